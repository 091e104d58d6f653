"""Tables for the terminal: the per-point summary of ``hpsweep grid``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.table import Table

from ..stats import summarize

if TYPE_CHECKING:  # pandas is imported where a table is made, not when the CLI starts
    import pandas as pd


def _fmt(value, ci, scale=1.0, digits=3):
    import pandas as pd

    if pd.isna(value):
        return "-"
    return f"{value * scale:.{digits}f} ± {ci * scale:.{digits}f}" if pd.notna(ci) else f"{value * scale:.{digits}f}"


def format_value(column: str, value) -> str:
    if isinstance(value, str):
        return value
    if column.endswith("pressure"):
        return f"{value / 1e6:g} MPa"
    if column == "speed":
        return f"{value * 3.6:.3g} km/h"
    return f"{value:g}"


SUMMARY_COLUMNS = ("ba_rms", "sws_rms", "dtd_rms", "sws_peak", "stroke_exceedance", "lift_off", "stop_contact",
                   "top_out", "status")


def summary_table(frame: pd.DataFrame, columns: list[str], title: str = "") -> Table:
    """Pooled RMS ± 95 % CI per grid point, in the paper's units."""
    import pandas as pd

    table = Table(title=title, title_justify="left")
    table.add_column("point", justify="right")
    for c in columns:
        table.add_column(c, justify="right")
    for label in ("ok", "BA [m/s²]", "SWS [mm]", "DTD [mm]", "|x|>stroke", "on a stop"):
        table.add_column(label, justify="right")
    if frame.empty:
        return table
    summary = summarize(frame, ["point", *columns])
    for _, r in summary.iterrows():
        table.add_row(
            str(int(r["point"])), *[format_value(c, r[c]) for c in columns], f"{int(r['ok'])}/{int(r['n'])}",
            _fmt(r.ba_rms, r.ba_rms_ci), _fmt(r.sws_rms, r.sws_rms_ci, 1e3, 2), _fmt(r.dtd_rms, r.dtd_rms_ci, 1e3, 2),
            f"{r.stroke_exceedance:.2%}" if pd.notna(r.stroke_exceedance) else "-",
            f"{r.stop_contact:.2%}" if pd.notna(r.stop_contact) else "-",
        )
    return table


def failure_lines(frame: pd.DataFrame, columns: list[str]) -> tuple[list[str], int]:
    """``(warnings, points where every trajectory failed)`` for the per-point summary.

    Failed trajectories (``status`` other than ``ok``) have NaN metrics and are left out of
    the pooled values, which then describe the survivors only: that must be said, per point.
    """
    if frame.empty:
        return [], 0
    lines, all_failed = [], 0
    for key, g in frame.groupby(["point", *columns], sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        status = g["status"].astype(str)
        failed = status[status != "ok"]
        if failed.empty:
            continue
        kinds = ", ".join(f"{n} {kind}" for kind, n in failed.value_counts().items())
        where = f"point {int(key[0])}" + (" (" + ", ".join(f"{c} = {format_value(c, v)}" for c, v in zip(columns, key[1:])) + ")"
                                           if columns else "")
        if len(failed) == len(g):
            all_failed += 1
            lines.append(f"{where}: all {len(g)} trajectories failed ({kinds}); it has no metrics")
        else:
            lines.append(f"{where}: {len(failed)} of {len(g)} trajectories failed ({kinds}); its pooled values "
                         f"describe the {len(g) - len(failed)} survivors only")
    return lines, all_failed
