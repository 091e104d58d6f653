"""Tables for the terminal: the per-point summary of ``hpsweep grid``."""

from __future__ import annotations

import pandas as pd
from rich.table import Table

from ..stats import summarize


def _fmt(value, ci, scale=1.0, digits=3):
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
