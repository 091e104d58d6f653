"""Aggregates over trajectories (docs/model.md §1.5): pooled RMS with a 95 % confidence interval.

Every estimate is made of moments (count, mean, sums of squared deviations; :mod:`hpsweep.core.moments`) of blocks
of :data:`BLOCK_ROWS` consecutive trajectories, merged in order (Chan et al.'s pairwise update). A group of
trajectories is summarised the same way whether its rows come at once (:func:`summarize`) or part by part
(:class:`GroupSummary`, :class:`PointSummaries`: memory flat in the number of trajectories), to the same bits.
"""

from __future__ import annotations

import array
import functools
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .core.moments import column_moments, joint_moments
from .metrics import METRICS, STATUS_COUNTS, metric_of, twin_column

if TYPE_CHECKING:  # pandas is imported where a table is made
    import pandas as pd

Z95 = 1.959963984540054  # the normal's 97.5 % quantile: the limit of t95 for many degrees of freedom
BLOCK_ROWS = 4096  # trajectories per block of moments: the blocks, not the parts or chunks, fix the rounding
SKEW_RULE = 25.0  # Cochran's rule: the normal interval of a mean needs n >= 25 g1² (g1 the values' skewness)
SKEW_METRICS = ("ba_rms", "sws_rms", "dtd_rms", "wk_rms", "absorbed_power")  # whose summary says when n is too few


def _t_two_sided(t: float, df: int) -> float:
    """``P(|T| <= t)`` for Student's t with an integer ``df`` (Abramowitz & Stegun 26.7.3-4: finite sums in
    ``θ = atan(t / sqrt(df))``)."""
    theta = math.atan(t / math.sqrt(df))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if df % 2:  # odd
        term, total = math.cos(theta), 0.0
        for k in range(1, (df - 1) // 2 + 1):
            total += term
            term *= c2 * (2 * k) / (2 * k + 1)
        return 2.0 / math.pi * (theta + s * total) if df > 1 else 2.0 * theta / math.pi
    term, total = 1.0, 0.0
    for k in range(1, df // 2 + 1):
        total += term
        term *= c2 * (2 * k - 1) / (2 * k)
    return s * total


@functools.lru_cache(maxsize=4096)
def t95(df: int) -> float:
    """The 97.5 % quantile of Student's t with ``df`` degrees of freedom: the factor of a 95 % interval of a mean of
    ``df + 1`` values (or of a regression's intercept on ``df`` residual degrees of freedom). Exact (Newton on the
    t distribution's closed-form CDF) up to 400 degrees of freedom, Cornish-Fisher's expansion to ``df^-4`` beyond
    (error < 1e-10 there); ``inf`` for ``df < 1``."""
    if df < 1:
        return math.inf
    z = Z95
    t = z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2) + \
        (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3) + \
        (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * df**4)
    if df == 1:
        return math.tan(0.95 * math.pi / 2)
    if df > 400:
        return t
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    for _ in range(50):
        step = (_t_two_sided(t, df) - 0.95) / (2.0 * math.exp(log_c - (df + 1) / 2 * math.log1p(t * t / df)))
        t -= step
        if abs(step) < 1e-14 * t:
            break
    return t


class _ColumnMoments:
    """Count, mean and sum of squared deviations of ``k`` columns (each over its finite values), merged block by
    block."""

    def __init__(self, k: int):
        self.n = np.zeros(k, np.int64)
        self.mean = np.full(k, np.nan)
        self.m2 = np.zeros(k)
        self.m3 = np.zeros(k)

    def add_block(self, v: np.ndarray) -> None:
        """Merge the moments of the rows of ``v`` [rows, k] (at most one block)."""
        k = v.shape[1]
        n, mean, m2, m3 = np.empty(k, np.int64), np.empty(k), np.empty(k), np.empty(k)
        column_moments(v, n, mean, m2, m3)
        first, both = (self.n == 0) & (n > 0), (self.n > 0) & (n > 0)
        self.mean[first], self.m2[first], self.m3[first] = mean[first], m2[first], m3[first]
        if both.any():
            na, nb = self.n[both].astype(float), n[both].astype(float)
            total = na + nb
            delta = mean[both] - self.mean[both]
            # Pébay's update of the third central moment (before m2 is updated: it uses both halves' m2)
            self.m3[both] += m3[both] + delta**3 * (na * nb * (na - nb) / total**2) + \
                3.0 * delta * (na * m2[both] - nb * self.m2[both]) / total
            self.mean[both] += delta * (nb / total)
            self.m2[both] += m2[both] + delta * delta * (na * nb / total)
        self.n += n

    def skewness(self, j: int) -> float:
        """The sample skewness ``g1 = (m3 / n) / (m2 / n)^1.5`` of column ``j`` (NaN with fewer than 3 values or none
        spread)."""
        n = int(self.n[j])
        if n < 3 or not self.m2[j] > 0:
            return float("nan")
        return float((self.m3[j] / n) / (self.m2[j] / n) ** 1.5)

    def rms(self, j: int) -> tuple[float, float]:
        """Column ``j`` holds mean squares: the pooled RMS ``sqrt(mean)`` and the half-width of its 95 % CI."""
        n, ms = int(self.n[j]), float(self.mean[j])
        if n == 0:
            return float("nan"), float("nan")
        rms = float(np.sqrt(ms))
        if n < 2 or rms == 0.0:
            return rms, float("nan") if n < 2 else 0.0
        return rms, float(t95(n - 1) * np.sqrt(self.m2[j] / (n - 1)) / np.sqrt(n) / (2.0 * rms))

    def mean_ci(self, j: int) -> tuple[float, float]:
        """The mean of column ``j`` and the half-width of its 95 % CI."""
        n = int(self.n[j])
        if n == 0:
            return float("nan"), float("nan")
        return float(self.mean[j]), float(t95(n - 1) * np.sqrt(self.m2[j] / (n - 1)) / np.sqrt(n)) if n > 1 else \
            float("nan")


class _JointMoments:
    """Mean vector and co-moment matrix of ``k`` columns over the rows finite in all of them, merged block by block."""

    def __init__(self, k: int):
        self.n = 0
        self.mean = np.full(k, np.nan)
        self.comoment = np.zeros((k, k))

    def add_block(self, v: np.ndarray) -> None:
        k = v.shape[1]
        mean, comoment = np.empty(k), np.empty((k, k))
        n = int(joint_moments(v, mean, comoment))
        if n == 0:
            return
        if self.n == 0:
            self.n, self.mean, self.comoment = n, mean, comoment
            return
        total = self.n + n
        delta = mean - self.mean
        self.comoment = self.comoment + comoment + np.outer(delta, delta) * (self.n * n / total)
        self.mean = self.mean + delta * (n / total)
        self.n = total

    def plain(self) -> tuple[float, float]:
        """The mean of the last column (the fitted values) and its 95 % half-width, ignoring the controls."""
        plain = _ColumnMoments(1)
        plain.n[0], plain.mean[0], plain.m2[0] = self.n, self.mean[-1], self.comoment[-1, -1]
        return plain.mean_ci(0)

    def control_variate(self, mu) -> tuple[float, float]:
        """The regression estimate of the last column's mean with the others as controls of known means ``mu``."""
        n, p = self.n, len(self.mean) - 1
        if n < p + 3:
            return self.plain()
        sxx, sxy, syy = self.comoment[:p, :p], self.comoment[:p, p], self.comoment[p, p]
        d = self.mean[:p] - np.asarray(mu, dtype=float)
        scale = np.sqrt(np.diag(sxx))
        if not (scale > 0).all() or np.linalg.cond(sxx / np.outer(scale, scale)) > 1e12:
            return self.plain()  # a control without variance, or two that are one: no fit
        try:
            beta = np.linalg.solve(sxx, sxy)
            leverage = float(d @ np.linalg.solve(sxx, d))
        except np.linalg.LinAlgError:  # a control without variance: no fit
            return self.plain()
        s2 = float(syy - sxy @ beta) / (n - p - 1)
        var0 = s2 * (1.0 / n + leverage)  # [(Z'Z)^-1]_00 of the fit on [1, x - mu]
        return float(self.mean[p] - beta @ d), float(t95(n - p - 1) * np.sqrt(max(var0, 0.0)))


def _blocks(n: int):
    return ((a, min(a + BLOCK_ROWS, n)) for a in range(0, max(n, 1), BLOCK_ROWS))


def _merged(moments, v: np.ndarray):
    """``moments`` (:class:`_ColumnMoments` or :class:`_JointMoments`) of the rows of ``v`` [n, k], block by block."""
    for a, b in _blocks(len(v)):
        moments.add_block(v[a:b])
    return moments


def _column_moments(v: np.ndarray) -> _ColumnMoments:
    v = np.ascontiguousarray(v, dtype=float)
    v = v[:, None] if v.ndim == 1 else v
    return _merged(_ColumnMoments(v.shape[1]), v)


def pooled_rms(rms_values) -> tuple[float, float]:
    """Pooled RMS ``sqrt(mean(rms_i²))`` and the half-width of its 95 % CI.

    Trajectories have independent road noise, so the per-trajectory mean
    squares are i.i.d.; the CI of their mean (Student's t on n - 1 degrees of
    freedom, :func:`t95`) is carried to the RMS by the delta method:
    half-width = t SE(mean square) / (2 RMS).
    NaN values (failed trajectories) are excluded; NaN when fewer than 2 remain.
    """
    return _column_moments(np.asarray(rms_values, dtype=float) ** 2).rms(0)


def mean_ci(values) -> tuple[float, float]:
    """Mean and 95 % CI half-width of per-trajectory values (fractions, peaks)."""
    return _column_moments(np.asarray(values, dtype=float)).mean_ci(0)


def control_variate(y, x, mu) -> tuple[float, float]:
    """The regression (control-variate) estimate of ``E[y]`` and the half-width of its 95 % CI (docs/model.md §1.6).

    ``y`` [n]: per-trajectory values; ``x`` [n, p]: per-trajectory controls whose expectations ``mu`` [p] are known
    exactly. The estimate is the intercept of the least-squares fit of ``y`` on ``x - mu``, ``ȳ - β (x̄ - mu)``, and its
    standard error the fit's (residual variance on ``n - p - 1`` degrees of freedom): unbiased for any
    relation between ``y`` and ``x`` as long as ``mu`` is exact. Rows with a non-finite value are left out; with fewer
    than ``p + 3`` rows left, or a control without variance, the plain mean. The fit is made of the moments of
    ``[x, y]`` (:class:`_JointMoments`), never of the ``n x (p + 1)`` design matrix.
    """
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    v = np.column_stack([x, y])
    return _merged(_JointMoments(v.shape[1]), v).control_variate(mu)


def control_variate_rms(rms_values, controls, mu) -> tuple[float, float]:
    """:func:`control_variate` of the mean square of an RMS metric, as a pooled RMS ``sqrt`` of it with the CI carried
    by the delta method, as :func:`pooled_rms`."""
    return _rms_of(*control_variate(np.asarray(rms_values, dtype=float) ** 2, controls, mu))


def _rms_of(ms: float, ci: float) -> tuple[float, float]:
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




class GroupSummary:
    """The summary row of one group of trajectories, fed with its rows in order (:meth:`add`, any number of rows at
    a time) and read once (:meth:`row`): counts by status (when the rows have a ``status``), pooled RMS ± CI of every metric of the registry (NaN
    where the group lacks it), mean ± CI of fractions and peaks. It holds less than one block of rows.

    With ``control_variates``, BA, SWS, DTD, W_k and absorbed power (and a vehicle's per-axle SWS and DTD and its
    pitch) are estimated with the linear twin as control
    variate (docs/model.md §1.6): ``<metric>`` and ``<metric>_ci`` become the control-variate estimate,
    ``<metric>_plain`` and ``<metric>_plain_ci`` keep the plain one. ``twin`` is the twin's exact mean squares by
    controlled metric (:func:`hpsweep.twin.twin_of`); every twin column the group has with a value (the comfort ones
    only with ``run.comfort``) is a control of every estimate, jointly (:func:`control_variate` on those columns, to
    the same bits). Without a twin (no exact value: measured profiles, obstacles) the row keeps the plain
    estimate and gets the ``_plain`` columns equal to it.
    """

    def __init__(self, control_variates: bool = False, twin: Mapping[str, float] | None = None):
        self.control_variates, self.twin = control_variates, twin if control_variates else None
        self._pending: list[dict] = []  # rows short of a block, copied
        self._pending_n = 0
        self._metrics: list[tuple[str, bool]] | None = None  # (column, RMS-pooled) of the metrics the group has
        self._status = dict.fromkeys(STATUS_COUNTS, 0)
        self._n = 0
        self._row: dict | None = None

    def _setup(self, columns: Mapping[str, np.ndarray]) -> None:
        names = {m.name for m in METRICS}
        extra = [c for c in columns if metric_of(c) is not None and c not in names]  # a vehicle's pitch, per-axle
        self._all = [m.name for m in METRICS if m.row is not None or m.name in columns] + extra
        self._metrics = [(c, metric_of(c).pooling == "rms") for c in self._all if c in columns]
        self._plain = _ColumnMoments(len(self._metrics))
        twin = self.twin or {}
        self._candidates = [m for m in twin if twin_column(m) in columns]  # (a vehicle's: per axle, and its pitch)
        self._controlled = [m for m in self._all if twin_column(m) is not None and m in columns]
        self._joint: dict[tuple, _JointMoments] = {}  # (metric, controls with a value in the block) -> moments
        self._with_values: set[str] = set()  # the controls with a value somewhere in the group
        self._columns = [*(["status"] if "status" in columns else []), *(c for c, _ in self._metrics),
                         *(twin_column(m) for m in self._candidates)]

    def add(self, columns: Mapping[str, np.ndarray]) -> GroupSummary:
        """Add rows (column name -> values, the group's next rows in order)."""
        if self._row is not None:
            raise RuntimeError("GroupSummary.add after row()")
        if self._metrics is None:
            self._setup(columns)
        n = len(columns[self._columns[0]])
        at = 0
        if self._pending_n:
            at = min(BLOCK_ROWS - self._pending_n, n)
            self._pending.append({c: np.asarray(columns[c][:at]) for c in self._columns})
            self._pending_n += at
            if self._pending_n < BLOCK_ROWS:
                return self
            self._flush()
        while n - at >= BLOCK_ROWS:
            self._block({c: np.asarray(columns[c][at:at + BLOCK_ROWS]) for c in self._columns})
            at += BLOCK_ROWS
        if at < n:
            self._pending = [{c: np.array(columns[c][at:]) for c in self._columns}]
            self._pending_n = n - at
        return self

    def _flush(self) -> None:
        if self._pending_n:
            block = {c: np.concatenate([p[c] for p in self._pending]) for c in self._columns}
            self._pending, self._pending_n = [], 0
            self._block(block)

    def _block(self, block: dict) -> None:
        n = len(block[self._columns[0]])
        self._n += n
        if "status" in block:
            status = np.asarray(block["status"]).astype(str)
            for name in STATUS_COUNTS:
                self._status[name] += int((status == name).sum())
        values = {}
        v = np.empty((n, len(self._metrics)))
        for j, (c, rms) in enumerate(self._metrics):
            values[c] = np.asarray(block[c], dtype=float)
            v[:, j] = values[c] ** 2 if rms else values[c]
        self._plain.add_block(v)
        if not self._candidates:
            return
        controls = [np.asarray(block[twin_column(m)], dtype=float) for m in self._candidates]
        having = tuple(m for m, x in zip(self._candidates, controls) if np.isfinite(x).any())
        if not having:
            return
        self._with_values.update(having)
        x = [x for m, x in zip(self._candidates, controls) if m in having]
        rms = dict(self._metrics)
        for m in self._controlled:
            y = values[m] ** 2 if rms[m] else values[m]
            self._joint.setdefault((m, having), _JointMoments(len(having) + 1)).add_block(np.column_stack([*x, y]))

    def _skew_warning(self) -> str:
        """``""``, or which ride metrics have per-trajectory values too skewed for a 95 % interval from this many
        trajectories (Cochran's rule ``n < 25 g1²``; docs/validation.md measures the coverage that costs)."""
        notes = []
        for j, (c, _) in enumerate(self._metrics):
            if c in SKEW_METRICS:
                g1 = self._plain.skewness(j)
                if g1 == g1 and self._plain.n[j] < SKEW_RULE * g1 * g1:
                    notes.append(f"{c} (skewness {g1:.1f}: needs {int(math.ceil(SKEW_RULE * g1 * g1))} trajectories)")
        return ("95 % CI may cover less: " + ", ".join(notes)) if notes else ""

    def row(self) -> dict:
        """The summary row (computed once)."""
        if self._row is not None:
            return self._row
        if self._metrics is None:
            raise ValueError("GroupSummary.row of a group without rows")
        self._flush()
        row = {"n": self._n, **(self._status if "status" in self._columns else {})}
        estimates = {c: (self._plain.rms(j) if rms else self._plain.mean_ci(j))
                     for j, (c, rms) in enumerate(self._metrics)}
        for c in self._all:
            row[c], row[c + "_ci"] = estimates.get(c, (float("nan"), float("nan")))
        row["ci_warning"] = self._skew_warning()
        if self.control_variates:
            used = tuple(m for m in self._candidates if m in self._with_values)  # the twin columns with a value in the group
            mu = [self.twin[m] for m in used]
            rms = dict(self._metrics)
            for name in (c for c in self._all if twin_column(c) is not None):
                row[name + "_plain"], row[name + "_plain_ci"] = row[name], row[name + "_ci"]
                if used and name in rms:  # (a vehicle's worst axle has no twin of its own: the others control it)
                    joint = self._joint.get((name, used)) or _JointMoments(len(used) + 1)
                    estimate = joint.control_variate(mu)
                    row[name], row[name + "_ci"] = _rms_of(*estimate) if rms[name] else estimate
        self._row = row
        return row


def summarize(frame: pd.DataFrame, by: list[str], twins: Mapping | bool | None = None) -> pd.DataFrame:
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
    with ``"point"``), BA, SWS, DTD, W_k and absorbed power are control-variate estimates and ``<metric>_plain`` keeps
    the plain ones (:class:`GroupSummary`). Without it, a frame of one configuration (:func:`hpsweep.simulate`'s)
    carries its twin in ``frame.attrs["twin"]`` and gets the control-variate estimates the CLI prints;
    ``twins=False`` asks for the plain ones. (:func:`hpsweep.summarize` does the same for a sweep's rows.)
    """
    if twins is False:
        twins = None
    elif twins is None and frame.attrs.get("twin") is not None:  # one configuration: its twin for every group
        one = frame.attrs["twin"]
        return _summarize(frame, by, lambda key: one)
    return _summarize(frame, by, None if twins is None else (lambda key: twins.get(int(key[0]))))


def _summarize(frame: pd.DataFrame, by: list[str], twin_of_group) -> pd.DataFrame:
    """:func:`summarize` with ``twin_of_group(key)`` the twin of a group (None: plain estimates throughout)."""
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
        twin = twin_of_group(key) if twin_of_group is not None else None
        rows.append({**dict(zip(by, key)), **GroupSummary(twin_of_group is not None, twin).add(group).row()})
    return pd.DataFrame(rows)


_MISSING = object()  # a key a row does not have (SummaryRows)


class SummaryRows(Sequence):
    """Summary rows (a dict per grid point, made on access) held as columns: 8 bytes a number where a dict per row held
    about 5 KB (a grid of 10^5 points: 50 MB instead of 550). Counts stay integers, swept strings strings.
    ``columns()`` gives them as numpy arrays (what a DataFrame is made of)."""

    def __init__(self):
        self._columns: dict[str, array.array | list] = {}
        self._n = 0

    def append(self, row: Mapping) -> None:
        for key in row:
            if key not in self._columns:  # typed by the first row's value; a key that comes later: a plain list
                self._columns[key] = _typed(row[key]) if self._n == 0 else [_MISSING] * self._n
        for key, column in self._columns.items():
            value = row.get(key, _MISSING)
            try:
                column.append(value)
            except (TypeError, OverflowError):  # another type than the column's so far: a plain list from now on
                self._columns[key] = [*column, value]
        self._n += 1

    def reordered(self, order) -> "SummaryRows":
        """The rows in ``order`` (indices into these rows)."""
        out = SummaryRows()
        out._n = len(order)
        if not out._n:
            return out
        for key, column in self._columns.items():
            if isinstance(column, array.array):
                out._columns[key] = array.array(column.typecode, np.frombuffer(column, dtype=column.typecode)[order].tobytes())
            else:
                out._columns[key] = [column[i] for i in order]
        return out

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._n))]
        return {k: v for k, c in self._columns.items() if (v := c[index]) is not _MISSING}

    def __eq__(self, other):
        return isinstance(other, Sequence) and len(self) == len(other) and all(a == b for a, b in zip(self, other))

    __hash__ = None

    def columns(self) -> dict[str, np.ndarray]:
        """``{key: numpy array}`` of every key (object arrays where a value is missing or not a number)."""
        out = {}
        for key, column in self._columns.items():
            if isinstance(column, array.array):
                out[key] = np.frombuffer(column, dtype=column.typecode).copy()
            else:
                out[key] = np.array([None if v is _MISSING else v for v in column], dtype=object)
        return out


def _typed(value) -> array.array | list:
    """An empty column for values like ``value``: integers ("q") and floats ("d") in arrays, anything else in a list."""
    if isinstance(value, (bool, np.bool_)):
        return []
    if isinstance(value, (int, np.integer)):
        return array.array("q")
    if isinstance(value, (float, np.floating)):
        return array.array("d")
    return []


class PointSummaries:
    """The summary row of every grid point, fed part by part (:meth:`add`: rows sorted by point, then seed, each
    point's parts in seed order), as ``hpsweep grid`` and ``hpsweep report`` stream a results folder: a point whose
    last seed (``seeds - 1``) has come is summarised and let go, so memory holds the open points' last partial
    blocks and the rows made, not the trajectories. The same rows as :func:`point_summaries` of all rows at once.
    ``columns``: the swept columns (taken from each point's first row); ``twins``: :func:`summarize`'s."""

    def __init__(self, columns: list[str], twins: Mapping | None = None, seeds: int | None = None):
        self.columns, self.twins, self.seeds = list(columns), twins, seeds
        self._open: dict[int, tuple[dict, GroupSummary]] = {}
        self._done = SummaryRows()  # in the order the points finished
        self._done_points: list[int] = []
        self._finished: set[int] = set()
        self._handed_out = False
        self.trajectories = 0

    def add(self, rows: Mapping[str, np.ndarray]) -> PointSummaries:
        point = np.asarray(rows["point"])
        if not len(point):
            return self
        self.trajectories += len(point)
        starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
        stops = np.r_[starts[1:], len(point)]
        for a, b in zip(starts.tolist(), stops.tolist()):
            p = int(point[a])
            if p in self._finished:
                raise ValueError(f"rows of point {p} after its last seed")
            if p not in self._open:
                key = {"point": p, **{c: rows[c][a] for c in self.columns}}  # a point's swept values: its first row's
                twin = self.twins.get(p) if self.twins is not None else None
                self._open[p] = (key, GroupSummary(self.twins is not None, twin))
            key, summary = self._open[p]
            summary.add({c: v[a:b] for c, v in rows.items()})
            if self.seeds is not None and int(rows["seed"][b - 1]) == self.seeds - 1:
                self._finish(p)
        return self

    def _finish(self, p: int) -> None:
        key, summary = self._open.pop(p)
        if self._handed_out:  # rows() returned these rows: they stay as they were
            self._done, self._handed_out = self._done.reordered(np.arange(len(self._done))), False
        self._done.append({**key, **summary.row()})
        self._done_points.append(p)
        self._finished.add(p)

    def rows(self) -> SummaryRows:
        """Every point's summary row, by point (a sequence of dicts held as columns: :class:`SummaryRows`)."""
        for p in list(self._open):
            self._finish(p)
        points = np.asarray(self._done_points, dtype=np.int64)
        if np.all(points[1:] > points[:-1]):  # finished in point order (the plan's, for most sweeps): no copy
            self._handed_out = True  # ... until another point finishes (_finish copies first)
            return self._done
        return self._done.reordered(np.argsort(points, kind="stable"))


def point_summaries(rows: Mapping[str, np.ndarray], columns: list[str], twins: Mapping | None = None) -> list[dict]:
    """The summary row (:class:`GroupSummary`) of each grid point of ``rows`` (numpy columns sorted by point, as
    :func:`hpsweep.sweep.compute_sweep` returns them), with ``point`` and its swept ``columns``: no pandas. With
    ``twins`` (:func:`summarize`), BA, SWS, DTD, W_k and absorbed power are control-variate estimates."""
    if not rows or not len(rows["point"]):
        return []
    return list(PointSummaries(columns, twins).add(rows).rows())
