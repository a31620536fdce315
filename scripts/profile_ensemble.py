"""Where an ensemble's time goes (solver.ensemble): the stage's parts timed one by one on a
real state of K fig9 runs side by side, in ns per run and cell, for K = 1 and larger K.

    python scripts/profile_ensemble.py [--k 1 8 32] [--json]

Each part is a loop of calls (fastest of 5 loops): the reconstruction over all columns, the
interior Riemann solutions, the cell rates, and a whole step (both stages, every run's two
closures, the update); "closures and update" is the step less twice the three cell parts.
"""

import argparse
import json
import time

import numpy as np

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver.ensemble import Ensemble, step_lanes
from drillsim.solver.kernels import cell_rates, interior_fluxes, reconstruct


def _best(call, loops):
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(loops):
            call()
        best = min(best, (time.perf_counter() - t0) / loops)
    return best


def profile(k, loops=200):
    scenarios = [load_scenario("fig9", overrides={"bit.wob_initial": 30e3 + 1e3 * i}) for i in range(k)]
    e = Ensemble([Simulation(sc) for sc in scenarios])
    e.advance(60)
    per = 1e9 / (k * e.n_cells)

    def recon():
        reconstruct(e.U, e.rho, e.cells, e.faces, e.params, e.aux, e.q, e.slope, e.sigma, e.q_left, e.q_right)

    def interior():
        interior_fluxes(e.U, e.q_left, e.q_right, e.aux, e.cells, e.faces, e.params, e.flux)

    def rates():
        cell_rates(e.U, e.flux, e.slope, e.aux, e.cells, e.faces, e.params, e.dudt)

    U0, b0 = e.U.copy(), e.bstate.copy()

    def step():
        step_lanes(e.U, e.rho, e.bstate, e.inputs, e.dt, e.ports, e.bvel, e.element, e.element_params, e.cells,
                   e.faces, e.params,
                   e.run_params, e.alive, e.aux, e.q, e.slope, e.sigma, e.q_left, e.q_right, e.flux, e.dudt,
                   e.u1, e.face_top, e.face_bottom, e.b1, e.b2, e.diag, e.totals, e.ctx_top, e.ctx_bottom,
                   e.bitlaw, e.nozzle, e.net1, e.net2)

    recon()
    parts = {"reconstruction, per stage": _best(recon, loops) * per,
             "interior Riemann solutions, per stage": _best(interior, loops) * per,
             "cell rates, per stage": _best(rates, loops) * per}
    whole = _best(step, max(1, loops // 4)) * per
    e.U[...], e.bstate[...] = U0, b0
    parts["one step"] = whole
    parts["closures and update, per step"] = whole - 2 * sum(v for key, v in parts.items() if "stage" in key)
    return parts


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 8, 32])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = {k: profile(k) for k in args.k}
    if args.json:
        print(json.dumps(res, indent=2))
        return
    names = list(next(iter(res.values())))
    width = max(len(n) for n in names)
    print(f"{'ns per run and cell':<{width}}  " + "  ".join(f"K = {k:>3}" for k in res))
    for n in names:
        print(f"{n:<{width}}  " + "  ".join(f"{res[k][n]:7.1f}" for k in res))


if __name__ == "__main__":
    main()
