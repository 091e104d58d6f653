"""hpsweep: Monte Carlo parameter sweeps of a quarter car with a hydropneumatic spring.

Notebook use::

    from hpsweep import Model, Road, Run, simulate
    df = simulate(Model(charge_pressure=5e6), Road(iso_class="D"), Run(seeds=64))

The names below are imported on first use (PEP 562), so ``import hpsweep`` and the
command line start without loading numba, pandas or pyarrow before they are needed.
"""

from ._version import __version__

_LAZY = {
    "simulate": "engine", "simulate_history": "engine",
    "METRICS": "metrics",
    "Model": "params", "Road": "params", "Run": "params", "ParameterError": "errors",
    "read_results": "sweep.store",
}

__all__ = ["METRICS", "Model", "ParameterError", "Road", "Run", "read_results", "simulate", "simulate_history",
           "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hpsweep' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
