"""Orchestration: sweep files, chunk plans, executors and the Parquet results store."""

from .runner import run_sweep
from .spec import Sweep, SweepError, load_sweep

__all__ = ["Sweep", "SweepError", "load_sweep", "run_sweep"]
