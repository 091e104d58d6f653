"""hpsweep: Monte Carlo parameter sweeps of a quarter car with a hydropneumatic spring.

Notebook use::

    from hpsweep import Model, Road, Run, simulate
    df = simulate(Model(charge_pressure=5e6), Road(iso_class="D"), Run(seeds=64))
"""

from ._version import __version__
from .engine import simulate, simulate_history
from .metrics import METRICS
from .params import Model, ParameterError, Road, Run

__all__ = ["METRICS", "Model", "ParameterError", "Road", "Run", "simulate", "simulate_history", "__version__"]
