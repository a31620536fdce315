"""Modal analysis independent of the finite-volume solver: natural periods of the axial,
torsional and fluid systems from the geometry and boundary conditions, and the linear stability
of the torsional string against the linearised bit/motor boundary (MODEL.md §3–§8, §11).

Plain numpy/scipy, Python-side (not a hot loop). Nothing here calls the scheme; the steady
operating point (drillsim.steady) only supplies the point to linearise about.

Conventions
-----------
Perturbations go as e^{λt}, λ = σ + iω_d (complex frequency, 1/s). σ = Re λ is the growth
rate: σ > 0 grows, σ < 0 decays. The period is T = 2π/Im λ. For the undamped (lossless, energy
conserving) boundary conditions the roots lie on the imaginary axis and are found by a fine scan
of D(iω) on the real ω axis with brentq on each sign change; otherwise by a grid search of
|D(λ)| in the complex plane refined with a complex secant iteration (or by continuation from the
undamped root).

Uniform sections (transfer matrices)
------------------------------------
String, torsion (ω, B) and axial (u, T_e): a flow-like v and a force-like F with

    m ∂v/∂t = ∂F/∂s,   ∂F/∂t = k ∂v/∂s        torsion m = ρI_p, k = GI_p;  axial m = ρA*, k = EA*

(the vertical well has no Coulomb friction, f_n = 0; the pressure terms of the axial equation
and the Poisson coupling to the mud are left out). Speed c = sqrt(k/m), impedance Z = sqrt(mk)
= mc. Over a section of length ℓ, with γ = λℓ/c,

    [v(ℓ)]   [ cosh γ      sinh γ / Z ] [v(0)]        at λ = iω:  [ cos kℓ     i sin kℓ / Z ]
    [F(ℓ)] = [ Z sinh γ    cosh γ     ] [F(0)]                    [ i Z sin kℓ  cos kℓ      ]

Mud, pipe (k = i) and annulus (k = o), pressure and volume flow (p, Q), Q positive downward,
linearised about the steady flow with the friction slope r = (dp_loss/dv)/A (Pa·s/m⁴):

    ∂p/∂s = −(ρ/A) ∂Q/∂t − r Q,    ∂Q/∂s = −(A/(ρ c_eff²)) ∂p/∂t

series impedance z = λρ/A + r, shunt admittance y = λA/(ρc_eff²), Γ = sqrt(zy), Z_c = sqrt(z/y):

    [p(ℓ)]   [ cosh Γℓ          −Z_c sinh Γℓ ] [p(0)]
    [Q(ℓ)] = [ −sinh Γℓ / Z_c   cosh Γℓ      ] [Q(0)]

(c_eff the Korteweg speed of the compliant conduit, as the model's cells carry it; the
convective terms, Mach ≈ 0.002, and the pipe–annulus coupling through the wall are left out.)
Sections are joined by continuity of (v, F) or (p, Q) (eq. 29): the matrices multiply.
The entries are entire functions of λ (cosh and sinh/Z_c, Z_c sinh are even in the root), so the
determinants below have no branch cuts.

Left out of the transfer matrices (the solver has them): the mud's forces on the string
(pressure-gradient terms of the axial equation and the pressure part of T_e, i.e. the Poisson
force and the shoulder and end forces, the wall shear τ_pipe), the strain dependence of the
conduit areas, the wall's pipe–annulus compliance and Coulomb friction (zero in a vertical
well). The mud enters only through the motor (δQ̄ against Z_f). These couplings are NOT small
for the first torsional mode: the coupled lines below (coupled_line_system) include them all
and find the nearly neutral root of torsional_stability (σ = +0.002 1/s at 37 kN) replaced by a
growing/decaying pair (3.04 s, σ = +0.100; 3.27 s, σ = −0.102), which the solver reproduces.

The coupled lines (coupled_line_system, line_modes, coupled_line_stability, energy_bounds)
-----------------------------------------------------------------------------------------
The whole linear system along the string — mud in pipe and annulus (acoustic, friction
linearised about the steady flow, wall compliance), the axial string with the mud's pressure
forces (Poisson force and shoulder/end forces, fluid wall shear) and the strain in the conduit
areas, the torsional string, and the bit/PDM/nozzle/drum boundaries above — on a staggered,
energy-conserving finite-difference grid (h = 10 … 2.5 m; second order, eigenvalues by sparse
shift-invert Arnoldi, extrapolated to h → 0). It is independent of the finite-volume scheme. With
all couplings off it reproduces torsional_stability to 4e-6 1/s. Options switch it towards the
simplifications of an independent implementation (strain_law, elastic_walls, mud_density,
friction_slope, shoulders, displacement, motor_torque_lag; docs/validation.md tabulates them).

Boundary conditions as impedances
---------------------------------
top    torsion: rotary table speed prescribed, δω(0) = 0 ("fixed"), or "free" δB(0) = 0.
       axial: the drum J_w d(u(0)/r_w)/dt = r_w T_e(0) − B_w with the brake torque B_w following
       its control (it holds a force, not a position): δT_e(0) = M_w λ δu(0), M_w = J_w/r_w²
       ("drum"); or "fixed" δu(0) = 0, "free" δT_e(0) = 0.
       mud: the pump fixes the volume flow δQ_i(0) = 0; the wellhead fixes δp_o(0) = 0.
bottom torsion: δB(L) = −Y(λ) δω(L) (Y = 0 free, Y = ∞ fixed, Y from bit_boundary_impedance).
       axial: "clamped" δu(L) = 0, "free" δT_e(L) = 0, "bit" the bit law as a damper at fixed bit
       speed δT_e(L) = −δG_b = −K_b δu(L), K_b = ∂G_b/∂u = 2π a1/Ω.
       mud: continuity δQ_o(L) = −δQ_i(L) and the jump δp_i − δp_o = R_b δQ (+ k_p δB_m), with
       R_b = ∂(ΔP_I + ΔP_h)/∂Q = ξ_d ρ + ρ|Q|/(C_d² A_n²); limits "closed" (R_b → ∞) and
       "open" (R_b = 0).

Package layout (lower modules never import higher ones)
-------------------------------------------------------
common           TWO_PI and the scenario/steady-state input helpers
results          Modes, StabilityResult, LineModes, LineStability (result containers, reports)
roots            real-axis scan, complex secant, grid search, continuation
string_transfer  Section, string_sections, propagate, natural_modes
bottom_laws      BottomCoefficients, bottom_coefficients (PDM, bit, nozzle slopes)
axial            axial_modes, axial_input_impedance
fluid            FluidSection, fluid_sections, propagate_fluid, fluid_impedance, fluid_modes
bit_boundary     bit_boundary_impedance, bottom_linear_system, coupled_determinant, coupled_roots
torsion          torsional_modes
stability        modal_inertia, torsional_stability
line_system      LineSystem, coupled_line_system (the coupled lines' discretisation)
line_eigen       line_modes, line_modes_in_band, line_torsional_mode, richardson,
                 coupled_line_stability, energy_bounds
pencil           matrix_pencil: the poles of a run's signal (the solver's modes, to check against)
"""

from __future__ import annotations

# The package's public names (those of __all__ and the helpers used as modal.X, e.g. Section,
# natural_modes, fluid_sections), whichever submodule defines them.
from drillsim.modal.axial import axial_input_impedance, axial_modes
from drillsim.modal.bit_boundary import (
    bit_boundary_impedance, bottom_linear_system, coupled_determinant, coupled_roots,
)
from drillsim.modal.bottom_laws import BottomCoefficients, bottom_coefficients
from drillsim.modal.common import TWO_PI
from drillsim.modal.fluid import (
    FluidSection, fluid_bottom_states, fluid_impedance, fluid_modes, fluid_sections, propagate_fluid,
)
from drillsim.modal.line_eigen import (
    coupled_line_stability, energy_bounds, line_modes, line_modes_in_band, line_torsional_mode,
    richardson,
)
from drillsim.modal.line_system import BOTTOM_PRESETS, LINE_FIELDS, LineSystem, coupled_line_system
from drillsim.modal.results import LineModes, LineStability, Modes, StabilityResult
from drillsim.modal.stability import modal_inertia, torsional_stability
from drillsim.modal.string_transfer import Section, natural_modes, propagate, string_sections
from drillsim.modal.torsion import torsional_modes

__all__ = [
    "Modes", "BottomCoefficients", "StabilityResult",
    "torsional_modes", "axial_modes", "fluid_modes",
    "bottom_coefficients", "bit_boundary_impedance", "bottom_linear_system",
    "coupled_determinant", "coupled_roots", "torsional_stability",
    "LineSystem", "LineModes", "LineStability", "coupled_line_system", "line_modes",
    "line_modes_in_band", "line_torsional_mode", "coupled_line_stability", "energy_bounds",
    "richardson",
]
