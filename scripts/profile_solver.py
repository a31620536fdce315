"""Where one solver stage spends its time: the compiled kernels timed one by one on a real state.

    python scripts/profile_solver.py                 # fig9 at t = 48 s (stick-slip), a table
    python scripts/profile_solver.py --t 3 --json
    python scripts/profile_solver.py --friction table   # the solver with numerics.friction = "table"

Runs `scenario` (default fig9) from its steady state to `--t` simulated seconds, then times, in
loops of `--calls` calls (fastest of `--repeat` loops), on that state:

* the stage's parts: `kernels.reconstruct`, `kernels.interface_fluxes`, `kernels.cell_rates`,
  and one whole Heun step (`stepper.step`, two stages, both closures and the update);
* inside the reconstruction, per cell, the parts it is made of, the kernels' own functions on
  the same arrays: the density Newton (passes over the cells), the fluid's cell
  quantities, the two momentum-flux rows (logarithms in SIMD lanes), the two Herschel–Bulkley
  friction rows (`hb_loss_row`; and the tabulated law's, `hb_loss_tabulated_row`, on the same
  state), the four face-pressure rows (exponentials in SIMD lanes), the
  string's loads, and the limited slopes and faces of the eight fields.

Numbers are wall nanoseconds per cell (µs for the whole kernels) on one core; the machine's
noise shows as the spread between runs, so compare rows of one run. docs/performance.md has a
run and the sampling profiles (perf, py-spy) beside it.
"""

import argparse
import json
import time

import numba

from drillsim.monolithic import Simulation
from drillsim.physics.rheology import hb_loss_row, hb_loss_tabulated_row
from drillsim.scenario import load_scenario
from drillsim.solver import kernels as K
from drillsim.solver import layout as L
from drillsim.solver.model import build_model
from drillsim.solver.stepper import step

_jit = numba.njit(error_model="numpy")


@_jit
def _newton(U, rho, guess, cells, params, aux):
    for k in range(2):  # from the same guess every call
        for j in range(U.shape[1]):
            rho[k, j] = guess[k, j]
    K._densities_of_cells(U, rho, cells, params, aux, K.A_WORK0)


@_jit
def _losses(U, rho, cells, params, aux):
    mud = (L.C_HB_K, L.C_HB_N, L.C_HB_A, L.C_HB_B, L.C_HB_REC)
    hb_loss_row(U, L.V_I, rho, 0, cells, L.C_HBI_YIELD, L.C_HBI_SHEAR, L.C_HBI_DHYD, *mud,
                aux, K.A_WORK0, K.A_WORK1, K.A_WORK2, K.A_LOSSI)
    hb_loss_row(U, L.V_O, rho, 1, cells, L.C_HBO_YIELD, L.C_HBO_SHEAR, L.C_HBO_DHYD, *mud,
                aux, K.A_WORK0, K.A_WORK1, K.A_WORK2, K.A_LOSSO)


@_jit
def _losses_table(U, rho, cells, params, aux):
    hb_loss_tabulated_row(U, L.V_I, rho, 0, cells, L.C_HBI_YIELD, L.C_HBI_SHEAR, L.C_HBI_DHYD, L.C_HB_K,
                          L.C_HB_N, params, L.P_TABLE, aux, K.A_WORK0, K.A_WORK1, K.A_WORK2, K.A_LOSSI)
    hb_loss_tabulated_row(U, L.V_O, rho, 1, cells, L.C_HBO_YIELD, L.C_HBO_SHEAR, L.C_HBO_DHYD, L.C_HB_K,
                          L.C_HB_N, params, L.P_TABLE, aux, K.A_WORK0, K.A_WORK1, K.A_WORK2, K.A_LOSSO)


@_jit
def _momentum_fluxes(U, rho, cells, params, q):
    # the rows hold ρ/ρ0 on entry (as _fluid_cell_quantities leaves them)
    for j in range(U.shape[1]):
        q[L.Q_RI, j] = rho[0, j] / params[L.P_RHO0]
        q[L.Q_RO, j] = rho[1, j] / params[L.P_RHO0]
    K._momentum_fluxes(q, L.Q_RI, U, L.V_I, cells, params[L.P_G])
    K._momentum_fluxes(q, L.Q_RO, U, L.V_O, cells, params[L.P_G])


@_jit
def _face_pressures(aux, q_left, q_right, cells, faces, params):
    K._face_pressures_of_cells(q_left, 0, q_right, 0, aux, K.A_PIL, K.A_PIR, K.A_POL, K.A_POR, cells, faces, params, 1)


@_jit
def _slopes_and_faces(q, slope, cells, params, sigma, q_left, q_right):
    K._slopes_and_faces(q, slope, cells, params, sigma, q_left, q_right, 0, L.N_RECON, 1)  # one run


def _best(fun, args, calls, repeat):
    fun(*args)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fun(*args)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def profile(scenario="fig9", t=48.0, calls=2000, repeat=5, friction="exact"):
    """{"cells", "t_s", "kernels_us": {...}, "reconstruction_ns_per_cell": {...}}; the solver with
    the friction law `friction` (numerics.friction)."""
    sim = Simulation(load_scenario(scenario, overrides=[f'numerics.friction="{friction}"']))
    table_params = build_model(load_scenario(scenario, overrides=['numerics.friction="table"'])).params
    sim.advance(max(1, int(round(t / sim.dt))))
    m, ws = sim.model, sim.ws
    n = m.n_cells
    U, rho = sim.U.copy(), sim.rho.copy()
    bstate = sim.bstate.copy()
    recon = (U, rho, m.cells, m.faces, m.params, ws.aux, ws.q, ws.slope, ws.sigma, ws.q_left, ws.q_right)
    K.reconstruct(*recon)
    parts = {
        "reconstruct": _best(K.reconstruct, recon, calls, repeat),
        "interface_fluxes": _best(K.interface_fluxes, (U, ws.q_left, ws.q_right, ws.aux, m.cells, m.faces,
                                                       m.params, ws.face_top, ws.face_bottom, ws.flux),
                                  calls, repeat),
        "cell_rates": _best(K.cell_rates, (U, ws.flux, ws.slope, ws.aux, m.cells, m.faces, m.params, ws.dudt),
                            calls, repeat),
    }

    def one_step():
        # from the same state every time: the step is in place
        U[:] = sim.U
        bstate[:] = sim.bstate
        step(U, rho, bstate, ws.inputs, m.dt, sim.ports, ws.bvel, sim.element, sim.element_params, m.cells,
             m.faces, m.params,
             *ws.arrays()[:9], ws.face_top, ws.face_bottom, ws.b1, ws.b2, ws.diag, ws.totals,
             ws.ctx_top, ws.ctx_bottom, ws.bitlaw, ws.nozzle)

    parts["step (two stages, closures, update)"] = _best(one_step, (), max(1, calls // 2), repeat)
    U[:] = sim.U
    K.reconstruct(*recon)
    # each part on copies of the reconstruction's own arrays, so that repeating it repeats the
    # same work (the parts that transform rows in place recompute their inputs first)
    aux, q, slope = ws.aux.copy(), ws.q.copy(), ws.slope.copy()
    sigma, q_left, q_right = ws.sigma.copy(), ws.q_left.copy(), ws.q_right.copy()
    laws = {
        "density Newton (passes over the cells)": _best(_newton, (U, rho.copy(), rho, m.cells, m.params, aux),
                                                        calls, repeat),
        "fluid cell quantities (P, 1/m, Z, W)": _best(K._fluid_cell_quantities, (U, m.cells, m.params, aux, q),
                                                      calls, repeat),
        "momentum fluxes (log rows x 2)": _best(_momentum_fluxes, (U, rho, m.cells, m.params, q), calls, repeat),
        "friction, pipe + annulus (hb_loss_row x 2)": _best(_losses, (U, rho, m.cells, m.params, aux),
                                                            calls, repeat),
        "friction table, pipe + annulus (x 2)": _best(_losses_table, (U, rho, m.cells, table_params, aux),
                                                      calls, repeat),
        "face pressures (exp rows x 4)": _best(_face_pressures, (aux, ws.q_left, ws.q_right, m.cells, m.faces, m.params),
                                               calls, repeat),
        "string loads (T_e, contact force, friction)": _best(K._string_loads, (U, m.cells, m.params, aux, q, slope),
                                                             calls, repeat),
        "slopes and faces, 8 fields": _best(_slopes_and_faces, (ws.q, ws.slope, m.cells, m.params, sigma,
                                                                q_left, q_right), calls, repeat),
    }
    return {"scenario": scenario, "friction": friction, "cells": n, "t_s": sim.time,
            "kernels_us": {k: v * 1e6 for k, v in parts.items()},
            "reconstruction_ns_per_cell": {k: v * 1e9 / n for k, v in laws.items()},
            "reconstruct_ns_per_cell": parts["reconstruct"] * 1e9 / n}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="fig9")
    ap.add_argument("--t", type=float, default=48.0, help="simulated seconds before profiling (default 48)")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--friction", default="exact", choices=("exact", "table"),
                    help="the solver's friction law (numerics.friction; default exact)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = profile(args.scenario, args.t, args.calls, args.repeat, args.friction)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{res['scenario']} at t = {res['t_s']:.2f} s, {res['cells']} cells, friction {res['friction']}")
    for k, v in res["kernels_us"].items():
        print(f"  {k:<46} {v:8.1f} µs")
    print(f"  reconstruction per cell: {res['reconstruct_ns_per_cell']:.0f} ns, of which")
    for k, v in res["reconstruction_ns_per_cell"].items():
        print(f"    {k:<44} {v:8.1f} ns")


if __name__ == "__main__":
    main()
