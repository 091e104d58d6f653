"""Executors: where chunks run. Each yields ``(chunk_id, columns)`` as chunks finish.

A chunk's rows (:func:`chunk_columns`) depend only on the chunk (its points, its seeds, the master
seed), never on which worker ran it or when, so every executor gives
bit-identical results.
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

from ..engine import batch_columns, run_batch, warm_up
from ..road_input import require_profile
from ..params import Model, Road, Run
from .spec import GridPoints, SweepError

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd


@dataclass(frozen=True)
class Task:
    """Everything a worker needs for one chunk (picklable, small)."""

    chunk_id: str
    point_index: tuple[int, ...]
    point_values: tuple[dict, ...]
    models: tuple[Model, ...]
    roads: tuple[Road, ...]
    run: Run
    first_seed: int
    stop_seed: int
    columns: tuple[str, ...]  # swept columns, in grid order
    profiles: tuple[tuple[str, str], ...] = ()  # (path, SHA-256) of each measured profile the sweep was validated on
    twins: tuple | None = None  # each point's linear twin (stiffness, damping) where made already, else None

    @property
    def trajectories(self) -> int:
        return len(self.point_index) * (self.stop_seed - self.first_seed)


def compute_chunk_result(task: Task) -> tuple[str, dict]:
    """Simulate one chunk: ``(chunk id, the run_batch arrays)``. What workers run: numpy only, no pandas."""
    for path, sha256 in task.profiles:  # the validated bytes: a forked worker has them, any other checks the file
        require_profile(path, sha256)
    return task.chunk_id, run_batch(list(zip(task.models, task.roads)), task.run, task.first_seed, task.stop_seed,
                                    twins=task.twins)


def chunk_columns(task: Task, result: dict) -> dict[str, np.ndarray]:
    """A chunk's rows (one per trajectory) from its :func:`compute_chunk_result` arrays, as the columns of its part:
    ``point``, the swept columns, ``seed``, the metrics, ``status`` (numpy only: the parent builds them)."""
    batch = batch_columns(result, task.first_seed, task.point_index)
    n_seeds = task.stop_seed - task.first_seed
    columns = {"point": batch.pop("point")}
    for column in task.columns:
        values = [v[column] for v in task.point_values]
        columns[column] = np.repeat(np.asarray(values, dtype=object if isinstance(values[0], str) else float), n_seeds)
    columns.update(batch)
    return columns


def compute_chunk(task: Task) -> tuple[str, pd.DataFrame]:
    """Simulate one chunk and return its tidy rows (one per trajectory) as a DataFrame."""
    import pandas as pd

    chunk_id, result = compute_chunk_result(task)
    return chunk_id, pd.DataFrame(chunk_columns(task, result))


def default_workers() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def resolve_workers(workers: int | None, on_warning: Callable[[str], None] | None = None) -> int:
    """``--workers`` (and ``workers=`` of the Python API), the same in every command: N >= 1 processes, 0 or None
    one per CPU core (:func:`default_workers`); anything else is bad input. More than the CPU cores are capped to
    them (each worker is a CPU-bound process; 10,000 of them only exhaust the memory), with ``on_warning(message)``
    saying so (default: a :class:`RuntimeWarning`)."""
    if workers is None or workers == 0:
        return default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise SweepError(f"--workers = {workers!r}: must be >= 1 (or 0 for all CPU cores)")
    cores = default_workers()
    if workers > cores:
        message = f"--workers = {workers}: this machine has {cores} CPU cores, so {cores} workers run"
        if on_warning is None:
            import warnings

            warnings.warn(message, RuntimeWarning, stacklevel=2)
        else:
            on_warning(message)
        return cores
    return workers


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (no orphans after a SIGKILL of the CLI)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the parent's cleanup still terminates the workers
            pass


def _worker_init(lock_fd: int | None) -> None:
    """Worker start-up: interrupts are the parent's business; die with it; let go of its folder lock.

    SIGINT and SIGTERM are ignored: a terminal's Ctrl-C, and ``timeout``'s, systemd's or a batch scheduler's
    SIGTERM, reach the whole process group, and a worker that died of it would break the pool under the parent
    (exit 1, ``BrokenProcessPool``) before the parent could stop cleanly with 130 or 143. The parent ends its workers
    with SIGKILL (:func:`stop_pool`), and they die with it (:func:`die_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_parent()
    if lock_fd is not None:
        with contextlib.suppress(OSError):
            os.close(lock_fd)


def worker_pool(workers: int, lock_fd: int | None = None) -> ProcessPoolExecutor:
    # multiprocessing and the pool are imported here, by the runs that fork: a 1-worker run never needs them.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init, initargs=(lock_fd,))


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is pending and end the workers now (a running chunk is lost; its part was never written)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=2.0)


TWIN_POOL_POINTS = 256  # grid points from which their linear twins are computed on the workers (~0.3 s serial)


def parallel_point_twins(points, workers: int, lock_fd: int | None = None):
    """:func:`hpsweep.twin.point_twins` of ``points`` on ``workers`` forked processes, in contiguous slices (each
    twin is computed by the same code wherever it runs: the same bits). A grid of 10^4 points spent longer on its
    twins (1.2 ms each, serial) than on its trajectories. The first point's twin is made here first: the workers
    inherit the compiled filter code instead of each loading it."""
    from ..twin import PointTwins, point_twins

    if workers <= 1 or len(points) < TWIN_POOL_POINTS:
        return point_twins(points)
    first = point_twins(points[:1])
    step = -(-(len(points) - 1) // (4 * workers))
    starts = range(1, len(points), step)
    pool = worker_pool(workers, lock_fd)
    try:
        # The grid's points travel as their rule (made on demand in the worker), never as a list of them.
        parts = list(pool.map(_twins_of_range, itertools.repeat(points, len(starts)), starts,
                              [min(s + step, len(points)) for s in starts]))
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return PointTwins.join([first, *parts])


def _twins_of_range(points, start: int, stop: int):
    from ..twin import point_twins

    return point_twins(points[i] for i in range(start, stop))


def kernel_kinds(points) -> list[tuple]:
    """``(model, road, run)`` of the first point of each kernel a sweep's ``points`` need: the passive and the
    controlled kernel (docs/model.md §7) of its vehicle, so that a sweep whose first chunks are passive still compiles
    the controlled kernel before its workers fork."""
    if isinstance(points, GridPoints):  # the first point of each distinct model, not every point
        grid = points
        points = (grid[grid.first_index({"model": m})] for m in range(grid.combinations("model")))
    kinds = {}
    for p in points:
        kinds.setdefault(p.model.controlled, (p.model, p.road, p.run))
        if len(kinds) == 2:
            break
    return list(kinds.values())


def run_local(tasks: Iterable[Task], workers: int, lock_fd: int | None = None,
              on_start: Callable[[], None] | None = None,
              on_compile: Callable[[], None] | None = None, warm: list | None = None) -> Iterator[tuple[str, dict]]:
    """Run chunks on ``workers`` processes (in this process when ``workers == 1``).

    Tasks are submitted a few per worker at a time, so a plan of any size needs
    little memory; on any exception (an interrupt included) the workers are ended.
    ``on_start()`` is called once, when the work starts; ``on_compile()`` if numba
    is still compiling the kernels a second later (:func:`hpsweep.engine.warm_up`). ``warm``: ``(model, road, run)``
    of one point per kernel the run needs (:func:`kernel_kinds`), all compiled before the fork; default: the first
    task's first point.
    """
    tasks = iter(tasks)
    first = next(tasks, None)
    if on_start is not None:
        on_start()
    if first is None:  # a complete results folder: nothing to compile
        return
    # Compiled (or loaded from numba's cache) once, before forking: the workers inherit them.
    for model, road, run in warm or [(first.models[0], first.roads[0], first.run)]:
        warm_up(model, road, run, on_slow=on_compile)
    if workers <= 1:
        for task in itertools.chain([first], tasks):
            chunk_id, result = compute_chunk_result(task)
            yield chunk_id, chunk_columns(task, result)
        return
    from concurrent.futures import FIRST_COMPLETED, wait

    pool = worker_pool(workers, lock_fd)
    try:
        window = 4 * workers
        pending = {pool.submit(compute_chunk_result, t): t for t in itertools.chain([first], itertools.islice(tasks, window - 1))}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                task = pending.pop(future)
                chunk_id, result = future.result()
                yield chunk_id, chunk_columns(task, result)
            pending.update({pool.submit(compute_chunk_result, t): t for t in itertools.islice(tasks, window - len(pending))})
    except BaseException:
        stop_pool(pool)
        raise
    else:
        pool.shutdown(wait=True)
