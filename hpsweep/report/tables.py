"""Tables for the terminal: the per-point summary of ``hpsweep grid``."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..metrics import metric_of
from ..metrics import METRIC_SETS, STATUS_COUNTS

if TYPE_CHECKING:  # rich is imported when a table is made: after a run's workers have forked, not before
    from rich.table import Table


def _missing(value) -> bool:
    """None or NaN (a summary cell without a value)."""
    return value is None or value != value


def _fmt(value, ci, scale=1.0, digits=3):
    if math.isnan(value):
        return "-"
    return f"{value * scale:.{digits}f} ± {ci * scale:.{digits}f}" if not math.isnan(ci) else f"{value * scale:.{digits}f}"


def _percent(fraction) -> str:
    return "-" if math.isnan(fraction) else f"{fraction * 100:.2f}"


def format_value(column: str, value) -> str:
    if isinstance(value, str):
        return value
    if column.endswith("pressure"):
        return f"{value / 1e6:g} MPa"
    if column == "speed":
        return f"{value * 3.6:.3g} km/h"
    return f"{value:g}"


# Display units of swept columns (format_value's): the label names the unit its values are shown in.
_DISPLAY_UNITS = {"speed": "km/h"}


def registry_unit(column: str) -> str:
    """The SI unit of a swept column from the parameter registry (a per-axle or per-wheel column's key's: ``_a2``,
    ``_a2l`` stripped), ``""`` for a plain number or a column the registry does not know."""
    import re

    from ..sweep.spec import PARAMETER_INFO

    key = re.sub(r"_a\d+[lr]?$", "", column)
    for info in PARAMETER_INFO.values():
        if key in info:
            return "" if info[key]["unit"] in ("", "1") else info[key]["unit"]
    return ""


def column_label(column: str) -> str:
    """A swept column in words, with the unit its values are shown in: ``charge_pressure`` -> ``charge pressure
    [MPa]``, ``seat_mass`` -> ``seat mass [kg]``, ``damping_scale`` -> ``damping scale``."""
    words = column.replace("_", " ")
    unit = "MPa" if column.endswith("pressure") else _DISPLAY_UNITS.get(column) or registry_unit(column)
    return f"{words} [{unit}]" if unit else words


def value_label(column: str, value) -> str:
    """``column`` = ``value`` for a legend or a panel, in words and display units: ``charge pressure 7 MPa``,
    ``damping scale 2``, ``speed 45 km/h``, ``pitch inertia 12000 kg m^2``."""
    shown = format_value(column, value)
    unit = "" if isinstance(value, str) or column.endswith("pressure") or column in _DISPLAY_UNITS \
        else registry_unit(column)
    return f"{column.replace('_', ' ')} {shown}" + (f" {unit}" if unit else "")


SUMMARY_COLUMNS = (*METRIC_SETS["summary"], "status")


def summary_table(summaries: list[dict], columns: list[str], title: str = "") -> Table:
    """Pooled RMS ± 95 % CI per grid point, in the paper's units, from :func:`hpsweep.stats.point_summaries`."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title=Text(title), title_justify="left")  # a Text: the user's title is printed as written, no markup
    table.add_column("point", justify="right")
    for c in columns:
        table.add_column(c, justify="right")
    for label in ("ok", "BA [m/s²]", "SWS [mm]", "DTD [mm]", "|x| > stroke [%]", "on a stop [%]"):
        table.add_column(label, justify="right")
    for r in summaries:
        table.add_row(
            str(int(r["point"])), *[format_value(c, r[c]) for c in columns], f"{int(r['ok'])}/{int(r['n'])}",
            _fmt(r["ba_rms"], r["ba_rms_ci"]), _fmt(r["sws_rms"], r["sws_rms_ci"], 1e3, 2),
            _fmt(r["dtd_rms"], r["dtd_rms_ci"], 1e3, 2), _percent(r["stroke_exceedance"]), _percent(r["stop_contact"]),
        )
    return table


def write_summary_csv(summaries: list[dict], path, loaded=None) -> str:
    """Every grid point's summary row (:func:`hpsweep.stats.point_summaries`) as CSV at ``path``, written whole and
    renamed (the csv module: no pandas in ``hpsweep grid``); returns the path. With ``loaded`` (the columns the
    summaries were made from), a metric's columns are written only if it was loaded: no column of NaN for a metric
    that was never read (``hpsweep report`` writes every metric)."""
    import csv
    import os
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fields = list(summaries[0])
    if loaded is not None:
        def base(key):
            for suffix in ("_plain_ci", "_plain", "_ci"):
                if key.endswith(suffix) and metric_of(key[: -len(suffix)]) is not None:
                    return key[: -len(suffix)]
            return key

        fields = [k for k in fields if metric_of(base(k)) is None or base(k) in loaded]
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(summaries)
    os.replace(tmp, path)
    return str(path)


def failure_lines(summaries: list[dict], columns: list[str]) -> tuple[list[str], int]:
    """``(warnings, points where every trajectory failed)`` from per-point summary rows (their status counts).

    Failed trajectories (``status`` other than ``ok``) have NaN metrics and are left out of
    the pooled values, which then describe the survivors only: that must be said, per point.
    """
    lines, all_failed = [], 0
    for r in summaries:
        n, failed = int(r["n"]), int(r["n"]) - int(r["ok"])
        if not failed:
            continue
        counts = sorted(((int(r[kind]), kind) for kind in STATUS_COUNTS if kind != "ok" and r[kind]),
                        key=lambda c: -c[0])  # most frequent first (stable: STATUS_COUNTS order on a tie)
        kinds = ", ".join(f"{count} {kind}" for count, kind in counts)
        where = f"point {int(r['point'])}" + (" (" + ", ".join(f"{c} = {format_value(c, r[c])}" for c in columns) + ")"
                                               if columns else "")
        if failed == n:
            all_failed += 1
            lines.append(f"{where}: all {n} trajectories failed ({kinds}); it has no metrics")
        else:
            lines.append(f"{where}: {failed} of {n} trajectories failed ({kinds}); its pooled values "
                         f"describe the {n - failed} survivors only")
    return lines, all_failed


def interval_lines(summaries, columns: list[str]) -> list[str]:
    """One line per point whose summary says its 95 % intervals may cover less (``ci_warning``: per-trajectory values
    too skewed for this many trajectories, :meth:`hpsweep.stats.GroupSummary.row`)."""
    lines = []
    for r in summaries:
        note = r.get("ci_warning")
        if isinstance(note, str) and note:
            where = f"point {int(r['point'])}" + (" (" + ", ".join(f"{c} = {format_value(c, r[c])}" for c in columns)
                                                   + ")" if columns else "")
            lines.append(f"{where}: {note}")
    return lines


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table whose separator always has as many columns as its header."""
    def escape(cell: str) -> str:  # a literal pipe (e.g. "|x|") would split the cell
        return str(cell).replace("|", "\\|")

    lines = ["| " + " | ".join(map(escape, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(escape, row)) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def metric_cell(r, name: str) -> str:
    """``value ± CI`` of metric column ``name`` (per-axle columns included) in summary row ``r``, in its display unit."""
    unit, scale, digits = metric_of(name).display
    if _missing(r[name]):
        return "-"
    ci = r[name + "_ci"]
    text = f"{r[name] * scale:.{digits}f}" + (f" ± {ci * scale:.{digits}f}" if not _missing(ci) else "")
    return text + (f" {unit}" if unit == "%" else "")
