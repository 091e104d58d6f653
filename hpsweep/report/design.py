"""A design folder (docs/model.md §8): the console summary, the conflict diagram, the parameters along the front,
the sensitivity bar charts, and the Markdown report."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..metrics import METRIC_SETS, metric_of  # noqa: E402
from ..sweep.store import report_folder  # noqa: E402
from .tables import column_label, markdown_table  # noqa: E402



HEADLINE_METRICS = METRIC_SETS["design"]


def bound_summary(front) -> str | None:
    """One sentence on how many front settings sit at a bound of the space, by parameter and side; None if none."""
    if front is None or not len(front) or "at_bound" not in front:
        return None
    hits = [h for cell in front["at_bound"] for h in cell.split(", ") if h]
    if not hits:
        return None
    counts = {h: hits.count(h) for h in dict.fromkeys(hits)}
    on = sum(1 for cell in front["at_bound"] if cell)
    return (f"{on} of {len(front)} front settings sit at a bound of the design space ("
            + ", ".join(f"{h.replace('=', ' at its ')} bound: {n}" for h, n in counts.items())
            + "): the optimum there may lie beyond; widen [design.space] on that side")


def _display(column: str) -> tuple[str, float]:
    """Axis label and scale of a metric column in its display unit."""
    if column == "limit_speed":
        return "limit speed [km/h]", 3.6
    m = metric_of(column)
    return m.heading, m.display[1]


def _value_text(column: str, r, ci: bool = True, unit: bool = True) -> str:
    """An objective's value (± its 95 % CI) in its display unit, 4 significant digits: ``1.214 ± 0.003 m/s²``,
    ``26.68 ± 0.08 mm``, ``51.26 ± 0.36 km/h``."""
    label, scale = _display(column)
    shown = label[label.index("[") + 1:-1] if "[" in label and unit else ""
    value = r[column] * scale
    digits = max(0, 3 - int(np.floor(np.log10(abs(value))))) if value else 3
    text = f"{value:.{digits}f}"
    if ci and column + "_ci" in r and r[column + "_ci"] == r[column + "_ci"]:
        text += f" ± {r[column + '_ci'] * scale:.{digits}f}"
    return f"{text} {shown}".rstrip()


def _parameter_text(column: str, value, unit: bool = True) -> str:
    """A design parameter's value in its display unit, 4 significant digits (``7.336 MPa``, ``11.29``)."""
    if isinstance(value, str):
        return value
    return f"{value / 1e6:.4g}{' MPa' if unit else ''}" if column.endswith("pressure") else f"{value:.4g}"


def _numbers(cell: str) -> str:
    """``"#1, #2, #3, #5"`` as ``"#1-#3, #5"``: runs of front numbers as ranges."""
    numbers = [int(x.strip().lstrip("#")) for x in cell.split(",") if x.strip().lstrip("#").isdigit()]
    if not numbers:
        return cell or "none"
    runs, start = [], numbers[0]
    for a, b in zip(numbers, numbers[1:] + [None]):
        if b != a + 1:
            runs.append(f"#{start}" if start == a else f"#{start}-#{a}")
            start = b
    return ", ".join(runs)


def _heading(column: str) -> str:
    return _display(column)[0]


def design_summary(design, result, out) -> str:
    """What the console prints after ``hpsweep design``."""
    lines = [f"{design.title} ({design.method}, {len(result.evaluations)} evaluations) -> {out}"]
    if result.front is not None and len(result.front):
        lines.append(f"confirmed front ({len(result.front)} settings, {design.confirm_seeds} fresh seeds):")
        for _, r in result.front.iterrows():
            params = ", ".join(f"{c} {_parameter_text(c, r[c])}" for c in design.columns)
            objs = ", ".join(f"{o.column} {_value_text(o.column, r)}" for o in design.objectives)
            lines.append(f"  {params}: {objs}" + (f"  [at bound: {r['at_bound']}]" if r.get("at_bound") else ""))
        bounds = bound_summary(result.front)
        if bounds:
            lines.append(bounds)
    if result.indices is not None and len(result.indices):
        shown = result.indices[result.indices["metric"].isin(HEADLINE_METRICS)]
        lines.append(f"sensitivity indices of {', '.join(HEADLINE_METRICS)} (every metric in indices.parquet):")
        lines.append(shown.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    return "\n".join(lines)


def design_report(directory: Path) -> str:
    """``DIR/_report/report.md`` of a design folder with its figures; returns the Markdown."""
    directory = Path(directory)
    out = report_folder(directory)
    evaluations = pd.read_parquet(directory / "evaluations.parquet")
    parts = [f"# Design `{directory.name}`\n", f"{len(evaluations)} evaluations, every candidate on the same seeds "
             "(common random numbers).\n"]
    front_path, indices_path = directory / "front.parquet", directory / "indices.parquet"
    params = [c for c in evaluations.columns if not _is_result_column(c)]
    if front_path.exists():
        front = pd.read_parquet(front_path)
        objectives = [c[: -len("_search")] for c in front.columns if c.endswith("_search")]
        papers = directory / "paper_settings.parquet"
        paper = pd.read_parquet(papers) if papers.exists() else None
        if len(objectives) >= 2 and len(front):
            conflict_diagram(evaluations, front, objectives[:2], out / "conflict.png", paper, f"Design {directory.name}")
            parts.append("Conflict diagram: every evaluation (grey, search seeds), the confirmed front (fresh seeds, "
                         "95 % CI), the paper's settings where they lie in the space (the same fresh seeds)."
                         "\n\n![conflict](conflict.png)\n")
            if paper is not None and len(paper):
                rows = [[r["setting"], *(_value_text(o, r, unit=False) for o in objectives[:2])]
                        for _, r in paper.iterrows()]
                header = ["setting", *(_heading(o) for o in objectives[:2])]
                if "dominated_by" in paper:
                    header.append("dominated by (front #, beyond both CIs)")
                    for row, (_, r) in zip(rows, paper.iterrows()):
                        row.append(_numbers(r["dominated_by"]) if r["dominated_by"] else "none")
                parts.append("The paper's settings on the confirmation seeds:\n\n" + markdown_table(header, rows))
                if "dominated_by" in paper:
                    beaten = [r["setting"] for _, r in paper.iterrows() if r["dominated_by"]]
                    kept = [r["setting"] for _, r in paper.iterrows() if not r["dominated_by"]]
                    parts.append(f"**Decision**: {len(beaten)} of the paper's {len(paper)} settings "
                                 f"{'are' if len(beaten) != 1 else 'is'} dominated by the front beyond both CIs"
                                 + (f" ({'; '.join(beaten)})" if beaten else "")
                                 + (f"; {'; '.join(kept)} {'are' if len(kept) > 1 else 'is'} not: as good as the front "
                                    "within the CIs in at least one objective" if kept else
                                    ": a setting of the front is better in both objectives") + ".\n")
        if len(front):
            front_parameters(front, params, objectives[0], out / "front_parameters.png", f"Design {directory.name}",
                             design_space(directory))
            parts.append("The parameters along the front:\n\n![front parameters](front_parameters.png)\n")
            header = ["#", *map(column_label, params), *(f"{_heading(o)} (confirmed)" for o in objectives),
                      *(f"{_heading(o)} (search)" for o in objectives)]
            rows = [[str(k)] + [_parameter_text(c, r[c], unit=False) for c in params]
                    + [_value_text(o, r, unit=False) for o in objectives]
                    + [_value_text(o, {o: r[o + "_search"]}, ci=False, unit=False) for o in objectives]
                    for k, (_, r) in enumerate(front.iterrows(), start=1)]
            if "at_bound" in front:
                header.append("at a bound")
                for row, (_, r) in zip(rows, front.iterrows()):
                    row.append(r["at_bound"] or "-")
            parts.append("Confirmed front (re-run on fresh seeds; the search values beside show how far confirmation "
                         "moved them):\n\n" + markdown_table(header, rows))
            bounds = bound_summary(front)
            if bounds:
                parts.append(f"**{bounds}.**\n")
    if indices_path.exists():
        indices = pd.read_parquet(indices_path)
        if len(indices):
            index_bars(indices, out / "indices.png", f"Design {directory.name}")
            parts.append("Sensitivity indices with their 95 % bootstrap CIs:\n\n![indices](indices.png)\n")
            cols = [c for c in indices.columns]
            parts.append(markdown_table(cols, [[f"{v:.3f}" if isinstance(v, float) else str(v) for v in r]
                                               for r in indices.itertuples(index=False)]))
    text = "\n".join(parts)
    (out / "report.md").write_text(text)
    return text


def _is_result_column(column: str) -> bool:
    return (metric_of(column) is not None or column.endswith(("_se", "_ci", "_search"))
            or column in ("limit_speed", "limit_status", "ok", "n", "generation", "feasible"))


def conflict_diagram(evaluations: pd.DataFrame, front: pd.DataFrame, objectives: list[str], path: Path,
                     paper: pd.DataFrame | None = None, title: str = "") -> None:
    (xlabel, sx), (ylabel, sy) = _display(objectives[0]), _display(objectives[1])
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    ax.plot(evaluations[objectives[0]] * sx, evaluations[objectives[1]] * sy, "o", color="0.75", ms=3,
            label="evaluations (search seeds)")
    f = front.sort_values(objectives[0])
    ax.errorbar(f[objectives[0]] * sx, f[objectives[1]] * sy, xerr=f[objectives[0] + "_ci"] * sx,
                yerr=f[objectives[1] + "_ci"] * sy, fmt="o-", color="tab:red", ms=4, capsize=2,
                label="confirmed front (fresh seeds, 95 % CI)")
    if paper is not None and len(paper):  # the paper's settings, on the confirmation's fresh seeds
        ax.errorbar(paper[objectives[0]] * sx, paper[objectives[1]] * sy, xerr=paper[objectives[0] + "_ci"] * sx,
                    yerr=paper[objectives[1] + "_ci"] * sy, fmt="k*", ms=9, capsize=2, label="the paper's settings")
        for _, r in paper.iterrows():
            ax.annotate(r["setting"], (r[objectives[0]] * sx, r[objectives[1]] * sy), fontsize=7,
                        textcoords="offset points", xytext=(5, 3))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title((title + ": " if title else "") + f"{xlabel.split(' [')[0]} against {ylabel.split(' [')[0]}",
                 fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def design_space(directory: Path) -> dict:
    """``{column: (low, high, log)}`` of the design a folder holds, from its design file where that is still the one
    the folder was made from (``_design.json``'s file and hash); empty where it is not."""
    import json

    from ..design import load_design

    try:
        held = json.loads((directory / "_design.json").read_text())
        design = load_design(held["file"])
    except Exception:  # no manifest, a moved or changed file: the figure goes without the bounds
        return {}
    if design.hash != held.get("design_hash"):
        return {}
    return {p.column: (p.low, p.high, p.log) for p in design.space}


def front_parameters(front: pd.DataFrame, params: list[str], objective: str, path: Path, title: str = "",
                     space: dict | None = None) -> None:
    """Each parameter along the front (against the first objective), its axis spanning the design space with the
    bounds drawn: a parameter pinned at a bound shows as one, not as an autoscaled wiggle."""
    label, scale = _display(objective)
    fig, axes = plt.subplots(len(params), 1, figsize=(6.4, 2.2 * len(params) + 0.5), constrained_layout=True,
                             squeeze=False)
    f = front.sort_values(objective)
    for ax, p in zip(axes[:, 0], params):
        s = 1e-6 if p.endswith("pressure") else (3.6 if p == "speed" else 1.0)
        ax.plot(f[objective] * scale, f[p] * s, "o-")
        if space and p in space:
            low, high, log = space[p]
            for bound in (low, high):
                ax.axhline(bound * s, color="0.4", ls="--", lw=1)
            if log:
                ax.set_yscale("log")
                ax.set_ylim(low * s / 1.15, high * s * 1.15)
            else:
                pad = 0.06 * (high - low) * s
                ax.set_ylim(low * s - pad, high * s + pad)
        ax.set_ylabel(column_label(p))
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(label)
    fig.suptitle((title + "\n" if title else "") + "the parameters along the confirmed front"
                 + (" (dashed: the design space's bounds)" if space else ""), fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def index_bars(indices: pd.DataFrame, path: Path, title: str = "") -> None:
    metrics = list(dict.fromkeys(indices["metric"]))
    fig, axes = plt.subplots(len(metrics), 1, figsize=(7, 2.0 * len(metrics)), constrained_layout=True, squeeze=False)
    for ax, metric in zip(axes[:, 0], metrics):
        g = indices[indices["metric"] == metric]
        x = np.arange(len(g))
        if "ST" in g:
            ax.bar(x - 0.2, g["S1"], 0.4, yerr=g["S1_conf"], capsize=2, label="S1 (first order)")
            ax.bar(x + 0.2, g["ST"], 0.4, yerr=g["ST_conf"], capsize=2, label="ST (total)")
        else:
            ax.bar(x, g["mu_star"], 0.5, yerr=g["mu_star_conf"], capsize=2, label="mu* (Morris)")
        ax.set_xticks(x, [p.split(".", 1)[1].replace("_", " ") for p in g["parameter"]], fontsize=8)
        ax.set_title(metric, loc="left", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle((title + ": " if title else "") + "sensitivity indices (95 % bootstrap CIs)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
