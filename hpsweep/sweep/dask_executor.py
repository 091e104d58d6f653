"""Dask executor: chunks become tasks on a ``dask.distributed`` cluster.

Workers only compute; each returns its chunk's small table to the client, which
writes the Parquet parts exactly as the local executor does, so the cluster
needs no shared filesystem. A worker that dies loses only its running tasks,
which the scheduler re-runs elsewhere; a chunk's result does not depend on
where it ran, and a part is written once per chunk id, so the result set is
complete and duplicate-free.

Connecting is checked before anything is written: the address must parse as
``tcp://HOST:PORT``, a TCP connection must open within 5 s, and the Dask
handshake must complete within :data:`CONNECT_TIMEOUT` seconds (checked from a
helper thread, since a server that accepts the connection but never speaks the
Dask protocol can make the client wait far past its own timeout).
"""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import threading
from collections.abc import Iterator
from urllib.parse import urlsplit

from .executors import Task, chunk_columns, compute_chunk_result
from .spec import SweepError

INSTALL_HINT = "pip install 'hpsweep[dask]'"
CONNECT_TIMEOUT = 10.0  # [s] Dask handshake
TCP_TIMEOUT = 5.0  # [s] plain TCP connect


def check_dask() -> None:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise SweepError(f"--executor dask needs dask.distributed, which is not installed; install it with: {INSTALL_HINT}") from None


def parse_address(address: str) -> tuple[str, int]:
    """``(host, port)`` of ``tcp://HOST:PORT`` (or ``HOST:PORT``); SweepError when malformed."""
    text = address if "://" in address else f"tcp://{address}"
    try:
        parts = urlsplit(text)
        scheme, host, port = parts.scheme, parts.hostname, parts.port
    except ValueError:  # e.g. a port that is not a number
        scheme = host = port = None
    if not host or scheme != "tcp":
        raise SweepError(f"--scheduler = {address!r}: must be a Dask scheduler address tcp://HOST:PORT")
    if port is None or not 0 < port < 65536:
        raise SweepError(f"--scheduler = {address!r}: needs a port, tcp://HOST:PORT (Dask's default is 8786)")
    return host, port


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _quiet_distributed() -> None:
    # distributed logs connection retries and shutdown chatter as tracebacks at WARNING/ERROR level;
    # the CLI reports what matters itself.
    for name in ("distributed", "distributed.comm", "distributed.client", "distributed.worker", "distributed.nanny",
                 "distributed.scheduler", "distributed.core", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


class DaskSession:
    """A connected client (and, without a scheduler address, its LocalCluster).

    Connecting happens before the results folder is touched, so an unreachable
    scheduler is reported as bad input with nothing written. With a LocalCluster,
    the number of workers is capped at the number of tasks.
    """

    def __init__(self, workers: int, scheduler: str | None, n_tasks: int | None = None):
        from dask.distributed import Client, LocalCluster

        _quiet_distributed()
        self.cluster = None
        self.client = None
        if scheduler is None:
            n = max(1, min(workers, n_tasks)) if n_tasks else workers
            # Worker processes inherit an ignored SIGINT (POSIX keeps SIG_IGN across exec, and Python then
            # leaves it so): a terminal's Ctrl-C reaches the whole process group, and the client, not each
            # worker, decides what happens (it closes the cluster).
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
            try:
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                            silence_logs=logging.CRITICAL)
            finally:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            self.client = Client(self.cluster)
            return
        host, port = parse_address(scheduler)
        try:
            with socket.create_connection((host, port), timeout=TCP_TIMEOUT):
                pass
        except OSError as e:
            raise SweepError(f"--scheduler {scheduler}: cannot connect ({e.strerror or e}); is a Dask scheduler "
                             "running there?") from None
        result: dict = {}

        def connect():
            try:
                result["client"] = Client(scheduler, timeout=f"{CONNECT_TIMEOUT:g}s")
            except BaseException as e:  # noqa: BLE001 - reported below
                result["error"] = e

        thread = threading.Thread(target=connect, daemon=True)
        thread.start()
        thread.join(CONNECT_TIMEOUT + 3.0)
        if "client" in result:
            self.client = result["client"]
            return
        error = result.get("error")
        what = f"{type(error).__name__}: {error}" if error else f"no Dask handshake within {CONNECT_TIMEOUT:g} s"
        raise SweepError(f"--scheduler {scheduler}: not a Dask scheduler, or not answering ({what})")

    def run(self, tasks: list[Task]) -> Iterator[tuple[str, dict]]:
        from dask.distributed import as_completed

        # pure=False: each submission is computed; retries cover workers that die mid-task.
        futures = [self.client.submit(compute_chunk_result, t, pure=False, retries=3) for t in tasks]
        task_of = {future.key: t for future, t in zip(futures, tasks)}
        try:
            for future in as_completed(futures):
                chunk_id, result = future.result()
                yield chunk_id, chunk_columns(task_of[future.key], result)
                future.release()
        finally:
            for future in futures:
                with contextlib.suppress(Exception):
                    future.cancel()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close(timeout=5)
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close(timeout=5)
        self.client = self.cluster = None
