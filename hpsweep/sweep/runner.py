"""Run a sweep into a results folder: lock it, plan, verify what is there, execute the rest, store."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..engine import say_compiling
from .executors import Task, kernel_kinds, resolve_workers, run_local
from .spec import Sweep, SweepError
from .store import ResultStore, with_keys

if TYPE_CHECKING:
    import pandas as pd

    from ..twin import PointTwins


def tasks_for(sweep: Sweep, skip: set[str] | dict = frozenset(), twins: PointTwins | None = None) -> Iterator[Task]:
    """The tasks of every chunk not in ``skip``, lazily, in plan order. ``twins``: the points' linear twins where
    made already (:func:`hpsweep.twin.point_twins`): their stiffness and damping go with the task, so that no worker
    solves for them again."""
    columns = tuple(sweep.swept_columns)
    profiles = tuple(sorted((sweep.profiles or {}).items()))
    for chunk in sweep.chunks():
        if chunk.id in skip:
            continue
        pts = [sweep.points[i] for i in chunk.points]
        made = tuple(twins.parameters(i) for i in chunk.points) if twins else None
        yield Task(chunk.id, chunk.points, tuple(p.values for p in pts), tuple(p.model for p in pts),
                   tuple(p.road for p in pts), pts[0].run, chunk.first_seed, chunk.stop_seed, columns, profiles, made)


def run_sweep(sweep: Sweep, out: str | Path | None = None, **options) -> pd.DataFrame:
    """Compute every missing chunk of ``sweep`` into ``out`` and return all its rows as a DataFrame.

    Takes the options of :func:`compute_sweep`, which returns the same rows as numpy columns; the units of the
    columns are in ``frame.attrs["units"]``.
    """
    import pandas as pd

    from .store import with_units

    return with_units(pd.DataFrame(compute_sweep(sweep, out, **options)), sweep)


def summarize(frame: pd.DataFrame, by: list[str], twins=None) -> pd.DataFrame:
    """:func:`hpsweep.stats.summarize` with the estimates ``hpsweep grid`` prints: a sweep's rows
    (:func:`run_sweep`, :func:`hpsweep.read_results`: ``frame.attrs["sweep_toml"]``) grouped by ``"point"`` first get
    the control-variate estimates of each point's linear twin (docs/model.md §1.6) without a ``twins`` argument; a
    frame of one configuration (:func:`hpsweep.simulate`) its own twin's. ``twins=False``: the plain estimates."""
    import tomllib

    import pandas as pd

    from ..stats import summarize as summarize_rows
    from ..twin import point_twins
    from .spec import sweep_from_dict

    text = frame.attrs.get("sweep_toml")
    if twins is None and text and by and by[0] == "point" and len(frame):
        sweep = sweep_from_dict(tomllib.loads(text), frame.attrs.get("sweep", "<sweep>"))
        twins = point_twins([sweep.points[int(p)] for p in pd.unique(frame["point"])])
    return summarize_rows(frame, by, twins)


def compute_sweep(sweep: Sweep, out: str | Path | None = None, *, workers: int | None = None, executor: str = "local",
                  scheduler: str | None = None, force: bool = False, wait: bool = False,
                  on_start: Callable[[int, int], None] | None = None,
                  on_chunk: Callable[[int], None] | None = None,
                  on_compile: Callable[[], None] | None = None,
                  on_warning: Callable[[str], None] | None = None,
                  columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """Compute every missing chunk of ``sweep`` into ``out`` and return all its rows (column -> numpy array,
    sorted by point and seed; empty when nothing is finished). Imports no pandas.

    ``workers``: processes (None or 0: one per CPU core). ``on_start(total, already_done)`` (once, when the work
    starts) and ``on_chunk(trajectories)`` (after each part is written) report progress in trajectories,
    ``on_compile()`` that numba is compiling the kernels (a first run on this CPU: tens of seconds; called from a
    timer thread), ``on_warning(message)`` what the folder held that does not count. A re-run into the same folder
    computes only the chunks without a verified part; a different sweep there is refused unless ``force``;
    a folder another run is writing is refused unless ``wait``.
    ``columns`` limits the returned table (all columns by default).
    """
    def rows(store, scan, written):
        return store.read_columns(sweep, columns, scan=scan, written=written)

    return _computed(sweep, out, rows, keep=with_keys(columns) or True, workers=workers, executor=executor,
                     scheduler=scheduler, force=force, wait=wait, on_start=on_start, on_chunk=on_chunk,
                     on_compile=on_compile, on_warning=on_warning)


class SweepSummary(NamedTuple):
    """What :func:`compute_summaries` returns."""

    rows: list[dict]  # the summary row of every grid point (hpsweep.stats.GroupSummary), by point
    trajectories: int  # finished trajectories summarised
    twins: PointTwins  # {point: the linear twin's exact mean squares} of the points that have one (hpsweep.twin.point_twins)


def compute_summaries(sweep: Sweep, out: str | Path | None = None, *, control_variates: bool = True,
                      columns: list[str] | None = None, **options) -> SweepSummary:
    """:func:`compute_sweep` (its options), returning the summary row of every grid point instead of the rows
    (:class:`hpsweep.stats.PointSummaries`; with ``control_variates``, the linear twin's as in
    :func:`hpsweep.stats.summarize`): each part is read back from the folder (its checksums verified) and summarised in
    turn, so that memory does not grow with the number of trajectories. ``columns``: the metric columns to load (the
    swept ones and the keys always come)."""
    from ..stats import PointSummaries
    from .executors import parallel_point_twins

    from ..twin import PointTwins

    workers = resolve_workers(options.get("workers"), options.get("on_warning") or (lambda message: None))
    made = {}

    def twins(store):
        # Before the run, on workers for a grid of many points; the run's tasks take the twins' damping from them.
        made["twins"] = parallel_point_twins(sweep.points, workers, store.lock_fd) if control_variates else PointTwins()
        return made["twins"]

    def summaries(store, scan, written):
        summary = PointSummaries(sweep.swept_columns, made["twins"] if control_variates else None, seeds=sweep.seeds)
        wanted = None if columns is None else [*sweep.swept_columns, *columns]
        for part in store.iter_parts(sweep, wanted, scan=scan):
            summary.add(part)
        return SweepSummary(summary.rows(), summary.trajectories, made["twins"])

    return _computed(sweep, out, summaries, keep=False, before_run=twins, **options)


def _computed(sweep: Sweep, out, finish, *, keep, before_run=None, workers: int | None = None, executor: str = "local",
              scheduler: str | None = None, force: bool = False, wait: bool = False, on_start=None, on_chunk=None,
              on_compile=None, on_warning=None):
    """Run the missing chunks of ``sweep`` into ``out`` under the folder's lock, then ``finish(store, scan,
    written)`` (still under it). ``keep``: which columns of the new parts to hold in memory as ``written``
    (True: all, False: none, a list: those). ``before_run(store)``, once the folder is ready: the points' linear
    twins where the caller makes them (:func:`tasks_for`)."""
    out = Path(out) if out is not None else Path("results") / sweep.name
    warn = on_warning or (lambda message: None)
    workers = resolve_workers(workers, warn)
    if executor not in ("local", "dask"):
        raise SweepError(f"--executor = {executor!r}: must be 'local' or 'dask'")
    session = None
    if executor == "dask":
        from .dask_executor import DaskSession, check_dask

        check_dask()
        session = DaskSession(workers, scheduler, n_tasks=len(sweep.plan))
    store = ResultStore(out)
    try:
        with store.locked(wait=wait, force=force):
            for message in store.prepare(sweep, force=force):
                warn(message)
            scan = store.scan(sweep)
            for message in store.scan_warnings(scan):
                warn(message)
            done = scan.parts
            missing = sweep.trajectories - sum(sweep.plan.chunk(i).trajectories for i in done)

            def start() -> None:
                if on_start:
                    on_start(sweep.trajectories, sweep.trajectories - missing)

            tasks = tasks_for(sweep, skip=done, twins=before_run(store) if before_run else None)
            if session is not None:
                start()
                results = session.run(list(tasks))
            else:
                # no more processes than chunks to compute (a worker without a chunk costs a fork and its memory)
                results = run_local(tasks, min(workers, max(1, len(sweep.plan) - len(done))), lock_fd=store.lock_fd,
                                    on_start=start, on_compile=on_compile or say_compiling,
                                    warm=kernel_kinds(sweep.points))
            written = {}  # the new parts, kept in memory (the columns asked for) instead of read back
            for chunk_id, rows in results:
                path = store.write_part(chunk_id, rows, sweep)
                if keep is not False:
                    written[chunk_id] = rows if keep is True else {c: rows[c] for c in keep}
                else:
                    scan.parts[chunk_id] = path
                if on_chunk:
                    on_chunk(len(rows["point"]))
            return finish(store, scan, written)
    finally:
        if session is not None:
            session.close()
