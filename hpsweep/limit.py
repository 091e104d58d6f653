"""Ride-limiting speed: the speed at which a ride criterion is reached on a given terrain.

For each configuration of a sweep (its grid without ``road.speed``), the
criterion metric is aggregated over the sweep's seeds at a trial speed; the
speed is bracketed and bisected. Every evaluation uses the same seeds, i.e.
the same innovation sequences (common random numbers), so the metric of the
fixed sample varies smoothly with speed instead of jumping by its Monte Carlo
error, which is what makes bisection well defined. With the cut-off given as a
wavenumber each class keeps the same terrain statistics at every speed (the
profile realisation itself is not the same: the noise is drawn per time step).

The limit's 95 % confidence interval comes from the metric's CI at the final
bracket carried through the local slope (delta method):
``half-width(v*) = half-width(metric) / (d metric / d v)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .engine import run_batch, warm_up
from .errors import InputError
from .metrics import CRITERIA, twin_column
from .params import Model, Road, Run
from .stats import GroupSummary
from .twin import twin_of

DEFAULT_SPEEDS = (1.0, 40.0)  # [m/s] search range when the sweep does not sweep road.speed
DEFAULT_TOLERANCE = 0.05  # [m/s] final bracket width
MIN_RELATIVE_TOLERANCE = 1e-9  # the smallest tolerance, relative to the top of the search range
MAX_BISECTIONS = 60
EVALUATION_SEEDS = 65_536  # seeds per kernel call of an evaluation at most: its memory is bounded whatever run.seeds


class CriterionError(InputError):
    """A malformed --criterion; the message is complete."""


@dataclass(frozen=True)
class Criterion:
    name: str
    value: float

    @property
    def metric(self) -> str:
        return CRITERIA[self.name].name

    @property
    def aggregate(self) -> str:
        return CRITERIA[self.name].pooling

    @property
    def unit(self) -> str:
        return CRITERIA[self.name].unit

    @classmethod
    def parse(cls, text: str) -> "Criterion":
        """``"absorbed-power=6"``, ``"absorbed_power=6"`` (the column's name works too), ``"wk-rms=1.0"``,
        ``"sws-peak=0.1"`` or ``"sws-peak=100 mm"``: a bare value is in the metric's SI unit (W, m/s², m)."""
        name, sep, value = text.partition("=")
        key = CRITERION_NAMES.get(name.strip().lower())
        if not sep or key is None:
            raise CriterionError(f"--criterion = {text!r}: must be one of {criteria_help()}")
        try:
            v = float(value)
        except ValueError:
            from .units import UnitError, to_si

            try:
                v = to_si(value, CRITERIA[key].unit)
            except UnitError as e:
                raise CriterionError(f"--criterion = {text!r}: {value.strip()!r} {e}; allowed: {criteria_help()}") from None
        if not (math.isfinite(v) and v > 0):
            raise CriterionError(f"--criterion = {text!r}: the value must be a finite number > 0")
        return cls(key, v)


# A criterion by its short name (``absorbed-power``) or by its metric column's (``absorbed_power``).
CRITERION_NAMES = {**{m.name: k for k, m in CRITERIA.items()}, **{k: k for k in CRITERIA}}


def criteria_help() -> str:
    """Every criterion with its unit, from the metric registry (for messages and ``--help``)."""
    return ", ".join(f"{k}=VALUE [{CRITERIA[k].unit}]" for k in CRITERIA)


@dataclass(frozen=True)
class Evaluation:
    speed: float  # [m/s]
    estimate: float  # aggregated metric
    half_width: float  # its 95 % CI half-width
    ok: int  # trajectories that finished (the others are excluded and counted)
    failed: int
    rim_contact: float = 0.0  # mean fraction of samples with a tyre on its rim (model.tyre_section_height)


@dataclass(frozen=True)
class LimitResult:
    status: str  # "found", "below" (criterion exceeded already at the lowest speed), "above" (not reached)
    speed: float  # [m/s] limit speed (NaN unless found)
    half_width: float  # [m/s] 95 % CI half-width
    evaluations: tuple[Evaluation, ...] = field(default=())


def _metric_values(args) -> dict:
    """The criterion's metric and the linear twin's columns (where the batch has them) of a seed range."""
    model, road, run, first, stop, metric = args
    frame = run_batch([(model, road)], run, first, stop)
    twins = [c for c in frame if c.startswith("twin_")]
    return {c: frame[c][0] for c in (metric, "rim_contact", *twins) if c in frame}


def evaluate(model: Model, road: Road, run: Run, speed: float, criterion: Criterion, pool=None,
             parts: int = 1) -> Evaluation:
    """The criterion metric over seeds ``0 .. run.seeds-1`` at ``speed`` [m/s].

    With a process ``pool``, the seeds are split into ``parts`` contiguous
    ranges computed in parallel (and into ranges of at most :data:`EVALUATION_SEEDS` anyway), each summarised as
    it comes; a trajectory's result does not depend on how seeds are grouped, nor the summary (its blocks are
    fixed), so the evaluation is bit-identical either way.
    BA, SWS, DTD, W_k and absorbed power of a quarter car or a vehicle on a random road are
    control-variate estimates (the linear twin, docs/model.md §1.6), as in the
    grid summary; other metrics and roads keep the plain estimate.
    """
    road = road.replace(speed=float(speed))
    pieces = max(parts if pool is not None else 1, -(-run.seeds // EVALUATION_SEEDS))
    edges = np.linspace(0, run.seeds, pieces + 1).round().astype(int)
    jobs = [(model, road, run, int(a), int(b), criterion.metric) for a, b in zip(edges[:-1], edges[1:]) if b > a]
    twin = None
    if twin_column(criterion.metric) is not None:
        twin = twin_of(model, road, run)
    # Each seed range is summarised as it comes, in seed order (GroupSummary: the same bits however the seeds
    # are split), with the twin's columns as control variates where they have values (GroupSummary's rule)
    summary = GroupSummary(True, twin.mean_squares if twin is not None else None)
    ok = n = 0
    for columns in (pool.map(_metric_values, jobs) if pool is not None and len(jobs) > 1 else map(_metric_values, jobs)):
        values = columns[criterion.metric]
        ok, n = ok + int(np.isfinite(values).sum()), n + len(values)
        summary.add(columns)
    row = summary.row()
    estimate, hw = row[criterion.metric], row[criterion.metric + "_ci"]
    rim = row.get("rim_contact", float("nan"))
    rim = rim if np.isfinite(rim) else 0.0
    return Evaluation(float(speed), estimate, hw, ok, n - ok, rim)


def limit_speed(model: Model, road: Road, run: Run, criterion: Criterion, low: float, high: float,
                tolerance: float = DEFAULT_TOLERANCE, pool=None, parts: int = 1) -> LimitResult:
    """The ride- (or shock-) limiting speed of one configuration: where the aggregated metric reaches
    ``criterion.value``.

    Parameters
    ----------
    model, road, run : the configuration (``road.speed`` is replaced by each trial speed)
    criterion : e.g. ``Criterion.parse("absorbed-power=6")`` (6 W)
    low, high : the search range [m/s]
    tolerance : final bracket width [m/s]
    pool, parts : a process pool over which each evaluation's seeds are split (bit-identical either way)

    Returns
    -------
    :class:`LimitResult`: ``status`` ``"found"``, ``"below"`` (exceeded at ``low`` already) or ``"above"`` (not
    reached at ``high``), ``speed`` [m/s] and ``half_width`` [m/s] (95 % CI, the metric's CI through the local
    slope), and every evaluation. The same seeds at every speed (common random numbers) make the metric a smooth
    function of speed, which the bracketing and bisection follow.
    """
    target = criterion.value

    def evaluate_at(speed):
        return evaluate(model, road, run, speed, criterion, pool, parts)

    evals = [evaluate_at(low), evaluate_at(high)]
    lo, hi = evals
    if lo.estimate >= target:
        return LimitResult("below", math.nan, math.nan, tuple(evals))
    if not hi.estimate >= target:  # also NaN: nothing finished at the top speed
        return LimitResult("above", math.nan, math.nan, tuple(evals))
    for _ in range(MAX_BISECTIONS):  # a bound whatever the tolerance: 60 halvings reach any float's resolution
        if not hi.speed - lo.speed > tolerance:
            break
        mid = evaluate_at(0.5 * (lo.speed + hi.speed))
        evals.append(mid)
        if mid.estimate >= target:
            hi = mid
        else:
            lo = mid
    slope = (hi.estimate - lo.estimate) / (hi.speed - lo.speed)
    speed = lo.speed + (target - lo.estimate) / slope
    half_width = 0.5 * (lo.half_width + hi.half_width) / slope if slope > 0 else math.nan
    return LimitResult("found", speed, half_width, tuple(evals))


def _run_configuration(args):
    model, road, run, criterion, low, high, tolerance = args
    return limit_speed(model, road, run, criterion, low, high, tolerance)


def limit_speeds(configurations, criterion: Criterion, low: float, high: float,
                 tolerance: float = DEFAULT_TOLERANCE, workers: int = 1) -> list[LimitResult]:
    """:func:`limit_speed` for each ``(model, road, run)``, on ``workers`` processes.

    With at least as many configurations as workers, each process bisects
    whole configurations; with fewer, the configurations are bisected one
    after the other and each evaluation's seeds are split over the workers.
    Either way the results are the same, bit for bit.
    """
    jobs = [(m, r, run, criterion, low, high, tolerance) for m, r, run in configurations]
    if workers <= 1:
        return [_run_configuration(j) for j in jobs]
    from .sweep.executors import stop_pool, worker_pool

    for model, road, run in configurations:  # compiled here, before forking (each kind once: the rest hit the cache)
        warm_up(model, road, run)
    pool = worker_pool(workers)
    try:
        if len(jobs) >= workers:
            return list(pool.map(_run_configuration, jobs))
        return [limit_speed(*job, pool=pool, parts=workers) for job in jobs]
    except BaseException:
        stop_pool(pool)
        raise
    finally:
        pool.shutdown(wait=False)


def rim_contact_at_limit(result: LimitResult, criterion: Criterion) -> float:
    """The rim-contact fraction where the criterion is reached: at the slowest evaluation that reaches it (the
    bracket's top; the lowest speed when the limit is below the range), or at the fastest one when none does."""
    if not result.evaluations:
        return 0.0
    reached = [e for e in result.evaluations if e.estimate >= criterion.value]
    at = min(reached, key=lambda e: e.speed) if reached else max(result.evaluations, key=lambda e: e.speed)
    return at.rim_contact


def results_frames(labels: list[dict], results: list[LimitResult], criterion: Criterion) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(limits, evaluations)`` tables: one row per configuration, one per evaluated speed."""
    limits, evals = [], []
    for i, (label, res) in enumerate(zip(labels, results)):
        limits.append({"configuration": i, **label, "criterion": criterion.name, "criterion_value": criterion.value,
                       "status": res.status, "limit_speed": res.speed, "limit_speed_ci": res.half_width,
                       "evaluations": len(res.evaluations), "rim_contact": rim_contact_at_limit(res, criterion)})
        for e in res.evaluations:
            evals.append({"configuration": i, **label, "speed": e.speed, "estimate": e.estimate,
                          "half_width": e.half_width, "ok": e.ok, "failed": e.failed, "rim_contact": e.rim_contact})
    return pd.DataFrame(limits), pd.DataFrame(evals).sort_values(["configuration", "speed"], ignore_index=True)


@dataclass(frozen=True)
class LimitStudy:
    """The ride-limiting speed of every configuration of a sweep (its grid points without ``road.speed``)."""

    criterion: Criterion
    labels: tuple[dict, ...]  # swept values other than speed, per configuration
    results: tuple[LimitResult, ...]
    low: float  # [m/s] search range
    high: float
    seeds: int
    warnings: tuple[str, ...] = ()

    def frames(self) -> tuple[pd.DataFrame, pd.DataFrame]:
        return results_frames(list(self.labels), list(self.results), self.criterion)

    def failure_warning(self) -> str | None:
        """One line when failed trajectories were excluded from the criterion metric, else None."""
        _, evals = self.frames()
        failed = evals[evals["failed"] > 0]
        if not len(failed):
            return None
        return (f"{int(failed['failed'].sum())} trajectories failed (bottomed out or non-finite) in {len(failed)} "
                f"evaluations, from {failed['speed'].min() * 3.6:.1f} km/h up; the criterion metric excludes them "
                "(see evaluations.parquet, columns ok and failed)")


def configurations_of(sweep) -> tuple[list[dict], list[tuple[Model, Road, Run]]]:
    """The sweep's distinct configurations other than speed: ``(labels, [(model, road, run), ...])``."""
    labels, configurations = [], []
    for p in sweep.points:
        label = {k: v for k, v in p.values.items() if k != "speed"}
        if label not in labels:
            labels.append(label)
            configurations.append((p.model, p.road, p.run))
    return labels, configurations


def limit_study(sweep, criterion: Criterion, speeds: tuple[float, float] | None = None,
                tolerance: float = DEFAULT_TOLERANCE, workers: int | None = 1) -> LimitStudy:
    """:func:`limit_speed` for every configuration of ``sweep`` (a :class:`hpsweep.sweep.Sweep`), on ``workers``
    processes (0 or None: one per CPU core).

    The search range is ``speeds`` [m/s], else the grid's ``road.speed`` range, else
    :data:`DEFAULT_SPEEDS`. Raises :class:`CriterionError` for an impossible request.
    """
    from .sweep.executors import resolve_workers

    workers = resolve_workers(workers)
    swept = sweep.grid.get("road.speed")
    low, high = speeds if speeds else ((min(swept), max(swept)) if swept else DEFAULT_SPEEDS)
    if not (0 < low < high and math.isfinite(high)):
        raise CriterionError(f"--speeds = {low!r} {high!r}: must satisfy 0 < LO < HI (m/s)")
    if not (tolerance >= MIN_RELATIVE_TOLERANCE * high and math.isfinite(tolerance)):
        raise CriterionError(f"--tolerance = {tolerance!r}: must be at least {MIN_RELATIVE_TOLERANCE:g} x HI = "
                             f"{MIN_RELATIVE_TOLERANCE * high:.3g} m/s (a bisection in floating point narrows no further)")
    if CRITERIA[criterion.name].comfort and not sweep.points[0].run.comfort:
        raise CriterionError(f"{sweep.path}: run.comfort = false: the criterion {criterion.name} needs the comfort metrics")
    labels, configurations = configurations_of(sweep)
    warnings = ()
    if any(r.cutoff_frequency is not None and r.G0 > 0 for _, r, _ in configurations):
        warnings = (f"{sweep.path}: road.cutoff_frequency is fixed in Hz, so the terrain's long waves change with "
                    "speed; give road.cutoff_wavenumber (cycles/m) to keep the same terrain",)
    results = limit_speeds(configurations, criterion, low, high, tolerance, workers)
    return LimitStudy(criterion, tuple(labels), tuple(results), low, high, sweep.seeds, warnings)


LIMIT_OUTPUTS = ("limits.csv", "evaluations.parquet", "limit_speed.png", "limit_curve.png")
"""Every file ``hpsweep limit-speed`` may write: what it claims in its folder (:func:`hpsweep.sweep.store.claim_outputs`)."""


def write_limit_tables(study: LimitStudy, folder) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``limits.csv`` and ``evaluations.parquet`` into ``folder``; returns the two tables."""
    from pathlib import Path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    limits, evals = study.frames()
    at = limits.columns.get_loc("limit_speed_ci") + 1  # the speeds in km/h beside the SI ones (m/s)
    limits.insert(at, "limit_speed_kmh", limits["limit_speed"] * 3.6)
    limits.insert(at + 1, "limit_speed_ci_kmh", limits["limit_speed_ci"] * 3.6)
    limits.to_csv(folder / "limits.csv", index=False)
    evals.to_parquet(folder / "evaluations.parquet", index=False)
    return limits, evals
