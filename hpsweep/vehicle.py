"""The bounce-and-pitch vehicle of docs/model.md §5: pack a :class:`hpsweep.params.PitchPlane`, drive its kernel, reduce.

Each axle's strut and wheel is a :class:`hpsweep.params.Model` whose ``sprung_mass`` is the axle's
static load over g, so ``p0,i = W_i / A1`` and ``H0,i = H_c p_c / p0,i`` follow from the quarter car's
own laws. :class:`PitchPlaneKind` is the vehicle contract's implementation (:mod:`hpsweep.kinds`), through which
:func:`hpsweep.engine.run_batch` runs pitch-plane points, so sweeps, the store and ``limit-speed`` treat the vehicle
like the quarter car.
"""

from __future__ import annotations


import numpy as np

from .core import pitch_kernel as pk
from .core.filters import comfort_filters
from .core.kernel import STATUS_NAMES
from .core.noise import LANES
from .kinds import IDLE_WHEEL, VehicleKind, delayed_batch, wheel_fields
from .metrics import METRICS, metric_columns, reduce_accumulators
from .params import (ParameterError, PitchPlane, Road, Run, check_enveloping, check_time_step,  # noqa: F401
                     default_axle_loads, tyre_radius_of)
from .physics.road import road_update_coefficients
from .road_input import pack_tables, profile_offsets, uniform_of
from .physics.control import initial_scale
from .twin import vehicle_twin_parameters
from .full_vehicle import full_history, full_trace_units, ring_at, run_body_batch, run_each_on_its_kernel, uses_body  # noqa: F401


def equilibrium_pose(vehicle: PitchPlane, road_heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heave and pitch [m, rad] of the body closest (least squares) to rest on ``road_heights`` [axles, lanes]."""
    x = np.asarray(vehicle.axle_positions)
    a = np.vstack([np.ones_like(x), x]).T  # z + x_i th = z_r,i
    sol, *_ = np.linalg.lstsq(a, road_heights, rcond=None)
    return sol[0], sol[1]


def delay_steps(vehicle: PitchPlane, road: Road, run: Run) -> np.ndarray:
    """Each axle's road delay behind the front axle in steps, ``tau_i / dt`` (docs/model.md §5)."""
    return vehicle.delays(road.speed) / run.dt


def pack_vehicle(vehicle: PitchPlane, road: Road, run: Run) -> np.ndarray:
    """Unit-free parameter vector of one vehicle point (slots: :data:`hpsweep.core.pitch_kernel.PITCH_PARAMS`)."""
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    twin_k, twin_c = vehicle_twin_parameters(vehicle, road)
    delays = delay_steps(vehicle, road, run)
    axles = vehicle.axles
    blocks = [pk.AXLE.new(x=vehicle.axle_positions[a], delay=delays[a],
                          **wheel_fields(axles[a], run.dt, (twin_k[a], twin_c[a]))) if a < len(axles)
              else pk.AXLE.new(**IDLE_WHEEL)  # an unused axle: no forces, so it stays at rest
              for a in range(pk.MAX_AXLES)]
    return pk.PITCH_PARAMS.new(inv_m=1.0 / vehicle.body_mass, inv_i=1.0 / vehicle.pitch_inertia,
                               driver=vehicle.driver_position, phi=phi, q=q, sigma=road.sigma, speed=road.speed,
                               axles=np.concatenate(blocks), filters=comfort_filters(run.dt, run.shock_cutoff).reshape(-1))


def run_vehicle(vehicle: PitchPlane, road: Road, run: Run, first_seed: int, stop_seed: int,
                zero_delays: bool = False, record=None, block: int = 8192) -> dict[str, np.ndarray]:
    """Simulate seeds ``first_seed .. stop_seed-1``: per-trajectory metric arrays and status.

    ``zero_delays`` (a test hook) gives every axle the front axle's road. ``record(step, accel, work, ring)``,
    if given, is called after each kernel call of ``block`` steps from ``step`` on, with the
    driver-seat acceleration [m/s²] ``accel[steps, lanes]``, the state ``work[N_PITCH_WORK, lanes]``
    and the front road's ring buffer ``ring[n_hist, lanes]`` at its end (lanes = seeds in order, padded
    to 16; only for runs of one lane group). Results do not depend on ``block``.
    """
    if uses_body(vehicle):
        raise ValueError("run_vehicle: a pitch plane with model.seat_mass or the thermal gas law runs on the body kernel "
                         "(hpsweep.full_vehicle.run_full; hpsweep.engine.run_batch dispatches it)")
    if run.precision != "float64":
        raise ParameterError("run.precision", run.precision, "the pitch-plane vehicle integrates in float64 only")
    check_time_step(vehicle, run.dt)
    check_enveloping(vehicle, road)
    prm = pack_vehicle(vehicle, road, run)
    tables = pack_tables(prm[None, :], [(vehicle, road)], run, pk.PITCH_PARAMS)
    span = vehicle.axle_positions[0] - vehicle.axle_positions[-1]
    axles = vehicle.axles
    n_axles = len(axles)
    if zero_delays:
        for a in range(pk.MAX_AXLES):
            prm[pk.Q_AXLE + a * pk.AXLE_SIZE + pk.A_DELAY] = 0.0
    delays = np.array([prm[pk.Q_AXLE + a * pk.AXLE_SIZE + pk.A_DELAY] for a in range(n_axles)])
    n_pre, n_hist, n_seeds, n_groups, keys = delayed_batch(delays, run, first_seed, stop_seed, record)
    work = np.zeros((1, n_groups, pk.N_PITCH_WORK, LANES))
    hist = np.zeros((1, n_groups, n_hist, LANES))
    phi, q, sigma = prm[pk.Q_PHI], prm[pk.Q_Q], prm[pk.Q_SIGMA]
    pre_blocks = -(-n_pre // 4)
    forces = np.empty(n_axles * LANES)
    for g in range(n_groups):
        gk = keys[g * 2 * LANES:(g + 1) * 2 * LANES]
        z0 = np.empty(4 * LANES)
        pk.fill_normals(gk, 0, z0)
        front = sigma * z0[:LANES]
        # The front road before t = 0, backwards from z_r(0): the stationary OU process is time-reversible.
        pre = np.empty(4 * pre_blocks * LANES)
        pk.fill_normals(gk, pk.PRE_ROAD_BLOCK, pre)
        pre = pre.reshape(-1, LANES)
        z = front.copy()
        hist[0, g, 0] = z
        for j in range(1, n_pre + 1):
            z = phi * z + q * pre[j - 1]
            hist[0, g, (-j) % n_hist] = z
        work[0, g, pk.R_ZR] = front
        if road.deterministic_input:  # docs/model.md §6 under the front axle; its rear axle starts at the profile offset
            offsets = profile_offsets(road, run, uniform_of(z0[LANES:2 * LANES]), span, tyre_radius_of(vehicle)) + span
            work[0, g, pk.R_OFFSET] = offsets
            pk.add_front_road_history(hist[0, g].reshape(-1), tables, prm, offsets, run.dt, n_pre, n_hist)
        # Equilibrium over the initial road heights (docs/model.md §5): wheels on their roads, body fitted to them.
        under = np.empty((n_axles, LANES))
        for a in range(n_axles):
            under[a] = ring_at(hist[0, g], -delays[a])
            work[0, g, pk.R_ZU + 2 * a] = under[a]
        zb, th = equilibrium_pose(vehicle, under)
        work[0, g, pk.R_Z], work[0, g, pk.R_TH] = zb, th
        # FSAL forces at the start.
        deflection = np.empty((n_axles, LANES))
        for a in range(n_axles):
            deflection[a] = under[a] - (zb + vehicle.axle_positions[a] * th)
        pk.start_strut_forces(prm, deflection.reshape(-1), forces)
        work[0, g, pk.R_F:pk.R_F + n_axles] = forces.reshape(n_axles, LANES)
        # The linear twin starts there too (docs/model.md §1.6).
        work[0, g, pk.R_TWIN], work[0, g, pk.R_TWIN + 2] = zb, th
        work[0, g, pk.R_TWIN + 4:pk.R_TWIN + 4 + 2 * n_axles:2] = under
        work[0, g, pk.R_SCALE:pk.R_SCALE + pk.MAX_AXLES] = 1.0
        work[0, g, pk.R_SCALE:pk.R_SCALE + n_axles] = np.array([initial_scale(m) for m in axles])[:, None]
    flat, hflat = work.reshape(-1), hist.reshape(-1)
    normals = np.empty(4 * (block // 4 + 2) * LANES)
    accel = np.empty(2 * block * LANES)  # the model's and the twin's seat accelerations, interleaved
    # the kernel without seal friction where no axle has it (the same bits, faster), as the quarter car's
    friction = vehicle.frictional
    advance = {(False, True): pk.advance_pitch_block, (True, True): pk.advance_pitch_block_controlled,
               (False, False): pk.advance_pitch_block_no_friction,
               (True, False): pk.advance_pitch_block_controlled_no_friction}[vehicle.controlled, friction]
    for step in range(0, run.n_steps, block):
        steps = min(block, run.n_steps - step)
        advance(flat, hflat, prm[None, :], keys, step, steps, run.warmup_steps, run.dt, n_hist, normals, accel,
                run.comfort, tables)
        if record is not None:
            record(step, accel[:2 * steps * LANES].reshape(steps, 2, LANES)[:, 0], work[0, 0], hist[0, 0])
    rows = work.transpose(2, 0, 1, 3).reshape(pk.N_PITCH_WORK, n_groups * LANES)[:, :n_seeds]
    if not vehicle.controlled:  # the passive kernel does not sum the valve scales: they are 1 at every step
        rows[pk.R_SCALE_SUM:pk.R_SCALE_SUM + pk.MAX_AXLES] = run.n_steps - run.warmup_steps
    return reduce_vehicle_rows(rows, n_axles, run)


def reduce_vehicle_rows(rows: np.ndarray, n_axles: int, run: Run) -> dict[str, np.ndarray]:
    """Metric columns from the pitch kernel's rows, with the registry's reductions (:mod:`hpsweep.metrics`).

    Per-axle metrics get one column per axle and, unsuffixed, the worst axle (the largest value), or the sum or mean
    over the axles (the registry's ``axles``).
    """
    accumulators = {}
    for m in METRICS:
        if m.pitch_row is None:  # the quarter car's only
            continue
        if m.per_axle:
            accumulators.update({f"{m.name}_a{a + 1}": rows[m.pitch_row + a] for a in range(n_axles)})
        else:
            accumulators[m.name] = rows[m.pitch_row]
    out = reduce_accumulators(accumulators, run.n_steps - run.warmup_steps, run.dt, run.comfort)
    for m in METRICS:
        if m.per_axle:
            per_axle = [out[f"{m.name}_a{a + 1}"] for a in range(n_axles)]
            out[m.name] = {"max": np.max, "sum": np.sum, "mean": np.mean}[m.axles](per_axle, axis=0)
    out = {name: out[name] for name in metric_columns(n_axles)}  # the Parquet column order
    status = rows[pk.R_STATUS].astype(np.int8)
    for v in out.values():
        v[status != pk.OK] = np.nan
    out["status"] = status
    return out


def run_vehicle_batch(points, run: Run, first_seed: int, stop_seed: int) -> dict[str, np.ndarray]:
    """:func:`run_vehicle` at each ``(vehicle, road)`` point, stacked ``[P, S]`` like :func:`hpsweep.engine.run_batch`."""
    results = [run_vehicle(v, r, run, first_seed, stop_seed) for v, r in points]
    return {k: np.stack([res[k] for res in results]) for k in results[0]}


def seat_acceleration(vehicle: PitchPlane, road: Road, run: Run, seeds: range = range(16)) -> np.ndarray:
    """Driver-seat acceleration histories [m/s²] of up to 16 seeds, ``float64[n_steps, len(seeds)]`` (warm-up included)."""
    out = np.empty((run.n_steps, LANES))

    def keep(step, accel, work, ring):
        out[step:step + accel.shape[0]] = accel

    run_vehicle(vehicle, road, run, seeds.start, seeds.stop, record=keep)
    return out[:, :len(seeds)]


_BODY_TRACE = {"z": "m", "theta": "rad", "a_seat": "m/s^2"}  # vehicle_history's columns, each with its unit
_AXLE_TRACE = {"z_r": "m", "z_u": "m", "x": "m", "strut_force": "N", "valve_scale": "1", "actuator_force": "N"}
VEHICLE_TRACE_UNITS = {"t": "s", **_BODY_TRACE, **{f"{c}_a{a}": u for a in range(1, pk.MAX_AXLES + 1)
                                                   for c, u in _AXLE_TRACE.items()}}


def vehicle_history(vehicle: PitchPlane, road: Road, run: Run, seed: int = 0):
    """Time histories of trajectory ``seed`` (the same numbers as in the batch: the batch kernel, one step per call).

    Returns ``(DataFrame indexed by t [s], status name)`` with the body heave ``z`` [m] and pitch
    ``theta`` [rad, nose up], the driver-seat acceleration ``a_seat`` [m/s²] and per axle the road
    under the wheel ``z_r_a1`` (random and deterministic, as the kernel reads it), the wheel ``z_u_a1``,
    the strut deflection ``x_a1 = z_u - (z + x_1 theta)`` [m], the strut force on the body
    ``strut_force_a1`` [N] (minus its static value), and the valve scale ``valve_scale_a1`` [-] and actuator force
    ``actuator_force_a1`` [N] held over the step that ended there (docs/model.md §7), … (a1 = front), from t = dt on.
    10-25 µs per step (a kernel call each).
    """
    import pandas as pd

    n = vehicle.n_axles
    out = np.full((run.n_steps + 1, 3 + 6 * n), np.nan)
    controlled = vehicle.controlled
    x = np.asarray(vehicle.axle_positions)
    delays = delay_steps(vehicle, road, run)

    def keep(step, accel, work, ring):
        k = step + 1
        z, th = work[pk.R_Z, 0], work[pk.R_TH, 0]
        zu = work[pk.R_ZU:pk.R_ZU + 2 * n:2, 0]
        out[k, :3] = z, th, accel[-1, 0]
        for a in range(n):  # the road under axle a: the ring at step k - D_a
            out[k, 3 + a] = ring_at(ring[:, 0], k - delays[a])
        out[k, 3 + n:3 + 2 * n] = zu
        out[k, 3 + 2 * n:3 + 3 * n] = zu - (z + x * th)
        force, scale = work[pk.R_FORCE:pk.R_FORCE + n, 0], work[pk.R_SCALE:pk.R_SCALE + n, 0]
        if controlled:  # the FSAL rows hold the spring and damper parts (hpsweep.core.pitch_kernel)
            out[k, 3 + 3 * n:3 + 4 * n] = work[pk.R_F:pk.R_F + n, 0] - scale * work[pk.R_DAMPER:pk.R_DAMPER + n, 0] + force
            out[k, 3 + 4 * n:3 + 5 * n], out[k, 3 + 5 * n:] = scale, force
        else:
            out[k, 3 + 3 * n:3 + 4 * n] = work[pk.R_F:pk.R_F + n, 0]
            out[k, 3 + 4 * n:3 + 5 * n], out[k, 3 + 5 * n:] = 1.0, 0.0

    result = run_vehicle(vehicle, road, run, seed, seed + 1, record=keep, block=1)
    columns = [*_BODY_TRACE, *(f"{c}_a{a + 1}" for c in _AXLE_TRACE for a in range(n))]
    frame = pd.DataFrame(out, columns=columns)
    frame.index = pd.Index(np.arange(run.n_steps + 1) * run.dt, name="t")
    return frame.iloc[1:], STATUS_NAMES[int(result["status"][0])]


class PitchPlaneKind(VehicleKind):
    """The bounce-and-pitch vehicle (docs/model.md §5): :class:`hpsweep.params.PitchPlane` on the kernels of
    :mod:`hpsweep.core.pitch_kernel` (float64; passive and controlled)."""

    name, model_type = "pitch_plane", PitchPlane

    def run_batch(self, points, run, first_seed, stop_seed, block_steps=8192, twins=None):
        # a suspended seat or the thermal gas law: the body kernel's one-track case (docs/model.md §9, §11)
        return run_each_on_its_kernel(points, lambda at: run_vehicle_batch([points[i] for i in at], run, first_seed,
                                                                           stop_seed), run, first_seed, stop_seed)

    def history(self, model, road, run, seed):
        return full_history(model, road, run, seed) if uses_body(model) else vehicle_history(model, road, run, seed)

    def trace_units(self):
        return {**VEHICLE_TRACE_UNITS, **full_trace_units(tuple(f"a{a}" for a in range(1, pk.MAX_AXLES + 1)))}

    def n_axles(self, model):
        return model.n_axles

    def wheelbase(self, model):
        return model.axle_positions[0] - model.axle_positions[-1]


PITCH_PLANE = PitchPlaneKind()
