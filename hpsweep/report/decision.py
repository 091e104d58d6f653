"""The decision a grid supports (docs/model.md §3.6): for each objective, the best setting under each condition, whether
the grid tells it from the next best, and whether it lies on the grid's edge.

*Settings* are the swept ``model.*`` keys (what the engineer chooses: charge pressure, damping, controller);
*conditions* the swept ``road.*`` and ``run.*`` keys (what the vehicle meets: class, speed). Every objective is a ride
metric where less is better (``METRIC_SETS["decision"]``). A best setting at the smallest or largest swept value of a
numeric key is said to lie on the grid's edge, with the key to extend: the optimum may lie beyond. Where the
controller is swept, a best controlled setting is compared with the best passive one under the same condition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..metrics import BY_NAME, METRIC_SETS, metric_of
from .tables import format_value, markdown_table, metric_cell


@dataclass(frozen=True)
class Choice:
    """The best setting for one objective under one condition."""

    metric: str  # the objective's column (less is better)
    condition: tuple[tuple[str, object], ...]  # (column, value) of each swept condition
    setting: tuple[tuple[str, object], ...]  # (column, value) of each swept setting at the best point
    point: int  # the grid point
    value: float  # its pooled value [SI]
    ci: float  # the half-width of its 95 % CI [SI]
    ties: tuple[int, ...]  # other points of this condition whose value the CIs cannot tell from the best's
    edges: tuple[str, ...]  # one remark per setting key at the grid's edge ("extend model.damping_scale above 2")
    passive: tuple[int, float] | None = None  # (point, value) of the best passive setting, where it is not the best


def setting_columns(column_keys: dict[str, str]) -> list[str]:
    """The swept columns that are settings (their grid key is a ``model.`` key)."""
    return [c for c, key in column_keys.items() if key.startswith("model.")]


def _shown(column: str, value) -> str:
    return f"{column.replace('_', ' ')} {format_value(column, value)}"


def _edge(column: str, key: str, value, values) -> str | None:
    """The remark for a best ``value`` at the end of the swept ``values`` of a numeric column, else None."""
    numbers = sorted({v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)})
    if len(numbers) < 2 or isinstance(value, str) or not math.isfinite(value):  # inf: no valve, no heat exchange
        return None
    if value == numbers[-1]:
        return f"extend {key} above {format_value(column, value)}"
    if value == numbers[0] and value != 0:  # 0 (no bar, no friction, no damping) is a key's physical end
        return f"extend {key} below {format_value(column, value)}"
    return None


def _missing(value) -> bool:
    return value is None or value != value


def _number(value) -> float:
    """A CI cell as a float, NaN where there is none (no tie can then be told)."""
    return math.nan if value is None else float(value)


def choices(summary, column_keys: dict[str, str], metrics=None) -> list[Choice]:
    """The best setting per objective and condition of a grid's summary (a DataFrame, or its records: one per point,
    with ``point``, the swept columns, each metric and its ``_ci``); empty where no setting is swept. ``metrics``: the
    objectives (default ``METRIC_SETS["decision"]``, those in the summary). Plain Python: ``hpsweep grid`` imports no
    pandas."""
    records = summary.to_dict("records") if hasattr(summary, "to_dict") else list(summary)
    settings = setting_columns(column_keys)
    if not settings or not records:
        return []
    conditions = [c for c in column_keys if c not in settings]
    metrics = [m for m in (metrics or METRIC_SETS["decision"])
               if any(not _missing(r.get(m)) for r in records)]
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault(tuple(r[c] for c in conditions), []).append(r)
    out = []
    for key, group in groups.items():
        for m in metrics:
            valid = [r for r in group if not _missing(r.get(m))]
            if len(valid) < 2:
                continue
            best = min(valid, key=lambda r: r[m])  # the first of equal values, in grid order
            ci = _number(best.get(m + "_ci"))
            ties = tuple(int(r["point"]) for r in valid if r is not best
                         and r[m] - best[m] <= math.hypot(ci, _number(r.get(m + "_ci"))))
            edges = tuple(dict.fromkeys(e for c in settings  # a per-axle key's columns: one remark
                                        if (e := _edge(c, column_keys[c], best[c], [r[c] for r in group])) is not None))
            passive = None
            if "control" in settings and best["control"] != "passive":
                pas = [r for r in valid if r["control"] == "passive"]
                if pas:
                    top = min(pas, key=lambda r: r[m])
                    passive = (int(top["point"]), float(top[m]))
            out.append(Choice(m, tuple(zip(conditions, key)), tuple((c, best[c]) for c in settings), int(best["point"]),
                              float(best[m]), ci, ties, edges, passive))
    return out


def _value(metric: str, value: float, ci: float | None = None) -> str:
    """``value ± ci`` as the tables print a metric (:func:`hpsweep.report.tables.metric_cell`), with its unit."""
    unit = metric_of(metric).display[0]
    text = metric_cell({metric: value, metric + "_ci": ci}, metric)
    return text if unit in ("", "%") else f"{text} {unit}"


def sentence(choice: Choice) -> str:
    """One line in words: ``lowest BA at speed 45 km/h: charge pressure 7 MPa, damping scale 2 (point 7, 1.38 ± 0.002
    m/s²); on the grid's edge: extend model.damping_scale above 2``."""
    where = (" at " + ", ".join(_shown(c, v) for c, v in choice.condition)) if choice.condition else ""
    text = (f"lowest {BY_NAME[choice.metric].label}{where}: " + ", ".join(_shown(c, v) for c, v in choice.setting)
            + f" (point {choice.point}, {_value(choice.metric, choice.value, choice.ci)})")
    if choice.passive is not None:
        point, value = choice.passive
        text += f", {100 * (1 - choice.value / value):.1f} % below the best passive setting (point {point})"
    if choice.ties:
        shown = ", ".join(map(str, choice.ties[:4])) + (" ..." if len(choice.ties) > 4 else "")
        text += f"; not told apart at 95 % from point{'s' if len(choice.ties) > 1 else ''} {shown}"
    if choice.edges:
        text += "; on the grid's edge (the optimum may lie beyond): " + "; ".join(choice.edges)
    return text


def decision_section(summary, column_keys: dict[str, str]) -> str | None:
    """The report's decision: a table of the best setting per objective and condition, and what to extend; None where
    nothing is chosen (no ``model.`` key swept)."""
    found = choices(summary, column_keys)
    if not found:
        return None
    conditions = [c for c, _ in found[0].condition]
    settings = [c for c, _ in found[0].setting]
    header = [*(c.replace("_", " ") for c in conditions), "objective", *(c.replace("_", " ") for c in settings),
              "point", "value ± 95 % CI", "tied with points", "on the grid's edge"]
    rows = [[*(format_value(c, v) for c, v in ch.condition), f"lowest {BY_NAME[ch.metric].label}",
             *(format_value(c, v) for c, v in ch.setting), str(ch.point), _value(ch.metric, ch.value, ch.ci)
             + (f" ({100 * (1 - ch.value / ch.passive[1]):.1f} % below the best passive, point {ch.passive[0]})"
                if ch.passive else ""),
             ", ".join(map(str, ch.ties)) or "-", "; ".join(ch.edges) or "-"] for ch in found]
    edges = sorted({e for ch in found for e in ch.edges})
    advice = ("\nThe best setting lies on the grid's edge for some objective, and the optimum may lie beyond: "
              + "; ".join(edges) + "." if edges else
              "\nEvery best setting lies inside the grid.")
    return ("## Decision\n\nThe best swept setting for each objective (less is better) under each condition. "
            "*Tied*: points whose value the two 95 % CIs cannot tell from the best's (a conservative test: on common "
            "random numbers a paired comparison is sharper). Settings are the swept `model` keys, conditions the "
            "swept `road` and `run` keys (docs/model.md §3.6).\n\n" + markdown_table(header, rows) + advice + "\n")
