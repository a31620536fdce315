"""Result containers of the modal analysis and their text reports: Modes (eigenvalues of one
modal problem), StabilityResult (first torsional mode against the linearised bottom), LineModes
and LineStability (modes of the coupled lines, per grid and extrapolated)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drillsim.modal.common import TWO_PI


@dataclass
class Modes:
    """Eigenvalues λ = σ + iω_d (1/s) of one modal problem, sorted by Im λ (perturbations
    ∝ e^{λt}; σ > 0 grows)."""
    eigenvalues: np.ndarray
    description: str = ""

    @property
    def periods(self) -> np.ndarray:
        """T = 2π / Im λ (s)."""
        return TWO_PI / np.imag(self.eigenvalues)

    @property
    def growth_rates(self) -> np.ndarray:
        """σ = Re λ (1/s), > 0 grows."""
        return np.real(self.eigenvalues)

    @property
    def angular_frequencies(self) -> np.ndarray:
        return np.imag(self.eigenvalues)

    def __str__(self):
        rows = [f"{self.description}:"]
        for lam in self.eigenvalues:
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s")
        return "\n".join(rows)


@dataclass
class StabilityResult:
    """The first torsional mode with the linearised bottom."""
    eigenvalue: complex
    free_eigenvalue: complex        # the same mode with a free bottom (Y = 0)
    admittance: complex             # Y at the eigenvalue
    admittance_at_free: complex     # Y(iω_0) at the undamped frequency
    modal_inertia: float            # J* = ∫ρI_p φ² ds / φ(L)² of the free mode (kg·m²)
    sigma_estimate: float           # first-order estimate −Re Y(iω_0)/(2 J*)
    options: dict

    @property
    def period(self):
        """2π/Im λ (s); inf for a non-oscillatory (real) root."""
        if abs(self.eigenvalue.imag) < 1e-9:
            return math.inf
        return TWO_PI / self.eigenvalue.imag

    @property
    def growth_rate(self):
        return self.eigenvalue.real

    def __str__(self):
        return (f"T = {self.period:.4f} s, sigma = {self.growth_rate:+.5f} 1/s "
                f"(estimate {self.sigma_estimate:+.5f}; Y(iω0) = {self.admittance_at_free.real:+.2f}"
                f"{self.admittance_at_free.imag:+.2f}i N·m·s; {self.options})")


@dataclass
class LineModes:
    """Eigenvalues of a LineSystem with the share of each field group in the mode's energy
    (E-weighted: axial, fluid, torsion; the bottom unknowns carry none but the rotor's)."""
    eigenvalues: np.ndarray
    fractions: np.ndarray      # (n_modes, 3): axial, fluid, torsion
    h: float
    description: str = ""
    shares: np.ndarray | None = None   # (n_modes, 5) in SHARES order, where the vectors were at hand

    GROUPS = ("axial", "fluid", "torsion")
    # what moves in a mode: its energy by part of the system (the rotor apart from the string)
    SHARES = ("torsion", "axial", "pipe_mud", "annulus_mud", "rotor")

    @property
    def periods(self):
        return TWO_PI / np.imag(self.eigenvalues)

    @property
    def growth_rates(self):
        return np.real(self.eigenvalues)

    def kind(self, i):
        return self.GROUPS[int(np.argmax(self.fractions[i]))]

    def __str__(self):
        rows = [f"{self.description} (h = {self.h} m):"]
        for i, lam in enumerate(self.eigenvalues):
            f = self.fractions[i]
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s   "
                        f"axial {f[0]:.2f} fluid {f[1]:.2f} torsion {f[2]:.2f}")
        return "\n".join(rows)


@dataclass
class LineStability:
    """Modes of the coupled lines in a band, on several grids and extrapolated to h → 0."""
    modes: LineModes                 # extrapolated eigenvalues, energy shares of the finest grid
    by_grid: dict                    # h → eigenvalues matched to modes.eigenvalues
    options: dict

    @property
    def torsional(self):
        """Indices of the modes with most of their energy in torsion, by period (longest first)."""
        idx = [i for i in range(len(self.modes.eigenvalues)) if self.modes.kind(i) == "torsion"]
        return sorted(idx, key=lambda i: self.modes.eigenvalues[i].imag)

    def growing(self):
        return [i for i in range(len(self.modes.eigenvalues)) if self.modes.eigenvalues[i].real > 0]

    def refinement_error(self, i):
        """|λ(finest) − λ(extrapolated)|: the size of the discretisation error left."""
        hs = sorted(self.by_grid)
        return abs(self.by_grid[hs[0]][i] - self.modes.eigenvalues[i])

    def __str__(self):
        hs = sorted(self.by_grid)
        rows = [f"coupled lines, h = {hs} m → 0 ({self.options}):"]
        for i, lam in enumerate(self.modes.eigenvalues):
            f = self.modes.fractions[i]
            rows.append(f"  T = {TWO_PI / lam.imag:8.4f} s   sigma = {lam.real:+.5f} 1/s   "
                        f"(h = {hs[0]}: {self.by_grid[hs[0]][i].real:+.5f})   "
                        f"axial {f[0]:.2f} fluid {f[1]:.2f} torsion {f[2]:.2f}")
        return "\n".join(rows)
