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


class DaskSession:
    """A connected client (and, without a scheduler address, its LocalCluster).

    Connecting happens before the results folder is touched, so an unreachable
    scheduler is reported as bad input with nothing written.
    """

    def __init__(self, workers: int, scheduler: str | None):
        from dask.distributed import Client, LocalCluster

        self.cluster = None
        if scheduler is None:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as e:
                raise SweepError(f"--scheduler {scheduler}: cannot connect ({e})") from None

    def run(self, tasks: list[Task]) -> Iterator[tuple[str, pd.DataFrame]]:
        from dask.distributed import as_completed

        try:
            # pure=False: each submission is computed; retries cover workers that die mid-task.
            futures = [self.client.submit(compute_chunk, t, pure=False, retries=3) for t in tasks]
            for future in as_completed(futures):
                yield future.result()
                future.release()
        finally:
            self.close()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
