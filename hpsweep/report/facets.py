"""Figures of N-factor grids as small multiples: one swept key on the x axis, one as the lines, one panel per value
of the others (a row of panels per combination, a column per metric), the legend outside the axes, every axis with
its unit, 95 % CIs as whiskers (a band for long lines)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from ..metrics import metric_of  # noqa: E402
from .tables import column_label, format_value, value_label  # noqa: E402

MAX_PANEL_ROWS = 8  # beyond this many combinations of the facet keys the figure shows the first ones and says so
MANY_POINTS = 40  # beyond this many points on a line, the CI is a band instead of a whisker per point
_X_SCALE = {"speed": 3.6}  # column_label's display units: km/h; pressures in MPa


def line_with_ci(ax, x, y, ci, label, **style) -> None:
    """``y`` against ``x`` with its 95 % CI: whiskers for a few points, a band for many (10^5 whiskers take minutes
    to draw and show nothing)."""
    if len(x) > MANY_POINTS:
        (line,) = ax.plot(x, y, "-", lw=1, label=label, **style)
        ax.fill_between(x, y - ci, y + ci, color=line.get_color(), alpha=0.25, lw=0)
    else:
        ax.errorbar(x, y, yerr=ci, fmt="o-", ms=3, capsize=2, label=label, **style)


def x_scale(column: str) -> float:
    """The factor from a swept column's SI values to the unit :func:`column_label` names."""
    return 1e-6 if column.endswith("pressure") else _X_SCALE.get(column, 1.0)


def facet_layout(summary: pd.DataFrame, columns: list[str], x: str | None = None
                 ) -> tuple[str | None, str | None, list[str]]:
    """``(x, lines, facets)``: the swept key on the x axis (``x`` if given and swept, else the numeric key with the
    most values), the one drawn as lines (the next most values) and the rest, one row of panels per combination.
    ``x`` is None where no numeric key varies (the caller draws bars)."""
    varying = []
    for c in (c for c in columns if summary[c].nunique() > 1):  # one per factor: a per-axle key's columns move together
        if not any(_same_partition(summary, c, other) for other in varying):
            varying.append(c)
    numeric = [c for c in varying if pd.api.types.is_numeric_dtype(summary[c])]
    if x not in numeric:
        x = max(numeric, key=lambda c: summary[c].nunique()) if numeric else None
    rest = [c for c in varying if c != x]
    lines = max(rest, key=lambda c: summary[c].nunique()) if rest else None
    return x, lines, [c for c in rest if c != lines]


def _same_partition(summary: pd.DataFrame, a: str, b: str) -> bool:
    """Whether columns ``a`` and ``b`` take their values together (each value of one goes with one of the other): two
    columns of one swept key (a per-axle value), one factor of the figure."""
    return (summary.groupby(a, sort=False)[b].nunique().max() == 1
            and summary.groupby(b, sort=False)[a].nunique().max() == 1)


def plot_facets(summary: pd.DataFrame, columns: list[str], metrics: list[str], path: Path, title: str,
                x: str | None = None, reference: dict[str, tuple[float, str]] | None = None) -> None:
    """Each metric (a column of panels) against the x key (:func:`facet_layout`), one line per value of the lines key,
    one row of panels per combination of the facet keys. ``reference``: ``{metric: (value [SI], label)}``, a
    horizontal line (e.g. the 6 W absorbed-power limit) in the panels whose values reach half of it (elsewhere it would
    squash the data into a strip)."""
    x, lines, facets = facet_layout(summary, columns, x)
    groups = list(summary.groupby(facets, sort=False)) if facets else [((), summary)]
    shown = groups[:MAX_PANEL_ROWS]
    n_rows, n_cols = len(shown), len(metrics)
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(4.0 * n_cols + 1.2, 2.9 * n_rows + 0.7), squeeze=False,
                             sharex=True, layout="constrained")
    for row, (key, part) in zip(axes, shown):
        key = key if isinstance(key, tuple) else (key,)
        where = ", ".join(value_label(c, v) for c, v in zip(facets, key))
        for ax, m in zip(row, metrics):
            unit, scale, _ = metric_of(m).display
            for value, g in (part.groupby(lines, sort=False) if lines else [(None, part)]):
                g = g.sort_values(x)
                line_with_ci(ax, g[x] * x_scale(x), g[m] * scale, g[m + "_ci"] * scale,
                             format_value(lines, value) if lines else "95 % CI")
            if reference and m in reference and part[m].max() >= 0.5 * reference[m][0]:  # where the data come near it
                value, label = reference[m]
                ax.axhline(value * scale, color="k", ls="--", lw=1, label=label)
            ax.set_ylabel(metric_of(m).heading)
            ax.grid(alpha=0.3)
            if where:
                ax.set_title(where, fontsize=9, loc="left")
        for ax in row:
            ax.set_xlabel(column_label(x))
            ax.xaxis.set_tick_params(labelbottom=True)
    handles, labels = {}, []
    for ax in axes.flat:  # every line's and reference's entry once, in drawing order
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in handles:
                handles[label] = h
                labels.append(label)
    if len(labels) > 1 or lines:
        fig.legend([handles[label] for label in labels], labels, loc="center left", bbox_to_anchor=(1.0, 0.5),
                   fontsize=8, frameon=False, title=column_label(lines) if lines else None, title_fontsize=8)
    more = (f"\n(the first {MAX_PANEL_ROWS} of {len(groups)} combinations of "
            f"{', '.join(c.replace('_', ' ') for c in facets)}; every point is in summary.csv)"
            if len(groups) > MAX_PANEL_ROWS else "")
    fig.suptitle(title + " (95 % CI)" + more, fontsize=10)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
