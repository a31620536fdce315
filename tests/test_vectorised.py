"""The plain-numpy solver (drillsim.solver.vectorised) against the compiled one: the same scheme,
so the same numbers.

numpy's SIMD exp/log/pow differ from the kernels' (libmvec's exp and log through
drillsim.vector_math, the C library's pow) in the last bit for some arguments; with
`kernel_functions()` the vectorised laws use the kernels' own and
the two solvers are bit-identical, which is checked too (a stronger check than a tolerance).
"""

import numba
import numpy as np
import pytest

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import kernels as K
from drillsim.solver import layout as L
from drillsim.solver import vectorised as V
from drillsim.solver.stepper import Workspace

TOL = 1e-9

# bit-identity needs the compiled kernels' scalar pow and sin to be the C library's, as Python's
# math module does; numba linked against Intel's SVML may call others
needs_libm = pytest.mark.skipif(bool(getattr(numba.config, "USING_SVML", False)),
                                reason="numba uses SVML: its elementary functions are not the C library's")


@pytest.fixture(scope="module")
def fig9():
    return Simulation(load_scenario("fig9"))


@pytest.fixture(scope="module")
def fig12():
    """The J well: inclination, build-up curvature, so contact forces and friction are on."""
    return Simulation(load_scenario("fig12"))


def _clone(sim):
    """A second Simulation in exactly sim's state (same model and steady state)."""
    other = Simulation(sim.model.scenario, steady=sim.steady)
    other.restore(sim.snapshot())
    return other


def _differences(sim, vs, rows_numba, rows_vec, n_steps):
    """Largest relative differences, vectorised against compiled, by what is compared."""
    def rel(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return float(np.max(np.abs(a - b) / np.where(b != 0.0, np.abs(b), 1.0)))

    u_scale = np.max(np.abs(sim.U), axis=1, keepdims=True)
    gross = sim.model.params[L.P_RHO0] * sim.model.params[L.P_QNOM] * sim.dt * n_steps
    col_scale = np.max(np.abs(rows_numba), axis=0)
    return {
        "U": float(np.max(np.abs(vs.U - sim.U) / u_scale)),     # per field, of its largest value
        "rho": rel(vs.rho, sim.rho),
        "bstate": rel(vs.bstate, sim.bstate),
        "diag": rel(vs.diag, sim.ws.diag),
        "rows": float(np.max(np.abs(rows_vec - rows_numba) / np.where(col_scale > 0, col_scale, 1.0))),
        "pumped": abs(vs.totals[0] - sim.ws.totals[0]) / gross,
        "steps": abs(vs.totals[1] - sim.ws.totals[1]) + abs(vs.step_index - sim.step_index),
    }


def _run_both(sim, n_steps):
    """Advance a clone of sim by the compiled solver and the vectorised one; their differences."""
    numba_sim = _clone(sim)
    vs = V.VectorisedStepper(sim)
    rows_numba = numba_sim.advance(n_steps)
    rows_vec = vs.advance(n_steps)
    assert rows_numba.shape == rows_vec.shape and len(rows_numba) > 0
    return _differences(numba_sim, vs, rows_numba, rows_vec, n_steps), numba_sim, vs


def _pulsed(sim):
    """sim's steady state with smooth pulses in every field (mud velocity and mass in pipe and
    annulus, axial velocity and strain, angular velocity and twist) so that waves run through
    the string and the fluids, and through both ends, during the comparison."""
    pulsed = _clone(sim)
    s = sim.model.well.md
    U = pulsed.U
    bump = np.exp(-((s - 0.5 * s[-1]) / 150.0) ** 2)
    near_bit = np.exp(-((s - s[-1]) / 100.0) ** 2)
    U[L.V_I] += 0.05 * bump
    U[L.M_I] *= 1.0 + 2e-4 * near_bit
    U[L.V_O] -= 0.03 * bump
    U[L.M_O] *= 1.0 - 1e-4 * bump
    U[L.U_AX] += 2e-3 * bump
    U[L.EPS] *= 1.0 + 1e-2 * near_bit
    U[L.OMEGA] += 0.5 * bump
    U[L.THETA] *= 1.0 + 1e-2 * bump
    return pulsed


@pytest.mark.parametrize("case", ["fig9", "fig12"])
def test_200_steps_from_steady_state_match_compiled(case, fig9, fig12):
    """200 steps (1/3 s) from the steady state of fig9 and of the J well fig12, numpy's own
    elementary functions: vectorised and compiled agree to ≤ 1e-9 relative on U (per field, of
    its largest value), ρ, the boundary state, the diagnostics (per entry), the output rows
    (per column) and the pumped mass (of the mass pumped).

    Measured max differences (U, ρ, bstate, diag, rows): fig9 1.5e-11, 4.9e-16, 4.5e-12,
    3.4e-12, 9.9e-12; fig12 1.1e-11, 3.3e-16, 1.0e-11, 9.6e-12, 1.5e-11 — all from the last bit
    of exp, log and pow (with the kernels' functions they vanish: the tests below)."""
    sim = fig9 if case == "fig9" else fig12
    diff, _numba_sim, _vs = _run_both(sim, 200)
    print(case, {k: f"{v:.2e}" for k, v in diff.items()})
    assert diff["steps"] == 0
    for key in ("U", "rho", "bstate", "diag", "rows", "pumped"):
        assert diff[key] <= TOL, (key, diff[key])


@needs_libm
@pytest.mark.parametrize("case", ["fig9", "fig12"])
def test_200_steps_of_a_transient_bit_identical_with_the_kernels_functions(case, fig9, fig12):
    """200 steps from the steady state with pulses in every field (_pulsed: waves through the
    string and both fluids, reflected at both ends), the kernels' exp/log/pow in the
    vectorised laws: U, ρ, bstate, diagnostics, output rows and pumped mass bit-identical to the
    compiled solver (measured max difference 0). With numpy's functions the fig9 transient
    amplifies their last-bit differences to 2e-8 of max |u| (fig12: 3e-10): see the next test."""
    base = fig9 if case == "fig9" else fig12
    sim = _pulsed(base)
    with V.kernel_functions():
        diff, numba_sim, vs = _run_both(sim, 200)
    print(case, {k: f"{v:.2e}" for k, v in diff.items()})
    assert all(v == 0.0 for v in diff.values()), diff
    assert np.array_equal(vs.U, numba_sim.U) and np.array_equal(vs.bstate, numba_sim.bstate)
    # the comparison saw a transient, not a state at rest
    moved = np.max(np.abs(numba_sim.U - base.U), axis=1) / np.max(np.abs(base.U), axis=1)
    assert np.all(moved > 1e-5), moved


@needs_libm
def test_across_the_hardening_bit_identical_with_the_kernels_functions(fig9):
    """fig9 from 0.95 s (advanced by the compiled solver) for 200 steps, across the rock
    hardening at t = 1 s, to 1.283 s, with the kernels' exp/log/pow in the vectorised
    laws: every U, ρ, boundary state, diagnostic, output row and the pumped mass are
    bit-identical (measured max difference 0).

    With numpy's own functions the last-bit differences grow in this window: from ≈ 1.09 s the
    fig9 solution amplifies round-off in the axial velocity, at grid scale (the compiled solver
    alone: a 1e-13 relative change of one cell's v_i at 0.95 s becomes 8.7e-5 of max |u| by
    1.283 s; 3.8e-12 at Courant 0.45), vectorised against compiled 3e-3 — so a tolerance
    comparison of two exp implementations is meaningful there only up to ≈ 1.08 s: see the
    next test."""
    sim = _clone(fig9)
    sim.advance(570)
    with V.kernel_functions():
        diff, numba_sim, vs = _run_both(sim, 200)
    print({k: f"{v:.2e}" for k, v in diff.items()})
    assert numba_sim.time > 1.0 > sim.time
    assert numba_sim.ws.inputs[L.IN_E] == 180e6 and vs.inputs[L.IN_E] == 180e6
    assert all(v == 0.0 for v in diff.values()), diff
    assert np.array_equal(vs.U, numba_sim.U) and np.array_equal(vs.bstate, numba_sim.bstate)


def test_across_the_hardening_numpy_functions(fig9):
    """fig9 from 0.95 s for 60 steps, across the hardening at 1 s, to 1.05 s, numpy's own
    functions: agreement ≤ 1e-9 (measured max: U 3.3e-11, bstate, diag ≤ 2e-12)."""
    sim = _clone(fig9)
    sim.advance(570)
    diff, numba_sim, _vs = _run_both(sim, 60)
    print({k: f"{v:.2e}" for k, v in diff.items()})
    assert numba_sim.ws.inputs[L.IN_E] == 180e6
    assert diff["steps"] == 0
    for key in ("U", "rho", "bstate", "diag", "rows", "pumped"):
        assert diff[key] <= TOL, (key, diff[key])


def _stage_state(sim):
    """A state that takes every branch of the cell laws: reversed, zero and creeping
    (Re_G < 1) mud flow, deviations from equilibrium of both signs for the limiters."""
    U = _pulsed(sim).U.copy()
    rng = np.random.default_rng(7)
    U *= 1.0 + 1e-5 * rng.standard_normal(U.shape)
    U[L.V_I, 10:20] *= -1.0
    U[L.V_I, 20] = 0.0
    U[L.V_O, 30:35] = 1e-7
    U[L.V_O, 35] = 0.0
    U[L.U_AX, 40:45] = 0.0
    U[L.OMEGA, 46] = 0.0
    return U


@pytest.mark.parametrize("order,limiter", [(2, L.LIMITER_MC), (2, L.LIMITER_MINMOD),
                                           (2, L.LIMITER_SUPERBEE), (2, L.LIMITER_VANLEER),
                                           (1, L.LIMITER_MC)])
@pytest.mark.parametrize("libm", [pytest.param(True, marks=needs_libm), False])
def test_one_stage_every_branch(order, limiter, libm, fig12):
    """reconstruct, interface_fluxes and cell_rates on a state with every branch taken
    (_stage_state), every limiter and first order: bit-identical to the kernels with the C
    library's functions; with numpy's, within 1e-9 of each row's largest value (measured
    ≤ 3.2e-11, in σ)."""
    m = fig12.model
    params = m.params.copy()
    params[L.P_ORDER] = float(order)
    params[L.P_LIMITER] = float(limiter)
    U = _stage_state(fig12)
    n = U.shape[1]
    ws = Workspace(n)
    rho_numba = fig12.rho.copy()
    rho_vec = fig12.rho.copy()
    K.reconstruct(U, rho_numba, m.cells, m.faces, params, ws.aux, ws.q, ws.slope, ws.sigma,
                  ws.q_left, ws.q_right)
    face_top = ws.q_left[:, 0] + 0.01 * np.abs(ws.q_left[:, 0])
    face_bottom = ws.q_right[:, -1] - 0.01 * np.abs(ws.q_right[:, -1])
    K.interface_fluxes(U, ws.q_left, ws.q_right, ws.aux, m.cells, m.faces, params, face_top,
                       face_bottom, ws.flux)
    K.cell_rates(U, ws.flux, ws.slope, ws.aux, m.cells, m.faces, params, ws.dudt)
    assert np.any(ws.sigma != 0.0) == (order == 2)

    def vectorised():
        aux, q, slope, sigma, q_left, q_right = V.reconstruct(U, rho_vec, m.cells, m.faces, params)
        flux = V.interface_fluxes(U, q_left, q_right, aux, m.cells, m.faces, params, face_top,
                                  face_bottom)
        dudt = V.cell_rates(U, flux, slope, aux, m.cells, m.faces, params)
        return {"rho": rho_vec, "aux": aux, "q": q, "slope": slope, "sigma": sigma,
                "q_left": q_left, "q_right": q_right, "flux": flux, "dudt": dudt}

    if libm:
        with V.kernel_functions():
            got = vectorised()
    else:
        got = vectorised()
    want = {"rho": rho_numba, "aux": ws.aux[:K.N_AUX_CELL], "q": ws.q, "slope": ws.slope, "sigma": ws.sigma,
            "q_left": ws.q_left, "q_right": ws.q_right, "flux": ws.flux, "dudt": ws.dudt}
    worst = {}
    for key, b in want.items():
        a = got[key]
        assert a.shape == b.shape, key
        if libm:
            assert np.array_equal(a, b), (key, np.argwhere(a != b)[:5])
        else:
            scale = np.max(np.abs(b), axis=-1, keepdims=True)
            worst[key] = float(np.max(np.abs(a - b) / np.where(scale > 0, scale, 1.0)))
            assert worst[key] <= TOL, (key, worst[key])
    print(order, limiter, worst)


@pytest.mark.parametrize("law", ["_hb_loss", "_contact_force", "_face_pressure"])
def test_the_comparison_detects_a_wrong_law(law, fig12, monkeypatch):
    """The check can fail: one cell law of the vectorised solver off by 1e-7 relative (the mud
    friction, the soft-string contact force, the face pressures) makes the 200-step comparison
    from the J well's steady state miss the 1e-9 tolerance (measured: 2.3e-7, 8.9e-8, 3.2e-6)."""
    exact = getattr(V, law)
    monkeypatch.setattr(V, law, lambda *args: exact(*args) * (1.0 + 1e-7))
    diff, _numba_sim, _vs = _run_both(fig12, 200)
    print(law, {k: f"{v:.2e}" for k, v in diff.items()})
    assert max(diff[k] for k in ("U", "rho", "bstate", "diag", "rows")) > 10 * TOL
