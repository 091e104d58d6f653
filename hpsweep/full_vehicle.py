"""A rigid body on wheels (docs/model.md §9): the whole vehicle on two tracks, and every kind with a suspended seat.

:class:`Body` describes what :mod:`hpsweep.core.body_kernel` integrates: the rigid body, its wheels (each the quarter
car's :class:`hpsweep.params.Model` carrying its share of its axle's load, so ``p0`` follows from the quarter car's own
laws), anti-roll bars, the driver's point and the seat. :func:`body_of` makes it of a
:class:`hpsweep.params.FullVehicle` (two wheels an axle, two tracks) and of a quarter car or pitch plane with a seat
(``seat_mass`` given: one wheel an axle, one track, no roll), so one kernel carries the seat for every kind.
:class:`FullVehicleKind` is the whole vehicle's implementation of the vehicle contract (:mod:`hpsweep.kinds`).
"""

from __future__ import annotations

import math

import numpy as np

from .core import body_kernel as bk
from .core.filters import comfort_filters
from .core.kernel import STATUS_NAMES
from .core.noise import LANES, PRE_ROAD_BLOCK, STREAM_BLOCK, fill_normals
from .kinds import VehicleKind, delayed_batch, wheel_fields
from .metrics import METRICS, reduce_accumulators, wheel_labels
from .params import SEAT_STOP_RATIO, FullVehicle, ParameterError, Road, Run, check_enveloping, check_time_step, tyre_radius_of
from .physics.control import initial_scale
from .physics.road import coherence_filter, road_update_coefficients, track_mixing
from .road_input import pack_tables, profile_offsets, right_track_table, uniform_of
from .bodies import Body, body_columns, body_labels, body_of, streams_of, uses_body  # noqa: F401 (re-exported)
from .twin import twin_struts

L = LANES


def ring_at(ring: np.ndarray, position: float):
    """The road of ``ring[n_hist, ...]`` (slot ``k mod n_hist`` holds step ``k``) at fractional step ``position``,
    interpolated linearly with the kernels' arithmetic."""
    i0 = math.floor(position)
    w = position - i0
    n = ring.shape[0]
    return ring[i0 % n] * (1.0 - w) + ring[(i0 + 1) % n] * w


def pack_body(model, road: Road, run: Run) -> np.ndarray:
    """Unit-free parameter vector of one point (slots: :data:`hpsweep.core.layout.FULL_PARAMS`)."""
    body = body_of(model)
    two_tracks = isinstance(model, FullVehicle)
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    streams = streams_of(road) if two_tracks else 1
    c_z0 = c_y = c_z1 = c_h = 0.0
    if streams == 4:
        c_z0, c_y, c_z1, c_h, _, _ = coherence_filter(road.sigma, road.f0, road.coherence_wavenumber, road.speed, run.dt)
    s_z, s_y, d_z, d_y = track_mixing(road.track_correlation, road.coherence_wavenumber) if two_tracks else (1.0, 0, 0, 0)
    delays = body.delays(road.speed) / run.dt
    twin_k, twin_c = twin_struts(model, road)
    blocks = []
    for w in range(bk.MW):
        if w < body.n_wheels:
            a = int(body.axle_of[w])
            blocks.append(bk.WHEEL.new(x=body.x[w], y=body.y[w], side=float(body.side[w]), delay=delays[a],
                                       **wheel_fields(body.axles[a], run.dt, (twin_k[a], twin_c[a]))))
        else:  # an unused wheel: the kernel's wheel loops stop before it
            blocks.append(bk.WHEEL.new())
    arb = np.zeros(bk.FULL_MAX_AXLES)
    inv_track = np.ones(bk.FULL_MAX_AXLES)
    for i, (k, b) in enumerate(body.bars):
        arb[i], inv_track[i] = k, 1.0 / b
    seat = dict(inv_seat=0.0, seat_k=0.0, seat_c=0.0, seat_travel=math.inf, seat_stop_k=0.0)
    if body.seat is not None:
        m_s, k_s, c_s, travel = body.seat
        seat = dict(inv_seat=1.0 / m_s, seat_k=k_s, seat_c=c_s, seat_travel=math.inf if travel is None else travel,
                    seat_stop_k=0.0 if travel is None else SEAT_STOP_RATIO * k_s)
    side = road.obstacle_side
    return bk.FULL_PARAMS.new(
        inv_m=1.0 / body.mass, inv_iy=1.0 / body.pitch_inertia, inv_ix=1.0 / body.roll_inertia,
        n_wheels=float(body.n_wheels), n_arb=float(len(body.bars)), driver_x=body.driver[0], driver_y=body.driver[1],
        **seat, phi=phi, q=q, sigma=road.sigma, c_z0=c_z0, c_y=c_y, c_z1=c_z1, c_h=c_h, s_z=s_z, s_y=s_y, d_z=d_z,
        d_y=d_y, streams=float(streams), speed=road.speed, prof_base=0.0, prof_n=2.0, obs_base=0.0, obs_n=2.0,
        rprof_base=0.0, rprof_n=2.0, obs_left=float(side in ("both", "left")), obs_right=float(side in ("both", "right")),
        arb=arb, inv_track=inv_track, wheels=np.concatenate(blocks),
        filters=comfort_filters(run.dt, run.shock_cutoff).reshape(-1))


def _pack_tables(prm: np.ndarray, vehicle, road: Road, run: Run) -> np.ndarray:
    """The deterministic road's tables: a two-track profile's right track in its own table, else the right track
    reads the left's (a one-column profile drives both)."""
    two_tracks = isinstance(vehicle, FullVehicle)  # a seated quarter car or pitch plane rides one track
    tables = pack_tables(prm[None, :], [(vehicle, road)], run, bk.FULL_PARAMS, two_tracks)
    right = right_track_table(road, tyre_radius_of(vehicle)) if two_tracks else None
    if right is None:
        bk.FULL_PARAMS.pack(prm, rprof_base=prm[bk.P_PROF], rprof_n=prm[bk.P_PROF + 1], rprof_s0=prm[bk.P_PROF + 2],
                            rprof_inv_ds=prm[bk.P_PROF + 3])
        return tables
    table, s0, inv_ds = right
    bk.FULL_PARAMS.pack(prm, rprof_base=float(tables.size), rprof_n=float(table.size), rprof_s0=s0, rprof_inv_ds=inv_ds)
    return np.concatenate([tables, table])


def equilibrium_pose(x: np.ndarray, y: np.ndarray, road_heights: np.ndarray) -> np.ndarray:
    """Heave, pitch and roll [m, rad, rad] of the body closest (least squares) to rest on ``road_heights``
    [wheels, lanes] (one axle: no pitch; one track: no roll)."""
    a = np.column_stack([np.ones_like(x), x, y])
    sol, *_ = np.linalg.lstsq(a, road_heights, rcond=None)
    return sol


def _pre_road(gk: np.ndarray, stream: int, n_pre: int, phi: float, q: float, sigma: float):
    """A track process's value at t = 0 (normal 0 of its stream) and its values at ``-j dt``, ``j = 1 .. n_pre``,
    backwards (the stationary process is time-reversible): ``(z0[L], before[n_pre, L], the stream's first normals)``;
    stream 0 is the one-track vehicles' front road, the same numbers."""
    z0 = np.empty(4 * L)
    fill_normals(gk, stream * STREAM_BLOCK, z0)
    pre = np.empty(4 * (-(-n_pre // 4)) * L)
    fill_normals(gk, PRE_ROAD_BLOCK + stream * STREAM_BLOCK, pre)
    pre = pre.reshape(-1, L)
    z = sigma * z0[:L]
    out = np.empty((n_pre, L))
    for j in range(n_pre):
        z = phi * z + q * pre[j]
        out[j] = z
    return sigma * z0[:L], out, z0


def _filter_history(gk: np.ndarray, stream: int, z_path: np.ndarray, coefficients) -> np.ndarray:
    """The low-pass ``y`` of a track process along ``z_path[n_pre + 1, L]`` (oldest first), forward from its
    stationary value given the oldest ``z``: the exact conditional update (:func:`hpsweep.physics.road.coherence_filter`)."""
    c_z0, c_y, c_z1, c_h, g, e = coefficients
    n = z_path.shape[0]
    eta = np.empty(4 * (-(-(n + 1) // 4)) * L)
    fill_normals(gk, PRE_ROAD_BLOCK + stream * STREAM_BLOCK, eta)
    eta = eta.reshape(-1, L)
    y = np.empty_like(z_path)
    y[0] = g * z_path[0] + e * eta[0]
    for j in range(1, n):
        y[j] = c_z0 * z_path[j - 1] + c_y * y[j - 1] + c_z1 * z_path[j] + c_h * eta[j]
    return y


def run_body(model, road: Road, run: Run, first_seed: int, stop_seed: int, record=None,
             block: int = 8192) -> np.ndarray:
    """Simulate seeds ``first_seed .. stop_seed-1`` of a model on the body kernel (:func:`uses_body`): the kernel's
    rows ``[N_FULL_WORK, seeds]``.

    ``record(step, accel, work, rings)``, if given, is called after each kernel call of ``block`` steps from ``step`` on
    with the seat's acceleration ``accel[steps, lanes]`` [m/s²], the state ``work[N_FULL_WORK, lanes]`` and the
    tracks' ring buffers ``rings[2, n_hist, lanes]`` at its end (runs of one lane group only). Results do not depend
    on ``block``.
    """
    if run.precision != "float64":
        raise ParameterError("run.precision", run.precision, "the vehicles and the seat integrate in float64 only")
    check_time_step(model, run.dt)
    check_enveloping(model, road)
    vehicle = body_of(model)
    prm = pack_body(model, road, run)
    tables = _pack_tables(prm, model, road, run)
    x, y = vehicle.x, vehicle.y
    n_wheels = x.size
    span = vehicle.axle_positions[0] - vehicle.axle_positions[-1]
    delays = vehicle.delays(road.speed) / run.dt
    n_pre, n_hist, n_seeds, n_groups, keys = delayed_batch(delays, run, first_seed, stop_seed, record)
    work = np.zeros((1, n_groups, bk.N_FULL_WORK, L))
    hist = np.zeros((1, n_groups, 2, n_hist, L))
    phi, q, sigma = prm[bk.P_PHI], prm[bk.P_Q], prm[bk.P_SIGMA]
    streams = int(prm[bk.P_STREAMS])
    s_z, s_y, d_z, d_y = (prm[bk.P_SZ], prm[bk.P_SY], prm[bk.P_DZ], prm[bk.P_DY_])
    filt = coherence_filter(road.sigma, road.f0, road.coherence_wavenumber, road.speed, run.dt) if streams == 4 else None
    for g in range(n_groups):
        gk = keys[g * 2 * L:(g + 1) * 2 * L]
        paths = np.zeros((2, n_pre + 1, L))  # z_1, z_2 from t = -n_pre dt (row 0) to t = 0 (row n_pre)
        filters = np.zeros((2, n_pre + 1, L))
        z0_normals = None
        for j in range(min(streams, 2)):
            z0, before, normals0 = _pre_road(gk, j, n_pre, phi, q, sigma)
            paths[j, n_pre] = z0
            paths[j, :n_pre] = before[::-1]
            z0_normals = normals0 if j == 0 else z0_normals
        if streams == 4:
            for j in range(2):
                filters[j] = _filter_history(gk, 2 + j, paths[j], filt)
        s = s_z * paths[0] + s_y * filters[0]
        d = d_z * paths[1] + d_y * filters[1]
        for side, track in enumerate((s + d, s - d)):
            for j in range(n_pre + 1):  # row n_pre - j is t = -j dt, ring slot -j mod n_hist
                hist[0, g, side, (-j) % n_hist] = track[n_pre - j]
        work[0, g, bk.R_ROAD] = paths[0, n_pre]
        work[0, g, bk.R_ROAD + 1] = paths[1, n_pre]
        work[0, g, bk.R_ROAD + 2] = filters[0, n_pre]
        work[0, g, bk.R_ROAD + 3] = filters[1, n_pre]
        if road.deterministic_input:  # docs/model.md §6 under the front axle; the rear axle starts at the offset
            offsets = profile_offsets(road, run, uniform_of(z0_normals[L:2 * L]), span, tyre_radius_of(model)) + span
            work[0, g, bk.R_OFFSET] = offsets
            bk.add_track_history(hist[0, g, 0].reshape(-1), hist[0, g, 1].reshape(-1), tables, prm,
                                 work[0, g].reshape(-1), run.dt, n_pre, n_hist)
        # Equilibrium over the initial road heights: wheels on their roads, the body fitted to them, the seat on it.
        under = np.empty((n_wheels, L))
        for w in range(n_wheels):
            under[w] = ring_at(hist[0, g, vehicle.side[w]], -delays[vehicle.axle_of[w]])
        work[0, g, bk.R_ZU:bk.R_ZU + n_wheels] = under
        work[0, g, bk.R_TEMP:bk.R_TEMP + bk.MW] = 1.0  # each gas at its wall temperature (docs/model.md §11)
        zb, th, ph = equilibrium_pose(x, y, under)
        work[0, g, bk.R_Z], work[0, g, bk.R_Z + 2], work[0, g, bk.R_Z + 4] = zb, th, ph
        work[0, g, bk.R_ZS] = zb + vehicle.driver[0] * th + vehicle.driver[1] * ph if vehicle.seat is not None else 0.0
        deflection = under - (zb + x[:, None] * th + y[:, None] * ph)
        spring, damper = np.empty(n_wheels * L), np.empty(n_wheels * L)
        bk.start_strut_parts(prm, deflection.reshape(-1), spring, damper)
        work[0, g, bk.R_SPRING:bk.R_SPRING + n_wheels] = spring.reshape(n_wheels, L)
        work[0, g, bk.R_DAMPER:bk.R_DAMPER + n_wheels] = damper.reshape(n_wheels, L)
        # The linear twin starts there too (docs/model.md §1.6).
        work[0, g, bk.R_TWIN:bk.R_TWIN + 8] = work[0, g, bk.R_Z:bk.R_Z + 8]
        work[0, g, bk.R_TWIN_ZU:bk.R_TWIN_ZU + n_wheels] = under
        work[0, g, bk.R_SCALE:bk.R_SCALE + bk.MW] = 1.0
        work[0, g, bk.R_SCALE:bk.R_SCALE + n_wheels] = np.array([initial_scale(vehicle.axles[a])
                                                                 for a in vehicle.axle_of])[:, None]
    flat, hflat = work.reshape(-1), hist.reshape(-1)
    normals = np.empty(bk.N_STREAMS * 4 * (block // 4 + 2) * L)
    accel = np.empty(2 * block * L)
    for step in range(0, run.n_steps, block):
        steps = min(block, run.n_steps - step)
        bk.advance_full_block(flat, hflat, prm[None, :], keys, step, steps, run.warmup_steps, run.dt, n_hist, normals,
                              accel, run.comfort, tables)
        if record is not None:
            record(step, accel[:2 * steps * L].reshape(steps, 2, L)[:, 0], work[0, 0], hist[0, 0])
    return work.transpose(2, 0, 1, 3).reshape(bk.N_FULL_WORK, n_groups * L)[:, :n_seeds]


def run_full(model, road: Road, run: Run, first_seed: int, stop_seed: int, record=None,
             block: int = 8192) -> dict[str, np.ndarray]:
    """Simulate seeds ``first_seed .. stop_seed-1`` of a model on the body kernel: its metric columns (the kind's,
    :meth:`hpsweep.kinds.VehicleKind.columns`) and status. ``record``: :func:`run_body`'s."""
    rows = run_body(model, road, run, first_seed, stop_seed, record, block)
    return reduce_body_rows(rows, body_labels(model), run, body_columns(model))


def reduce_body_rows(rows: np.ndarray, labels: tuple[str, ...], run: Run, columns) -> dict[str, np.ndarray]:
    """The metric ``columns`` from the body kernel's rows with the registry's reductions (:mod:`hpsweep.metrics`):
    per-wheel metrics one column per wheel (suffixes ``labels``) and, unsuffixed, the worst wheel (or the sum or mean:
    ``axles``)."""
    accumulators = {}
    for m in METRICS:
        if m.full_row is None:
            continue
        if m.per_axle:
            accumulators.update({f"{m.name}_{w}": rows[m.full_row + i] for i, w in enumerate(labels)})
        else:
            accumulators[m.name] = rows[m.full_row]
    out = reduce_accumulators(accumulators, run.n_steps - run.warmup_steps, run.dt, run.comfort)
    for m in METRICS:
        if m.per_axle and m.full_row is not None:
            per_wheel = [out[f"{m.name}_{w}"] for w in labels]
            out[m.name] = {"max": np.max, "sum": np.sum, "mean": np.mean}[m.axles](per_wheel, axis=0)
    out = {name: out[name] for name in columns}
    status = rows[bk.R_STATUS].astype(np.int8)
    for v in out.values():
        v[status != bk.OK] = np.nan
    out["status"] = status
    return out


_BODY_TRACE = {"z": "m", "theta": "rad", "phi": "rad", "z_seat": "m", "a_seat": "m/s^2"}
_WHEEL_TRACE = {"z_r": "m", "z_u": "m", "x": "m", "strut_force": "N", "valve_scale": "1", "actuator_force": "N"}


def full_trace_units(labels=wheel_labels(6)) -> dict[str, str]:
    """:func:`full_history`'s columns and units (per wheel: the suffixes ``labels``)."""
    return {"t": "s", **_BODY_TRACE, **{f"{c}_{w}": u for c, u in _WHEEL_TRACE.items() for w in labels}}


def full_history(model, road: Road, run: Run, seed: int = 0):
    """Time histories of trajectory ``seed`` of a model on the body kernel (the batch kernel, one step per call: the
    batch's numbers).

    ``(DataFrame indexed by t [s], status name)`` with the body heave ``z`` [m], pitch ``theta`` (nose up) and roll
    ``phi`` (left side up) [rad], the seat ``z_seat`` [m] (the driver's point without a suspended seat), its
    acceleration ``a_seat`` [m/s²], and per wheel (``_a1l``, ``_a1r``, … ; one track: ``_a1``, …) the road under it
    ``z_r``, the wheel ``z_u``, the strut deflection ``x`` [m], the strut force on the body ``strut_force`` [N] (minus
    its static value), the valve scale and actuator force held over the step.
    """
    import pandas as pd

    body = body_of(model)
    labels = body_labels(model)
    nw = len(labels)
    x, y = body.x, body.y
    delays = body.delays(road.speed) / run.dt
    out = np.full((run.n_steps + 1, len(_BODY_TRACE) + len(_WHEEL_TRACE) * nw), np.nan)
    xd, yd = body.driver

    def keep(step, accel, work, rings):
        k = step + 1
        z, th, ph = work[bk.R_Z, 0], work[bk.R_Z + 2, 0], work[bk.R_Z + 4, 0]
        zs = work[bk.R_ZS, 0] if body.seat is not None else z + xd * th + yd * ph
        zu = work[bk.R_ZU:bk.R_ZU + nw, 0]
        out[k, :5] = z, th, ph, zs, accel[-1, 0]
        c = 5
        out[k, c:c + nw] = [ring_at(rings[body.side[w], :, 0], k - delays[body.axle_of[w]]) for w in range(nw)]
        out[k, c + nw:c + 2 * nw] = zu
        out[k, c + 2 * nw:c + 3 * nw] = zu - (z + x * th + y * ph)
        scale, force = work[bk.R_SCALE:bk.R_SCALE + nw, 0], work[bk.R_FORCE:bk.R_FORCE + nw, 0]
        out[k, c + 3 * nw:c + 4 * nw] = work[bk.R_SPRING:bk.R_SPRING + nw, 0] - scale * work[bk.R_DAMPER:bk.R_DAMPER + nw, 0] + force
        out[k, c + 4 * nw:c + 5 * nw], out[k, c + 5 * nw:] = scale, force

    rows = run_body(model, road, run, seed, seed + 1, record=keep, block=1)
    columns = [*_BODY_TRACE, *(f"{c}_{w}" for c in _WHEEL_TRACE for w in labels)]
    frame = pd.DataFrame(out, columns=columns)
    frame.index = pd.Index(np.arange(run.n_steps + 1) * run.dt, name="t")
    return frame.iloc[1:], STATUS_NAMES[int(rows[bk.R_STATUS][0])]


def run_body_batch(points, run: Run, first_seed: int, stop_seed: int) -> dict[str, np.ndarray]:
    """:func:`run_full` at each ``(model, road)`` point, stacked ``[P, S]`` like :func:`hpsweep.engine.run_batch`."""
    results = [run_full(m, r, run, first_seed, stop_seed) for m, r in points]
    return {k: np.stack([res[k] for res in results]) for k in results[0]}


def run_each_on_its_kernel(points, own, run: Run, first_seed: int, stop_seed: int) -> dict[str, np.ndarray]:
    """A one-track kind's batch with each point on its kernel: the body kernel where :func:`uses_body` (a seat, the
    thermal gas law), else ``own(indices)`` (the kind's kernel at those points); stacked ``[P, S]`` in the points'
    order. A point's kernel follows from its own parameters, so its numbers do not depend on its chunk's others."""
    on_body = [i for i, (m, _) in enumerate(points) if uses_body(m)]
    if len(on_body) == len(points):
        return run_body_batch(points, run, first_seed, stop_seed)
    rest = [i for i in range(len(points)) if i not in set(on_body)]
    if not on_body:
        return own(rest)
    parts = ((on_body, run_body_batch([points[i] for i in on_body], run, first_seed, stop_seed)), (rest, own(rest)))
    names = parts[1][1].keys()
    if set(names) != set(parts[0][1]):
        raise ValueError("run_each_on_its_kernel: the kernels' columns differ "
                         f"({sorted(set(names) ^ set(parts[0][1]))})")
    out = {}
    for name in names:
        first = parts[1][1][name]
        out[name] = np.empty((len(points), *first.shape[1:]), dtype=first.dtype)
        for index, result in parts:
            out[name][index] = result[name]
    return out


class FullVehicleKind(VehicleKind):
    """The whole vehicle on two tracks (docs/model.md §9): :class:`hpsweep.params.FullVehicle` on
    :mod:`hpsweep.core.body_kernel` (float64; every strut and control law)."""

    name, model_type = "full", FullVehicle

    def run_batch(self, points, run, first_seed, stop_seed, block_steps=8192, twins=None):
        return run_body_batch(points, run, first_seed, stop_seed)

    def history(self, model, road, run, seed):
        return full_history(model, road, run, seed)

    def trace_units(self):
        return full_trace_units()

    def n_axles(self, model):
        return model.n_axles

    def wheels(self, model):
        return wheel_labels(model.n_axles)

    def wheelbase(self, model):
        return model.axle_positions[0] - model.axle_positions[-1]


FULL = FullVehicleKind()
