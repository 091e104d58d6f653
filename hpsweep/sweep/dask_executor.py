"""Dask executor: chunks become tasks on a ``dask.distributed`` cluster.

Workers only compute; each returns its chunk's small table to the client, which
writes the Parquet parts exactly as the local executor does, so the cluster
needs no shared filesystem. A worker that dies loses only its running tasks,
which the scheduler re-runs elsewhere; a chunk's result does not depend on
where it ran, and a part is written once per chunk id, so the result set is
complete and duplicate-free.
"""

from __future__ import annotations

from collections.abc import Iterator

import pandas as pd

from .executors import Task, compute_chunk
from .spec import SweepError

INSTALL_HINT = "pip install 'hpsweep[dask]'"


def check_dask() -> None:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise SweepError(f"--executor dask needs dask.distributed, which is not installed; install it with: {INSTALL_HINT}") from None


def run_dask(tasks: list[Task], workers: int, scheduler: str | None) -> Iterator[tuple[str, pd.DataFrame]]:
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise SweepError(f"--scheduler {scheduler}: cannot connect ({e})") from None
    try:
        # key = chunk id: a chunk is computed once per cluster even if submitted twice.
        futures = [client.submit(compute_chunk, t, key=f"hpsweep-{t.chunk_id}-{id(tasks)}", retries=3) for t in tasks]
        for future in as_completed(futures):
            yield future.result()
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
