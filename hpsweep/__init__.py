"""hpsweep: Monte Carlo parameter sweeps of a quarter car with a hydropneumatic spring.

Notebook use::

    from hpsweep import Model, Road, Run, simulate, make_sweep, run_sweep, summarize
    df = simulate(Model(charge_pressure=5e6), Road(iso_class="D"), Run(seeds=64))
    sweep = make_sweep("p", model={"charge_pressure": "5 MPa"}, grid={"road.speed": ["30 km/h", "50 km/h"]})
    rows = run_sweep(sweep, "results/p")            # one row per trajectory, units in rows.attrs["units"]

The names below are imported on first use (PEP 562), so ``import hpsweep`` and the
command line start without loading numba, pandas or pyarrow before they are needed.
"""

from ._version import __version__

_LAZY = {
    "simulate": "engine", "simulate_history": "engine",
    "METRICS": "metrics",
    "Model": "params", "Road": "params", "Run": "params", "ParameterError": "errors",
    "read_results": "sweep.store",
    "load_sweep": "sweep", "make_sweep": "sweep", "sweep_from_dict": "sweep", "run_sweep": "sweep",
    "summarize": "sweep.runner", "limit_speed": "limit", "Criterion": "limit", "PitchPlane": "params", "FullVehicle": "params",
}

__all__ = ["Criterion", "FullVehicle", "METRICS", "Model", "ParameterError", "PitchPlane", "Road", "Run", "limit_speed", "load_sweep",
           "make_sweep", "read_results", "run_sweep", "simulate", "simulate_history", "summarize", "sweep_from_dict",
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
