"""The `drillsim sweep` command."""

from __future__ import annotations

import os
import sys

import click

from drillsim.cli_errors import fail
from drillsim.sweep.plots import plot_sweep
from drillsim.sweep.running import run_sweep
from drillsim.sweep.spec import CSV_NAME, SweepError, load_sweep



@click.command("sweep", context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("sweep")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder: sweep.csv (a row per run, appended as runs finish) and the plots.")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Address of an existing Dask scheduler, e.g. tcp://HOST:8786. "
                   "Default: a LocalCluster on this machine.")
@click.option("--workers", type=click.IntRange(min=1), default=None, metavar="N",
              help="Workers of the LocalCluster, one thread each. Default: the cores of this machine.")
@click.option("--no-plot", is_flag=True, help="Skip the plots.")
@click.option("--ensembles/--single-runs", default=True, show_default=True,
              help="Advance the runs that share a grid together, 8 to a task (the same rows; "
                   "docs/sweeps.md), or each run alone.")
def sweep_command(sweep, out_dir, scheduler, workers, no_plot, ensembles):
    """Run the parameter sweep SWEEP (a shipped name or a TOML file) on Dask.

    A rerun into the same --out folder runs only the grid points not yet in sweep.csv."""
    from tqdm import tqdm

    if scheduler and workers:
        fail("--workers is for the LocalCluster; with --scheduler the cluster has its own workers")
    try:
        sw = load_sweep(sweep)
    except SweepError as err:
        fail(err.problems)
    bar = None

    def on_start(planned, done):
        nonlocal bar
        bar = tqdm(total=planned, initial=done, unit="run", disable=not sys.stderr.isatty(),
                   desc=sw.name)

    def on_result(row):
        bar.update(1)
        if row.get("error"):
            bar.set_postfix_str("last failed: " + row["error"][:60])

    csv_path = os.path.join(out_dir, CSV_NAME)
    try:
        res = run_sweep(sw, out_dir, scheduler=scheduler, workers=workers, plots=False,
                        on_result=on_result, on_start=on_start, ensembles=ensembles)
    except SweepError as err:
        if bar is not None:
            bar.close()
        fail(err.problems)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        click.echo(f"interrupted: the finished runs are in {csv_path}; rerun the same command to "
                   "run the others", err=True)
        sys.exit(130)
    if bar is not None:
        bar.close()
    if not no_plot:
        res.plots = plot_sweep(sw, res.rows, out_dir)
    rate = f", {res.runs_per_s:.2f} runs/s" if res.submitted else ""
    on = f" on {res.workers} worker{'s' if res.workers != 1 else ''}" if res.submitted else ""
    click.echo(f"{sw.name}: {res.planned} runs: {res.skipped} already in {CSV_NAME}, {res.executed} run now"
               f"{on} in {res.wall_s:.1f} s wall{rate}; {res.failed} failed → {out_dir}")
    for p in res.plots:
        click.echo(f"  {p}")
    if res.lost:
        raise click.ClickException(
            f"{res.lost} runs did not come back from the workers ({res.lost_error}); the others are "
            f"in {csv_path}: rerun to retry them")
