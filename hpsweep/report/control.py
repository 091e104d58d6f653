"""The report section of a sweep with a controlled strut (docs/model.md §7): each strategy against passive, BA
against DTD with every strategy marked.

A *strategy* is a value of ``model.control`` with, where it is swept, ``model.damping_scale`` (the passive
coefficients the valve scales); every other swept column is a *condition* (road class, speed, ...), and each
strategy is compared with the passive strut at damping 1 under the same condition, on the same seeds.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from ..metrics import BY_NAME, METRIC_SETS  # noqa: E402
from ..sweep.spec import Sweep  # noqa: E402
from .tables import column_label, format_value, markdown_table, metric_cell  # noqa: E402

STRATEGY_COLUMNS = ("control", "damping_scale")
METRICS = METRIC_SETS["control"]
CHANGES = METRIC_SETS["control_changes"]  # shown as % against passive x1 as well
CONTROL_ORDER = ("passive", "skyhook", "groundhook", "hybrid", "active")
BEST_CHANGES = ("ba_rms", "dtd_rms")  # against the best passive damping (lowest BA) under the same condition


def is_controlled(sweep: Sweep) -> bool:
    """Whether a sweep has a controlled strut at some point (and so this section)."""
    return any(p.model.controlled for p in sweep.points)


def strategy_label(row, columns) -> str:
    """``skyhook x2``: a summary row's strategy, in words."""
    control = row["control"] if "control" in columns else "controlled"
    return control + (f" x{row['damping_scale']:g}" if "damping_scale" in columns else "")


def _is_reference(row, columns) -> bool:
    """Passive at damping 1 (or passive, where damping is not swept)."""
    return (row.get("control", "passive") == "passive"
            and ("damping_scale" not in columns or row["damping_scale"] == 1.0))


def best_passive(summary: pd.DataFrame, columns: list[str]) -> dict:
    """``{condition: the passive row with the lowest BA}`` where the passive damping is swept (else empty): the honest
    baseline of a semi-active strategy is the best passive setting on the same seeds, not the paper's x1."""
    if "damping_scale" not in columns or "control" not in columns:
        return {}
    conditions = [c for c in columns if c not in STRATEGY_COLUMNS]
    passive = summary[summary["control"] == "passive"]
    if passive["damping_scale"].nunique() < 2:
        return {}
    groups = passive.groupby(conditions) if conditions else [((), passive)]
    return {(key if isinstance(key, tuple) else (key,)): g.loc[g["ba_rms"].idxmin()] for key, g in groups}


def strategy_layout(summary: pd.DataFrame, columns: list[str]) -> str:
    """One row per grid point: condition, strategy, the metrics with CIs, and the change against passive x1."""
    conditions = [c for c in columns if c not in STRATEGY_COLUMNS]
    reference = {tuple(r[c] for c in conditions): r for _, r in summary.iterrows() if _is_reference(r, columns)}
    best = best_passive(summary, columns)
    header = [*(column_label(c) for c in conditions), "strategy", *(BY_NAME[m].heading for m in METRICS),
              *(f"{BY_NAME[m].label} vs passive x1" for m in CHANGES if reference),
              *(f"{BY_NAME[m].label} vs best passive" for m in BEST_CHANGES if best)]
    rows = []
    order = {c: i for i, c in enumerate(CONTROL_ORDER)}
    ordered = summary.assign(_order=summary.get("control", pd.Series("passive", index=summary.index)).map(order))
    for _, r in ordered.sort_values([*conditions, "_order", *(c for c in ("damping_scale",) if c in columns)]).iterrows():
        ref = reference.get(tuple(r[c] for c in conditions))
        changes = []
        if reference:
            changes = [f"{100 * (r[m] / ref[m] - 1):+.1f} %" if ref is not None and ref[m] else "-" for m in CHANGES]
        if best:
            top = best.get(tuple(r[c] for c in conditions))
            changes += [f"{100 * (r[m] / top[m] - 1):+.1f} %" if top is not None and top[m] else "-"
                        for m in BEST_CHANGES]
        rows.append([*(format_value(c, r[c]) for c in conditions), strategy_label(r, columns),
                     *(metric_cell(r, m) for m in METRICS), *changes])
    return markdown_table(header, rows)


def plot_trade_off(summary: pd.DataFrame, columns: list[str], path: Path, title: str) -> None:
    """BA against DTD, one marker per strategy (colour: control law; marker: damping scale), one panel per road
    class (or per condition other than speed), points joined in order of speed."""
    panels_by = [c for c in columns if c not in STRATEGY_COLUMNS and c != "speed"]
    keys = sorted(summary.groupby(panels_by).groups) if panels_by else [None]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 4.4), squeeze=False)
    colours = dict(zip(CONTROL_ORDER, ("0.25", "tab:blue", "tab:green", "tab:orange", "tab:red")))
    markers = {1.0: "o", 2.0: "s", 4.0: "^"}
    for ax, key in zip(axes[0], keys):
        part = summary if key is None else summary[(summary[panels_by] == pd.Series(
            key if isinstance(key, tuple) else (key,), index=panels_by)).all(axis=1)]
        strategies = [c for c in STRATEGY_COLUMNS if c in columns]
        for label, group in (part.groupby(strategies) if strategies else [((), part)]):
            row = group.iloc[0]
            group = group.sort_values("speed") if "speed" in group else group
            control = row.get("control", "passive")
            damping = row.get("damping_scale", 1.0)
            ax.errorbar(group["dtd_rms"] * 1e3, group["ba_rms"], xerr=group["dtd_rms_ci"] * 1e3, yerr=group["ba_rms_ci"],
                        color=colours.get(control, "k"), marker=markers.get(damping, "D"), ms=6, capsize=2,
                        ls="--" if control == "passive" else "-", label=strategy_label(row, columns))
        where = ", ".join(format_value(c, v) for c, v in zip(panels_by, key if isinstance(key, tuple) else (key,))) \
            if key is not None else ""
        ax.set_title(f"class {where}" if panels_by == ["iso_class"] else where, fontsize=10)
        ax.set_xlabel("DTD, RMS dynamic tyre deflection [mm]")
        ax.set_ylabel("BA, RMS body acceleration [m/s²]")
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=8, frameon=False)
    fig.suptitle(title + ("\n(lines join the speeds, from low to high)" if "speed" in columns else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.06 + 0.04 * ((len(labels) - 1) // 6), 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def control_section(sweep: Sweep, summary: pd.DataFrame, out: Path) -> list[str]:
    """The report's Markdown parts for a sweep with a controlled strut; writes ``trade_off.png`` to ``out``."""
    columns = sweep.swept_columns
    plot_trade_off(summary, columns, out / "trade_off.png", sweep.title)
    return [
        "## The controlled strut (docs/model.md §7)\n",
        "Each strategy on the same seeds as passive at the paper's damping (x1) and, where the passive damping is "
        "swept, as the best passive setting under the same condition (the one with the lowest BA: the honest "
        "baseline, since x1 is under-damped, ζ ≈ 0.09). "
        "The valve scale is the mean of s (the valve's duty: 1 is the passive strut); the damper power is the mean "
        "power the damper dissipates, s F_d(v) v. An ideal sensor, the valve's first-order lag and a zero-order "
        "hold at the integration rate; a semi-active valve never adds energy (damper power >= 0 in every "
        "trajectory).\n",
        strategy_layout(summary, columns),
        "BA against DTD: comfort against road holding, every strategy marked.\n\n![trade-off](trade_off.png)\n",
    ]
