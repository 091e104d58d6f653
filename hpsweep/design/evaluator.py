"""Pooled metrics of design candidates on the sweep engine, every candidate on the same seeds."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..limit import limit_speeds
from ..stats import GroupSummary
from ..sweep.executors import Task, resolve_workers, run_local
from ..sweep.spec import POINTS_PER_CHUNK, SEEDS_PER_CHUNK, sweep_from_dict
from ..twin import twin_of
from .spec import Design, DesignError, _with_values

class Evaluator:
    """Pooled metrics of candidates (rows of unit coordinates), each on the same seeds of one master seed."""

    def __init__(self, design: Design, workers: int | None = None, lock_fd: int | None = None,
                 on_compile: Callable[[], None] | None = None, executor: str = "local", scheduler: str | None = None):
        if executor not in ("local", "dask"):
            raise DesignError(f"--executor = {executor!r}: must be 'local' or 'dask'")
        self.design, self.workers, self.lock_fd, self.on_compile = design, resolve_workers(workers), lock_fd, on_compile
        self.executor, self.scheduler, self._session = executor, scheduler, None
        self._points: dict[tuple, object] = {}

    def _run(self, tasks):
        """The chunks' rows, on local workers or on a Dask cluster (one session for the whole design)."""
        if self.executor == "local":
            return run_local(tasks, self.workers, lock_fd=self.lock_fd, on_compile=self.on_compile)
        if self._session is None:
            from ..sweep.dask_executor import DaskSession, check_dask

            check_dask()
            self._session = DaskSession(self.workers, self.scheduler)
        return self._session.run(tasks)

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None

    def point(self, values: dict):
        """The validated grid point of ``values`` (``{key: SI value}``) over the design's base tables."""
        frozen = tuple(sorted(values.items()))
        if frozen not in self._points:
            self._points[frozen] = sweep_from_dict(_with_values(self.design.base, values), self.design.file).points[0]
        return self._points[frozen]

    def _label(self, values: dict) -> dict:
        """A point's label in its chunk: its designed parameters' columns (every key of ``values`` if none)."""
        if self.design.space and all(p.key in values for p in self.design.space):
            return {p.column: values[p.key] for p in self.design.space}
        return {key.split(".", 1)[1]: value for key, value in values.items()}

    def values(self, unit_rows: np.ndarray) -> list[dict]:
        return [{p.key: p.value(float(u)) for p, u in zip(self.design.space, row)} for row in unit_rows]

    def __call__(self, unit_rows: np.ndarray, seed: int, seeds: int) -> list[dict]:
        """Summary rows (:class:`hpsweep.stats.GroupSummary`) of each candidate over seeds ``0 .. seeds-1`` of master
        seed ``seed``; with a ``limit_speed`` objective, its search's ``limit_speed`` and ``limit_speed_ci`` too."""
        return self.evaluate(self.values(unit_rows), seed, seeds)

    def evaluate(self, values: list[dict], seed: int, seeds: int) -> list[dict]:
        """:meth:`__call__` at points given by their values (``{"section.key": value}`` over the base tables, a value
        in SI or with its unit), each labelled in its chunk by the design space's columns (or by its own keys)."""
        points = [self.point(v) for v in values]
        runs = [dataclasses.replace(p.run, seed=seed, seeds=seeds) for p in points]
        # The linear twin (docs/model.md §1.6): BA, SWS, DTD, W_k, absorbed power (and pitch) as control variates.
        twins = [twin_of(p.model, p.road, r) for p, r in zip(points, runs)]
        columns = tuple(self.design.columns)
        tasks = []
        for start in range(0, len(points), POINTS_PER_CHUNK):
            idx = tuple(range(start, min(start + POINTS_PER_CHUNK, len(points))))
            groups: dict = {}
            for i in idx:  # a task holds candidates of one run
                groups.setdefault(runs[i], []).append(i)
            for run, members in groups.items():
                for first in range(0, seeds, SEEDS_PER_CHUNK):
                    tasks.append(Task(f"c{members[0]:05d}-{first:07d}", tuple(members),
                                      tuple(self._label(values[i]) for i in members),
                                      tuple(points[i].model for i in members), tuple(points[i].road for i in members),
                                      run, first, min(first + SEEDS_PER_CHUNK, seeds), columns,
                                      tuple(sorted((self.design.sweep.profiles or {}).items()))))
        collected: dict[int, list[dict]] = {i: [] for i in range(len(points))}
        for _, rows in self._run(tasks):  # in the order the workers finish
            point = rows["point"]
            for i in np.unique(point):
                mask = point == i
                collected[int(i)].append({k: v[mask] for k, v in rows.items()})
        out = []
        for i in range(len(points)):
            twin = twins[i]
            summary = GroupSummary(True, None if twin is None else twin.mean_squares)
            for part in sorted(collected[i], key=lambda part: int(part["seed"][0])):  # in seed order, whoever finished
                summary.add(part)  # first: the same bits on any number of workers
            out.append(summary.row())
        limits = [o for o in self.design.objectives if o.criterion is not None]
        for objective in limits[:1]:
            configurations = [(points[i].model, points[i].road, runs[i]) for i in range(len(points))]
            results = limit_speeds(configurations, objective.criterion, *self.design.speeds, workers=self.workers)
            for row, result in zip(out, results):
                low, high = self.design.speeds
                # A candidate that fails the criterion at the lowest speed gets that bound, and is marked.
                row["limit_speed"] = {"found": result.speed, "below": low, "above": high}[result.status]
                row["limit_speed_ci"] = result.half_width if result.status == "found" else float("nan")
                row["limit_status"] = result.status
        return out


def objective_values(design: Design, rows: list[dict]) -> np.ndarray:
    """``F`` of pymoo (minimised): each objective's pooled value times its sense; NaN (all trajectories failed)
    counts as the worst."""
    F = np.array([[o.sense * row[o.column] for o in design.objectives] for row in rows], dtype=float)
    return np.where(np.isfinite(F), F, 1e300)


def constraint_values(design: Design, rows: list[dict]) -> np.ndarray:
    return np.array([[c.violation(row[c.metric]) for c in design.constraints] for row in rows], dtype=float)
