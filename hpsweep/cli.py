"""Command line (docs/model.md §3.2): a thin layer over :mod:`hpsweep.sweep`, :mod:`hpsweep.limit` and :mod:`hpsweep.report`.

Exit status: 0 success, 2 bad input (one message on stderr), 1 failure while running,
130 / 143 interrupted by SIGINT / SIGTERM (a second interrupt exits at once).
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, List, Optional, Tuple

import typer

from ._version import __version__
from .engine import COMPILING
from .errors import ParameterError, check_memory
from .exits import (STOP, Interrupted, check_interrupted, console, escape, exit_interrupted, fail,  # noqa: F401
                    interruptible, reported, warn)  # (Interrupted: hpsweep.cli.Interrupted, as before)
from .metrics import BY_NAME, METRIC_SETS, TWIN_CONTROLS, TWIN_METRICS, criterion_help
from .sweep.spec import SweepError
from .sweep.store import dangling_link

if TYPE_CHECKING:
    from rich.progress import Progress


def _version(value: bool):
    if value:
        print(f"hpsweep {__version__}")
        raise typer.Exit(0)


app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    rich_markup_mode=None,  # help texts are plain: "[default: ...]" and "[s]" stay as written
    help="Monte Carlo ride-quality sweeps of vehicles with hydropneumatic struts (quarter car, pitch-plane vehicle) on random, measured and obstacle roads.",
)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")):
    """Monte Carlo ride-quality sweeps of a quarter car with a hydropneumatic spring on ISO 8608 roads."""
    import warnings

    from .errors import ParameterWarning

    # The sweep loader prints its own remarks (file, key, value); the Python API's form of them would repeat each.
    warnings.filterwarnings("ignore", category=ParameterWarning)


def _progress_bar() -> Progress:
    """The grid's progress bar on stderr. It redraws 4 times a second on a terminal and not at all into a file or
    pipe (its final state is printed at the end): the parent shares the cores with the workers, and each redraw
    costs them."""
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task) -> Text:
            # rich's own estimate needs redraws; into a file or pipe there are none: the mean rate of this run then
            done = task.completed - task.fields.get("resumed", 0)
            speed = task.finished_speed or task.speed or (done / task.elapsed if task.elapsed and done > 0 else None)
            return Text(f"{speed:,.0f} traj/s" if speed else "- traj/s", style="progress.data.speed")

    err = console(stderr=True)
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("trajectories"),
                    RateColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=err, transient=False, refresh_per_second=4,
                    auto_refresh=err.is_terminal)


def _output_folder(folder: Path) -> Path:
    """``--out`` of a command that writes a few files, checked before any work: a folder, or a path where one can
    be made (its writer creates it); bad input otherwise."""
    dangling_link(folder)
    if folder.exists() and not folder.is_dir():
        raise SweepError(f"{folder}: --out must be a folder, and this is a file")
    for parent in folder.parents:
        if parent.exists():
            if not parent.is_dir():
                raise SweepError(f"{folder}: --out cannot be created: {parent} is a file")
            break
    return folder


SWEEP_ARGUMENT = dict(metavar="SWEEP.toml")
SUMMARY_ROWS = 40  # grid points printed on the console; a longer summary is written to a file
# The options that grid and design share (typer reads the defaults; one definition serves both).
WORKERS_OPTION = typer.Option(None, "--workers", metavar="N", help="Worker processes [default: 0 = all CPU cores].")
EXECUTOR_OPTION = typer.Option("local", "--executor", metavar="local|dask",
                               help="'local' (process pool) or 'dask' (dask.distributed).")
WAIT_OPTION = typer.Option(False, "--wait", help="If another run is writing --out, wait for it instead of exiting.")
SET_OPTION = typer.Option(None, "--set", metavar="SECTION.KEY=VALUE",
                          help="Set one key of the file, with units (repeatable): --set road.speed='50 km/h' "
                               "--set model.charge_pressure='5 MPa'. A swept key becomes that one value.")
SCHEDULER_OPTION = typer.Option(None, "--scheduler", metavar="tcp://HOST:PORT",
                                help="Dask scheduler address [default: a LocalCluster of --workers processes].")


def _say_compiling() -> None:
    """numba is compiling the kernels (a timer thread calls this during the warm-up): say so, it takes a while."""
    console(stderr=True).print(COMPILING, highlight=False, markup=False)


CRITERION_HELP = criterion_help()  # the metric registry's (hpsweep.metrics imports no numba)


@app.command(short_help="Run a sweep file: every grid point x every seed, into Parquet.")
def grid(
    sweep_file: Path = typer.Argument(..., help="Sweep file (TOML, see docs/model.md §3.1 and the README).", **SWEEP_ARGUMENT),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Results folder [default: results/<name>]."),
    seeds: Optional[int] = typer.Option(None, "--seeds", metavar="N", help="Override run.seeds: trajectories per grid point."),
    duration: Optional[float] = typer.Option(None, "--duration", metavar="S", help="Override run.duration [s], warm-up included."),
    warmup: Optional[float] = typer.Option(None, "--warmup", metavar="S", help="Override run.warmup [s], not sampled."),
    dt: Optional[float] = typer.Option(None, "--dt", metavar="S", help="Override run.dt: the RK4 time step [s]."),
    settings: Optional[List[str]] = SET_OPTION,
    workers: Optional[int] = WORKERS_OPTION,
    executor: str = EXECUTOR_OPTION,
    scheduler: Optional[str] = SCHEDULER_OPTION,
    force: bool = typer.Option(False, "--force", help="Discard the results already in --out (of this or a different sweep) and recompute."),
    wait: bool = WAIT_OPTION,
):
    """Run a sweep: every grid point x every seed, written as Parquet parts to the results folder.

    Re-running the same sweep into the same folder computes only the chunks that
    are missing (e.g. after an interrupted run).
    """
    interruptible()
    from .report.tables import SUMMARY_COLUMNS, failure_lines, interval_lines, summary_table, write_summary_csv
    from .metrics import twin_columns
    from .sweep import compute_summaries, load_sweep
    from .sweep.store import report_folder

    state = {"done": 0, "total": 0, "target": out}
    progress = None

    def kept() -> str:
        if not state["total"]:
            return "no results were saved"
        return (f"{state['done']} of {state['total']} trajectories are saved in {state['target']}; "
                "run the same command again to compute the rest")

    def on_start(total, done):  # when the work starts (compute_sweep)
        nonlocal progress
        state.update(total=total, done=done)
        if done:
            STOP.nothing_saved = kept()
        progress = _progress_bar()
        state["task"] = progress.add_task(sweep.name, total=total, completed=done, resumed=done)
        progress.start()

    def on_chunk(n):
        state["done"] += n
        STOP.keeping = True  # a part is saved: from now on a first signal stops at the next safe point
        check_interrupted()
        progress.advance(state["task"], n)

    if executor == "dask":  # a Dask cluster must be closed, not left behind: signals always wait for a safe point
        STOP.keeping = True
    started = time.perf_counter()
    try:
        with reported(kept):
            sweep = load_sweep(sweep_file, seeds=seeds, duration=duration, warmup=warmup, dt=dt, settings=settings)
            state["target"] = out or Path("results") / sweep.name
            for w in sweep.warnings:
                warn(w)
            loaded = [*SUMMARY_COLUMNS, *(c for c in sweep.metric_columns if c in twin_columns(sweep.wheels, True))]  # the linear twin's, for the control variates
            # Each part is summarised as it is read back (memory flat in the number of trajectories), with the linear
            # twin's exact values for the control variates (docs/model.md §1.6)
            summaries, n_rows, twins = compute_summaries(
                sweep, out, columns=loaded, workers=workers, executor=executor, scheduler=scheduler,
                force=force, wait=wait, on_start=on_start, on_chunk=on_chunk, on_compile=_say_compiling,
                on_warning=warn)
    finally:
        if progress is not None:
            progress.stop()
    target = state["target"]
    elapsed = time.perf_counter() - started
    in_float32 = ", float32" if sweep.precision == "float32" else ""  # float64, the default, goes unsaid
    shown = summaries
    if len(summaries) > SUMMARY_ROWS:  # longer than a screen: the whole table goes to a file, the console gets its head
        with reported():
            written = write_summary_csv(summaries, report_folder(target) / "summary.csv",
                                        loaded={*sweep.swept_columns, *loaded})
        shown = summaries[:SUMMARY_ROWS]
    console().print(summary_table(shown, sweep.swept_columns, title=f"{sweep.title} ({n_rows} trajectories"
                                    f"{in_float32}, {elapsed:.1f} s) -> {target}"))
    if shown is not summaries:
        console().print(f"... and {len(summaries) - SUMMARY_ROWS} more grid points: every point is in {written}",
                         highlight=False, markup=False)
    if twins:
        here = [BY_NAME[m].label for m in METRIC_SETS["summary"] if BY_NAME[m].twin]
        also = [BY_NAME[m].label for m in (TWIN_CONTROLS if sweep.n_axles else TWIN_METRICS)
                if m not in METRIC_SETS["summary"]]
        console().print(f"{', '.join(here)}{' of ' + str(len(twins)) + ' points' if len(twins) < len(summaries) else ''}: "
                         f"control-variate estimates with the linear twin (docs/model.md §1.6), as are {', '.join(also)} "
                         "in 'hpsweep report', which puts the plain ones beside them", highlight=False, markup=False)
    _print_decision(summaries, sweep, target)
    lines, all_failed = failure_lines(summaries, sweep.swept_columns)
    skewed = interval_lines(summaries, sweep.swept_columns)
    for line in skewed[:SUMMARY_ROWS]:
        warn(line)
    if len(skewed) > SUMMARY_ROWS:
        warn(f"... and {len(skewed) - SUMMARY_ROWS} more grid points whose intervals may cover less (ci_warning in "
             "the summary)")
    for line in lines[:SUMMARY_ROWS]:
        warn(line)
    if len(lines) > SUMMARY_ROWS:
        warn(f"... and {len(lines) - SUMMARY_ROWS} more grid points with failed trajectories (the status columns of "
              "the summary)")
    if all_failed:
        fail(f"every trajectory failed at {all_failed} grid point(s): no metric there (see the status column)", 1)


DECISION_ROWS = 10  # decision lines on the console; the report has them all


def _print_decision(summaries: list[dict], sweep, target) -> None:
    """The best setting per objective (and condition) under the summary table (hpsweep.report.decision)."""
    from .report.decision import choices, sentence

    found = choices(summaries, sweep.column_keys)
    for choice in found[:DECISION_ROWS]:
        console().print("best: " + sentence(choice), highlight=False, markup=False)
    if len(found) > DECISION_ROWS:
        console().print(f"... and {len(found) - DECISION_ROWS} more objectives and conditions: 'hpsweep report "
                        f"{target}' has them all", highlight=False, markup=False)


@app.command(short_help="Tables, figures and the paper's values for a results folder.")
def report(
    results_dir: Path = typer.Argument(..., metavar="DIR", help="A folder written by hpsweep: a sweep's results, a "
                                       "limit-speed study, a spring study or road figures."),
    print_markdown: bool = typer.Option(False, "--print", help="Also print the Markdown to stdout."),
    point: Optional[int] = typer.Option(None, "--point", metavar="N", help="Grid point of the trajectory figure "
                                        "[default: the lowest BA's]."),
    seed: int = typer.Option(0, "--seed", metavar="N", help="Trajectory (seed) of the trajectory figure."),
):
    """Pivot a results folder into the paper's tables (with the paper's values), the best setting per objective, and
    write DIR/_report/report.md with figures; prints the path it wrote."""
    from .report.build import build_report, report_path

    with reported():
        text = build_report(results_dir, trajectory_seed=seed, on_warning=warn, trajectory_point=point)
    if print_markdown:
        console().print(text, highlight=False, markup=False)
    console().print(f"report: {report_path(results_dir)}", highlight=False, markup=False)


@app.command(short_help="One trajectory's time histories and its figure.")
def simulate(
    sweep_file: Path = typer.Argument(..., help="Sweep file (TOML).", **SWEEP_ARGUMENT),
    point: int = typer.Option(0, "--point", metavar="N", help="Grid point index (0-based, in grid order)."),
    seed: int = typer.Option(0, "--seed", metavar="N", help="Trajectory (seed) index; same road as in 'grid'."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Output folder [default: results/<name>/_trajectories]."),
    duration: Optional[float] = typer.Option(None, "--duration", metavar="S", help="Override run.duration [s]."),
    warmup: Optional[float] = typer.Option(None, "--warmup", metavar="S", help="Override run.warmup [s]."),
    dt: Optional[float] = typer.Option(None, "--dt", metavar="S", help="Override run.dt [s]."),
    settings: Optional[List[str]] = SET_OPTION,
):
    """Write one trajectory's time histories (Parquet) and its figure (paper Figs. 9-12)."""
    from .report.trajectory import write_trajectory
    from .sweep import load_sweep
    from .sweep.store import refuse_another_tools_folder

    with reported():
        sweep = load_sweep(sweep_file, duration=duration, warmup=warmup, dt=dt, settings=settings)
        if not 0 <= point < len(sweep.points):
            raise SweepError(f"--point = {point}: must be in 0..{len(sweep.points) - 1} for {sweep_file}")
        if not 0 <= seed < sweep.seeds:
            raise SweepError(f"--seed = {seed}: must be in 0..{sweep.seeds - 1} (run.seeds = {sweep.seeds})")
        folder = _output_folder(out or Path("results") / sweep.name / "_trajectories")
        refuse_another_tools_folder(folder, "simulate")
        parquet, png, status = write_trajectory(sweep, point, seed, folder)
    console().print(f"trajectory point {point}, seed {seed}: {status}\n  {parquet}\n  {png}")


@app.command(short_help="The spring itself: force, stiffness, load loops (Figs. 4-7).")
def spring(
    sweep_file: Optional[Path] = typer.Argument(None, help="Sweep file whose [model] (and [spring]) to use "
                                                "[default: the paper's spring].", **SWEEP_ARGUMENT),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Output folder [default: results/<name>-spring, "
                                       "results/spring without a sweep file]."),
):
    """Characterise the spring itself (paper Figs. 4-7): force and stiffness against deflection
    for several charge pressures, load loops under a sinusoidal stroke with and without oil
    compressibility; writes Parquet tables and PNG figures and prints the energy per cycle."""
    from .params import Model
    from .report.figures import spring_figures
    from .spring import SPRING_OUTPUTS, SpringStudy, characterise, write_tables
    from .sweep.store import claim_outputs
    from .sweep import load_sweep

    with reported():
        if sweep_file is None:
            model, study, pressures, name = Model(), SpringStudy(), None, None
        else:
            sweep = load_sweep(sweep_file)
            for w in sweep.warnings:
                warn(w)
            model, study, name = sweep.base_model(), sweep.spring, sweep.name
            if model.spring != "hydropneumatic":
                raise SweepError(f"{sweep_file}: model.spring = {model.spring!r}: 'hpsweep spring' characterises "
                                 "the hydropneumatic spring; use spring = \"hydropneumatic\"")
            swept = sweep.grid.get("model.charge_pressure")  # a vehicle's value may list one pressure per axle
            pressures = tuple(sorted({p for v in swept for p in (v if isinstance(v, tuple) else (v,))})) if swept else None
        try:
            result = characterise(model, study, charge_pressures=study.charge_pressures or pressures)
        except ParameterError as e:  # a value valid alone but not with this spring (e.g. stroke beyond collapse)
            raise SweepError(f"{sweep_file}: {e}" if sweep_file else str(e)) from None
        folder = _output_folder(out or Path("results") / (f"{name}-spring" if name else "spring"))
        claim_outputs(folder, "spring", SPRING_OUTPUTS)
        paths = write_tables(result, folder) + spring_figures(result, model, study, folder)
    from rich.table import Table

    table = Table(title=f"Energy dissipated per cycle, X = {study.amplitude * 1e3:g} mm, "
                        f"{model.charge_pressure / 1e6:g} MPa -> {folder}")
    for column in ("f [Hz]", "peak speed [m/s]", "incompressible [J]", "closed form [J]", "compressible [J]",
                   "force range [kN]"):
        table.add_column(escape(column), justify="right")
    e = result.energy
    for f, g in e.groupby("frequency"):
        inc, comp = g[g["oil"] == "incompressible"].iloc[0], g[g["oil"] == "compressible"].iloc[0]
        table.add_row(f"{f:g}", f"{inc['peak_velocity']:.3f}", f"{inc['energy_per_cycle']:.2f}",
                      f"{inc['closed_form_damper']:.2f}", f"{comp['energy_per_cycle']:.2f}",
                      f"{inc['min_force'] / 1e3:.1f} .. {inc['peak_force'] / 1e3:.1f}")
    console().print(table)
    console().print("\n".join(f"  {p}" for p in paths), highlight=False)


@app.command("limit-speed", short_help="The speed at which a ride or shock criterion is reached.")
def limit_speed(
    sweep_file: Path = typer.Argument(..., help="Sweep file; every grid configuration except road.speed gets a limit.",
                                      **SWEEP_ARGUMENT),
    criterion: str = typer.Option(..., "--criterion", metavar="NAME=VALUE", help=CRITERION_HELP),
    speeds: Optional[Tuple[float, float]] = typer.Option(None, "--speeds", metavar="LO HI", help="Search range LO HI [m/s] "
                                                         "[default: the grid's road.speed range, else 1 40]."),
    tolerance: float = typer.Option(0.05, "--tolerance", metavar="M/S", help="Final bracket width [m/s]."),
    seeds: Optional[int] = typer.Option(None, "--seeds", metavar="N", help="Override run.seeds."),
    duration: Optional[float] = typer.Option(None, "--duration", metavar="S", help="Override run.duration [s]."),
    warmup: Optional[float] = typer.Option(None, "--warmup", metavar="S", help="Override run.warmup [s]."),
    settings: Optional[List[str]] = SET_OPTION,
    workers: Optional[int] = typer.Option(None, "--workers", metavar="N", help="Processes, one configuration each [default: 0 = all CPU cores]."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Output folder [default: results/<name>-limit]."),
):
    """Ride-limiting speed: for each configuration, the speed at which the criterion is reached
    (bracketing and bisection with common random numbers), with its 95 % CI and a plot."""
    interruptible()
    from .limit import LIMIT_OUTPUTS, Criterion, limit_study, write_limit_tables
    from .sweep.store import check_outputs, claim_outputs
    from .report.figures import plot_limit_curve, plot_limits
    from .sweep import load_sweep

    with reported():
        crit = Criterion.parse(criterion)
        sweep = load_sweep(sweep_file, seeds=seeds, duration=duration, warmup=warmup, settings=settings)
        for w in sweep.warnings:
            warn(w)
        folder = _output_folder(out or Path("results") / f"{sweep.name}-limit")  # before the work, not after it
        check_outputs(folder, "limit-speed", LIMIT_OUTPUTS)
        study = limit_study(sweep, crit, speeds, tolerance, workers)
    for w in study.warnings:
        warn(w)
    if study.failure_warning():
        warn(study.failure_warning())
    with reported():
        claim_outputs(folder, "limit-speed", LIMIT_OUTPUTS)
        limits, evals = write_limit_tables(study, folder)
        plot_limits(limits, evals, crit, folder / "limit_speed.png")
        numeric = [c for c in study.labels[0] if isinstance(study.labels[0][c], float)]
        if len(study.labels[0]) == 1 and numeric and len(limits) > 2:
            plot_limit_curve(limits, numeric[0], crit, folder / "limit_curve.png")
    kind = "Shock-limiting" if crit.name == "peak-accel" else "Ride-limiting"
    sample = f"{study.seeds} seeds, CRN" if study.seeds > 1 else "deterministic road, 1 trajectory"
    from rich.table import Table

    table = Table(title=escape(f"{kind} speed, {crit.name} = {crit.value:g} {crit.unit} ({sample}) -> {folder}"))
    rim = bool((limits["rim_contact"] > 0).any())  # a tyre bottomed on its rim where the criterion is reached
    for c in [*study.labels[0].keys(), "limit [km/h]", "95 % CI [km/h]", "evaluations", *(["on the rim [%]"] if rim else [])]:
        table.add_column(escape(c), justify="right")
    for label, row in zip(study.labels, limits.itertuples()):
        if row.status == "found":
            speed = f"{row.limit_speed * 3.6:.2f}"
            ci = f"± {row.limit_speed_ci * 3.6:.2f}" if row.limit_speed_ci == row.limit_speed_ci else "-"
        elif row.status == "below":
            speed, ci = f"< {study.low * 3.6:.1f}", "-"
        else:
            speed, ci = f"> {study.high * 3.6:.1f}", "-"
        table.add_row(*[str(v) for v in label.values()], speed, ci, str(row.evaluations),
                      *([f"{100 * row.rim_contact:.3g}"] if rim else []))
    console().print(table)
    if rim:
        console().print("on the rim: the share of samples with a tyre compressed beyond model.tyre_section_height "
                         "where the criterion is reached (limits.csv, column rim_contact)", markup=False)


@app.command(short_help="Pareto front, sensitivity or best setting of a design file.")
def design(
    design_file: Path = typer.Argument(..., metavar="DESIGN.toml", help="Design file: a sweep file without [grid], "
                                       "plus [design] and [design.space] (docs/model.md §8)."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Output folder [default: results/<name>]."),
    seeds: Optional[int] = typer.Option(None, "--seeds", metavar="N", help="Override run.seeds: trajectories per evaluation."),
    duration: Optional[float] = typer.Option(None, "--duration", metavar="S", help="Override run.duration [s]."),
    warmup: Optional[float] = typer.Option(None, "--warmup", metavar="S", help="Override run.warmup [s]."),
    budget: Optional[int] = typer.Option(None, "--budget", metavar="N", help="Override design.budget: evaluations."),
    settings: Optional[List[str]] = SET_OPTION,
    workers: Optional[int] = WORKERS_OPTION,
    executor: str = EXECUTOR_OPTION,
    scheduler: Optional[str] = SCHEDULER_OPTION,
    force: bool = typer.Option(False, "--force", help="Discard what --out holds of another design and start again."),
    wait: bool = WAIT_OPTION,
):
    """Search a design space on common random numbers: NSGA-II fronts (pymoo), Sobol or Morris sensitivity (SALib),
    or a Latin hypercube; the front is confirmed on fresh seeds. Resumable: the same command continues."""
    interruptible()
    from .design import load_design, need_libraries, run_design
    from .design.store import stored_evaluations

    state = {"done": 0, "total": 0}

    def kept() -> str:
        # counted on disk: the search's, the confirmation's and the paper settings' batches alike
        saved = stored_evaluations(out) if out is not None else 0
        return (f"{saved} evaluations are saved in {out}; run the same command again to continue" if saved
                else "no results were saved")

    def on_batch(done, total, computed):
        state.update(done=done, total=total)
        STOP.keeping = True
        check_interrupted()
        console(stderr=True).print(f"{design_file.name}: {done}/{total} evaluations" + ("" if computed else " (kept)"),
                                    highlight=False, markup=False)

    with reported(kept):
        need_libraries()
        given = [f"{k}={v}" for k, v in (("run.seeds", seeds), ("run.duration", duration), ("run.warmup", warmup),
                                         ("design.budget", budget)) if v is not None]
        spec = load_design(design_file, settings=[*given, *(settings or ())])
        for w in spec.sweep.warnings:
            warn(w)
        out = out or Path("results") / spec.name
        if executor == "dask":  # a Dask cluster must be closed: signals wait for a safe point
            STOP.keeping = True
        result = run_design(spec, out, workers=workers, force=force, wait=wait, executor=executor, scheduler=scheduler,
                            on_batch=on_batch, on_compile=_say_compiling, on_warning=warn)
    from .report.design import design_report, design_summary

    with reported():
        design_report(out)
    console().print(design_summary(spec, result, out), highlight=False, markup=False)
    console().print(f"report: {out / '_report' / 'report.md'}", highlight=False, markup=False)


@app.command(short_help="Fit unknown parameters to measured ride metrics (weighted least squares).")
def calibrate(
    calibration_file: Path = typer.Argument(..., metavar="CAL.toml", help="Calibration file: a sweep file without "
                                            "[grid], plus [calibrate] (docs/model.md §12)."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Output folder [default: results/<name>]."),
    settings: Optional[List[str]] = SET_OPTION,
    workers: Optional[int] = WORKERS_OPTION,
    executor: str = EXECUTOR_OPTION,
    scheduler: Optional[str] = SCHEDULER_OPTION,
    force: bool = typer.Option(False, "--force", help="Discard what --out holds of another calibration."),
    wait: bool = WAIT_OPTION,
):
    """Weighted least squares of the model's pooled metrics against measurements, every trial on the same seeds:
    estimates with 95 % CIs, unidentified parameters said so, out-of-sample predictions. Resumable."""
    interruptible()
    from .calibration import load_calibration, run_calibration
    from .report.calibration import calibration_report, calibration_summary

    with reported(lambda: "the evaluations done are kept; run the same command again to continue"):
        spec = load_calibration(calibration_file, settings=settings or ())
        for w in spec.sweep.warnings:
            warn(w)
        out = out or Path("results") / spec.name
        if executor == "dask":
            STOP.keeping = True

        def on_batch(done, computed):
            STOP.keeping = True
            check_interrupted()
            console(stderr=True).print(f"{calibration_file.name}: {done} evaluations" + ("" if computed else " (kept)"),
                                        highlight=False, markup=False)

        run_calibration(spec, out, workers=workers, force=force, wait=wait, executor=executor, scheduler=scheduler,
                        on_batch=on_batch, on_compile=_say_compiling, on_warning=warn)
    with reported():
        calibration_report(out)
    console().print(calibration_summary(out), highlight=False, markup=False)
    console().print(f"report: {out / '_report' / 'report.md'}", highlight=False, markup=False)


@app.command(short_help="A road profile's PSD, ISO 8608 fit and class.")
def road(
    profile: Optional[Path] = typer.Argument(None, metavar="PROFILE", help="Measured profile: CSV with header "
                                             "distance,elevation (or distance,left,right: two tracks) [m], or Parquet "
                                             "with those columns."),
    iso_class: Optional[str] = typer.Option(None, "--iso-class", metavar="A..H", help="Instead of a file: generate a "
                                            "synthetic profile of this ISO 8608 class (docs/model.md §1.4 in distance) and classify it."),
    length: float = typer.Option(2000.0, "--length", metavar="M", help="Length of the synthetic profile [m]."),
    spacing: float = typer.Option(0.05, "--spacing", metavar="M", help="Sample spacing of the synthetic profile [m]."),
    seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of the synthetic profile."),
    out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Folder for the figure [default: results/road]."),
):
    """Characterise a road profile: length, spacing, spatial PSD (Welch), the fitted ISO 8608 G_d(n0) and
    waviness w (one line, and two lines meeting at n0), and its class; each track of a two-track profile; writes the
    PSD figure with the A-H class bands."""
    from .physics.profile import CLASS_LETTERS, fit_iso_8608, read_profile, synthetic_profile
    from .report.figures import plot_road_fit
    from .sweep.store import claim_outputs

    with reported(os_error=2):  # it reads the user's file and writes a figure
        if (profile is None) == (iso_class is None):
            raise SweepError("give a PROFILE file or --iso-class (A..H), one of the two")
        if iso_class is not None:
            iso_class = iso_class.upper()
            if iso_class not in CLASS_LETTERS:
                raise SweepError(f"--iso-class = {iso_class!r}: must be one of {', '.join(CLASS_LETTERS)}")
            if not (length > 0 and 0 < spacing < length / 100):
                raise SweepError(f"--length = {length!r}, --spacing = {spacing!r}: need length > 0 and 0 < spacing < length / 100")
            if seed < 0:
                raise SweepError(f"--seed = {seed}: must be >= 0")
            # the profile, its noise and Welch's segments: a few float64 arrays of length / spacing samples
            check_memory("--length", length, 6 * 8.0 * length / spacing, f"a profile sampled every {spacing:g} m")
            distance, elevation = synthetic_profile(iso_class, length, spacing, seed)
            name = f"synthetic class {iso_class}, {length:g} m"
            tracks = [(name, f"synthetic-{iso_class}", elevation)]
        else:
            p = read_profile(profile)
            distance, name = p.distance, str(profile)
            stem = Path(name).stem
            tracks = ([(name, stem, p.elevation)] if not p.two_track else
                      [(f"{name}, {side} track", f"{stem}_{side}", z) for side, z in zip(("left", "right"), p.tracks)])
        folder = _output_folder(out or Path("results") / "road")
        claim_outputs(folder, "road", [f"{stem}_psd.png".replace(" ", "_") for _, stem, _ in tracks])
        fits = []
        for label, stem, elevation in tracks:
            fit = fit_iso_8608(distance, elevation)
            figure = folder / f"{stem}_psd.png".replace(" ", "_")
            plot_road_fit(fit, figure, f"{label}: ISO 8608 fit over {fit.band[0]:.3g}..{fit.band[1]:.3g} cycles/m")
            fits.append((label, fit, figure))
    for label, fit, figure in fits:
        console().print(f"profile: {label}\nlength: {fit.length:.2f} m\nspacing: {fit.spacing:g} m\n"
                          f"spatial PSD: Welch (Hann, 50 % overlap), averaged in {len(fit.band_centres)} third-octave bands and "
                          f"fitted over {fit.band[0]:.3g}..{fit.band[1]:.3g} cycles/m\n"
                          f"waviness w = {fit.waviness:.3f}\nG_d(n0) = {fit.roughness:.4g} m³\nISO 8608 class: {fit.iso_class}\n"
                          + (f"two-line fit (ISO 8608, w1 below and w2 above n0 = 0.1 cycles/m): w1 = {fit.waviness_low:.3f}, "
                             f"w2 = {fit.waviness_high:.3f}, G_d(n0) = {fit.two_slope_roughness:.4g} m³, class "
                             f"{fit.two_slope_class}\n" if fit.two_slope_roughness is not None else "")
                          + f"figure: {figure}", highlight=False, markup=False)


def main(argv: list[str] | None = None):
    """Run the CLI (the console script goes through :func:`hpsweep._entry.main`)."""
    try:
        app(args=argv, prog_name="hpsweep")
    except SystemExit as e:
        raise SystemExit(e.code)
    except KeyboardInterrupt:  # a command without its own handler (report, simulate, spring, road)
        exit_interrupted(signal.SIGINT, "stopped")


if __name__ == "__main__":
    main(sys.argv[1:])
