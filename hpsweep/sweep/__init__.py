"""Orchestration: sweep files, chunk plans, executors and the Parquet results store.

``run_sweep`` is imported on first use: reading and validating a sweep file needs
neither the kernel nor pandas.
"""

from .spec import Sweep, SweepError, load_sweep

__all__ = ["Sweep", "SweepError", "load_sweep", "run_sweep"]


def __getattr__(name: str):
    if name == "run_sweep":
        from .runner import run_sweep

        return run_sweep
    raise AttributeError(f"module 'hpsweep.sweep' has no attribute {name!r}")
