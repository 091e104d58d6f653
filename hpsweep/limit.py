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

from .engine import run_batch
from .metrics import CRITERIA
from .params import Model, Road, Run
from .stats import mean_ci, pooled_rms

DEFAULT_SPEEDS = (1.0, 40.0)  # [m/s] search range when the sweep does not sweep road.speed
DEFAULT_TOLERANCE = 0.05  # [m/s] final bracket width


class CriterionError(ValueError):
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
        """``"absorbed-power=6"``, ``"wk-rms=1.0"``, ``"sws-peak=0.1"`` (SI units: W, m/s², m)."""
        name, sep, value = text.partition("=")
        allowed = ", ".join(f"{k}=VALUE [{m.unit}]" for k, m in CRITERIA.items())
        if not sep or name.strip() not in CRITERIA:
            raise CriterionError(f"--criterion = {text!r}: must be one of {allowed}")
        try:
            v = float(value)
        except ValueError:
            raise CriterionError(f"--criterion = {text!r}: {value!r} is not a number; allowed: {allowed}") from None
        if not (math.isfinite(v) and v > 0):
            raise CriterionError(f"--criterion = {text!r}: the value must be a finite number > 0")
        return cls(name.strip(), v)


@dataclass(frozen=True)
class Evaluation:
    speed: float  # [m/s]
    estimate: float  # aggregated metric
    half_width: float  # its 95 % CI half-width
    ok: int  # trajectories that finished (the others are excluded and counted)
    failed: int


@dataclass(frozen=True)
class LimitResult:
    status: str  # "found", "below" (criterion exceeded already at the lowest speed), "above" (not reached)
    speed: float  # [m/s] limit speed (NaN unless found)
    half_width: float  # [m/s] 95 % CI half-width
    evaluations: tuple[Evaluation, ...] = field(default=())


def _metric_values(args) -> np.ndarray:
    model, road, run, first, stop, metric = args
    return run_batch([(model, road)], run, first, stop)[metric][0]


def evaluate(model: Model, road: Road, run: Run, speed: float, criterion: Criterion, pool=None,
             parts: int = 1) -> Evaluation:
    """The criterion metric over seeds ``0 .. run.seeds-1`` at ``speed`` [m/s].

    With a process ``pool``, the seeds are split into ``parts`` contiguous
    ranges computed in parallel; a trajectory's result does not depend on
    how seeds are grouped, so the evaluation is bit-identical either way.
    """
    road = road.replace(speed=float(speed))
    if pool is None or parts <= 1:
        values = _metric_values((model, road, run, 0, run.seeds, criterion.metric))
    else:
        edges = np.linspace(0, run.seeds, parts + 1).round().astype(int)
        jobs = [(model, road, run, int(a), int(b), criterion.metric) for a, b in zip(edges[:-1], edges[1:]) if b > a]
        values = np.concatenate(list(pool.map(_metric_values, jobs)))
    ok = int(np.isfinite(values).sum())
    estimate, hw = (pooled_rms if criterion.aggregate == "rms" else mean_ci)(values)
    return Evaluation(float(speed), estimate, hw, ok, len(values) - ok)


def limit_speed(model: Model, road: Road, run: Run, criterion: Criterion, low: float, high: float,
                tolerance: float = DEFAULT_TOLERANCE, pool=None, parts: int = 1) -> LimitResult:
    """Bracket and bisect the speed where the aggregated metric equals ``criterion.value``."""
    target = criterion.value

    def evaluate_at(speed):
        return evaluate(model, road, run, speed, criterion, pool, parts)

    evals = [evaluate_at(low), evaluate_at(high)]
    lo, hi = evals
    if lo.estimate >= target:
        return LimitResult("below", math.nan, math.nan, tuple(evals))
    if not hi.estimate >= target:  # also NaN: nothing finished at the top speed
        return LimitResult("above", math.nan, math.nan, tuple(evals))
    while hi.speed - lo.speed > tolerance:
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
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from .sweep.executors import warm_up

    warm_up()
    context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        if len(jobs) >= workers:
            return list(pool.map(_run_configuration, jobs))
        return [limit_speed(*job, pool=pool, parts=workers) for job in jobs]


def results_frames(labels: list[dict], results: list[LimitResult], criterion: Criterion) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(limits, evaluations)`` tables: one row per configuration, one per evaluated speed."""
    limits, evals = [], []
    for i, (label, res) in enumerate(zip(labels, results)):
        limits.append({"configuration": i, **label, "criterion": criterion.name, "criterion_value": criterion.value,
                       "status": res.status, "limit_speed": res.speed, "limit_speed_ci": res.half_width,
                       "evaluations": len(res.evaluations)})
        for e in res.evaluations:
            evals.append({"configuration": i, **label, "speed": e.speed, "estimate": e.estimate,
                          "half_width": e.half_width, "ok": e.ok, "failed": e.failed})
    return pd.DataFrame(limits), pd.DataFrame(evals).sort_values(["configuration", "speed"], ignore_index=True)


def plot_limits(limits: pd.DataFrame, evals: pd.DataFrame, criterion: Criterion, path) -> None:
    """Metric against speed for every configuration, criterion line, limits marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label_columns = [c for c in limits.columns if c not in ("configuration", "criterion", "criterion_value", "status",
                                                             "limit_speed", "limit_speed_ci", "evaluations")]
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, row in limits.iterrows():
        e = evals[evals["configuration"] == row["configuration"]]
        color = colors[i % len(colors)]
        name = ", ".join(f"{c} {row[c]}" for c in label_columns) or "configuration"
        ax.errorbar(e["speed"] * 3.6, e["estimate"], yerr=e["half_width"], fmt="o-", ms=3, color=color, label=name,
                    capsize=2, lw=1)
        if row["status"] == "found":
            ax.axvline(row["limit_speed"] * 3.6, color=color, ls=":", lw=1)
            ax.axvspan((row["limit_speed"] - row["limit_speed_ci"]) * 3.6, (row["limit_speed"] + row["limit_speed_ci"]) * 3.6,
                       color=color, alpha=0.15)
    ax.axhline(criterion.value, color="k", ls="--", lw=1, label=f"criterion {criterion.name} = {criterion.value:g} {criterion.unit}")
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel(f"{criterion.metric} [{criterion.unit}]")
    ax.set_title("Ride-limiting speed (bisection with common random numbers; 95 % CI)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
