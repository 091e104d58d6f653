"""Command line (SPEC §3.2): a thin layer over :mod:`hpsweep.sweep` and :mod:`hpsweep.report`.

Exit status: 0 success, 2 bad input (one message on stderr), 1 failure while running.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional, Tuple

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from .params import ParameterError
from .sweep.spec import SweepError

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    help="Monte Carlo ride-quality sweeps of a quarter car with a hydropneumatic spring on ISO 8608 roads.",
)
# Tables are wider than 80 columns: keep them unwrapped when output goes to a file or pipe.
out_console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)


def _fail(message: str, code: int = 2):
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


class _RateColumn(ProgressColumn):
    def render(self, task) -> Text:
        speed = task.finished_speed or task.speed
        return Text(f"{speed:,.0f} traj/s" if speed else "- traj/s", style="progress.data.speed")


@app.command()
def grid(
    sweep_file: Path = typer.Argument(..., help="Sweep file (TOML, see SPEC §3.1 and the README)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Results folder [default: results/<name>]."),
    seeds: Optional[int] = typer.Option(None, "--seeds", help="Override run.seeds: trajectories per grid point."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Override run.duration [s], warm-up included."),
    warmup: Optional[float] = typer.Option(None, "--warmup", help="Override run.warmup [s], not sampled."),
    dt: Optional[float] = typer.Option(None, "--dt", help="Override run.dt: the RK4 time step [s]."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes [default: all CPU cores]."),
    executor: str = typer.Option("local", "--executor", help="'local' (process pool) or 'dask' (dask.distributed)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address tcp://HOST:PORT "
                                            "[default: a LocalCluster of --workers processes]."),
    force: bool = typer.Option(False, "--force", help="Discard the results already in --out (of this or a different sweep) and recompute."),
):
    """Run a sweep: every grid point x every seed, written as Parquet parts to the results folder.

    Re-running the same sweep into the same folder computes only the chunks that
    are missing (e.g. after an interrupted run).
    """
    from .report.tables import SUMMARY_COLUMNS, summary_table
    from .sweep import load_sweep, run_sweep

    try:
        sweep = load_sweep(sweep_file, seeds=seeds, duration=duration, warmup=warmup, dt=dt)
        for w in sweep.warnings:
            _warn(w)
        progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("trajectories"), _RateColumn(), TimeRemainingColumn(), console=err_console,
                            transient=False)
        state = {}

        def on_start(total, done):
            state["task"] = progress.add_task(sweep.name, total=total, completed=done)
            progress.start()

        started = time.perf_counter()
        try:
            frame = run_sweep(sweep, out, workers=workers, executor=executor, scheduler=scheduler, force=force,
                              on_start=on_start, on_chunk=lambda n: progress.advance(state["task"], n),
                              columns=[*sweep.swept_columns, *SUMMARY_COLUMNS])
        finally:
            progress.stop()
    except (SweepError, ParameterError) as e:
        _fail(str(e))
    except KeyboardInterrupt:
        _fail("interrupted; finished chunks are saved, re-run the same command to complete the sweep", 1)
    except Exception as e:  # a failure while running, not bad input
        _fail(f"{type(e).__name__}: {e}", 1)
    elapsed = time.perf_counter() - started
    target = out or Path("results") / sweep.name
    out_console.print(summary_table(frame, sweep.swept_columns, title=f"{sweep.title} ({len(frame)} trajectories, "
                                    f"{elapsed:.1f} s) -> {target}"))


@app.command()
def report(
    results_dir: Path = typer.Argument(..., help="A results folder written by 'hpsweep grid'."),
):
    """Pivot a results folder into the paper's tables (with the paper's values) and write
    DIR/_report/report.md with figures."""
    from .report.build import build_report

    try:
        text = build_report(results_dir)
    except (SweepError, ParameterError) as e:
        _fail(str(e))
    out_console.print(text, highlight=False, markup=False)


@app.command()
def simulate(
    sweep_file: Path = typer.Argument(..., help="Sweep file (TOML)."),
    point: int = typer.Option(0, "--point", help="Grid point index (0-based, in grid order)."),
    seed: int = typer.Option(0, "--seed", help="Trajectory (seed) index; same road as in 'grid'."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder [default: results/<name>/_trajectories]."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Override run.duration [s]."),
    warmup: Optional[float] = typer.Option(None, "--warmup", help="Override run.warmup [s]."),
    dt: Optional[float] = typer.Option(None, "--dt", help="Override run.dt [s]."),
):
    """Write one trajectory's time histories (Parquet) and its figure (paper Figs. 9-12)."""
    from .report.trajectory import write_trajectory
    from .sweep import load_sweep

    try:
        sweep = load_sweep(sweep_file, duration=duration, warmup=warmup, dt=dt)
        if not 0 <= point < len(sweep.points):
            raise SweepError(f"--point = {point}: must be in 0..{len(sweep.points) - 1} for {sweep_file}")
        if not 0 <= seed < sweep.seeds:
            raise SweepError(f"--seed = {seed}: must be in 0..{sweep.seeds - 1} (run.seeds = {sweep.seeds})")
        folder = out or Path("results") / sweep.name / "_trajectories"
        parquet, png, status = write_trajectory(sweep, point, seed, folder)
    except (SweepError, ParameterError) as e:
        _fail(str(e))
    out_console.print(f"trajectory point {point}, seed {seed}: {status}\n  {parquet}\n  {png}")


def _warn(message: str):
    err_console.print(f"[bold yellow]warning:[/] {escape(message)}", highlight=False, soft_wrap=True)


@app.command()
def spring(
    sweep_file: Optional[Path] = typer.Argument(None, help="Sweep file whose [model] (and [spring]) to use "
                                                "[default: the paper's spring]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder [default: results/<name>-spring, "
                                       "results/spring without a sweep file]."),
):
    """Characterise the spring itself (paper Figs. 4-7): force and stiffness against deflection
    for several charge pressures, load loops under a sinusoidal stroke with and without oil
    compressibility; writes Parquet tables and PNG figures and prints the energy per cycle."""
    from .params import Model
    from .report.figures import spring_figures
    from .spring import SpringStudy, characterise, write_tables
    from .sweep import load_sweep

    try:
        if sweep_file is None:
            model, study, pressures, name = Model(), SpringStudy(), None, None
        else:
            sweep = load_sweep(sweep_file)
            for w in sweep.warnings:
                _warn(w)
            model, study, name = sweep.base_model(), sweep.spring, sweep.name
            if model.spring != "hydropneumatic":
                raise SweepError(f"{sweep_file}: model.spring = {model.spring!r}: 'hpsweep spring' characterises "
                                 "the hydropneumatic spring; use spring = \"hydropneumatic\"")
            pressures = tuple(sweep.grid["model.charge_pressure"]) if "model.charge_pressure" in sweep.grid else None
        result = characterise(model, study, charge_pressures=study.charge_pressures or pressures)
        folder = out or Path("results") / (f"{name}-spring" if name else "spring")
        paths = write_tables(result, folder) + spring_figures(result, model, study, folder)
    except SweepError as e:
        _fail(str(e))
    except ParameterError as e:  # a value valid alone but not with this spring (e.g. stroke beyond collapse)
        _fail(f"{sweep_file}: {e}" if sweep_file else str(e))
    except KeyboardInterrupt:
        _fail("interrupted", 1)
    except Exception as e:  # a failure while running, not bad input
        _fail(f"{type(e).__name__}: {e}", 1)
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
    out_console.print(table)
    out_console.print("\n".join(f"  {p}" for p in paths), highlight=False)


@app.command("limit-speed")
def limit_speed(
    sweep_file: Path = typer.Argument(..., help="Sweep file; every grid configuration except road.speed gets a limit."),
    criterion: str = typer.Option(..., "--criterion", help="absorbed-power=W, wk-rms=M/S2, sws-peak=M, ba-rms=M/S2 or "
                                  "tyre-load=DLC (SI units; e.g. absorbed-power=6)."),
    speeds: Optional[Tuple[float, float]] = typer.Option(None, "--speeds", help="Search range LO HI [m/s] "
                                                         "[default: the grid's road.speed range, else 1 40]."),
    tolerance: float = typer.Option(0.05, "--tolerance", help="Final bracket width [m/s]."),
    seeds: Optional[int] = typer.Option(None, "--seeds", help="Override run.seeds."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Override run.duration [s]."),
    warmup: Optional[float] = typer.Option(None, "--warmup", help="Override run.warmup [s]."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Processes, one configuration each [default: all cores]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder [default: results/<name>-limit]."),
):
    """Ride-limiting speed: for each configuration, the speed at which the criterion is reached
    (bracketing and bisection with common random numbers), with its 95 % CI and a plot."""
    from .limit import Criterion, CriterionError, limit_study, write_limit_tables
    from .report.figures import plot_limits
    from .sweep import load_sweep
    from .sweep.executors import default_workers

    try:
        crit = Criterion.parse(criterion)
        sweep = load_sweep(sweep_file, seeds=seeds, duration=duration, warmup=warmup)
        for w in sweep.warnings:
            _warn(w)
        if workers is not None and workers < 1:
            raise SweepError(f"--workers = {workers}: must be >= 1")
        study = limit_study(sweep, crit, speeds, tolerance, workers or default_workers())
    except (SweepError, ParameterError, CriterionError) as e:
        _fail(str(e))
    except KeyboardInterrupt:
        _fail("interrupted; nothing was written", 1)
    except Exception as e:  # a failure while running, not bad input
        _fail(f"{type(e).__name__}: {e}", 1)
    for w in study.warnings:
        _warn(w)
    if study.failure_warning():
        _warn(study.failure_warning())
    folder = out or Path("results") / f"{sweep.name}-limit"
    limits, evals = write_limit_tables(study, folder)
    plot_limits(limits, evals, crit, folder / "limit_speed.png")
    table = Table(title=escape(f"Ride-limiting speed, {crit.name} = {crit.value:g} {crit.unit} "
                               f"({study.seeds} seeds, CRN) -> {folder}"))
    for c in [*study.labels[0].keys(), "limit [km/h]", "95 % CI [km/h]", "evaluations"]:
        table.add_column(escape(c), justify="right")
    for label, row in zip(study.labels, limits.itertuples()):
        if row.status == "found":
            speed, ci = f"{row.limit_speed * 3.6:.2f}", f"± {row.limit_speed_ci * 3.6:.2f}"
        elif row.status == "below":
            speed, ci = f"< {study.low * 3.6:.1f}", "-"
        else:
            speed, ci = f"> {study.high * 3.6:.1f}", "-"
        table.add_row(*[str(v) for v in label.values()], speed, ci, str(row.evaluations))
    out_console.print(table)


def main(argv: list[str] | None = None):
    """Console-script entry point."""
    try:
        app(args=argv, prog_name="hpsweep")
    except SystemExit as e:
        raise SystemExit(e.code)


if __name__ == "__main__":
    main(sys.argv[1:])
