"""The vehicle contract: what a vehicle kind implements, and the wheel that every kind packs the same way.

As ``scipy.integrate.solve_ivp`` is a thin front over one ``OdeSolver`` contract, :mod:`hpsweep.engine` is a thin
front over :class:`VehicleKind`: the quarter car (:class:`hpsweep.engine.QuarterCar`) and the pitch-plane vehicle
(:class:`hpsweep.vehicle.PitchPlaneKind`) are its two implementations, and ``engine.kind_of(model)`` picks one by
the type of the validated model (:data:`hpsweep.engine.KINDS`). A new vehicle kind is one more implementation:

- ``model_type``: its validated parameter dataclass (:mod:`hpsweep.params`);
- :meth:`run_batch`: simulate seeds at points, per-trajectory metric arrays ``[P, S]`` and ``status``
  (its kernel call, the initial state, how its lanes reduce to the registry's columns);
- :meth:`history`: one trajectory's time histories, and :meth:`trace_units` for their columns;
- :meth:`n_axles` and :meth:`wheelbase`, which the sweep's columns (:func:`hpsweep.metrics.metric_columns`) and the
  profile's length follow from;
- its linear twin is :func:`hpsweep.twin.twin_of`'s (the twin's exact values are below this layer).

The strut, tyre and controller of each wheel are packed by :func:`wheel_fields`, one function for every kind:
the slot names are the same in the quarter car's parameter layout and in an axle's block
(:mod:`hpsweep.core.layout`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .coefficients import NEUTRAL_CONTROL, TyreCoefficients
from .core.kernel import seed_group_keys
from .physics.control import control_coefficients
from .physics.strut import strut_coefficients

if TYPE_CHECKING:
    import pandas as pd

    from .params import Road, Run


def wheel_fields(model, dt: float, twin: tuple[float, float]) -> dict:
    """The slots of one wheel (strut, tyre, controller, the metrics' thresholds and the twin's strut) of a
    :class:`hpsweep.params.Model` at step ``dt`` [s], by slot name: what the quarter car's parameter vector and a
    vehicle's axle block share. ``twin``: the linear twin's ``(stiffness [N/m], damping [N s/m])``."""
    physical = model.strut == "physical"
    return dict(
        inv_mu=1.0 / model.unsprung_mass, kt=model.tyre_stiffness, tyre=model.tyre_law(physical),
        inv_tyre=1.0 / model.tyre_static_load, strut=strut_coefficients(model),
        control=control_coefficients(model, dt), twin_k=twin[0], twin_c=twin[1], stroke=model.stroke_limit,
        lift=model.static_tyre_deflection, top=model.top_out_deflection,
        stop_c=model.bump_stop_position if physical else math.inf,
        stop_r=model.rebound_stop_position if physical else math.inf,
    )


def delayed_batch(delays, run, first_seed: int, stop_seed: int, record) -> tuple[int, int, int, int, "np.ndarray"]:
    """What a vehicle batch whose rear wheels read the front road ``delays`` [steps] later needs:
    ``(n_pre, n_hist, n_seeds, n_groups, keys)``, the road's history before t = 0 in steps, its ring buffer's length,
    the seeds, lane groups and noise keys (:func:`hpsweep.core.kernel.seed_group_keys`). ``record`` (a history's
    callback) needs a single lane group."""
    n_pre = int(math.ceil(max(delays))) + 2
    n_groups, keys = seed_group_keys(run.seed, first_seed, stop_seed)
    if record is not None and n_groups != 1:
        raise ValueError("record needs at most one lane group (16 seeds)")
    return n_pre, n_pre + 2, stop_seed - first_seed, n_groups, keys


IDLE_WHEEL = dict(inv_mu=1.0, stroke=1.0, lift=math.inf, stop_c=math.inf, stop_r=math.inf, top=-math.inf,
                  tyre=TyreCoefficients(floor=-math.inf, d_rim=-math.inf, k_rim=0.0), control=NEUTRAL_CONTROL)
"""The slots of an unused axle of a fixed-width axle block: no forces, so it stays at rest."""


class VehicleKind(ABC):
    """One kind of vehicle: the contract :mod:`hpsweep.engine` dispatches through (module docstring)."""

    name: ClassVar[str]  # the sweep file's model.vehicle
    model_type: ClassVar[type]  # its validated parameters

    @abstractmethod
    def run_batch(self, points: Sequence[tuple[object, Road]], run: Run, first_seed: int, stop_seed: int,
                  block_steps: int, twins: Sequence[tuple | None] | None = None) -> dict[str, np.ndarray]:
        """Seeds ``first_seed .. stop_seed-1`` at every point: the metric columns ``[P, S]`` (NaN where the status is
        not ok) and ``status`` (int8 codes of :data:`hpsweep.core.kernel.STATUS_NAMES`). ``twins``: each point's twin
        parameters where the caller has made them already (None: made here)."""

    @abstractmethod
    def history(self, model, road: Road, run: Run, seed: int) -> tuple[pd.DataFrame, str]:
        """The time histories of trajectory ``seed`` (indexed by ``t`` [s]) and its status name."""

    @abstractmethod
    def trace_units(self) -> dict[str, str]:
        """The unit of every column :meth:`history` may give."""

    def n_axles(self, model) -> int | None:
        """Axles with their own columns (``sws_rms_a1``, ...), None where the kind has one wheel."""
        return None

    def wheels(self, model) -> int | tuple[str, ...] | None:
        """What the metric columns follow from (:func:`hpsweep.metrics.metric_columns`): None for the quarter car, the
        axle count of a pitch plane, the wheel labels of the whole vehicle."""
        return self.n_axles(model)

    def columns(self, model) -> tuple[str, ...]:
        """The metric columns of its rows (:func:`hpsweep.metrics.metric_columns`): the sweep's Parquet layout."""
        from .metrics import metric_columns

        return metric_columns(self.wheels(model), getattr(model, "seat_mass", None) is not None)

    def wheelbase(self, model) -> float:
        """Front to rear axle [m]: what a measured profile must hold beyond the front wheel's path."""
        return 0.0
