"""Orchestration: sweep files, chunk plans, executors and the Parquet results store.

``run_sweep``, ``compute_sweep`` and ``compute_summaries`` are imported on first use: reading and validating a
sweep file needs neither the kernel nor pandas.
"""

from .spec import Sweep, SweepError, load_sweep, make_sweep, sweep_from_dict

__all__ = ["Sweep", "SweepError", "compute_summaries", "compute_sweep", "load_sweep", "make_sweep", "run_sweep", "sweep_from_dict"]


def __getattr__(name: str):
    if name in ("run_sweep", "compute_sweep", "compute_summaries"):
        from . import runner

        return getattr(runner, name)
    raise AttributeError(f"module 'hpsweep.sweep' has no attribute {name!r}")
