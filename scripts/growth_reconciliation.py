"""The paper point's growing modes with this model switched, one simplification at a time and
combined, towards those of an independent implementation of the same model (docs/validation.md,
"The first torsional pair against an independent implementation").

    .venv/bin/python scripts/growth_reconciliation.py [--hs 10,5] [--solver]

For each switch: the first torsional pair (period, σ: the growing and the damped branch), the
fastest-growing mode of 1.3–1.7 s and that of 0.53–0.60 s, from drillsim.modal's coupled lines
on the grids hs, extrapolated to h → 0. --solver adds the finite-volume solver's first
torsional pair (MUSCL, Δs = 10 m, matrix pencil of the stator speed over 2–40 s after a kick
δω = 1e-4 rad/s) for the switches the solver has: rigid conduits (numerics.elastic_areas) and
the strain law T_e = EA*ε (ν = ½ in the pressure part of T_e only; the steady state recomputed).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from drillsim import modal
from drillsim.scenario import load_scenario
from drillsim.steady import steady_state
from drillsim.modal.pencil import matrix_pencil

TWO_PI = 2.0 * math.pi
COMBINED = dict(elastic_walls=False, strain_law="effective", mud_density="reference")


def switches(dt):
    """(label, coupled_line_system options) in the order of the table."""
    lag = dict(motor_torque_lag=dt)
    return [
        ("this model (MODEL.md)", {}),
        ("rigid conduits (A const, c = 1400 m/s)", dict(elastic_walls=False)),
        ("strain law T_e = EA*ε", dict(strain_law="effective")),
        ("constant density ρ0 (no convective terms either way)", dict(mud_density="reference")),
        ("friction slope secant p/v instead of ∂p/∂v", dict(friction_slope="secant")),
        ("no shoulder/end forces (Lamé strain: Poisson only)", dict(shoulders=False)),
        ("  no force at the joint", dict(shoulders={"top", "bit"})),
        ("  no force at the bit", dict(shoulders={"top", "joints"})),
        ("  no force at the top", dict(shoulders={"joints", "bit"})),
        ("displaced volume added (the reverse: both omit it)", dict(displacement=True)),
        ("motor torque lagged by Δt", lag),
        ("rigid + T_e = EA*ε (the solver's two switches)", dict(elastic_walls=False, strain_law="effective")),
        ("combined: rigid + T_e = EA*ε + ρ0 + lag", dict(COMBINED, **lag)),
        ("combined + secant friction slope", dict(COMBINED, friction_slope="secant", **lag)),
        ("combined, no mud friction", dict(COMBINED, friction=False, **lag)),
        ("this model, no mud friction", dict(friction=False)),
    ]


def summary(eigenvalues, fractions):
    """(growing, damped) of the first torsional pair and the 1.5 s and 0.57 s modes."""
    lam = np.asarray(eigenvalues)
    per = TWO_PI / lam.imag
    tors = [z for z, t, f in zip(lam, per, fractions) if 2.6 < t < 3.6 and f[2] > 0.5]
    tors = sorted(tors, key=lambda z: -z.real)
    pick = {}
    for name, (lo, hi) in (("1.5 s", (1.3, 1.7)), ("0.57 s", (0.53, 0.60))):
        cand = [z for z, t in zip(lam, per) if lo < t < hi]
        pick[name] = max(cand, key=lambda z: z.real) if cand else None
    return tors[0], (tors[-1] if len(tors) > 1 else None), pick["1.5 s"], pick["0.57 s"]


def fmt(z):
    return "—" if z is None else f"{TWO_PI / z.imag:.3f} s, {z.real:+.4f}"


def solver_pair(variant, t_end=40.0):
    """The solver's first torsional pair for 'default', 'rigid', 'effective', 'rigid+effective'."""
    from drillsim import steady as steady_mod
    from drillsim.monolithic import Simulation
    from drillsim.solver import layout as L
    over = ("numerics.elastic_areas=false",) if "rigid" in variant else ()
    sc = load_scenario("paper", overrides=over)
    build = steady_mod.build_model
    if "effective" in variant:
        def build_half(*a, **k):   # (1 − 2ν) = 0 in the pressure part of T_e: T_e = EA*ε
            m = build(*a, **k)
            m.params[L.P_NU] = 0.5
            return m
        steady_mod.build_model = build_half
    try:        # not through the on-disk cache: the variant is not the scenario
        st = steady_mod._computed_steady_state(sc)
    finally:
        steady_mod.build_model = build
    sim = Simulation(sc, steady=st)
    sim.U[L.OMEGA] += 1e-4
    out = sim.advance(int(round(t_end / sim.dt)))
    poles = matrix_pencil(out[:, 0], out[:, 1 + L.D_STATOR])
    poles = sorted([p for p in poles if 2.5 < TWO_PI / p[0].imag < 4.0], key=lambda p: -p[1])[:2]
    return sorted([p[0] for p in poles], key=lambda z: -z.real)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hs", default="10,5")
    ap.add_argument("--solver", action="store_true")
    args = ap.parse_args()
    hs = tuple(float(x) for x in args.hs.split(","))
    st = steady_state(load_scenario("paper"))
    print("| switch | 3 s pair, growing | damped partner | ~1.5 s mode | ~0.57 s mode | growing, h = 10 m |")
    print("|---|---|---|---|---|---|")
    for label, opts in switches(st.model.dt):
        res = modal.coupled_line_stability(st, (1.0, 12.0), hs=hs, sigma_min=-1.0, **opts)
        g, d, m15, m057 = summary(res.modes.eigenvalues, res.modes.fractions)
        coarse = res.by_grid[max(hs)]
        g10 = summary(coarse, res.modes.fractions)[0]
        print(f"| {label} | {fmt(g)} | {fmt(d)} | {fmt(m15)} | {fmt(m057)} | {fmt(g10)} |", flush=True)
    if args.solver:
        for variant in ("default", "rigid", "effective", "rigid+effective"):
            print(f"solver, {variant}: " + "; ".join(fmt(z) for z in solver_pair(variant)), flush=True)


if __name__ == "__main__":
    main()
