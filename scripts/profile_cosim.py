"""Where a co-simulated step spends its time: line_profiler on the coordinator, the slaves and
the units, and the same step timed without it.

    python scripts/profile_cosim.py                  # fig9, 2 s of Gauss–Seidel steps, a table
    python scripts/profile_cosim.py --lines          # and line_profiler's per-line report
    python scripts/profile_cosim.py --json
    python scripts/profile_cosim.py --algorithm iterative

Needs the FMUs (`python build_fmu.py`) and line_profiler (`pip install -e '.[profile]'`).
The four FMUs run in this process (pythonfmu loads the slaves into the host's interpreter), so
line_profiler sees the coordinator's Python, pythonfmu's calls into the slaves, and the units'
steps down to the compiled calls. It runs `--warm` simulated seconds unprofiled (kernels
loaded, buffers made), times `--t` seconds of steps plain (fastest of `--repeat`), then the
same steps under line_profiler. The solver alone is timed on the monolithic solver (its closures
also solve the partners' laws, so it is if anything dearer than the string's own), one call a
step as the string's unit makes them.

The profiler's own cost is about a microsecond per traced line, so its totals overstate the
Python against the compiled calls it cannot look into (one line each); the plain timing is the
step's real cost, the per-function table is where inside the Python that cost sits, and
`string solver (advance)` is the one line that is the string's solver: the rest of a step is
the co-simulation's overhead. docs/performance.md has a run.
"""

import argparse
import importlib.util
import inspect
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _functions():
    """(label, function) for every Python function on a co-simulated step's path (every algorithm)."""
    from drillsim.cosim import coordinator as C
    from drillsim.cosim import master as M
    from drillsim.cosim import slave as S
    from drillsim.cosim import units as U
    from drillsim.monolithic import Simulation
    return [
        ("Coordinator.step", C.Coordinator.step),
        ("Coordinator._extrapolate", C.Coordinator._extrapolate),
        ("Coordinator._step_one", C.Coordinator._step_one),
        ("Coordinator._feed", C.Coordinator._feed),
        ("Master.feed", M.Master.feed),
        ("Master.advance", M.Master.advance),
        ("Coordinator._motor_and_bit", C.Coordinator._motor_and_bit),
        ("Instance.call", C.Instance.call),
        ("Instance.set_inputs", C.Instance.set_inputs),
        ("Instance.get_outputs", C.Instance.get_outputs),
        ("slave.set_real", S._SlaveMethods.set_real),
        ("slave.get_real", S._SlaveMethods.get_real),
        ("slave.do_step", S._SlaveMethods.do_step),
        ("slave._get_fmu_state", S._SlaveMethods._get_fmu_state),
        ("slave._set_fmu_state", S._SlaveMethods._set_fmu_state),
        ("Unit.check_step", U.Unit.check_step),
        ("Unit.solver_steps", U.Unit.solver_steps),
        ("Unit.nonfinite_outputs", U.Unit.nonfinite_outputs),
        ("Unit.snapshot", U.Unit.snapshot),
        ("_SolverUnit.snapshot", U._SolverUnit.snapshot),
        ("Unit.restore", U.Unit.restore),
        ("_SolverUnit.restore", U._SolverUnit.restore),
        ("StringHydraulicsUnit.step", U.StringHydraulicsUnit.step),
        ("StringHydraulicsUnit._publish", U.StringHydraulicsUnit._publish),
        ("DrawworksUnit.step", U.DrawworksUnit.step),
        ("PdmUnit.step", U.PdmUnit.step),
        ("BitUnit.step", U.BitUnit.step),
        ("Simulation.advance", Simulation.advance),
        ("Simulation.snapshot", Simulation.snapshot),
        ("Simulation.restore", Simulation.restore),
    ]


def _steps(coord, t0, n, h):
    t_start = time.perf_counter()
    for k in range(n):
        coord.step(t0 + k * h, h)
    return time.perf_counter() - t_start


def profile(models, scenario, t_span, warm, repeat, lines_out=None, algorithm="gauss-seidel"):
    from line_profiler import LineProfiler

    from drillsim.cosim.coordinator import Coordinator
    from drillsim.monolithic import Simulation
    from drillsim.scenario import load_scenario

    coord = Coordinator(Path(models) / "DrillingSystem.ssd", scenario=scenario, algorithm=algorithm)
    try:
        h = coord.step_size
        n_warm, n = int(round(warm / h)), int(round(t_span / h))
        _steps(coord, 0.0, n_warm, h)
        t = n_warm * h
        plain = []
        for _ in range(repeat):
            plain.append(_steps(coord, t, n, h))
            t += n * h
        # the solver alone on as many steps from the same time on, one call a step as the
        # string's unit makes them: the monolithic solver (the unit's own lives behind its FMU),
        # whose closures also solve the partners' laws, so if anything it costs more per step
        sim = Simulation(load_scenario(scenario))
        sim.advance(int(round(t / sim.dt)), last_only=True)
        solver = []
        for _ in range(repeat):
            t_start = time.perf_counter()
            for _k in range(n):
                sim.advance(1, last_only=True)
            solver.append(time.perf_counter() - t_start)

        lp = LineProfiler()
        funcs = _functions()
        for _label, fn in funcs:
            lp.add_function(fn)
        lp.enable_by_count()
        try:
            traced = _steps(coord, t, n, h)
        finally:
            lp.disable_by_count()
        stats = lp.get_stats()
    finally:
        coord.free()

    by_code = {}
    for (filename, _first_line, name), timings in stats.timings.items():
        by_code[(Path(filename).name, name)] = timings
    unit = stats.unit
    per_step = {}
    advance_line = None
    for label, fn in funcs:
        code = fn.__code__
        timings = by_code.get((Path(code.co_filename).name, getattr(code, "co_qualname", code.co_name)))
        if timings is None:
            continue
        total = sum(t for _ln, _hits, t in timings) * unit
        if total:
            per_step[label] = total / n * 1e6
        if label == "StringHydraulicsUnit.step":
            body, start = inspect.getsourcelines(fn)
            for ln, _hits, t_line in timings:
                if 0 <= ln - start < len(body) and "advance(" in body[ln - start]:
                    advance_line = t_line * unit / n * 1e6
    if lines_out is not None:
        lp.print_stats(stream=lines_out, stripzeros=True)
    return {
        "scenario": scenario, "algorithm": algorithm, "step_s": h, "steps": n,
        "step_us": min(plain) / n * 1e6,
        "string_solver_us": min(solver) / n * 1e6,
        "overhead_us": (min(plain) - min(solver)) / n * 1e6,
        "traced_step_us": traced / n * 1e6,
        "traced_us_per_step": per_step,
        "traced_string_solver_us": advance_line,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default=str(ROOT / "models"))
    ap.add_argument("--scenario", default="fig9")
    ap.add_argument("--algorithm", default="gauss-seidel", choices=("gauss-seidel", "iterative", "jacobi"))
    ap.add_argument("--t", type=float, default=2.0, help="simulated seconds timed and traced (default 2)")
    ap.add_argument("--warm", type=float, default=0.5, help="simulated seconds run first, untimed")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lines", action="store_true", help="print line_profiler's per-line report too")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not (Path(args.models) / "DrillingSystem.ssd").exists():
        sys.exit(f"{args.models}/DrillingSystem.ssd not found: build the FMUs first (python build_fmu.py)")
    if importlib.util.find_spec("line_profiler") is None:
        sys.exit("line_profiler is not installed: pip install -e '.[profile]'")
    res = profile(args.models, args.scenario, args.t, args.warm, args.repeat,
                  lines_out=sys.stdout if args.lines and not args.json else None, algorithm=args.algorithm)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{res['scenario']}, {res['algorithm']}, {res['steps']} steps of {res['step_s']:.6g} s")
    print(f"  a step, plain                              {res['step_us']:8.1f} µs")
    print(f"  the string's solver alone (same steps)     {res['string_solver_us']:8.1f} µs")
    print(f"  the rest: the co-simulation's overhead     {res['overhead_us']:8.1f} µs")
    print(f"  a step under line_profiler                 {res['traced_step_us']:8.1f} µs, of which (inclusive):")
    for k, v in res["traced_us_per_step"].items():
        print(f"    {k:<40} {v:8.1f} µs")
    if res["traced_string_solver_us"] is not None:
        print(f"    {'string solver (advance, one line)':<40} {res['traced_string_solver_us']:8.1f} µs")


if __name__ == "__main__":
    main()
