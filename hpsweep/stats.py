"""Aggregates over trajectories (docs/model.md §1.5): pooled RMS with a 95 % confidence interval."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from .metrics import METRICS, TWIN_CONTROLS, metric_of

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


def control_variate(y, x, mu) -> tuple[float, float]:
    """The regression (control-variate) estimate of ``E[y]`` and the half-width of its 95 % CI (docs/model.md §1.6).

    ``y`` [n]: per-trajectory values; ``x`` [n, p]: per-trajectory controls whose expectations ``mu`` [p] are known
    exactly. The estimate is the intercept of the least-squares fit of ``y`` on ``x - mu``, ``ȳ - β (x̄ - mu)``, and its
    standard error the fit's (residual variance on ``n - p - 1`` degrees of freedom): unbiased for any
    relation between ``y`` and ``x`` as long as ``mu`` is exact. Rows with a non-finite value are left out; with fewer
    than ``p + 3`` rows left, the plain mean.
    """
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float).reshape(len(y), -1)
    keep = np.isfinite(y) & np.isfinite(x).all(axis=1)
    if not keep.all():  # (copies only when a row must go: 10^6 trajectories x 5 controls is 40 MB)
        y, x = y[keep], x[keep]
    n, p = x.shape
    if n < p + 3:
        return mean_ci(y)
    z = np.empty((n, p + 1))  # [1, x - mu], built in place
    z[:, 0] = 1.0
    np.subtract(x, np.asarray(mu, dtype=float), out=z[:, 1:])
    zz = z.T @ z
    coef = np.linalg.lstsq(z, y, rcond=None)[0]
    residual = y - z @ coef
    s2 = float(residual @ residual) / (n - p - 1)
    try:
        var0 = s2 * float(np.linalg.inv(zz)[0, 0])
    except np.linalg.LinAlgError:
        return mean_ci(y)
    return float(coef[0]), float(Z95 * np.sqrt(max(var0, 0.0)))


def control_variate_rms(rms_values, controls, mu) -> tuple[float, float]:
    """:func:`control_variate` of the mean square of an RMS metric, as a pooled RMS ``sqrt`` of it with the CI carried
    by the delta method, as :func:`pooled_rms`."""
    ms, ci = control_variate(np.asarray(rms_values, dtype=float) ** 2, controls, mu)
    if not ms > 0.0:
        return float("nan"), float("nan")
    rms = float(np.sqrt(ms))
    return rms, ci / (2.0 * rms)


def metric_estimate(name: str, values, controls=None, mu=None) -> tuple[float, float]:
    """The pooled estimate of metric ``name`` and the half-width of its 95 % CI from per-trajectory ``values``: plain
    (:func:`pooled_rms` or :func:`mean_ci`, by the metric's pooling) or, with ``controls`` [n, p] of known means
    ``mu``, the control-variate one (:func:`control_variate_rms` or :func:`control_variate`)."""
    rms = metric_of(name).pooling == "rms"
    if controls is None:
        return pooled_rms(values) if rms else mean_ci(values)
    return (control_variate_rms if rms else control_variate)(np.asarray(values, dtype=float), controls, mu)


def twin_controls(group: Mapping[str, np.ndarray], twin: Mapping[str, float] | None) -> tuple[list, object, list]:
    """``(metrics, controls [n, p], their exact means [p])``: the linear twin's columns of ``group`` that have values
    (the comfort ones only with ``run.comfort``) and an exact mean in ``twin``, by the metric each controls;
    ``([], None, [])`` without any."""
    used = [] if twin is None else [m for m, c in TWIN_CONTROLS.items()
                                    if m in twin and c in group and np.isfinite(np.asarray(group[c], float)).any()]
    if not used:
        return [], None, []
    return used, np.column_stack([group[TWIN_CONTROLS[m]] for m in used]), [twin[m] for m in used]


def with_control_variates(row: dict, group: Mapping[str, np.ndarray], twin: Mapping[str, float] | None) -> dict:
    """A summary row with BA, SWS, DTD, W_k and absorbed power estimated with the linear twin as control variate
    (docs/model.md §1.6): ``<metric>`` and ``<metric>_ci`` become the control-variate estimate, ``<metric>_plain`` and
    ``<metric>_plain_ci`` keep the plain one. ``twin`` is the twin's exact mean squares by controlled metric
    (:func:`hpsweep.twin.twin_of`); every twin column the group has with a value (the comfort ones only with
    ``run.comfort``) is a control of every estimate, jointly. Without a twin (no exact value: measured profiles,
    obstacles, float32) the row keeps the plain estimate and gets the ``_plain`` columns equal to it."""
    out = dict(row)
    used, controls, mu = twin_controls(group, twin)
    for name in TWIN_CONTROLS:
        if name not in row:
            continue
        out[name + "_plain"], out[name + "_plain_ci"] = row[name], row[name + "_ci"]
        if name in used and name in group:
            out[name], out[name + "_ci"] = metric_estimate(name, group[name], controls, mu)
    return out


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


def summarize(frame: pd.DataFrame, by: list[str], twins: Mapping | None = None) -> pd.DataFrame:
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
    With ``twins`` (``{point: the linear twin's exact mean squares}``, :func:`hpsweep.twin.twin_of`; ``by`` must start
    with ``"point"``), BA, SWS, DTD, W_k and absorbed power are control-variate estimates and ``<metric>_plain`` keeps the plain ones
    (:func:`with_control_variates`).
    """
    import pandas as pd

    columns = {c: frame[c].to_numpy() for c in frame.columns}
    if by:  # each group's rows, in order of first appearance: a view where they are contiguous (a results folder is
        # sorted by point), so that 10^6 trajectories are not copied group by group
        found = frame.groupby(by, sort=False, dropna=False).indices
        groups = sorted(found.items(), key=lambda item: item[1][0])
    else:
        groups = [((), None)]
    rows = []
    for key, where in groups:
        key = key if isinstance(key, tuple) else (key,)
        if where is None:
            group = columns
        elif where[-1] - where[0] + 1 == len(where):
            group = {c: v[where[0]:where[-1] + 1] for c, v in columns.items()}
        else:
            group = {c: v[where] for c, v in columns.items()}
        row = summary_row(group)
        if twins is not None:
            row = with_control_variates(row, group, twins.get(int(key[0])))
        rows.append({**dict(zip(by, key)), **row})
    return pd.DataFrame(rows)


def point_summaries(rows: Mapping[str, np.ndarray], columns: list[str], twins: Mapping | None = None) -> list[dict]:
    """:func:`summary_row` of each grid point of ``rows`` (numpy columns sorted by point, as
    :func:`hpsweep.sweep.compute_sweep` returns them), with ``point`` and its swept ``columns``: no pandas. With
    ``twins`` (:func:`summarize`), BA, SWS, DTD, W_k and absorbed power are control-variate estimates."""
    if not rows or not len(rows["point"]):
        return []
    point = rows["point"]
    starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
    stops = np.r_[starts[1:], len(point)]
    out = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        key = {"point": int(point[a]), **{c: rows[c][a] for c in columns}}  # a point's swept values: its first row's
        group = {c: v[a:b] for c, v in rows.items()}
        row = summary_row(group)
        if twins is not None:
            row = with_control_variates(row, group, twins.get(key["point"]))
        out.append({**key, **row})
    return out
