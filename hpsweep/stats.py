"""Aggregates over trajectories (docs/model.md §1.5): pooled RMS with a 95 % confidence interval."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from .metrics import METRICS, metric_of

if TYPE_CHECKING:  # pandas is imported where a table is made
    import pandas as pd

Z95 = 1.959963984540054


def pooled_rms(rms_values) -> tuple[float, float]:
    """Pooled RMS ``sqrt(mean(rms_i²))`` and the half-width of its 95 % CI.

    Trajectories have independent road noise, so the per-trajectory mean
    squares are i.i.d.; the CI of their mean (normal approximation) is carried
    to the RMS by the delta method: half-width = 1.96 SE(mean square) / (2 RMS).
    NaN values (failed trajectories) are excluded; NaN when fewer than 2 remain.
    """
    ms = np.asarray(rms_values, dtype=float) ** 2
    ms = ms[np.isfinite(ms)]
    if ms.size == 0:
        return float("nan"), float("nan")
    rms = float(np.sqrt(ms.mean()))
    if ms.size < 2 or rms == 0.0:
        return rms, float("nan") if ms.size < 2 else 0.0
    return rms, float(Z95 * ms.std(ddof=1) / np.sqrt(ms.size) / (2.0 * rms))


def mean_ci(values) -> tuple[float, float]:
    """Mean and 95 % CI half-width of per-trajectory values (fractions, peaks)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(Z95 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


STATUS_COUNTS = ("ok", "bottomed_out", "non_finite")  # a summary row counts each status (docs/model.md §1.5)


def summary_row(group: Mapping[str, np.ndarray]) -> dict:
    """The summary of one group of trajectories (column name -> values): counts by status, pooled RMS ± CI of
    every metric of the registry (NaN where the group lacks it), mean ± CI of fractions and peaks."""
    names = {m.name for m in METRICS}
    extra = [c for c in group if metric_of(c) is not None and c not in names]  # a vehicle's pitch, per-axle columns
    metrics = [(m.name, m) for m in METRICS if m.row is not None or m.name in group] + [(c, metric_of(c)) for c in extra]
    status = np.asarray(group["status"]).astype(str)
    row = {"n": len(status), **{name: int((status == name).sum()) for name in STATUS_COUNTS}}
    for name, m in metrics:
        pool = pooled_rms if m.pooling == "rms" else mean_ci
        row[name], row[name + "_ci"] = pool(group[name]) if name in group else (float("nan"), float("nan"))
    return row


def summarize(frame: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Pooled values with 95 % confidence intervals, one row per group of trajectories.

    Parameters
    ----------
    frame : one row per trajectory (:func:`hpsweep.simulate`, :func:`hpsweep.run_sweep`, :func:`hpsweep.read_results`)
    by : the columns that name a group, e.g. ``["point", "charge_pressure"]`` (in order of appearance)

    Returns
    -------
    DataFrame with the ``by`` columns, ``n`` and ``ok`` (trajectories, and those that finished), the counts per
    status, and for every metric its pooled value (RMS metrics: ``sqrt`` of the mean of the per-trajectory mean
    squares; fractions and peaks: the mean) with ``<metric>_ci``, the 95 % half-width, in the metric's SI unit.
    """
    import pandas as pd

    groups = frame.groupby(by, sort=False, dropna=False) if by else [((), frame)]
    rows = []
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(by, key)), **summary_row({c: g[c].to_numpy() for c in g.columns})})
    return pd.DataFrame(rows)


def point_summaries(rows: Mapping[str, np.ndarray], columns: list[str]) -> list[dict]:
    """:func:`summary_row` of each grid point of ``rows`` (numpy columns sorted by point, as
    :func:`hpsweep.sweep.compute_sweep` returns them), with ``point`` and its swept ``columns``: no pandas."""
    if not rows or not len(rows["point"]):
        return []
    point = rows["point"]
    starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
    stops = np.r_[starts[1:], len(point)]
    out = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        key = {"point": int(point[a]), **{c: rows[c][a] for c in columns}}  # a point's swept values: its first row's
        out.append({**key, **summary_row({c: v[a:b] for c, v in rows.items()})})
    return out
