"""The `drillsim` command: a thin layer over keyword-only functions of the package."""

import csv
import json
import math
import os
import sys

import click

from drillsim.cli_errors import fail

from drillsim.scenario import ScenarioError, load_scenario

RPM = 30.0 / math.pi


def _load(scenario, overrides):
    try:
        return load_scenario(scenario, overrides=tuple(overrides))
    except ScenarioError as err:
        fail(err.problems or [str(err)])


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="drillsim")
def main():
    """Drilling-system dynamics with a positive displacement motor (Tikhonov et al. 2019)."""


_set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                           help="Override a scenario value (dotted key, SI units), e.g. bit.wob_initial=52e3.")


STEADY_TABLE = (
    ("regime", "regime", "", None),
    ("ROP", "rop_m_per_s", "m/h", 3600.0),
    ("bit speed", "bit_speed_rad_s", "rpm", RPM),
    ("stator speed", "stator_speed_rad_s", "rpm", RPM),
    ("depth of cut", "depth_of_cut_m", "mm", 1e3),
    ("WOB", "wob_N", "kN", 1e-3),
    ("TOB", "tob_Nm", "kN·m", 1e-3),
    ("relative motor flow Q̄", "motor_flow_rel", "", 1.0),
    ("PDM pressure drop", "motor_dp_Pa", "MPa", 1e-6),
    ("bit nozzle pressure drop", "nozzle_dp_Pa", "MPa", 1e-6),
    ("standpipe pressure", "standpipe_pressure_Pa", "MPa", 1e-6),
    ("bottom-hole pressure", "bottomhole_pressure_Pa", "MPa", 1e-6),
    ("hook load", "hook_load_N", "kN", 1e-3),
    ("surface torque", "surface_torque_Nm", "kN·m", 1e-3),
    ("drawworks brake torque", "brake_torque_Nm", "kN·m", 1e-3),
)


@main.command()
def scenarios():
    """List the shipped scenarios and sweeps with their descriptions."""
    from drillsim.scenario import shipped_scenarios
    from drillsim.sweep import SweepError, load_sweep, shipped_sweeps

    def natural(name):  # fig9 before fig10
        stem = name.rstrip("0123456789")
        return stem, int("0" + name[len(stem):])

    loaded = [_load(name, ()) for name in shipped_scenarios()]
    loaded.sort(key=lambda sc: (sc["meta"]["base"] is not None, natural(sc["meta"]["name"])))
    click.echo("Scenarios (drillsim run NAME; a scenario file of one's own starts from one with "
               'meta.base = "NAME"):')
    width = max(len(sc["meta"]["name"]) for sc in loaded)
    for sc in loaded:
        base = f"  [from {sc['meta']['base']}]" if sc["meta"]["base"] else ""
        click.echo(f"  {sc['meta']['name']:<{width}}  {sc['meta']['description']}{base}")
    sweeps = shipped_sweeps()
    click.echo("Sweeps (drillsim sweep NAME --out DIR):")
    width = max(len(n) for n in sweeps)
    for name in sweeps:
        try:
            sw = load_sweep(name)
        except SweepError as err:
            fail(err.problems)
        click.echo(f"  {name:<{width}}  {sw.description}  [on {sw.base}]")


@main.command()
@click.argument("scenario")
@_set_option
def show(scenario, overrides):
    """Print SCENARIO as a run uses it, as TOML: its bases merged, the --set overrides applied,
    every key given (SI units). `drillsim run FILE` takes the printed file back unchanged."""
    from drillsim.scenario import scenario_toml

    sc = _load(scenario, overrides)
    sets = "".join(f" --set {o}" for o in overrides)
    click.echo(scenario_toml(sc, header=f"Scenario {scenario}{sets} as a run uses it: bases merged, "
                                        "overrides applied, every key given (SI units)."), nl=False)


@main.command()
@click.argument("scenario")
@_set_option
@click.option("--modes", "n_modes", type=click.IntRange(min=1), default=5, show_default=True,
              help="How many of the least damped modes to list.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units).")
def stability(scenario, overrides, n_modes, as_json):
    """Linear stability of SCENARIO's operating point: the least damped modes of the coupled
    string, mud and bottom linearisation, each with its period, growth rate σ and what moves
    (its energy in torsion, axial, pipe mud, annulus mud and the rotor), and a verdict."""
    from drillsim.solver.model import CourantError
    from drillsim.stability import stability_report, verdict
    from drillsim.steady import SteadyStateError

    sc = _load(scenario, overrides)
    try:
        report = stability_report(sc, n_modes=n_modes)
    except (SteadyStateError, CourantError, ValueError) as err:
        fail(str(err))
    if as_json:
        click.echo(json.dumps(report, indent=2))
        return
    click.echo(f"{'period':>9}  {'growth σ':>10}  {'torsion':>7} {'axial':>6} {'pipe mud':>8} "
               f"{'annulus mud':>11} {'rotor':>6}")
    for mode in report["modes"]:
        sh = mode["energy_shares"]
        click.echo(f"{mode['period_s']:8.4f} s  {mode['growth_rate_per_s']:+8.4f}/s  {sh['torsion']:7.0%} "
                   f"{sh['axial']:6.0%} {sh['pipe_mud']:8.0%} {sh['annulus_mud']:11.0%} {sh['rotor']:6.0%}")
    click.echo(verdict(report))


@main.command()
@click.argument("scenario")
@_set_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (SI units).")
@click.option("--profiles", type=click.Path(dir_okay=False, writable=True),
              help="Write the profiles along the well as CSV.")
def steady(scenario, overrides, as_json, profiles):
    """The steady operating point of SCENARIO (a shipped name or a TOML file)."""
    from drillsim.steady import SteadyStateError, steady_state
    sc = _load(scenario, overrides)
    try:
        st = steady_state(sc)
    except SteadyStateError as err:
        fail(str(err))
    if profiles:
        names = list(st.profiles)
        with open(profiles, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(names)
            for row in zip(*(st.profiles[k] for k in names)):
                w.writerow([repr(float(x)) for x in row])
    if as_json:
        click.echo(json.dumps({"scenario": sc["meta"]["name"], **st.point}, indent=2))
        return
    click.echo(f"Steady state of scenario '{sc['meta']['name']}' "
               f"({st.model.n_cells} cells, scheme residual {st.residual:.1e})")
    for label, key, unit, scale in STEADY_TABLE:
        v = st.point[key]
        text = v if scale is None else f"{v * scale:12.4f}"
        click.echo(f"  {label:<26} {text:>12} {unit}")


@main.command()
@click.argument("scenario")
@_set_option
@click.option("--t-end", type=float, default=None, help="Simulated time (s); default numerics.t_end.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder: results.csv, summary.json, transients.png.")
@click.option("--no-plot", is_flag=True, help="Skip transients.png.")
def run(scenario, overrides, t_end, out_dir, no_plot):
    """Monolithic run of SCENARIO from its steady state."""
    from tqdm import tqdm

    from drillsim.monolithic import SolverDiverged, run as run_monolithic
    from drillsim.results import ResultsWriter, plot_transients, read_results, scenario_title, write_summary
    from drillsim.solver.model import CourantError
    from drillsim.steady import SteadyStateError

    sc = _load(scenario, overrides)
    if t_end is not None and not (t_end > 0 and math.isfinite(t_end)):
        fail(f"--t-end = {t_end}: must be a finite number > 0")
    os.makedirs(out_dir, exist_ok=True)
    total = sc["numerics"]["t_end"] if t_end is None else t_end
    csv_path = os.path.join(out_dir, "results.csv")
    bar = tqdm(total=round(total, 6), unit="s sim", disable=not sys.stderr.isatty(),
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")
    interrupted = False
    summary = None
    with ResultsWriter(csv_path) as writer:
        def progress(t):
            bar.n = round(min(t, total), 6)
            bar.refresh()
        try:
            _sim, summary = run_monolithic(sc, t_end=total, on_rows=writer.write, progress=progress)
        except KeyboardInterrupt:
            interrupted = True
        except (CourantError, SteadyStateError) as err:
            bar.close()
            fail(str(err))
        except SolverDiverged as err:
            bar.close()
            raise click.ClickException(f"{err}; rows up to then are in {csv_path}")
        finally:
            bar.close()
    if interrupted:
        click.echo(f"interrupted: the rows computed so far are in {csv_path}", err=True)
        sys.exit(130)
    write_summary(os.path.join(out_dir, "summary.json"), summary)
    if not no_plot:
        plot_transients(os.path.join(out_dir, "transients.png"), read_results(csv_path),
                        title=scenario_title(sc))
    click.echo(f"{sc['meta']['name']}: {summary['steps']} steps of {summary['time_step_s']:.4g} s on "
               f"{summary['cells']} cells in {summary['wall_time_s']:.2f} s wall → {out_dir}")


def _checked_ssd(sc, models, steps, algorithm, extrapolation, step_option="--step"):
    """The co-simulation options checked before any FMU starts (drillsim.cosim.preflight)."""
    from drillsim.cosim.preflight import PreflightError, check_cosim_options

    try:
        return check_cosim_options(sc, models=models, steps=steps, algorithm=algorithm,
                                   extrapolation=extrapolation, step_option=step_option)
    except PreflightError as err:
        fail(err.problems)


def _run_cosim(ssd, scenario, sc, overrides, t_end, step, algorithm, extrapolation, writer, bar,
               outputs=None, output_interval=0.01):
    from drillsim.compare import fmu_parameters
    from drillsim.cosim.coordinator import CosimError, cosimulate
    from drillsim.cosim.ssp import SystemFileError

    def progress(t):
        bar.n = round(min(t, t_end), 6)
        bar.refresh()
    try:
        return cosimulate(ssd, scenario=scenario, t_end=t_end, step=step, algorithm=algorithm,
                          extrapolation=extrapolation, parameters=fmu_parameters(overrides),
                          output_interval=sc["numerics"]["output_interval"] if sc else output_interval,
                          on_rows=None if writer is None else writer.write, on_outputs=outputs,
                          progress=progress)
    except SystemFileError as err:
        bar.close()
        fail(str(err))
    except CosimError as err:
        bar.close()
        raise click.ClickException(str(err))


def _algorithm_option(f):
    from drillsim.cosim import ALGORITHMS, EXTRAPOLATIONS

    f = click.option("--extrapolation", default="linear", show_default=True, metavar="|".join(EXTRAPOLATIONS),
                     help="The string's waves for the partners' corrector stage: its end-of-step waves "
                          "extrapolated to the end of the step (linear), or its previous predicted ones (none).")(f)
    return click.option("--algorithm", default="gauss-seidel", show_default=True, metavar="|".join(ALGORITHMS),
                        help="Master algorithm: gauss-seidel (one pass), iterative (two passes with "
                             "rollback, the motor–bit loop converged: the monolithic scheme at the "
                             "solver step), jacobi.")(f)


_models_option = click.option("--models", default="models", show_default=True,
                              type=click.Path(file_okay=False), help="Folder with the FMUs and DrillingSystem.ssd.")


@main.command()
@click.argument("scenario", required=False)
@_set_option
@click.option("--t-end", type=float, default=None, help="Simulated time (s); default numerics.t_end.")
@click.option("--step", type=float, default=None, help="Communication step (s); default the solver's step.")
@_algorithm_option
@_models_option
@click.option("--system", "system_file", default=None, type=click.Path(dir_okay=False),
              help="An SSP system (.ssd or .ssp) to run instead of MODELS/DrillingSystem.ssd; without "
                   "SCENARIO it runs with the scenario its file binds.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
@click.option("--no-plot", is_flag=True, help="Skip transients.png.")
def cosim(scenario, overrides, t_end, step, algorithm, extrapolation, models, system_file, out_dir, no_plot):
    """Co-simulate SCENARIO with the four subsystem FMUs (or the FMUs of --system) through fmpy.

    Writes results.csv (the paper's outputs, when the system holds the four drilling FMUs),
    outputs.csv (every output of every FMU, a column per instance.variable) and summary.json."""
    from tqdm import tqdm

    from drillsim.cosim.master import OutputsCsv
    from drillsim.results import ResultsWriter, plot_transients, read_results, scenario_title, write_summary

    if scenario is None and system_file is None:
        fail("give a SCENARIO, or a --system file that binds one")
    if overrides and scenario is None:
        fail("--set changes a scenario: give the SCENARIO it changes")
    sc = None if scenario is None else _load(scenario, overrides)
    if system_file is not None and not os.path.isfile(system_file):
        fail(f"--system {system_file}: no such file")
    if t_end is not None and not (t_end > 0 and math.isfinite(t_end)):
        fail(f"--t-end = {t_end}: must be a finite number > 0")
    if step is not None and not (step > 0 and math.isfinite(step)):
        fail(f"--step = {step}: must be a finite number > 0")
    # a system file of one's own is checked on load (drillsim.cosim.ssp); the shipped FMUs here
    ssd = _checked_ssd(sc, None if system_file else models, [step] if sc else [], algorithm, extrapolation)
    ssd = system_file or ssd
    # the system file read once for what the command needs of it; the master reads it to run it
    stop_time, drilling, _models = _system_facts(ssd)
    total = t_end if t_end is not None else (sc["numerics"]["t_end"] if sc else stop_time)
    if total is None:
        fail(f"{ssd} gives no stop time (DefaultExperiment stopTime): give --t-end")
    if not (total > 0 and math.isfinite(total)):
        fail(f"the run's end time {total}: must be a finite number > 0")
    os.makedirs(out_dir, exist_ok=True)
    csv_path = os.path.join(out_dir, "results.csv")
    bar = tqdm(total=round(total, 6), unit="s sim", disable=not sys.stderr.isatty(),
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")
    try:
        with OutputsCsv(os.path.join(out_dir, "outputs.csv")) as outputs:
            if drilling:
                with ResultsWriter(csv_path) as writer:
                    summary = _run_cosim(ssd, scenario, sc, overrides, total, step, algorithm, extrapolation,
                                         writer, bar, outputs)
            else:
                summary = _run_cosim(ssd, scenario, sc, overrides, total, step, algorithm, extrapolation,
                                     None, bar, outputs)
    except KeyboardInterrupt:
        bar.close()
        click.echo(f"interrupted: the rows computed so far are in {out_dir}", err=True)
        sys.exit(130)
    bar.close()
    summary["system"] = os.path.abspath(ssd)
    summary["scenario_as_run"] = sc
    write_summary(os.path.join(out_dir, "summary.json"), summary)
    name = sc["meta"]["name"] if sc else os.path.basename(ssd)
    if drilling and not no_plot:
        plot_transients(os.path.join(out_dir, "transients.png"), read_results(csv_path),
                        title=f"{scenario_title(sc) if sc else name}, co-simulated ({algorithm})")
    click.echo(f"{name}: {summary['steps']} communication steps of {summary['step_s']:.4g} s "
               f"({algorithm}) in {summary['wall_time_s']:.2f} s wall → {out_dir}")


def _system_facts(ssd):
    """(stop time or None, whether the system holds the four drilling FMUs: then results.csv
    is written, the model identifiers of its components) of a system file."""
    from drillsim.cosim.coordinator import REQUIRED_ROLES, ROLES
    from drillsim.cosim.ssp import SystemFileError, component_models, read_system
    try:
        desc = read_system(ssd)
    except SystemFileError as err:
        fail(str(err))
    try:
        models = set(component_models(desc).values())
    except SystemFileError as err:
        fail(str(err))
    finally:
        desc.close()
    return desc.stop_time, {m for m, role in ROLES.items() if role in REQUIRED_ROLES} <= models, models


@main.command()
@click.argument("scenario")
@_set_option
@click.option("--t-end", type=float, default=None, help="Simulated time (s); default numerics.t_end.")
@click.option("--step", type=float, default=None, help="Communication step (s); default the solver's step.")
@click.option("--steps", default=None, help="Comma-separated communication steps for a convergence study.")
@_algorithm_option
@_models_option
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
@click.option("--system", "system_file", default=None, type=click.Path(dir_okay=False),
              help="Co-simulate this SSP system (.ssd or .ssp) instead of MODELS/DrillingSystem.ssd; it must hold "
                   "the four drilling FMUs (e.g. models/DrillingSystemControlled.ssd, with the surface controls).")
@click.option("--json", "as_json", is_flag=True, help="Print the comparison as JSON.")
def compare(scenario, overrides, t_end, step, steps, algorithm, extrapolation, models, system_file, out_dir, as_json):
    """Run SCENARIO monolithic and co-simulated and compare every output."""
    from drillsim import compare as cmp
    from drillsim.cosim.coordinator import CosimError
    from drillsim.results import COLUMN_LABELS, RESULT_COLUMNS, plot_transients, scenario_title

    sc = _load(scenario, overrides)
    total = sc["numerics"]["t_end"] if t_end is None else t_end
    if not (total > 0 and math.isfinite(total)):
        fail(f"--t-end = {total}: must be a finite number > 0")
    if step is not None and steps is not None:
        fail("give --step or --steps, not both")
    try:
        hs = [float(x) for x in steps.split(",")] if steps else [step]
    except ValueError:
        fail(f"--steps = {steps!r}: a comma-separated list of numbers")
    for h in hs:
        if h is not None and not (h > 0 and math.isfinite(h)):
            fail(f"communication step {h}: must be a finite number > 0")
    ssd = _checked_ssd(sc, None if system_file else models, hs, algorithm, extrapolation,
                       "--steps" if steps else "--step")
    ssd = system_file or ssd
    _stop, drilling, system_models = _system_facts(ssd)
    if not drilling:
        fail(f"--system {system_file}: it does not hold the four drilling FMUs (StringHydraulics, Drawworks, "
             f"Pdm, Bit) that a comparison with the monolithic run needs")
    try:
        cmp.refuse_missing_controls(sc, system_models, ssd)
    except CosimError as err:
        fail(str(err))
    os.makedirs(out_dir, exist_ok=True)
    try:
        mono, runs, results = cmp.compare(scenario, sc, ssd_path=ssd, models=system_models, t_end=total, steps=hs,
                                          algorithm=algorithm, extrapolation=extrapolation,
                                          overrides=overrides)
    except CosimError as err:
        raise click.ClickException(str(err))
    series = lambda rows: {c: rows[:, i] for i, c in enumerate(RESULT_COLUMNS)}  # noqa: E731
    for h, rows, res in zip(hs, runs, results):
        tag = f"{res['step_s']:.6g}"
        plot_transients(os.path.join(out_dir, f"transients_step_{tag}.png"), series(mono),
                        others=series(rows), title=f"{scenario_title(sc)}\nmonolithic vs co-simulated, step {tag} s ({algorithm})")
        cmp.plot_differences(os.path.join(out_dir, f"differences_step_{tag}.png"), mono, rows,
                             title=f"{sc['meta']['name']}: co-simulated − monolithic, step {tag} s ({algorithm})",
                             floor=res.get("roundoff_floor"))
    if len(results) > 1:
        errors = [cmp.summary_error(r) for r in results]
        doc = {"steps": results,
               "observed_order": cmp.observed_order([r["step_s"] for r in results], errors),
               "order_error_measure": "median nRMS of " + ", ".join(cmp.KEY_OUTPUTS)}
    else:
        doc = results[0]
    with open(os.path.join(out_dir, "comparison.json"), "w") as f:
        json.dump(doc, f, indent=2)
    if as_json:
        click.echo(json.dumps(doc, indent=2))
        return
    for res in results:
        click.echo(f"step {res['step_s']:.6g} s ({algorithm}): monolithic {res['wall_monolithic_s']:.2f} s, "
                   f"co-simulated {res['wall_cosim_s']:.2f} s wall")
        floor = res.get("roundoff_floor", {})
        for name, d in res["outputs"].items():
            nrms = "—" if d["nrms"] is None else f"{d['nrms']:.2e}"
            f = floor.get(name, {}).get("nrms")
            ref = "" if f is None else f"   (monolithic round-off {f:.2e})"
            label = COLUMN_LABELS[name]
            unit = label[label.rfind("(") + 1:-1] if label.endswith(")") else ""
            click.echo(f"  {label:<28} nRMS {nrms:>8}   max |Δ| {d['max_abs']:<9.4g} {unit:<5}{ref}")
    if len(results) > 1:
        click.echo(f"observed order {doc['observed_order']:.3f} ({doc['order_error_measure']})")


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_models_option
@click.option("--quick", is_flag=True, help="Short spans (a smoke test of the benchmark itself).")
def bench(as_json, models, quick):
    """Measure throughput, start-up, scaling and co-simulation cost on this machine."""
    from drillsim.bench import dumps, format_table, run_benchmark

    res = run_benchmark(models=models, quick=quick)
    if as_json:
        click.echo(dumps(res))
    else:
        click.echo(f"drillsim bench (Python {res['machine']['python']}, {res['machine']['cpu_count']} cores; one used)")
        click.echo(format_table(res))


@main.command("fmu-env")
def fmu_env():
    """Print shell exports that run drillsim FMUs in a non-Python FMI host with this Python.

    Not needed for FMUs built by build_fmu.py: they load the Python they were built with by
    themselves (or the one DRILLSIM_FMU_PYTHON names; docs/fmus.md). The manual route, e.g. for
    FMUs built without the FMI front (--no-front)."""
    import site
    import sysconfig

    import drillsim

    libdir = sysconfig.get_config_var("LIBDIR") or ""
    lib = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    libpython = os.path.join(libdir, lib)
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not os.path.exists(libpython):
        fail(f"this Python ({sys.executable}) has no shared libpython ({libpython or 'none'}): "
              "pythonfmu FMUs need one in a non-Python host; use a Python built with --enable-shared")
    paths = [p for p in site.getsitepackages() + [site.getusersitepackages()] if os.path.isdir(p)]
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(drillsim.__file__)))
    if package_root not in paths:
        paths.append(package_root)  # an editable install is found through a .pth file PYTHONPATH skips
    click.echo(f"# drillsim FMUs in a non-Python FMI host, with the Python of {sys.executable}")
    click.echo(f'export LD_PRELOAD="{libpython}${{LD_PRELOAD:+:$LD_PRELOAD}}"')
    click.echo(f'export PYTHONHOME="{sys.base_prefix}"')
    click.echo(f'export PYTHONPATH="{os.pathsep.join(paths)}${{PYTHONPATH:+:$PYTHONPATH}}"')
    click.echo(f'export NUMBA_CACHE_DIR="{os.environ["NUMBA_CACHE_DIR"]}"')


from drillsim.sweep import sweep_command  # noqa: E402  (sweep.py never imports this module)

main.add_command(sweep_command)


if __name__ == "__main__":
    main()
