"""The user layer over the kernels: pack validated parameters, drive the batch, collect metrics.

``simulate(model, road, run)`` is the notebook entry point; :func:`run_batch`
is what the sweep engine calls for one chunk (several points, a range of seeds). Both dispatch through the
vehicle contract (:class:`hpsweep.kinds.VehicleKind`): :class:`QuarterCar` below and
:class:`hpsweep.vehicle.PitchPlaneKind` and :class:`hpsweep.full_vehicle.FullVehicleKind`, registered by model type in
:data:`KINDS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ._version import RESULTS_VERSION  # noqa: F401 (re-exported: hpsweep.engine.RESULTS_VERSION)
from .core import kernel
from .core.filters import comfort_filters  # noqa: F401 (re-exported: hpsweep.engine.comfort_filters)
from .core.noise import FIRST_STEP_NORMAL, trajectory_normals
from .errors import check_memory
from .kinds import VehicleKind, wheel_fields
from .metrics import QUARTER_CAR_METRICS, metric_columns, metric_of, reduce_accumulators
from .params import FullVehicle, Model, PitchPlane, Road, Run, check_enveloping, check_time_step
from .physics.road import road_update_coefficients
from .road_input import pack_tables, profile_offsets, uniform_of
from .physics.control import initial_scale
from .twin import twin_parameters
from .vehicle import PITCH_PLANE
from .full_vehicle import FULL, full_history, full_trace_units, run_each_on_its_kernel, uses_body

if TYPE_CHECKING:  # pandas is imported where a table is made, not at start-up
    import pandas as pd

STATUS_NAMES = kernel.STATUS_NAMES
BLOCK_STEPS = 8192  # steps per kernel call; a multiple of 4 keeps sub-blocks on noise-block boundaries


def pack_point(model: Model, road: Road, dt: float, shock_cutoff: float = 30.0,
               twin: tuple[float, float] | None = None) -> np.ndarray:
    """Unit-free parameter vector of one point for the kernel (slots: :data:`hpsweep.core.kernel.PARAMS`). ``twin``:
    the linear twin's ``(stiffness, damping)`` where already made (:func:`hpsweep.twin.twin_parameters`'s values)."""
    twin = twin_parameters(model, road) if twin is None else twin
    phi, q = road_update_coefficients(road.sigma, road.f0, dt)
    return kernel.PARAMS.new(
        inv_ms=1.0 / model.sprung_mass, **wheel_fields(model, dt, twin), phi=phi, q=q, sigma=road.sigma, speed=road.speed,
        # No deterministic road: both tables are the two zeros at the start of the tables array (pack_tables).
        prof_base=0.0, prof_n=2.0, obs_base=0.0, obs_n=2.0,
        filters=comfort_filters(dt, shock_cutoff).reshape(-1),
    )


COMPILING = "compiling the kernels for this CPU (the first run only; numba keeps them in its cache) ..."


def say_compiling() -> None:
    """The notice that numba is compiling (a first run on a CPU takes tens of seconds): one line on stderr, from the
    Python API as from the command line."""
    import sys

    sys.stderr.write(f"hpsweep: {COMPILING}\n")
    sys.stderr.flush()


def warm_up(model: Model | PitchPlane, road: Road, run: Run, on_slow: Callable[[], None] | None = None,
            slow_after: float = 1.0) -> None:
    """Compile the kernels a run of ``(model, road)`` calls, or load them from numba's cache, with a two-step run in
    this process: before worker processes fork, so that every worker inherits them and none compiles again.

    ``on_slow()`` is called (from a timer thread) when this takes longer than ``slow_after`` [s]: numba is
    compiling, which takes tens of seconds on the first run on a CPU; loading from its cache takes well under.
    """
    import threading

    timer = threading.Timer(slow_after, on_slow) if on_slow is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        run_batch([(model, road)], replace(run, duration=2 * run.dt, warmup=run.dt, seeds=1), 0, 1)
    finally:
        if timer is not None:
            timer.cancel()


def run_batch(points: Sequence[tuple[Model | PitchPlane, Road]], run: Run, first_seed: int, stop_seed: int,
              block_steps: int = BLOCK_STEPS, twins: Sequence[tuple | None] | None = None
              ) -> dict[str, np.ndarray]:
    """Simulate seeds ``first_seed .. stop_seed-1`` at every point; arrays shaped ``[P, S]``. ``twins``: each
    point's linear twin parameters where the caller has made them already (None: made here).

    The points are all of one vehicle kind (:func:`kind_of`), whose :meth:`~hpsweep.kinds.VehicleKind.run_batch`
    runs them (a vehicle's result has its extra columns, :func:`hpsweep.metrics.metric_columns`).

    Memory is independent of the duration: the kernel makes its own noise and the
    metrics are accumulated on the fly. Returns the metric columns (NaN where
    the status is not ok) and ``status`` (int8 codes of ``STATUS_NAMES``).
    """
    kind = kind_of(points[0][0])
    if any(type(m) is not kind.model_type for m, _ in points):
        raise ValueError("run_batch: the points of one batch must be of one vehicle kind")
    return kind.run_batch(points, run, first_seed, stop_seed, block_steps, twins)


class QuarterCar(VehicleKind):
    """The quarter car (docs/model.md §1, §4, §7): :class:`hpsweep.params.Model` on the kernels of
    :mod:`hpsweep.core.kernel` (float64 and float32, passive and controlled)."""

    name, model_type = "quarter_car", Model

    def run_batch(self, points, run, first_seed, stop_seed, block_steps=BLOCK_STEPS, twins=None):
        # a suspended seat or the thermal gas law: the body kernel's one wheel (docs/model.md §9, §11)
        twins = twins or [None] * len(points)
        return run_each_on_its_kernel(
            points, lambda at: self._run_own([points[i] for i in at], run, first_seed, stop_seed, block_steps,
                                             [twins[i] for i in at]), run, first_seed, stop_seed)

    def _run_own(self, points, run, first_seed, stop_seed, block_steps, twins):
        """The quarter car's kernels at ``points``."""
        params = np.stack([pack_point(m, r, run.dt, run.shock_cutoff, t) for (m, r), t in zip(points, twins, strict=True)])
        tables = pack_tables(params, points, run)
        n_points, n_seeds = len(points), stop_seed - first_seed
        n_groups, keys = kernel.seed_group_keys(run.seed, first_seed, stop_seed)
        z0 = np.empty((n_groups, 4 * kernel.LANES))
        for g in range(n_groups):
            kernel.fill_normals(keys[g * 2 * kernel.LANES:(g + 1) * 2 * kernel.LANES], 0, z0[g])
        work = kernel.new_work(n_points, n_groups)
        zr0 = params[:, kernel.P_SIGMA, None, None] * z0[None, :, :kernel.LANES]  # normal 0 of each stream
        work[:, :, kernel.W_ZR, :] = zr0
        # Normal 1 of each stream, as a uniform, places the trajectory on a measured profile (the same at every point).
        uniform = uniform_of(z0[:, kernel.LANES:2 * kernel.LANES])
        det0 = np.zeros(1)
        for p, (model, road) in enumerate(points):
            offsets = profile_offsets(road, run, uniform, tyre_radius=model.tyre_radius)
            work[p, :, kernel.W_OFFSET, :] = offsets
            if road.deterministic_input:
                for g in range(n_groups):
                    for l in range(kernel.LANES):
                        kernel.deterministic_road_series(tables, params[p], offsets[g, l], run.dt, det0)
                        work[p, g, kernel.W_DET, l] = det0[0]
        # Start at the static equilibrium over the initial road height (docs/model.md §1.5): z_s = z_u = z_r(0).
        work[:, :, kernel.W_ZS, :] = work[:, :, kernel.W_ZU, :] = work[:, :, kernel.W_ZR, :] + work[:, :, kernel.W_DET, :]
        work[:, :, kernel.W_SCALE, :] = np.array([initial_scale(m) for m, _ in points])[:, None, None]
        work[:, :, kernel.W_TWIN, :] = work[:, :, kernel.W_TWIN + 2, :] = work[:, :, kernel.W_ZS, :]  # the twin starts there too
        flat = work.reshape(-1)
        scratch = np.empty(2 * kernel.NORMALS_SCRATCH)
        accel = np.empty(2 * kernel.SUB_STEPS * kernel.LANES)  # the model's accelerations and its twin's
        dets = np.empty(2 * kernel.SUB_STEPS * kernel.LANES)
        single = (np.zeros(kernel.SCRATCH_F32, dtype=np.float32),) if run.precision == "float32" else ()
        # A batch with a controlled strut at any point runs the controlled kernel, its passive points included (the
        # neutral controller gives them the passive kernel's numbers); a passive batch never compiles it.
        controlled = any(m.controlled for m, _ in points)
        # ... and a batch without seal friction at any point the kernel without it (the same bits, faster)
        friction = any(m.frictional for m, _ in points)
        advance = {(False, False, True): kernel.advance_block, (False, True, True): kernel.advance_block_f32,
                   (True, False, True): kernel.advance_block_controlled,
                   (True, True, True): kernel.advance_block_f32_controlled,
                   (False, False, False): kernel.advance_block_no_friction,
                   (False, True, False): kernel.advance_block_f32_no_friction,
                   (True, False, False): kernel.advance_block_controlled_no_friction,
                   (True, True, False): kernel.advance_block_f32_controlled_no_friction}[controlled, bool(single),
                                                                                         friction]
        for step in range(0, run.n_steps, block_steps):
            steps = min(block_steps, run.n_steps - step)
            advance(flat, params, keys, step, steps, run.warmup_steps, run.dt, scratch, accel, run.comfort, tables, dets,
                    *single)
        rows = kernel.work_rows(work, n_seeds)
        if not controlled:  # the passive kernel does not sum the valve scale: it is 1 at every step
            rows[kernel.W_SCALE_SUM] = run.n_steps - run.warmup_steps
        accumulators = {m.name: rows[m.row] for m in QUARTER_CAR_METRICS}
        out = reduce_accumulators(accumulators, run.n_steps - run.warmup_steps, run.dt, run.comfort)
        status = rows[kernel.W_STATUS].astype(np.int8)
        failed = status != kernel.OK
        for v in out.values():
            v[failed] = np.nan
        out["status"] = status
        return out

    def history(self, model, road, run, seed):
        return full_history(model, road, run, seed) if uses_body(model) else _quarter_car_history(model, road, run, seed)

    def trace_units(self):
        return {"t": "s", **kernel.TRACE_CHANNELS, **full_trace_units(("a1",))}  # (with a seat: the body's histories)


QUARTER_CAR = QuarterCar()
KINDS: dict[type, VehicleKind] = {Model: QUARTER_CAR, PitchPlane: PITCH_PLANE, FullVehicle: FULL}
"""The vehicle kinds, by the type of their validated parameters."""


def kind_of(model) -> VehicleKind:
    """The vehicle kind of a validated model (:data:`KINDS`)."""
    try:
        return KINDS[type(model)]
    except KeyError:
        raise TypeError(f"{type(model).__name__} is no vehicle kind (one of {', '.join(k.__name__ for k in KINDS)})") from None


def batch_columns(result: dict[str, np.ndarray], first_seed: int, point_index: Sequence[int] | None = None
                  ) -> dict[str, np.ndarray]:
    """Flatten a :func:`run_batch` result into columns of one row per trajectory (numpy; ``status`` as names)."""
    n_points, n_seeds = result["status"].shape
    points = np.arange(n_points) if point_index is None else np.asarray(point_index)
    columns = {
        "point": np.repeat(points, n_seeds).astype(np.int64),
        "seed": np.tile(np.arange(first_seed, first_seed + n_seeds), n_points).astype(np.int64),
    }
    suffixes = tuple(name.removeprefix("sws_rms_") for name in result if name.startswith("sws_rms_a"))
    # a vehicle's per-axle columns (a1, a2, ...), or the whole vehicle's per-wheel ones (a1l, a1r, ...)
    wheels = (suffixes if suffixes[0].endswith(("l", "r")) else len(suffixes)) if suffixes else None
    for name in metric_columns(wheels, "seat_travel_rms" in result):
        columns[name] = result[name].reshape(-1)
    columns["status"] = _STATUS_ARRAY[result["status"].reshape(-1)]
    return columns


_STATUS_ARRAY = np.array(STATUS_NAMES, dtype=object)


def batch_frame(result: dict[str, np.ndarray], first_seed: int, point_index: Sequence[int] | None = None) -> pd.DataFrame:
    """:func:`batch_columns` as a DataFrame, ``status`` categorical."""
    import pandas as pd

    frame = pd.DataFrame(batch_columns(result, first_seed, point_index))
    frame["status"] = pd.Categorical.from_codes(result["status"].reshape(-1).astype(np.int64), categories=list(STATUS_NAMES))
    return frame


def simulate(model: Model | None = None, road: Road | None = None, run: Run | None = None,
             seeds: range | None = None) -> pd.DataFrame:
    """Monte Carlo ride metrics of one configuration, one row per trajectory.

    Parameters
    ----------
    model, road, run : validated parameters (defaults: the paper's configuration); ``model`` may be a
        :class:`hpsweep.params.PitchPlane`, whose rows are taken at the driver's seat with per-axle columns
    seeds : trajectory indices (default ``range(run.seeds)``); results for a
        given index are bit-identical however the indices are grouped

    Returns
    -------
    DataFrame with ``seed``, the metric columns of :mod:`hpsweep.metrics` (SI units,
    NaN unless ``status == "ok"``) and ``status``; ``frame.attrs["units"]`` gives each metric's unit.
    """
    model, road, run = model or Model(), road or Road(), run or Run()
    check_time_step(model, run.dt, shock_cutoff=run.shock_cutoff)
    check_enveloping(model, road)
    seeds = range(run.seeds) if seeds is None else seeds
    if seeds.step != 1:
        raise ValueError("seeds must be a contiguous range")
    warm_up(model, road, run, on_slow=say_compiling)  # a first call on this CPU compiles: say so, as the CLI does
    result = run_batch([(model, road)], run, seeds.start, seeds.stop)
    frame = batch_frame(result, seeds.start).drop(columns="point")
    frame.attrs["units"] = {c: metric_of(c).unit for c in frame.columns if metric_of(c) is not None}
    from .twin import twin_of

    twin = twin_of(model, road, run)  # its exact mean squares: summarize()'s control variates, as the CLI's
    frame.attrs["twin"] = dict(twin.mean_squares) if twin is not None else None
    return frame


def equilibrium_state(road_height: float) -> np.ndarray:
    """``(z_s, ż_s, z_u, ż_u)`` at rest in static equilibrium over the road height [m] (docs/model.md §1.5)."""
    return np.array([road_height, 0.0, road_height, 0.0])


def simulate_history(model: Model | PitchPlane | None = None, road: Road | None = None, run: Run | None = None,
                     seed: int = 0) -> tuple[pd.DataFrame, str]:
    """Full time histories of trajectory ``seed`` (same road as in :func:`simulate`), and its status name.

    For the quarter car a DataFrame indexed by time ``t`` [s] with the columns of
    ``TRACE_CHANNELS`` (z_s, z_u, z_r, x [m]; v [m/s]; a_s, a_u [m/s²];
    spring_force, damper_force [N]; tyre_force [N], the tyre force on the wheel
    minus its static value; v_s, v_u [m/s]; valve_scale [-], actuator_force [N]); for a vehicle
    :func:`hpsweep.vehicle.vehicle_history`'s. ``kind_of(model).trace_units()`` gives every column's unit.
    """
    model, road, run = model or Model(), road or Road(), run or Run()
    kind = kind_of(model)
    # every channel as float64 twice (the kernel's rows, the table), the road's series beside them
    check_memory("run.duration", run.duration, (run.n_steps + 1) * 8.0 * (2 * len(kind.trace_units()) + 4),
                 "one trajectory's time histories")
    return kind.history(model, road, run, seed)


def _quarter_car_history(model: Model, road: Road, run: Run, seed: int) -> tuple[pd.DataFrame, str]:
    import pandas as pd

    check_time_step(model, run.dt, shock_cutoff=run.shock_cutoff)
    check_enveloping(model, road)
    prm = pack_point(model, road, run.dt, run.shock_cutoff)
    tables = pack_tables(prm[None, :], [(model, road)], run)
    z = np.empty(run.n_steps + 1)
    first = trajectory_normals(run.seed, seed, 2)
    z[0] = prm[kernel.P_SIGMA] * first[0]
    xi = trajectory_normals(run.seed, seed, run.n_steps, start=FIRST_STEP_NORMAL)
    kernel.road_recursion(z, xi, prm[kernel.P_PHI], prm[kernel.P_Q])
    if road.deterministic_input:
        offset = float(profile_offsets(road, run, uniform_of(np.array([first[1]])), tyre_radius=model.tyre_radius)[0])
        det = np.empty(run.n_steps + 1)
        kernel.deterministic_road_series(tables, prm, offset, run.dt, det)
        z = z + det
    out = np.empty((run.n_steps + 1, kernel.N_TRACE))
    code = kernel.trace(equilibrium_state(z[0]), z, 0.5 * (z[:-1] + z[1:]), prm, run.dt, out)
    frame = pd.DataFrame(out, columns=list(kernel.TRACE_CHANNELS))
    frame.index = pd.Index(np.arange(run.n_steps + 1) * run.dt, name="t")
    return frame, STATUS_NAMES[code]

