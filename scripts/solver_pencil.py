"""The solver's spectrum at the paper's point: the measurement behind tests/test_modal.py's
SOLVER_PENCIL.

    python scripts/solver_pencil.py            # MUSCL and first order, Δs = 10 and 5 m
    python scripts/solver_pencil.py --t-end 40

From the steady state the string's ω is kicked by 1e-4 rad/s; the run's stator speed, WOB and
PDM pressure drop are each fitted over 2–35 s by a matrix pencil (Hua–Sarkar), and for each of
the modes the coupled lines predict (3.04, 3.27, 1.50, 0.57 s) the pole nearest in period, from
the signal where it is strongest relative to that signal's largest pole, is printed
(period s, σ 1/s).
"""

import argparse

import numpy as np

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L
from drillsim.modal.pencil import matrix_pencil

MODES = (3.044, 3.270, 1.505, 0.569)
SIGNALS = (L.D_STATOR, L.D_WOB, L.D_PDM_DP)


def measure(reconstruction, cell_length, t_end, fit_end):
    sc = load_scenario("paper", overrides=[f"numerics.reconstruction={reconstruction!r}".replace("'", '"'),
                                           f"numerics.cell_length={cell_length}"])
    sim = Simulation(sc)
    sim.U[L.OMEGA] += 1e-4
    out = sim.advance(int(round(t_end / sim.dt)))
    t = out[:, 0]
    found = []
    for period in MODES:
        best = None
        for d in SIGNALS:
            poles = matrix_pencil(t, out[:, 1 + d], t1=fit_end)
            top = max(a for _l, a in poles)
            lam, a = min(poles, key=lambda p: abs(2 * np.pi / p[0].imag - period))
            if best is None or a / top > best[1]:
                best = (lam, a / top)
        found.append((2 * np.pi / best[0].imag, best[0].real, best[1]))
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=40.0)
    ap.add_argument("--fit-end", type=float, default=35.0)
    args = ap.parse_args()
    for scheme in ("muscl", "first_order"):
        for ds in (10.0, 5.0):
            found = measure(scheme, ds, args.t_end, args.fit_end)
            txt = ", ".join(f"({p:.3f}, {s:+.4f})" for p, s, _w in found)
            weights = " ".join(f"{w:.2g}" for _p, _s, w in found)
            print(f'("{scheme}", {ds}): [{txt}]   relative amplitudes {weights}')


if __name__ == "__main__":
    main()
