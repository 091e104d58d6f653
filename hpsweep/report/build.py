"""`hpsweep report DIR`: the paper's tables reproduced side by side, figures, Markdown."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .. import reference  # noqa: E402
from ..params import Model, Road  # noqa: E402
from ..physics.comfort import ABSORBED_POWER_LIMIT  # noqa: E402
from ..sweep.spec import Sweep, SweepError  # noqa: E402
from ..sweep.executors import default_workers, parallel_point_twins  # noqa: E402
from ..sweep.store import MANIFEST, REPORT_DIR, ResultStore, own_outputs, report_folder  # noqa: E402
from ..metrics import BY_NAME, METRIC_SETS, TWIN_CONTROLS  # noqa: E402
from ..physics.linear import stationary_rms  # noqa: E402
from ..stats import PointSummaries  # noqa: E402
from .tables import column_label, failure_lines, format_value, interval_lines, markdown_table, metric_cell  # noqa: E402
from .facets import facet_layout, plot_facets  # noqa: E402
from .trajectory import plot_trajectory  # noqa: E402

PAPER_METRICS = METRIC_SETS["paper"]  # the paper's Tables 1-2, in its order
METRIC_LABELS = {m: (BY_NAME[m].label, *BY_NAME[m].display) for m in PAPER_METRICS}  # label, unit, scale, digits


def load_summary(directory: str | Path) -> tuple[Sweep, pd.DataFrame, int, dict, list[str]]:
    """The sweep (from the manifest, or rebuilt from the parts), the summary of its verified rows (one row per grid
    point, :func:`hpsweep.stats.summarize`'s with the linear twin's control variates), how many trajectories they
    are, the twins' exact values (:func:`hpsweep.twin.point_twins`, on every core for many points) and warnings. The parts are summarised one at a time (:class:`hpsweep.stats.PointSummaries`): memory flat in
    the number of trajectories."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SweepError(f"{directory}: not a folder; give a results folder written by 'hpsweep grid'")
    store = ResultStore(directory)
    sweep = store.sweep()
    scan = store.scan(sweep, quarantine=False)
    warnings = [w.replace("it will be recomputed", "it is not counted; 'hpsweep grid' will recompute it")
                for w in store.scan_warnings(scan)]
    if not scan.parts:
        if scan.quarantined:  # parts there are, but none verifies: say which and why, not "no chunks yet"
            shown = "; ".join(scan.quarantined[:3]) + (f"; and {len(scan.quarantined) - 3} more" if len(scan.quarantined) > 3
                                                       else "")
            raise SweepError(f"{directory}: no part verifies ({shown}); 'hpsweep grid' with the same sweep "
                             "quarantines and recomputes them")
        raise SweepError(f"{directory}: holds no finished chunks yet; run 'hpsweep grid' first")
    twins = parallel_point_twins(sweep.points, default_workers())
    summary = PointSummaries(sweep.swept_columns, twins, seeds=sweep.seeds)
    for part in store.iter_parts(sweep, scan=scan):
        summary.add(part)
    return sweep, pd.DataFrame(summary.rows().columns()), summary.trajectories, twins, warnings


def published_table(sweep: Sweep) -> tuple[str, str, dict] | None:
    """``(table name, swept column, values)`` when the sweep is one of the paper's tables.

    It is when the only swept key is the table's and every other parameter has
    the paper's value (docs/model.md §2): class D, 45 km/h, f0 = 0.125 Hz, paper vehicle.
    """
    if len(sweep.grid) != 1:
        return None
    (key, values), = sweep.grid.items()
    table = {"model.charge_pressure": ("Table 1", reference.TABLE_1),
             "model.damping_scale": ("Table 2", reference.TABLE_2)}.get(key)
    if table is None or not set(values) <= set(table[1]):
        return None
    column = key.split(".", 1)[1]
    for p in sweep.points:
        if p.model != Model(**{column: p.values[column]}) or p.road != Road():
            return None
    return table[0], column, table[1]


def _cell(value, ci, scale, digits, paper=None):
    text = f"{value * scale:.{digits}f} ± {ci * scale:.{digits}f}"
    if paper is not None:
        text += f" | {paper:g} | {100 * (value * scale / paper - 1):+.1f} %"
    return text


def paper_layout(summary: pd.DataFrame, name: str, column: str, values: dict) -> str:
    """Markdown of the published layout with the paper's value and the deviation beside each cell."""
    head = f"{name}: pooled RMS ± 95 % CI | paper | deviation\n\n"
    if name == "Table 1":
        cols = [format_value(column, v) for v in summary[column]]
        lines = ["| ride metric | " + " | ".join(f"{c} | paper | dev." for c in cols) + " |",
                 "|---|" + "---|---|---|" * len(cols)]
        for i, (m, (label, unit, scale, digits)) in enumerate(METRIC_LABELS.items()):
            cells = [_cell(r[m], r[m + "_ci"], scale, digits, values[r[column]][i]) for _, r in summary.iterrows()]
            lines.append(f"| {label} [{unit}] | " + " | ".join(cells) + " |")
    else:
        lines = ["| damping scale | " + " | ".join(f"{lab} [{u}] | paper | dev." for lab, u, _, _ in METRIC_LABELS.values()) + " |",
                 "|---|" + "---|---|---|" * 3]
        for _, r in summary.iterrows():
            ref = values[r[column]]
            cells = [_cell(r[m], r[m + "_ci"], s, d, ref[i]) for i, (m, (_, _, s, d)) in enumerate(METRIC_LABELS.items())]
            lines.append(f"| {r[column]:g} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


LINEAR_REFERENCE_DAMPING = 8000.0  # [N s/m] a viscous damper of the same order as the Blasius one at class D speeds


def linear_reference_layout(sweep: Sweep, summary: pd.DataFrame) -> str:
    """Exact stationary RMS of the linear quarter car with each point's gas stiffness, beside the nonlinear result.

    For the road of docs/model.md §1.4 (road velocity white above f0) the linear model's SWS barely depends
    on K_s while BA grows with it: the paper's falling SWS cannot come from that road model.
    """
    header = ["point", *sweep.swept_columns, "k_s [kN/m]", "exact linear BA [m/s²]", "exact linear SWS [mm]",
              "exact linear DTD [mm]", "nonlinear BA [m/s²]", "nonlinear SWS [mm]"]
    rows = []
    for p, (_, r) in zip(sweep.points, summary.iterrows()):
        m, road = p.model, p.road
        exact = stationary_rms(m.sprung_mass, m.unsprung_mass, m.tyre_stiffness, m.gas_stiffness,
                               LINEAR_REFERENCE_DAMPING, road.G0, road.speed, road.f0)
        rows.append([str(p.index), *(format_value(c, p.values[c]) for c in sweep.swept_columns),
                     f"{m.gas_stiffness / 1e3:.1f}", f"{exact['ba_rms']:.3f}", f"{exact['sws_rms'] * 1e3:.2f}",
                     f"{exact['dtd_rms'] * 1e3:.2f}", _cell(r["ba_rms"], r["ba_rms_ci"], 1.0, 3),
                     _cell(r["sws_rms"], r["sws_rms_ci"], 1e3, 2)])
    return (f"Linear quarter car with each point's linearised gas stiffness k_s and C_s = {LINEAR_REFERENCE_DAMPING:g} N s/m, "
            "exact stationary RMS (Lyapunov), beside the nonlinear result: on this road the linear SWS does not depend "
            "on the spring stiffness, while BA grows with it.\n\n" + markdown_table(header, rows))


def control_variate_layout(summary: pd.DataFrame, columns: list[str], twins: dict) -> str:
    """BA, SWS, DTD (and W_k, absorbed power where the run has them) by the control-variate estimator beside the
    plain pooled estimate, and the variance ratio."""
    header = ["point", *map(column_label, columns)]
    metrics = [m for m in TWIN_CONTROLS if m + "_plain" in summary and summary[m + "_plain"].notna().any()]
    for m in metrics:
        label, unit = BY_NAME[m].label, BY_NAME[m].display[0]
        header += [f"{label} plain [{unit}]", f"{label} control variate [{unit}]", f"{label} variance ÷"]
    rows = []
    for _, r in summary.iterrows():
        if int(r["point"]) not in twins:
            continue
        cells = [str(int(r["point"])), *(format_value(c, r[c]) for c in columns)]
        for m in metrics:
            _, scale, digits = BY_NAME[m].display
            cells += [f"{r[m + '_plain'] * scale:.{digits}f} ± {r[m + '_plain_ci'] * scale:.{digits}f}",
                      f"{r[m] * scale:.{digits}f} ± {r[m + '_ci'] * scale:.{digits}f}",
                      f"{(r[m + '_plain_ci'] / r[m + '_ci']) ** 2:.1f}" if r[m + "_ci"] > 0 else "-"]
        rows.append(cells)
    names = ", ".join(BY_NAME[m].label for m in metrics)
    return (f"{names} above are control-variate estimates (docs/model.md §1.6): each trajectory also "
            "integrates a linear twin on the same road (the strut's tangent stiffness, an equivalent linear damping), "
            "whose exact expected mean squares are known; the regression on the twin's mean squares removes the part "
            "of the Monte Carlo noise they share. Beside them the plain estimates (pooled RMS; absorbed power, a mean "
            "power, its plain mean), and the variance ratio (plain ÷ "
            "control variate: how many times more seeds the plain estimate would need for the same CI). The Parquet "
            "rows are unchanged: their mean is the plain estimate.\n\n" + markdown_table(header, rows))


def generic_layout(summary: pd.DataFrame, columns: list[str]) -> str:
    header = ["point", *columns, *(f"{lab} [{u}]" for lab, u, _, _ in METRIC_LABELS.values())]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns),
             *(_cell(r[m], r[m + "_ci"], s, d) for m, (_, _, s, d) in METRIC_LABELS.items())] for _, r in summary.iterrows()]
    return markdown_table(header, rows)


STROKE_METRICS = METRIC_SETS["stroke"]


def status_layout(summary: pd.DataFrame, columns: list[str]) -> str:
    header = ["point", *columns, "trajectories", "ok", "bottomed_out", "non_finite",
              *(f"{BY_NAME[m].label}" + (f" [{BY_NAME[m].display[0]}]" if BY_NAME[m].display[0] not in ("", "%") else "")
                for m in STROKE_METRICS)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns), str(int(r["n"])), str(int(r["ok"])),
             str(int(r["bottomed_out"])), str(int(r["non_finite"])), *(metric_cell(r, m) for m in STROKE_METRICS)]
            for _, r in summary.iterrows()]
    return markdown_table(header, rows)


def comfort_layout(summary: pd.DataFrame, columns: list[str]) -> str:
    shown = [BY_NAME[m] for m in METRIC_SETS["comfort"]]  # each in SI, to its display digits
    header = ["point", *columns, *(m.heading for m in shown)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns),
             *(_cell(r[m.name], r[m.name + "_ci"], 1.0, m.display[2]) for m in shown)] for _, r in summary.iterrows()]
    return markdown_table(header, rows)


REPORT_ROWS = 200  # rows of a per-point table in report.md (summary.csv holds every point)
def plot_against_speed(summary: pd.DataFrame, columns: list[str], path: Path, title: str) -> None:
    """W_k RMS, absorbed power (with the 6 W limit) and SWS against speed: small multiples of the other keys
    (:func:`hpsweep.report.facets.plot_facets`)."""
    plot_facets(summary, columns, ["wk_rms", "absorbed_power", "sws_rms"], path, title, x="speed",
                reference={"absorbed_power": (ABSORBED_POWER_LIMIT, f"{ABSORBED_POWER_LIMIT:g} W limit")})


BAR_POINTS = 8  # a grid of one key with at most this many points is drawn as bars (the paper's tables), else lines


def plot_metrics(summary: pd.DataFrame, columns: list[str], paper: tuple | None, path: Path, title: str) -> None:
    """BA, SWS, DTD per grid point with 95 % CI whiskers: bars with the paper's values marked for a short grid of one
    key (the paper's tables) or one without a numeric key, else small multiples (:func:`hpsweep.report.facets.plot_facets`)."""
    x, _, _ = facet_layout(summary, columns)
    if x is not None and not (len(columns) == 1 and len(summary) <= BAR_POINTS):
        plot_facets(summary, columns, list(PAPER_METRICS), path, title)
        return
    labels = [", ".join(format_value(c, r[c]) for c in columns) or "base" for _, r in summary.iterrows()]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), constrained_layout=True)
    x = np.arange(len(summary))
    for i, (ax, (m, (label, unit, scale, _))) in enumerate(zip(axes, METRIC_LABELS.items())):
        ax.bar(x, summary[m] * scale, yerr=summary[m + "_ci"] * scale, capsize=4, color="tab:blue", alpha=0.8,
               label="hpsweep (95 % CI)")
        if paper is not None:
            _, column, values = paper
            ax.plot(x, [values[v][i] for v in summary[column]], "rD", ms=7, label="paper")
        ax.set_xticks(x, labels, rotation=30 if len(x) > 4 else 0, ha="right" if len(x) > 4 else "center", fontsize=8)
        ax.set_xlabel(", ".join(column_label(c) for c in columns) or "grid point")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


PAPER_DIFFERENCE = (
    "**Why these levels differ from the paper's.** The paper prints its road input (eq. 19) without the reference "
    "wavenumber n0 and without saying which white-noise intensity it means; this study uses the ISO 8608-consistent "
    "one-sided road PSD and tunes no factor to the paper's tables. The pooled values therefore lie 5-29 % above the "
    "printed ones, while every trend (paired comparisons on common random numbers, far outside the confidence "
    "intervals) is reproduced. The unpublished polytropic exponent (1.4 here) also sets the spring's stiffness. See "
    "docs/validation.md in the hpsweep repository for the comparison in full.\n")


def report_path(directory: str | Path) -> Path:
    """Where :func:`build_report` writes the Markdown of ``directory``."""
    return Path(directory) / REPORT_DIR / "report.md"


def build_report(directory: str | Path, trajectory_seed: int = 0, on_warning=None,
                 trajectory_point: int | None = None) -> str:
    """The report of any folder hpsweep writes: a sweep's results (:func:`sweep_report`), a ride- or
    shock-limiting speed study (``limits.csv``), a spring study (``energy.parquet``) or road figures; written to
    ``DIR/_report/report.md`` (:func:`report_path`), the Markdown returned."""
    directory = Path(directory)
    if directory.is_dir() and (directory / "_calibration.json").is_file() and (directory / "fit.parquet").is_file():
        from .calibration import calibration_report

        return calibration_report(directory)
    if directory.is_dir() and (directory / "_design.json").is_file() and (directory / "evaluations.parquet").is_file():
        from .design import design_report

        return design_report(directory)
    if directory.is_dir() and (directory / "limits.csv").is_file():
        return _folder_report(directory, "Ride- or shock-limiting speeds", _limit_section(directory))
    if directory.is_dir() and (directory / "energy.parquet").is_file():
        return _folder_report(directory, "The spring itself", _spring_section(directory))
    if directory.is_dir() and not (directory / MANIFEST).exists() and not any(directory.glob("part-*.parquet")) \
            and any(directory.glob("*_psd.png")):
        return _folder_report(directory, "Road profiles", "")
    return sweep_report(directory, trajectory_seed, on_warning, trajectory_point)


def _folder_report(directory: Path, title: str, body: str) -> str:
    """A report of a folder of tables and figures: ``body`` and every figure of the folder."""
    figures = "\n".join(f"![{p.stem}](../{p.name})\n" for p in sorted(directory.glob("*.png")))
    text = f"# {title}\n\nFolder `{directory}`.\n\n{body}\n{figures}"
    report_folder(directory)
    report_path(directory).write_text(text)
    return text


def _limit_section(directory: Path) -> str:
    from .figures import LIMIT_FIXED, plot_limits

    limits = pd.read_csv(directory / "limits.csv")
    labels = [c for c in limits.columns if c not in LIMIT_FIXED]
    evaluations = directory / "evaluations.parquet"
    if ("limit_speed.png" in own_outputs(directory, "limit-speed") and evaluations.is_file() and len(limits)
            and limits["criterion"].nunique() == 1):  # the figure redrawn from the tables, as the command draws it
        from ..limit import Criterion

        criterion = Criterion.parse(f"{limits['criterion'].iloc[0]}={float(limits['criterion_value'].iloc[0])!r}")
        plot_limits(limits, pd.read_parquet(evaluations), criterion, directory / "limit_speed.png")
    rim = "rim_contact" in limits and bool((limits["rim_contact"] > 0).any())
    rows = []
    for r in limits.itertuples():
        if r.status == "found":
            speed = f"{r.limit_speed * 3.6:.2f} ± {r.limit_speed_ci * 3.6:.2f}" if r.limit_speed_ci == r.limit_speed_ci \
                else f"{r.limit_speed * 3.6:.2f}"
        else:
            speed = {"below": "below the search range", "above": "above the search range"}.get(r.status, r.status)
        rows.append([*(format_value(c, getattr(r, c)) for c in labels), f"{r.criterion} = {r.criterion_value:g}",
                     speed, str(r.evaluations),
                     *([f"{100 * r.rim_contact:.3g}" + (" (on the rim)" if r.rim_contact > 0 else "")] if rim else [])])
    text = ("Limit speed of each configuration (bracketing and bisection on common random numbers; 95 % CI through "
            "the local slope):\n\n" + markdown_table([*labels, "criterion (SI)", "limit [km/h]", "evaluations",
                                                      *(["rim contact [%]"] if rim else [])], rows))
    if rim:
        text += ("\n\nRows marked *on the rim*: at the limit a tyre was compressed beyond its section height "
                 "(model.tyre_section_height) in that share of the samples; there the rim, not the tyre, takes the "
                 "obstacle.")
    return text


def _spring_section(directory: Path) -> str:
    energy = pd.read_parquet(directory / "energy.parquet")
    rows = [[f"{r.frequency:g}", str(r.oil), f"{r.peak_velocity:.3f}", f"{r.energy_per_cycle:.2f}"]
            for r in energy.itertuples()]
    return ("Energy dissipated per cycle of the load loops:\n\n"
            + markdown_table(["f [Hz]", "oil", "peak speed [m/s]", "energy per cycle [J]"], rows))


def _trajectory_point(summary: pd.DataFrame, asked: int | None) -> tuple[int, str]:
    """The grid point of the report's trajectory figure and why: the one ``asked`` for, else the lowest BA's."""
    if asked is not None:
        if not 0 <= asked < len(summary):
            raise SweepError(f"--point {asked}: the grid has points 0 to {len(summary) - 1}")
        return asked, ""
    if len(summary) < 2 or not summary["ba_rms"].notna().any():
        return 0, ""
    return int(summary.loc[summary["ba_rms"].idxmin(), "point"]), " (the lowest BA)"


def sweep_report(directory: str | Path, trajectory_seed: int = 0, on_warning=None,
                 trajectory_point: int | None = None) -> str:
    """Write ``DIR/_report/{report.md, summary.csv, metrics.png, trajectory.png}``; return the Markdown.

    The trajectory figure shows seed ``trajectory_seed`` of grid point ``trajectory_point`` (default: the point with
    the lowest BA, the setting a reader is most likely to choose).

    The report lives under ``_report/`` because Parquet dataset discovery skips
    names starting with ``_``: ``pandas.read_parquet(DIR)`` keeps working.
    """
    from ..engine import simulate_history

    directory = Path(directory)
    sweep, summary, n_rows, twins, warnings = load_summary(directory)  # with control variates (docs/model.md §1.6)
    for w in warnings:
        (on_warning or (lambda message: None))(w)
    columns = sweep.swept_columns
    out = report_folder(directory)
    summary.to_csv(out / "summary.csv", index=False)
    paper = published_table(sweep)
    parts = [f"# {sweep.title}\n", f"Results folder `{directory}`: {n_rows} trajectories "
             f"({sweep.seeds} seeds x {len(sweep.points)} points; sweep hash `{sweep.hash}`).\n"]
    if sweep.precision == "float32":
        parts.append("Integrated in **float32** (`run.precision`; float64 accumulators, the same normals as float64: "
                     "pooled metrics agree with a float64 run to about 1e-6 relative).\n")
    if n_rows < sweep.trajectories:
        parts.append(f"**Incomplete**: {n_rows} of {sweep.trajectories} trajectories are finished.\n")
    parts.append("Pooled RMS over trajectories, ± the half-width of the 95 % confidence interval "
                 "(Student's t, delta method on the per-trajectory mean squares). Failed trajectories are excluded and "
                 "counted below.\n")
    records = summary.to_dict("records")
    skewed = interval_lines(records, columns)
    if skewed:
        parts.append("**Intervals that may cover less than 95 %** (per-trajectory values too skewed for the number "
                     "of trajectories, Cochran's rule n >= 25 g1²: more seeds or longer runs; docs/validation.md):\n\n"
                     + "\n".join(f"- {line}" for line in skewed[:REPORT_ROWS])
                     + (f"\n- ... and {len(skewed) - REPORT_ROWS} more" if len(skewed) > REPORT_ROWS else "") + "\n")
    failures, _ = failure_lines(records, columns)
    if failures:
        parts.append("**Failed trajectories** (their metrics are NaN; pooled values describe the survivors):\n\n"
                     + "\n".join(f"- {line}" for line in failures) + "\n")
    from .decision import decision_section

    decision = decision_section(summary, sweep.column_keys)
    if decision is not None:
        parts.append(decision)
    if paper is not None:
        parts.append(PAPER_DIFFERENCE)
        parts.append(paper_layout(summary, *paper))
        if paper[0] == "Table 1":
            parts.append(linear_reference_layout(sweep, summary))
    full = isinstance(sweep.wheels, tuple)  # the whole vehicle (docs/model.md §9)
    if full:
        parts.append("The whole vehicle on two tracks (docs/model.md §9): BA and the comfort columns are taken at the "
                     "seat, SWS, DTD and the stroke columns are the worst wheel; each wheel is in the section below.\n")
    elif sweep.n_axles is not None:
        parts.append("The vehicle in bounce and pitch (docs/model.md §5): BA and the comfort columns are taken at the driver's "
                     "seat, SWS, DTD and the stroke columns are the worst axle; each axle is in the section below.\n")
    # A table per point is read, not searched: beyond REPORT_ROWS points it shows the first ones, and summary.csv has all.
    shown = summary if len(summary) <= REPORT_ROWS else summary.head(REPORT_ROWS)
    more = ("" if shown is summary else f"\n... and {len(summary) - REPORT_ROWS} more grid points: every point is in "
            "[summary.csv](summary.csv).\n")
    parts.append("All grid points:\n\n" + generic_layout(shown, columns) + more)
    if twins:
        parts.append(control_variate_layout(shown, columns, twins) + more)
    parts.append("Status and stroke use:\n\n" + status_layout(shown, columns) + more)
    if summary["wk_rms"].notna().any():
        parts.append("Comfort (ISO 2631-1 W_k-weighted body acceleration; VDV over the sampled period; absorbed power, "
                     "vertical, Pradko & Lee; mean ± 95 % CI, W_k RMS pooled):\n\n" + comfort_layout(shown, columns)
                     + more)
    if "speed" in columns and summary["speed"].nunique() > 1:
        plot_against_speed(summary, columns, out / "speed.png", sweep.title)
        parts.append("Against speed (common random numbers: the same seeds at every speed):\n\n![speed](speed.png)\n")
    plot_metrics(summary, columns, paper, out / "metrics.png", sweep.title)
    parts.append("![metrics](metrics.png)\n")
    from .control import control_section, is_controlled

    if is_controlled(sweep):
        parts += control_section(sweep, summary, out)
    from ..full_vehicle import uses_body

    if sweep.n_axles is not None:
        from .vehicle import full_section, vehicle_section

        parts += full_section(sweep, summary, out) if full else vehicle_section(sweep, summary, out)
    index, why = _trajectory_point(summary, trajectory_point)
    p = sweep.points[index]
    hist, status = simulate_history(p.model, p.road, p.run, seed=trajectory_seed)
    label = ", ".join(f"{k} = {format_value(k, v)}" for k, v in p.values.items()) or "base configuration"
    title = f"point {index} ({label}), seed {trajectory_seed} [{status}]"
    if sweep.n_axles is not None or uses_body(p.model):  # a vehicle, a seat or a gas temperature: the body's histories
        from .trajectory import plot_vehicle_trajectory

        plot_vehicle_trajectory(hist, p.run.warmup, title, out / "trajectory.png")
        parts.append(f"A trajectory of point {index}{why}, seed {trajectory_seed}: the seat (or the body), pitch"
                     f"{' and roll' if full else ''}, each strut, and the seat PSD (`hpsweep report --point N --seed S` "
                     "shows another).\n\n![trajectory](trajectory.png)\n")
    else:
        plot_trajectory(hist, p.run.warmup, title, out / "trajectory.png", model=p.model)
        parts.append(f"A trajectory of point {index}{why}, seed {trajectory_seed}: the wheel and body accelerations, "
                     "the deflection and the damper force (the paper's Figures 9-12 show these channels), and the "
                     "body-acceleration PSD (`hpsweep report --point N --seed S` shows another).\n\n"
                     "![trajectory](trajectory.png)\n")
    text = "\n".join(parts)
    (out / "report.md").write_text(text)
    return text
