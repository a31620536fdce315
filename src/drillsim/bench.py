"""`drillsim bench`: what the solver costs on this machine, one core.

Every timing is a wall-clock measurement of a real run; start-up costs are measured in fresh
subprocesses (a cold numba cache is an empty temporary cache folder). Machines are noisy:
compare ratios, not absolute numbers, between runs.
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
from drillsim.solver.vectorised import VectorisedStepper

_STARTUP = """
import time, sys
t0 = time.perf_counter()
from drillsim.monolithic import Simulation
from drillsim.scenario import load_scenario
sim = Simulation(load_scenario("fig9"))
sim.advance(6)
print(time.perf_counter() - t0)
"""

_FMU_STARTUP = """
import time, sys, shutil
import fmpy
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
unzip = fmpy.extract(path)
t0 = time.perf_counter()
fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
t1 = time.perf_counter()
try:
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=float(md.defaultExperiment.stepSize))
    print(time.perf_counter() - t1)
except Exception:
    print("nan")
print(t1 - t0)
fmu.terminate()
fmu.freeInstance()
shutil.rmtree(unzip, ignore_errors=True)
"""


# the FMUs whose warm start-up is measured (Drawworks: like Bit, the lightest)
FMU_STARTUP_NAMES = ("Bit", "Pdm", "StringHydraulics", "DrillingSystem")


def _subprocess_seconds(code, env, *args, lines=1):
    """The last number a fresh subprocess prints (with lines=k, the last k numbers)."""
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True,
                         text=True, timeout=900)
    if out.returncode != 0 and not out.stdout.strip():
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr else "subprocess failed")
    values = [float(x) for x in out.stdout.strip().splitlines()[-lines:]]
    return values[0] if lines == 1 else values


def fmu_startup(fmu, env, repeat):
    """Medians over `repeat` fresh processes of (instantiate + initialise, first doStep) wall
    seconds of one FMU: the process imports fmpy first, as a Python host does."""
    runs = [_subprocess_seconds(_FMU_STARTUP, env, str(fmu), lines=2) for _ in range(repeat)]
    return float(np.median([r[1] for r in runs])), float(np.median([r[0] for r in runs]))


def monolithic_run(sc, t_end):
    """(wall s, cells, steps) of a run after the kernels are loaded."""
    sim = Simulation(sc)
    sim.advance(6)
    n = int(round(t_end / sim.dt))
    t0 = time.perf_counter()
    sim.advance(n)
    return time.perf_counter() - t0, sim.model.n_cells, n


def numpy_against_numba(sc, span, repeat=3):
    """(wall s per step of the plain-numpy solver, of the compiled one) over the same `span`
    simulated seconds from the steady state of sc, kernels loaded and both warmed up by a few
    steps; each the fastest of `repeat` runs of the span from the same state."""
    sim = Simulation(sc)
    sim.advance(6)
    n = max(1, int(round(span / sim.dt)))
    start = sim.snapshot()
    numba_s = []
    for _ in range(repeat):
        sim.restore(start)
        t0 = time.perf_counter()
        sim.advance(n)
        numba_s.append((time.perf_counter() - t0) / n)
    sim.restore(start)
    VectorisedStepper(sim).advance(2)   # warm-up: the closures' compiled callees, numpy's first calls
    numpy_s = []
    for _ in range(repeat):
        vs = VectorisedStepper(sim)
        t0 = time.perf_counter()
        vs.advance(n)
        numpy_s.append((time.perf_counter() - t0) / n)
    return min(numpy_s), min(numba_s)


# the flows of friction_table_error: |v| from 1e-6 to 20 m/s, both signs, at the mud's density
# and ±3 % (a run's compression)
TABLE_SPEEDS = np.geomspace(1e-6, 20.0, 4001)
TABLE_DENSITY_FACTORS = (0.97, 1.0, 1.03)


def friction_table_error(names=None):
    """The largest relative difference of the tabulated friction law's loss gradient (the row
    law the solver takes with numerics.friction = "table") from the exact law's, over a dense
    sample of flows in every conduit section (pipe and annulus) of the shipped scenarios."""
    from drillsim.physics import rheology as R
    from drillsim.scenario import shipped_scenarios
    from drillsim.solver import layout as L
    from drillsim.solver.model import build_model

    worst = 0.0
    seen = set()
    for name in names or shipped_scenarios():
        sc = load_scenario(name, overrides=['numerics.friction="table"'])
        m = build_model(sc)
        p = m.params
        rho0 = sc["mud"]["density"]
        v = np.tile(np.concatenate([TABLE_SPEEDS, -TABLE_SPEEDS]), len(TABLE_DENSITY_FACTORS))
        rho = np.repeat([f * rho0 for f in TABLE_DENSITY_FACTORS], 2 * TABLE_SPEEDS.size)
        n = v.size
        mud = (rho0, p[L.P_K], p[L.P_N])
        for rows in ((L.C_HBI_YIELD, L.C_HBI_SHEAR, L.C_HBI_DHYD), (L.C_HBO_YIELD, L.C_HBO_SHEAR, L.C_HBO_DHYD)):
            for yt, sf, d in set(zip(*(m.cells[r] for r in rows))):
                if (mud, yt, sf, d) in seen:
                    continue
                seen.add((mud, yt, sf, d))
                cells = np.array([np.full(n, x) for x in (yt, sf, d, p[L.P_K], p[L.P_N])])
                work = np.zeros((4, n))
                R.hb_loss_tabulated_row(v.reshape(1, n), 0, rho.reshape(1, n), 0, cells, 0, 1, 2, 3, 4, p,
                                        L.P_TABLE, work, 1, 2, 3, 0)
                exact = np.array([R.hb_loss(x, r, yt, sf, p[L.P_K], p[L.P_N], d, p[L.P_HB_A],
                                            p[L.P_HB_B], p[L.P_HB_REC]) for x, r in zip(v, rho)])
                worst = max(worst, float(np.max(np.abs(work[0] - exact) / np.abs(exact))))
    return worst


def _fastest(run, repeat):
    """The run (a callable returning a tuple whose first item is wall seconds) with the smallest
    wall time of `repeat`: on a shared machine the noise only ever adds time."""
    return min((run() for _ in range(repeat)), key=lambda r: r[0])


def controlled_against_plain(models, *, span, repeat):
    """What the surface controls cost: fig13-autodriller co-simulated (Gauss–Seidel) with the
    Autodriller and TopDrive FMUs (DrillingSystemControlled.ssd; the drive prescribed in that
    scenario) over the four-FMU system on the same scenario,
    and monolithic with the autodriller over fig13 without; runs alternated, fastest of each."""
    from drillsim.cosim.coordinator import cosimulate

    out = {}
    controlled, plain = models / "DrillingSystemControlled.ssd", models / "DrillingSystem.ssd"
    if controlled.exists() and plain.exists():
        for ssd in (controlled, plain):   # warm-up: both systems' kernels and steady states loaded
            cosimulate(str(ssd), scenario="fig13-autodriller", t_end=0.1)
        walls = {controlled: [], plain: []}
        for _ in range(repeat):
            for ssd in (controlled, plain):
                walls[ssd].append(cosimulate(str(ssd), scenario="fig13-autodriller", t_end=span)["wall_time_stepping_s"])
        out["controlled_cosim_wall_ratio"] = min(walls[controlled]) / min(walls[plain])
    else:
        out["controlled_cosim_wall_ratio"] = None
    with_ad, without = load_scenario("fig13-autodriller"), load_scenario("fig13")
    a, b = [], []
    for _ in range(repeat):
        a.append(monolithic_run(with_ad, span)[0])
        b.append(monolithic_run(without, span)[0])
    out["controlled_monolithic_wall_ratio"] = min(a) / min(b)
    return out


def ensembles_and_sweep(*, quick, repeat, workers=2):
    """Ensemble throughput for K = 1 … 64 (run-cell-steps/s, one core) and the wob-rpm sweep on
    a 16 × 16 grid of 10 s runs (4 × 4 of 2 s with quick) with and without ensembles on the same
    Dask workers."""
    from drillsim.bench_ensemble import ensemble_throughput, sweep_walls

    by_k, single = ensemble_throughput(0.2 if quick else 1.0, repeat)
    best = max(by_k, key=by_k.get)
    grid, run_length = (4, 2.0) if quick else (16, 10.0)
    packed, alone, runs = sweep_walls(grid, run_length, workers)
    return {"ensemble_cell_steps_per_s": by_k[best], "ensemble_best_k": best,
            "ensemble_cell_steps_per_s_by_k": {str(k): v for k, v in by_k.items()},
            "ensemble_single_run_cell_steps_per_s": single,
            "sweep_runs": runs, "sweep_workers": workers, "sweep_run_length_s": run_length,
            "sweep_wall_ensembles_s": packed, "sweep_wall_single_s": alone, "sweep_speedup": alone / packed}


def run_benchmark(*, t_end=60.0, cosim_t_end=10.0, models="models", quick=False):
    """All measurements, as a dict with the keys of `drillsim bench --json`. Wall times of runs
    are the fastest of three (one with quick), and each ratio is taken between runs made one
    after the other, so that the machine's noise moves both sides alike."""
    res = {"machine": {"python": sys.version.split()[0], "cpu_count": os.cpu_count()}}
    repeat = 1 if quick else 3
    res["timing"] = f"fastest of {repeat} runs each"
    sc = load_scenario("fig9")
    simulated = (5.0 if quick else t_end)
    # the exact friction law and the tabulated one (numerics.friction), runs alternated
    sc_table = load_scenario("fig9", overrides=['numerics.friction="table"'])
    runs, runs_table = [], []
    for _ in range(repeat):
        runs.append(monolithic_run(sc, simulated))
        runs_table.append(monolithic_run(sc_table, simulated))
    wall, cells, steps = min(runs)
    wall_table = min(runs_table)[0]
    res["cell_steps_per_s"] = cells * steps / wall
    res["cell_steps_per_s_table"] = cells * steps / wall_table
    res["friction_table_speedup"] = wall / wall_table
    res["friction_table_max_rel_error"] = friction_table_error()
    res["realtime_factor"] = simulated / wall
    res["monolithic_wall_s"] = wall
    res["monolithic_simulated_s"] = simulated

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        res["jit_cold_s"] = _subprocess_seconds(_STARTUP, env)
        res["jit_warm_s"] = _subprocess_seconds(_STARTUP, env)

    # scaling in the cell length: wall per simulated second, fitted against 1/Δs
    lengths = (10.0, 5.0) if quick else (10.0, 5.0, 2.5, 1.0)
    per_second = []
    for ds in lengths:
        span = 0.2 if ds >= 5.0 else 0.05
        scd = load_scenario("fig9", overrides=[f"numerics.cell_length={ds}"])
        w, _c, _s = _fastest(lambda: monolithic_run(scd, span), repeat)
        per_second.append(w / span)
    res["scaling"] = {"cell_length_m": list(lengths), "wall_per_simulated_s": per_second}
    res["scaling_exponent"] = float(np.polyfit(np.log(1.0 / np.array(lengths)), np.log(per_second), 1)[0])

    # the same scheme in plain numpy (drillsim.solver.vectorised) over a short span
    numpy_step, numba_step = numpy_against_numba(sc, 0.1 if quick else 0.3, repeat=1 if quick else 3)
    res["numpy_speedup"] = numpy_step / numba_step
    res["numpy_step_s"] = numpy_step
    res["numba_step_s"] = numba_step
    res["numpy_speedup_reference"] = (
        "wall per step of the same scheme in plain numpy (drillsim.solver.vectorised: cell loops "
        "as array expressions, no numba in them) over that of the compiled solver, fig9 from its "
        "steady state, " + ("0.1" if quick else "0.3") + " s simulated, fastest of "
        + ("1" if quick else "3") + " runs each")

    res.update(ensembles_and_sweep(quick=quick, repeat=repeat))

    ssd = Path(models) / "DrillingSystem.ssd"
    if ssd.exists():
        from drillsim.cosim.coordinator import cosimulate
        span = 2.0 if quick else cosim_t_end
        # warm-up, as for the monolithic run: kernels the FMUs first call while stepping (their
        # numba cache is cold right after build_fmu.py) are loaded or compiled here, not timed
        cosimulate(str(ssd), scenario="fig9", t_end=0.1)
        cosimulate(str(ssd), scenario="fig9", t_end=0.05, algorithm="iterative")
        def cosim_run(t_end_run, **kw):
            summary = cosimulate(str(ssd), scenario="fig9", t_end=t_end_run, **kw)
            # stepping only: instantiation is measured on its own below
            return summary["wall_time_stepping_s"], summary["wall_time_s"] - summary["wall_time_stepping_s"]

        cosim, mono = [], []
        for _ in range(repeat):  # alternated: both sides see the same stretch of the machine
            cosim.append(cosim_run(span))
            mono.append(monolithic_run(sc, span)[0])
        stepping, startup = min(cosim)
        res["cosim_wall_s"] = stepping
        res["cosim_startup_s"] = startup
        res["cosim_realtime_factor"] = span / stepping
        res["cosim_wall_ratio"] = stepping / min(mono)
        # the stage-exact algorithm (two passes, the motor–bit loop converged): what exactness costs
        span_it = 1.0 if quick else 4.0
        exact, mono_it = [], []
        for _ in range(repeat):
            exact.append(cosim_run(span_it, algorithm="iterative")[0])
            mono_it.append(monolithic_run(sc, span_it)[0])
        res["cosim_iterative_wall_ratio"] = min(exact) / min(mono_it)
        res.update(controlled_against_plain(Path(models), span=1.0 if quick else 4.0, repeat=repeat))
        repeat = 1 if quick else 5
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as home:
            # a cold start: empty numba cache (and steady-state cache, which lives in it) and no
            # stable copy of the FMU's solver yet; then warm starts, each in a fresh process
            env = dict(os.environ, NUMBA_CACHE_DIR=cache, HOME=home)
            res["fmu_instantiate_cold_s"] = _subprocess_seconds(
                _FMU_STARTUP, env, str(Path(models) / "StringHydraulics.fmu"), lines=2)[1]
            warm, first = {}, {}
            for name in FMU_STARTUP_NAMES:
                fmu = Path(models) / f"{name}.fmu"
                if fmu.exists():
                    _subprocess_seconds(_FMU_STARTUP, env, str(fmu), lines=2)  # fills the caches
                    warm[name], first[name] = fmu_startup(fmu, env, repeat)
        res["fmu_instantiate_warm_s"] = warm.get("StringHydraulics")
        res["fmu_instantiate_warm_max_s"] = max(warm.values()) if warm else None
        res["fmu_instantiate_warm_by_fmu_s"] = warm
        res["fmu_first_step_warm_s"] = first
    else:
        for key in ("cosim_wall_s", "cosim_realtime_factor", "cosim_wall_ratio", "cosim_iterative_wall_ratio",
                    "controlled_cosim_wall_ratio", "controlled_monolithic_wall_ratio",
                    "fmu_instantiate_cold_s", "fmu_instantiate_warm_s", "fmu_instantiate_warm_max_s"):
            res[key] = None
        res["note"] = f"{ssd} not found: build the FMUs (python build_fmu.py) to measure co-simulation"
    res["targets"] = against_targets(res)
    return res


# the performance targets the solver and the co-simulation are measured against
# (docs/performance.md, "Against the targets"): key → (comparison, bound)
TARGETS = {
    "cell_steps_per_s": (">=", 15e6),
    "monolithic_wall_s": ("<=", 0.6),        # fig9, 60 s simulated, after warm-up
    "cosim_wall_ratio": ("<=", 4.0),
    "controlled_cosim_wall_ratio": ("<=", 1.2),
    "fmu_instantiate_warm_max_s": ("<=", 0.5),
    "cell_steps_per_s_table": (">=", 7e6),    # numerics.friction = "table"
    "ensemble_cell_steps_per_s": (">=", 25e6),
    "sweep_speedup": (">=", 3.0),
}


def against_targets(res):
    """{key: {"target": "<= 0.5", "value": measured, "met": bool or None}} for TARGETS; None
    where the value was not measured (the FMUs not built, or a --quick span that is not the
    target's: the monolithic wall time is for fig9's 60 s)."""
    out = {}
    for key, (op, bound) in TARGETS.items():
        value = res.get(key)
        if key == "monolithic_wall_s" and res.get("monolithic_simulated_s") != 60.0:
            value = None
        if key == "sweep_speedup" and res.get("sweep_runs") != 256:
            value = None   # the target is for the 256-run sweep
        met = None if value is None else (value >= bound if op == ">=" else value <= bound)
        out[key] = {"target": f"{op} {bound:g}", "value": value, "met": met}
    return out


def _scaled(x, scale):
    return None if x is None else x * scale


def format_table(res):
    def f(x, spec):
        return "—" if x is None else format(x, spec)

    def ms(seconds):
        return f(None if seconds is None else 1e3 * seconds, ".2f")
    rows = [
        ("monolithic throughput", f(res["cell_steps_per_s"] / 1e6, ".3f"), "M cell-steps/s"),
        ("monolithic throughput, friction table", f(res["cell_steps_per_s_table"] / 1e6, ".3f"),
         f"M cell-steps/s (× {f(res.get('friction_table_speedup'), '.2f')} the exact law's)"),
        ("friction table, max relative error", f(res["friction_table_max_rel_error"], ".1e"),
         "(loss gradient, dense sample of flows, every section)"),
        ("real-time factor (fig9)", f(res["realtime_factor"], ".2f"), "simulated s / wall s"),
        ("JIT start-up, cold cache", f(res["jit_cold_s"], ".2f"), "s"),
        ("JIT start-up, warm cache", f(res["jit_warm_s"], ".2f"), "s"),
        ("co-simulation real-time factor", f(res["cosim_realtime_factor"], ".2f"), ""),
        ("co-simulated / monolithic wall", f(res["cosim_wall_ratio"], ".2f"), "(default: Gauss–Seidel)"),
        ("co-simulated / monolithic wall, iterative", f(res.get("cosim_iterative_wall_ratio"), ".2f"),
         "(stage-exact)"),
        ("controlled system (six FMUs) / four FMUs", f(res.get("controlled_cosim_wall_ratio"), ".2f"),
         "(Gauss–Seidel, fig13-autodriller; the TopDrive FMU too)"),
        ("monolithic with / without the autodriller", f(res.get("controlled_monolithic_wall_ratio"), ".2f"), ""),
        ("FMU instantiate + initialise, cold", f(res["fmu_instantiate_cold_s"], ".2f"), "s"),
        ("FMU instantiate + initialise, warm", f(res["fmu_instantiate_warm_s"], ".2f"),
         "s (StringHydraulics, median of fresh processes)"),
        ("FMU instantiate + initialise, warm, slowest", f(res.get("fmu_instantiate_warm_max_s"), ".2f"),
         "s (of " + ", ".join(FMU_STARTUP_NAMES) + ")"),
        ("ensemble throughput, best K", f(_scaled(res.get("ensemble_cell_steps_per_s"), 1e-6), ".3f"),
         f"M run-cell-steps/s (K = {res.get('ensemble_best_k')}; by K: "
         + ", ".join(f"{k}: {v / 1e6:.2f}" for k, v in (res.get("ensemble_cell_steps_per_s_by_k") or {}).items())
         + ")"),
        (f"sweep of {res.get('sweep_runs')} runs, single / ensembles", f(res.get("sweep_speedup"), ".2f"),
         f"× ({f(res.get('sweep_wall_single_s'), '.1f')} s / {f(res.get('sweep_wall_ensembles_s'), '.1f')} s "
         f"on {res.get('sweep_workers')} workers)"),
        ("scaling exponent against 1/Δs", f(res["scaling_exponent"], ".2f"), "(cells × steps: 2)"),
        ("speed-up over plain numpy (same scheme)", f(res["numpy_speedup"], ".1f"),
         f"× (numpy {ms(res.get('numpy_step_s'))} / numba {ms(res.get('numba_step_s'))} ms per step, fig9)"),
    ]
    width = max(len(r[0]) for r in rows)
    table = [f"  {name:<{width}}  {value:>10} {unit}" for name, value, unit in rows]
    # each target as "what ≥ bound unit", the bound from TARGETS, and this run's value
    shown = {"cell_steps_per_s": ("monolithic throughput", 1e-6, ".3f", "M cell-steps/s"),
             "monolithic_wall_s": ("fig9, 60 s simulated, wall", 1.0, ".2f", "s"),
             "cosim_wall_ratio": ("co-simulated / monolithic wall", 1.0, ".2f", "×"),
             "controlled_cosim_wall_ratio": ("controlled system / four FMUs", 1.0, ".2f", "×"),
             "fmu_instantiate_warm_max_s": ("slowest warm FMU start", 1.0, ".2f", "s"),
             "cell_steps_per_s_table": ("throughput, friction table", 1e-6, ".3f", "M cell-steps/s"),
             "ensemble_cell_steps_per_s": ("ensemble throughput", 1e-6, ".3f", "M run-cell-steps/s"),
             "sweep_speedup": ("256-run sweep, single / ensembles", 1.0, ".2f", "×")}
    targets = res.get("targets") or against_targets(res)
    table.append("  targets:")
    for key, (what, scale, spec, unit) in shown.items():
        op, bound = TARGETS[key]
        label = f"{what} {'≥' if op == '>=' else '≤'} {bound * scale:g} {unit}"
        t = targets[key]
        status = "not measured" if t["met"] is None else ("met" if t["met"] else "not met")
        value = "" if t["value"] is None else format(t["value"] * scale, spec)
        table.append(f"    {label:<{width - 2}}  {value:>10}  {status}")
    return "\n".join(table)


def dumps(res):
    return json.dumps(res, indent=2)
