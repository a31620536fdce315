"""Rows of Simulation(sc).advance(n) for every shipped scenario (fig9 60 s, the others 20 s):
`save DIR` writes them, `check DIR` compares today's rows with the saved ones exactly, on the
columns the saved rows have (time, the diagnostics and the boundary state of that layout)."""

import sys

import numpy as np

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver import layout as L

SCENARIOS = {"fig9": 60.0, "fig10": 20.0, "fig11": 20.0, "fig12": 20.0, "fig13": 20.0, "paper": 20.0}


def rows(name, t_end):
    sc = load_scenario(name)
    sim = Simulation(sc)
    return sim.advance(int(round(t_end / sim.dt)))


def main(action, where):
    bad = 0
    for name, t_end in SCENARIOS.items():
        out = rows(name, t_end)
        path = f"{where}/{name}.npz"
        if action == "save":
            np.savez(path, rows=out, n_diag=L.N_DIAG, n_bstate=L.N_BSTATE)
            print(name, out.shape, "saved", flush=True)
            continue
        old = np.load(path)
        ref, nd, nb = old["rows"], int(old["n_diag"]), int(old["n_bstate"])
        new = np.concatenate([out[:, :1 + nd], out[:, L.ROW_BSTATE:L.ROW_BSTATE + nb]], axis=1)
        same = ref.shape == new.shape and np.array_equal(ref, new)
        bad += not same
        print(name, ref.shape, "identical" if same else "DIFFERENT", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
