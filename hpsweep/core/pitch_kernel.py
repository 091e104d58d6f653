"""Fixed-step RK4 for the bounce-and-pitch vehicle (docs/model.md §5), batched across trajectories like the quarter car.

States per lane: body heave ``z`` and pitch ``th`` (nose up) with their rates, and per axle
``z_u, ż_u`` (up to :data:`MAX_AXLES`; an unused axle has zero coefficients and stays at rest).
Axle ``a`` at ``x_a`` (forward positive) has the strut of :mod:`hpsweep.physics.strut` between
the body point ``z + x_a th`` and its wheel, and reads the front axle's road delayed by
``D_a`` steps (``tau_a / dt``), linearly interpolated from a per-lane ring buffer of the front
road (``hist``), also inside the RK4 stages. The axle loop is written out: a constant-trip
inner loop would become the innermost loop and stop LLVM from vectorising across lanes.

Unit-free; :mod:`hpsweep.vehicle` packs and validates.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit, record_reader
from ..physics.control import controller_update
from ..physics.strut import strut_forces, strut_forces_frictionless, tyre_force_deviation
from .filters import comfort_and_twin_loop, shock_peak_loop
from .kernel import (controlled_force, collapse_resolved, deterministic_lanes, linear_strut_force, passive_force,
                     road_update, settle_status, store_states)
from .layout import AXLE, MAX_AXLES, OK, PITCH_PARAMS, PITCH_WORK, BOTTOMED_OUT, NON_FINITE  # noqa: F401
from .rk4 import rk4_combine
from .noise import FIRST_STEP_NORMAL, LANES, PRE_ROAD_BLOCK, fill_normals  # noqa: F401

A_X, A_INV_MU, A_KT, A_TYRE, A_LIFT, A_DELAY = AXLE.x, AXLE.inv_mu, AXLE.kt, AXLE.tyre, AXLE.lift, AXLE.delay
A_STROKE, A_TOP, A_STOP_C, A_STOP_R, A_INV_TYRE, A_STRUT = (AXLE.stroke, AXLE.top, AXLE.stop_c, AXLE.stop_r,
                                                            AXLE.inv_tyre, AXLE.strut)
A_CONTROL, A_TWIN_K, A_TWIN_C = AXLE.control, AXLE.twin_k, AXLE.twin_c
AXLE_SIZE = AXLE.size
Q_INV_M, Q_INV_I, Q_DRIVER = PITCH_PARAMS.inv_m, PITCH_PARAMS.inv_i, PITCH_PARAMS.driver
Q_PHI, Q_Q, Q_SIGMA = PITCH_PARAMS.phi, PITCH_PARAMS.q, PITCH_PARAMS.sigma
Q_AXLE, Q_FILTERS, Q_SPEED = PITCH_PARAMS.axles, PITCH_PARAMS.filters, PITCH_PARAMS.speed
Q_PROF_BASE, Q_PROF_N, Q_PROF_S0, Q_PROF_INV_DS = (PITCH_PARAMS.prof_base, PITCH_PARAMS.prof_n, PITCH_PARAMS.prof_s0,
                                                   PITCH_PARAMS.prof_inv_ds)
Q_OBS_BASE, Q_OBS_N, Q_OBS_S0, Q_OBS_INV_DS = (PITCH_PARAMS.obs_base, PITCH_PARAMS.obs_n, PITCH_PARAMS.obs_s0,
                                               PITCH_PARAMS.obs_inv_ds)
assert (Q_PROF_N, Q_PROF_S0, Q_PROF_INV_DS, Q_OBS_BASE, Q_OBS_N, Q_OBS_S0, Q_OBS_INV_DS) == tuple(
    range(Q_PROF_BASE + 1, Q_PROF_BASE + 8)), "deterministic_lanes reads the table slots in this order"
N_PITCH_PARAM = PITCH_PARAMS.size

W = PITCH_WORK
R_Z, R_VZ, R_TH, R_VTH, R_ZU, R_F, R_ZR, R_OFFSET = W.z, W.vz, W.th, W.vth, W.zu, W.f, W.zr, W.offset
R_BA2, R_PITCH2, R_X2, R_DTD2, R_PEAK, R_EXCEED, R_LIFT = W.ba2, W.pitch2, W.x2, W.dtd2, W.peak, W.exceed, W.lift
R_STOP, R_TOP, R_TYRE2, R_RIM, R_FILT = W.stop, W.top, W.tyre2, W.rim, W.filt
R_WK2, R_WK4, R_WKPEAK, R_AP2, R_SHOCKPEAK, R_STATUS = W.wk2, W.wk4, W.wkpeak, W.ap2, W.shockpeak, W.status
R_DAMPER, R_SCALE, R_FORCE = W.damper, W.scale, W.force
R_SCALE_SUM, R_DPOWER, R_APOWER, R_FORCE2 = W.scale_sum, W.dpower, W.apower, W.force2
R_TWIN, R_TWIN_BA2, R_TWIN_PITCH2, R_TWIN_X2, R_TWIN_DTD2 = W.twin, W.twin_ba2, W.twin_pitch2, W.twin_x2, W.twin_dtd2
R_TWIN_FILT, R_TWIN_WK2, R_TWIN_AP2, R_ROADS = W.twin_filt, W.twin_wk2, W.twin_ap2, W.roads
assert (R_ZU, R_F, R_DAMPER, R_SCALE, R_FORCE) == (R_Z + 4, R_Z + 10, R_Z + 13, R_Z + 16, R_Z + 19), "store_states order"
N_PITCH_WORK = W.size
del W


_read_strut, _read_tyre, _read_control = (record_reader(AXLE.record(slot)) for slot in ("strut", "tyre", "control"))


@jit(inline="always")
def _sp(prm, a):
    """Axle ``a``'s :class:`~hpsweep.coefficients.StrutCoefficients`."""
    return _read_strut(prm, Q_AXLE + a * AXLE_SIZE + A_STRUT)


@jit(inline="always")
def _tyre(prm, a):
    """Axle ``a``'s :class:`~hpsweep.coefficients.TyreCoefficients`."""
    return _read_tyre(prm, Q_AXLE + a * AXLE_SIZE + A_TYRE)


@jit(inline="always")
def _cp(prm, a):
    """Axle ``a``'s :class:`~hpsweep.coefficients.ControlCoefficients`."""
    return _read_control(prm, Q_AXLE + a * AXLE_SIZE + A_CONTROL)


@jit(inline="always")
def _rates(f0, f1, f2, zu0, zu1, zu2, r0, r1, r2, x0, x1, x2, inv_m, inv_i, m0, m1, m2, k0, k1, k2, ty0, ty1, ty2):
    """Accelerations of heave, pitch and each wheel from the strut forces and the roads under each wheel."""
    az = (f0 + f1 + f2) * inv_m
    ath = (x0 * f0 + x1 * f1 + x2 * f2) * inv_i
    a0 = (tyre_force_deviation(zu0 - r0, k0, ty0) - f0) * m0
    a1 = (tyre_force_deviation(zu1 - r1, k1, ty1) - f1) * m1
    a2 = (tyre_force_deviation(zu2 - r2, k2, ty2) - f2) * m2
    return az, ath, a0, a1, a2


@jit(inline="always")
def _twin_forces(s, tgeo):
    """The linear twin's strut forces on the body [N] in the state ``s`` (10 states, :data:`PITCH_WORK`'s ``twin``
    order): ``k_i x_i - c_i v_i`` (docs/model.md §1.6)."""
    x0, x1, x2, k0, k1, k2, c0, c1, c2 = tgeo[0], tgeo[1], tgeo[2], tgeo[8], tgeo[9], tgeo[10], tgeo[11], tgeo[12], tgeo[13]
    z, vz, th, vth = s[0], s[1], s[2], s[3]
    return (linear_strut_force(s[4] - (z + x0 * th), (vz + x0 * vth) - s[5], k0, c0),
            linear_strut_force(s[6] - (z + x1 * th), (vz + x1 * vth) - s[7], k1, c1),
            linear_strut_force(s[8] - (z + x2 * th), (vz + x2 * vth) - s[9], k2, c2))


@jit(inline="always")
def _offset(y, a, k):
    """``y + a k`` of two 10-tuples (an RK4 stage's state)."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4], y[5] + a * k[5],
            y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8], y[9] + a * k[9])


@jit(inline="always")
def _twin_stage(s, r0, r1, r2, tgeo):
    """The linear twin's rates in the state ``s`` on the roads ``r0, r1, r2`` under its axles: the tyre
    ``K_t (z_r - z_u)`` never leaves the ground (:func:`hpsweep.bodies.body_structure`'s linear system is this one)."""
    inv_m, inv_i, m0, m1, m2 = tgeo[3], tgeo[4], tgeo[5], tgeo[6], tgeo[7]
    kt0, kt1, kt2 = tgeo[14], tgeo[15], tgeo[16]
    f0, f1, f2 = _twin_forces(s, tgeo)
    az = (f0 + f1 + f2) * inv_m
    ath = (tgeo[0] * f0 + tgeo[1] * f1 + tgeo[2] * f2) * inv_i
    return (s[1], az, s[3], ath, s[5], (kt0 * (r0 - s[4]) - f0) * m0, s[7], (kt1 * (r1 - s[6]) - f1) * m1,
            s[9], (kt2 * (r2 - s[8]) - f2) * m2)


def _axle_laws(combine, strut_forces=strut_forces):
    """The axle's strut force and the RK4 stage with the force law ``combine`` (:func:`hpsweep.core.kernel.passive_force`
    or ``controlled_force``) and the strut law ``strut_forces`` (with the seal friction, or
    :func:`hpsweep.physics.strut.strut_forces_frictionless` for a batch without it: the same bits without its
    exponential): one source for the four kernels."""

    @jit(inline="always")
    def axle_force(z, vz, th, vth, zu, vu, x, sp, scale, force):
        """Strut force on the body at axle position ``x`` [N] (up), its spring and damper parts, the collapse flag."""
        spring, damper, collapsed = strut_forces(zu - (z + x * th), (vz + x * vth) - vu, sp)
        return combine(spring, damper, scale, force), spring, damper, collapsed

    @jit(inline="always")
    def stage(y, a, k, r0, r1, r2, geo, sp0, sp1, sp2, held):
        """RK4 stage at ``y + a k`` (10 states): the rates there and whether a strut collapsed. ``held``: each axle's
        valve scale and actuator force over the step."""
        x0, x1, x2, inv_m, inv_i, m0, m1, m2, k0, k1, k2, ty0, ty1, ty2 = geo
        s0, s1, s2, fa0, fa1, fa2 = held
        z, vz, th, vth = y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3]
        zu0, vu0, zu1, vu1, zu2, vu2 = (y[4] + a * k[4], y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7],
                                        y[8] + a * k[8], y[9] + a * k[9])
        f0, _, _, c0 = axle_force(z, vz, th, vth, zu0, vu0, x0, sp0, s0, fa0)
        f1, _, _, c1 = axle_force(z, vz, th, vth, zu1, vu1, x1, sp1, s1, fa1)
        f2, _, _, c2 = axle_force(z, vz, th, vth, zu2, vu2, x2, sp2, s2, fa2)
        az, ath, au0, au1, au2 = _rates(f0, f1, f2, zu0, zu1, zu2, r0, r1, r2, x0, x1, x2, inv_m, inv_i,
                                        m0, m1, m2, k0, k1, k2, ty0, ty1, ty2)
        return (vz, az, vth, ath, vu0, au0, vu1, au1, vu2, au2), c0 | c1 | c2

    return axle_force, stage


_LAWS = {(controlled, friction): _axle_laws(controlled_force if controlled else passive_force,
                                           strut_forces if friction else strut_forces_frictionless)
         for controlled in (False, True) for friction in (False, True)}  # (axle_force, stage) of each kernel


@jit
def add_front_road_history(ring, tables, prm, offsets, dt, n_pre, n_hist):
    """Add the deterministic road under the front axle at ``t = -j dt``, ``j = 0 .. n_pre``, to the ring buffer
    ``ring[n_hist * LANES]`` (slot ``-j mod n_hist``) of one lane group; ``offsets[LANES]``: the front's profile
    distance at t = 0 [m]. The same arithmetic as the kernel's ring writes (docs/model.md §6)."""
    v = prm[Q_SPEED]
    det = np.empty(LANES)
    for j in range(n_pre + 1):
        deterministic_lanes(det, 0, tables, prm, Q_PROF_BASE, offsets, 0, v * (-j * dt))
        slot = ((-j) % n_hist) * LANES
        for l in range(LANES):
            ring[slot + l] = ring[slot + l] + det[l]


@jit
def start_strut_forces(prm, deflection, out):
    """The FSAL strut forces at rest: ``out[a * LANES + l]`` = spring minus damper part of
    :func:`hpsweep.physics.strut.strut_forces` at ``deflection[a * LANES + l]`` [m] and zero velocity, with axle
    ``a``'s coefficients from ``prm``, for the ``deflection.size // LANES`` axles given."""
    for a in range(deflection.size // LANES):
        sp = _sp(prm, a)
        for l in range(LANES):
            spring, damper, _ = strut_forces(deflection[a * LANES + l], 0.0, sp)
            out[a * LANES + l] = spring - damper


@jit(inline="always")
def _roads(ring, l, slots):
    """The road under each axle at the three stage times of a step in lane ``l``: the ring buffer ``ring`` at the
    slots and weights of :func:`_slots` (``slots``: axle 0 at t_k, t_k + dt/2, t_k + dt, then axle 1, axle 2)."""
    (a00, b00, w00, a01, b01, w01, a02, b02, w02, a10, b10, w10, a11, b11, w11, a12, b12, w12,
     a20, b20, w20, a21, b21, w21, a22, b22, w22) = slots
    return (ring[a00 + l] * (1.0 - w00) + ring[b00 + l] * w00, ring[a01 + l] * (1.0 - w01) + ring[b01 + l] * w01,
            ring[a02 + l] * (1.0 - w02) + ring[b02 + l] * w02, ring[a10 + l] * (1.0 - w10) + ring[b10 + l] * w10,
            ring[a11 + l] * (1.0 - w11) + ring[b11 + l] * w11, ring[a12 + l] * (1.0 - w12) + ring[b12 + l] * w12,
            ring[a20 + l] * (1.0 - w20) + ring[b20 + l] * w20, ring[a21 + l] * (1.0 - w21) + ring[b21 + l] * w21,
            ring[a22 + l] * (1.0 - w22) + ring[b22 + l] * w22)


@jit(inline="always")
def _store_roads(lane, l, roads):
    """The nine roads of :func:`_roads` into lane ``l``'s scratch rows ``R_ROADS ..``."""
    for i in range(len(roads)):
        lane[(R_ROADS + i) * LANES + l] = roads[i]


@jit(inline="always")
def _load_roads(lane, l):
    """The nine roads :func:`_store_roads` wrote for lane ``l``."""
    r = R_ROADS * LANES + l
    return (lane[r], lane[r + LANES], lane[r + 2 * LANES], lane[r + 3 * LANES], lane[r + 4 * LANES],
            lane[r + 5 * LANES], lane[r + 6 * LANES], lane[r + 7 * LANES], lane[r + 8 * LANES])


@jit(inline="always")
def _slots(position, n_hist):
    """Ring-buffer offsets (in lanes) of the two samples around fractional step ``position``, and the weight of the second."""
    i0 = int(math.floor(position))
    return (i0 % n_hist) * LANES, ((i0 + 1) % n_hist) * LANES, position - i0


def _pitch_block(controlled, friction=True):
    """The body of :func:`advance_pitch_block`, for the passive or (``controlled``, a compile-time constant) the
    controlled struts: one controller per axle, reading the body point above it (docs/model.md §7); with or without
    (``friction``) the seal friction's law."""
    axle_force, stage = _LAWS[controlled, friction]

    @jit(inline="always")
    def block(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort, tables):
        n_points = params.shape[0]
        n_groups = work.shape[0] // (n_points * N_PITCH_WORK * LANES)
        stop = first_step + n_steps
        first_normal = FIRST_STEP_NORMAL + first_step
        first_block = first_normal // 4
        n_blocks = (first_normal + n_steps - 1) // 4 + 1 - first_block
        offset = first_normal - 4 * first_block
        h = 0.5 * dt
        inv_dt = 1.0 / dt
        for g in range(n_groups):
            fill_normals(keys[g * 2 * LANES:(g + 1) * 2 * LANES], first_block, normals[: 4 * n_blocks * LANES])
            for p in range(n_points):
                prm = params[p]
                b0 = (p * n_groups + g) * (N_PITCH_WORK * LANES)
                lane = work[b0: b0 + N_PITCH_WORK * LANES]
                hb = (p * n_groups + g) * (n_hist * LANES)
                ring = hist[hb: hb + n_hist * LANES]
                inv_m, inv_i, xd = prm[Q_INV_M], prm[Q_INV_I], prm[Q_DRIVER]
                phi, q = prm[Q_PHI], prm[Q_Q]
                v = prm[Q_SPEED]
                deterministic = prm[Q_PROF_N] > 2.0 or prm[Q_OBS_N] > 2.0
                b0_, b1_, b2_ = Q_AXLE, Q_AXLE + AXLE_SIZE, Q_AXLE + 2 * AXLE_SIZE
                x0, x1, x2 = prm[b0_ + A_X], prm[b1_ + A_X], prm[b2_ + A_X]
                m0, m1, m2 = prm[b0_ + A_INV_MU], prm[b1_ + A_INV_MU], prm[b2_ + A_INV_MU]
                k0, k1, k2 = prm[b0_ + A_KT], prm[b1_ + A_KT], prm[b2_ + A_KT]
                ty0, ty1, ty2 = _tyre(prm, 0), _tyre(prm, 1), _tyre(prm, 2)
                li0, li1, li2 = prm[b0_ + A_LIFT], prm[b1_ + A_LIFT], prm[b2_ + A_LIFT]
                d0, d1, d2 = prm[b0_ + A_DELAY], prm[b1_ + A_DELAY], prm[b2_ + A_DELAY]
                st0, st1, st2 = prm[b0_ + A_STROKE], prm[b1_ + A_STROKE], prm[b2_ + A_STROKE]
                top0, top1, top2 = prm[b0_ + A_TOP], prm[b1_ + A_TOP], prm[b2_ + A_TOP]
                sc0, sc1, sc2 = prm[b0_ + A_STOP_C], prm[b1_ + A_STOP_C], prm[b2_ + A_STOP_C]
                sr0, sr1, sr2 = -prm[b0_ + A_STOP_R], -prm[b1_ + A_STOP_R], -prm[b2_ + A_STOP_R]
                it0, it1, it2 = prm[b0_ + A_INV_TYRE], prm[b1_ + A_INV_TYRE], prm[b2_ + A_INV_TYRE]
                sp0, sp1, sp2 = _sp(prm, 0), _sp(prm, 1), _sp(prm, 2)
                cp0, cp1, cp2 = _cp(prm, 0), _cp(prm, 1), _cp(prm, 2)
                geo = (x0, x1, x2, inv_m, inv_i, m0, m1, m2, k0, k1, k2, ty0, ty1, ty2)
                tgeo = (x0, x1, x2, inv_m, inv_i, m0, m1, m2, prm[b0_ + A_TWIN_K], prm[b1_ + A_TWIN_K],
                        prm[b2_ + A_TWIN_K], prm[b0_ + A_TWIN_C], prm[b1_ + A_TWIN_C], prm[b2_ + A_TWIN_C], k0, k1, k2)
                for k in range(first_step, stop):
                    sampled = k >= warmup_steps
                    xi = normals[(offset + k - first_step) * LANES:(offset + k - first_step + 1) * LANES]
                    # Ring-buffer slots and weights of each axle's road at the stage times t_k, t_k + dt/2, t_k + dt.
                    a00, b00, w00 = _slots(k - d0, n_hist)
                    a01, b01, w01 = _slots(k + 0.5 - d0, n_hist)
                    a02, b02, w02 = _slots(k + 1.0 - d0, n_hist)
                    a10, b10, w10 = _slots(k - d1, n_hist)
                    a11, b11, w11 = _slots(k + 0.5 - d1, n_hist)
                    a12, b12, w12 = _slots(k + 1.0 - d1, n_hist)
                    a20, b20, w20 = _slots(k - d2, n_hist)
                    a21, b21, w21 = _slots(k + 0.5 - d2, n_hist)
                    a22, b22, w22 = _slots(k + 1.0 - d2, n_hist)
                    slots = (a00, b00, w00, a01, b01, w01, a02, b02, w02, a10, b10, w10, a11, b11, w11, a12, b12, w12,
                             a20, b20, w20, a21, b21, w21, a22, b22, w22)
                    new = (k + 1) % n_hist
                    if deterministic:  # the front axle's profile and obstacle at the step end, added in the ring
                        deterministic_lanes(ring, new * LANES, tables, prm, Q_PROF_BASE, lane, R_OFFSET * LANES,
                                            v * ((k + 1) * dt))
                        for l in range(LANES):
                            zr1 = road_update(lane[R_ZR * LANES + l], xi[l], phi, q)
                            lane[R_ZR * LANES + l] = zr1
                            ring[new * LANES + l] = zr1 + ring[new * LANES + l]
                            _store_roads(lane, l, _roads(ring, l, slots))
                    else:
                        for l in range(LANES):
                            zr1 = road_update(lane[R_ZR * LANES + l], xi[l], phi, q)
                            ring[new * LANES + l] = zr1
                            lane[R_ZR * LANES + l] = zr1
                            _store_roads(lane, l, _roads(ring, l, slots))
                    # Roads under each wheel (front: the same arithmetic as the quarter car's 0.5 (z0 + z1)), from the
                    # rows the road's loop wrote: this loop and the twin's read no ring-buffer slot at a run-time offset,
                    # so LLVM checks no overlap of those slots with the lane block before it vectorises them.
                    for l in range(LANES):
                        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load_roads(lane, l)

                        z, vz = lane[R_Z * LANES + l], lane[R_VZ * LANES + l]
                        th, vth = lane[R_TH * LANES + l], lane[R_VTH * LANES + l]
                        zu0, vu0 = lane[(R_ZU + 0) * LANES + l], lane[(R_ZU + 1) * LANES + l]
                        zu1, vu1 = lane[(R_ZU + 2) * LANES + l], lane[(R_ZU + 3) * LANES + l]
                        zu2, vu2 = lane[(R_ZU + 4) * LANES + l], lane[(R_ZU + 5) * LANES + l]
                        f0, f1, f2 = lane[R_F * LANES + l], lane[(R_F + 1) * LANES + l], lane[(R_F + 2) * LANES + l]
                        if controlled:  # each axle's controller reads the state at the step start (docs/model.md §7)
                            dm0, dm1, dm2 = (lane[R_DAMPER * LANES + l], lane[(R_DAMPER + 1) * LANES + l],
                                             lane[(R_DAMPER + 2) * LANES + l])
                            sv0, fa0 = controller_update(lane[R_SCALE * LANES + l], lane[R_FORCE * LANES + l],
                                                         vz + x0 * vth, vu0, dm0, cp0)
                            sv1, fa1 = controller_update(lane[(R_SCALE + 1) * LANES + l], lane[(R_FORCE + 1) * LANES + l],
                                                         vz + x1 * vth, vu1, dm1, cp1)
                            sv2, fa2 = controller_update(lane[(R_SCALE + 2) * LANES + l], lane[(R_FORCE + 2) * LANES + l],
                                                         vz + x2 * vth, vu2, dm2, cp2)
                            f0 = controlled_force(f0, dm0, sv0, fa0)  # f0, f1, f2 were the spring parts
                            f1 = controlled_force(f1, dm1, sv1, fa1)
                            f2 = controlled_force(f2, dm2, sv2, fa2)
                        else:
                            sv0 = sv1 = sv2 = 1.0
                            fa0 = fa1 = fa2 = 0.0
                        held = (sv0, sv1, sv2, fa0, fa1, fa2)
                        # RK4 (hpsweep.core.rk4): stage 1 from the FSAL forces, stages 2-4 through _stage.
                        y = (z, vz, th, vth, zu0, vu0, zu1, vu1, zu2, vu2)
                        az1, at1, au01, au11, au21 = _rates(f0, f1, f2, zu0, zu1, zu2, r00, r10, r20, x0, x1, x2, inv_m, inv_i,
                                                            m0, m1, m2, k0, k1, k2, ty0, ty1, ty2)
                        rate1 = (vz, az1, vth, at1, vu0, au01, vu1, au11, vu2, au21)
                        rate2, c0 = stage(y, h, rate1, r01, r11, r21, geo, sp0, sp1, sp2, held)
                        rate3, c1 = stage(y, h, rate2, r01, r11, r21, geo, sp0, sp1, sp2, held)
                        rate4, c2 = stage(y, dt, rate3, r02, r12, r22, geo, sp0, sp1, sp2, held)
                        zn = rk4_combine(z, rate1[0], rate2[0], rate3[0], rate4[0], dt)
                        vzn = rk4_combine(vz, rate1[1], rate2[1], rate3[1], rate4[1], dt)
                        thn = rk4_combine(th, rate1[2], rate2[2], rate3[2], rate4[2], dt)
                        vthn = rk4_combine(vth, rate1[3], rate2[3], rate3[3], rate4[3], dt)
                        zu0n = rk4_combine(zu0, rate1[4], rate2[4], rate3[4], rate4[4], dt)
                        vu0n = rk4_combine(vu0, rate1[5], rate2[5], rate3[5], rate4[5], dt)
                        zu1n = rk4_combine(zu1, rate1[6], rate2[6], rate3[6], rate4[6], dt)
                        vu1n = rk4_combine(vu1, rate1[7], rate2[7], rate3[7], rate4[7], dt)
                        zu2n = rk4_combine(zu2, rate1[8], rate2[8], rate3[8], rate4[8], dt)
                        vu2n = rk4_combine(vu2, rate1[9], rate2[9], rate3[9], rate4[9], dt)
                        n0, spn0, dmn0, c9 = axle_force(zn, vzn, thn, vthn, zu0n, vu0n, x0, sp0, sv0, fa0)
                        n1, spn1, dmn1, c10 = axle_force(zn, vzn, thn, vthn, zu1n, vu1n, x1, sp1, sv1, fa1)
                        n2, spn2, dmn2, c11 = axle_force(zn, vzn, thn, vthn, zu2n, vu2n, x2, sp2, sv2, fa2)
                        collapsed = c0 | c1 | c2 | c9 | c10 | c11
                        resolved = (collapse_resolved(zu0 - (z + x0 * th), (vz + x0 * vth) - vu0, sp0.alpha, dt)
                                    | collapse_resolved(zu1 - (z + x1 * th), (vz + x1 * vth) - vu1, sp1.alpha, dt)
                                    | collapse_resolved(zu2 - (z + x2 * th), (vz + x2 * vth) - vu2, sp2.alpha, dt))
                        st, alive = settle_status(lane[R_STATUS * LANES + l], collapsed, resolved,
                                                  zn + vzn + thn + vthn + zu0n + zu1n + zu2n + vu0n + vu1n + vu2n + n0 + n1 + n2)
                        # The metric updates are written out, as in the quarter car's lane loop, and combine booleans with
                        # & and |: under FMA contraction the exact shape of these sums decides the last bits (a shared
                        # helper for both kernels moved them by 1 ulp in a fifth of the golden trajectories).
                        if controlled:  # the FSAL rows hold the spring and damper parts, then the held scale and force
                            # Two calls: one of 22 values stays a loop (LLVM does not unroll it) and stops the lane
                            # loop from vectorising (measured: 5x slower).
                            store_states(lane, R_Z, l, (zn, vzn, thn, vthn, zu0n, vu0n, zu1n, vu1n, zu2n, vu2n,
                                                        spn0, spn1, spn2), alive)
                            store_states(lane, R_DAMPER, l, (dmn0, dmn1, dmn2, sv0, sv1, sv2, fa0, fa1, fa2), alive)
                        else:
                            store_states(lane, R_Z, l, (zn, vzn, thn, vthn, zu0n, vu0n, zu1n, vu1n, zu2n, vu2n, n0, n1, n2),
                                         alive)
                        lane[R_STATUS * LANES + l] = st
                        use = alive & sampled
                        az = (n0 + n1 + n2) * inv_m
                        ath = (x0 * n0 + x1 * n1 + x2 * n2) * inv_i
                        ad = az + xd * ath  # driver's seat
                        accel[(2 * (k - first_step)) * LANES + l] = ad if alive else 0.0
                        i = R_BA2 * LANES + l
                        lane[i] = lane[i] + (ad * ad if use else 0.0)
                        i = R_PITCH2 * LANES + l
                        lane[i] = lane[i] + (ath * ath if use else 0.0)
                        s0 = zu0n - (zn + x0 * thn)
                        s1 = zu1n - (zn + x1 * thn)
                        s2 = zu2n - (zn + x2 * thn)
                        t0, t1, t2 = zu0n - r02, zu1n - r12, zu2n - r22
                        lane[(R_X2 + 0) * LANES + l] += s0 * s0 if use else 0.0
                        lane[(R_X2 + 1) * LANES + l] += s1 * s1 if use else 0.0
                        lane[(R_X2 + 2) * LANES + l] += s2 * s2 if use else 0.0
                        lane[(R_DTD2 + 0) * LANES + l] += t0 * t0 if use else 0.0
                        lane[(R_DTD2 + 1) * LANES + l] += t1 * t1 if use else 0.0
                        lane[(R_DTD2 + 2) * LANES + l] += t2 * t2 if use else 0.0
                        i = R_PEAK * LANES + l
                        lane[i] = abs(s0) if (use & (abs(s0) > lane[i])) else lane[i]
                        i = (R_PEAK + 1) * LANES + l
                        lane[i] = abs(s1) if (use & (abs(s1) > lane[i])) else lane[i]
                        i = (R_PEAK + 2) * LANES + l
                        lane[i] = abs(s2) if (use & (abs(s2) > lane[i])) else lane[i]
                        lane[(R_EXCEED + 0) * LANES + l] += 1.0 if (use & (abs(s0) > st0)) else 0.0
                        lane[(R_EXCEED + 1) * LANES + l] += 1.0 if (use & (abs(s1) > st1)) else 0.0
                        lane[(R_EXCEED + 2) * LANES + l] += 1.0 if (use & (abs(s2) > st2)) else 0.0
                        lane[(R_LIFT + 0) * LANES + l] += 1.0 if (use & (t0 > li0)) else 0.0
                        lane[(R_LIFT + 1) * LANES + l] += 1.0 if (use & (t1 > li1)) else 0.0
                        lane[(R_LIFT + 2) * LANES + l] += 1.0 if (use & (t2 > li2)) else 0.0
                        lane[(R_STOP + 0) * LANES + l] += 1.0 if (use & ((s0 > sc0) | (s0 < sr0))) else 0.0
                        lane[(R_STOP + 1) * LANES + l] += 1.0 if (use & ((s1 > sc1) | (s1 < sr1))) else 0.0
                        lane[(R_STOP + 2) * LANES + l] += 1.0 if (use & ((s2 > sc2) | (s2 < sr2))) else 0.0
                        lane[(R_TOP + 0) * LANES + l] += 1.0 if (use & (s0 < top0)) else 0.0
                        lane[(R_TOP + 1) * LANES + l] += 1.0 if (use & (s1 < top1)) else 0.0
                        lane[(R_TOP + 2) * LANES + l] += 1.0 if (use & (s2 < top2)) else 0.0
                        y0 = tyre_force_deviation(t0, k0, ty0) * it0
                        y1 = tyre_force_deviation(t1, k1, ty1) * it1
                        y2 = tyre_force_deviation(t2, k2, ty2) * it2
                        lane[(R_TYRE2 + 0) * LANES + l] += y0 * y0 if use else 0.0
                        lane[(R_TYRE2 + 1) * LANES + l] += y1 * y1 if use else 0.0
                        lane[(R_TYRE2 + 2) * LANES + l] += y2 * y2 if use else 0.0
                        lane[(R_RIM + 0) * LANES + l] += 1.0 if (use & (t0 < ty0.d_rim)) else 0.0
                        lane[(R_RIM + 1) * LANES + l] += 1.0 if (use & (t1 < ty1.d_rim)) else 0.0
                        lane[(R_RIM + 2) * LANES + l] += 1.0 if (use & (t2 < ty2.d_rim)) else 0.0
                        # The struts' power at the step end, with the scale and force held over the step (docs/model.md §7).
                        w0 = (vzn + x0 * vthn) - vu0n
                        w1 = (vzn + x1 * vthn) - vu1n
                        w2 = (vzn + x2 * vthn) - vu2n
                        lane[(R_DPOWER + 0) * LANES + l] += (sv0 * dmn0) * w0 if use else 0.0
                        lane[(R_DPOWER + 1) * LANES + l] += (sv1 * dmn1) * w1 if use else 0.0
                        lane[(R_DPOWER + 2) * LANES + l] += (sv2 * dmn2) * w2 if use else 0.0
                        if controlled:  # (the passive valve is 1: the caller fills its column)
                            lane[(R_SCALE_SUM + 0) * LANES + l] += sv0 if use else 0.0
                            lane[(R_SCALE_SUM + 1) * LANES + l] += sv1 if use else 0.0
                            lane[(R_SCALE_SUM + 2) * LANES + l] += sv2 if use else 0.0
                            # The actuators' work over the step: each held force times its strut's travel.
                            lane[(R_APOWER + 0) * LANES + l] += fa0 * (((zu0 - (z + x0 * th)) - s0) * inv_dt) if use else 0.0
                            lane[(R_APOWER + 1) * LANES + l] += fa1 * (((zu1 - (z + x1 * th)) - s1) * inv_dt) if use else 0.0
                            lane[(R_APOWER + 2) * LANES + l] += fa2 * (((zu2 - (z + x2 * th)) - s2) * inv_dt) if use else 0.0
                            lane[(R_FORCE2 + 0) * LANES + l] += fa0 * fa0 if use else 0.0
                            lane[(R_FORCE2 + 1) * LANES + l] += fa1 * fa1 if use else 0.0
                            lane[(R_FORCE2 + 2) * LANES + l] += fa2 * fa2 if use else 0.0
                    # The linear twin on the same roads (a control variate, docs/model.md §1.6), in a lane loop of its own:
                    # in the model's, its loads and stores took LLVM's dependence analysis past its limit and nothing was
                    # vectorised (4.5x slower). It never fails, so it runs on in a failed lane (whose columns are NaN).
                    for l in range(LANES):
                        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _load_roads(lane, l)
                        t = R_TWIN * LANES + l
                        ty = (lane[t], lane[t + LANES], lane[t + 2 * LANES], lane[t + 3 * LANES], lane[t + 4 * LANES],
                              lane[t + 5 * LANES], lane[t + 6 * LANES], lane[t + 7 * LANES], lane[t + 8 * LANES],
                              lane[t + 9 * LANES])
                        trate1 = _twin_stage(ty, r00, r10, r20, tgeo)
                        trate2 = _twin_stage(_offset(ty, h, trate1), r01, r11, r21, tgeo)
                        trate3 = _twin_stage(_offset(ty, h, trate2), r01, r11, r21, tgeo)
                        trate4 = _twin_stage(_offset(ty, dt, trate3), r02, r12, r22, tgeo)
                        tn = (rk4_combine(ty[0], trate1[0], trate2[0], trate3[0], trate4[0], dt),
                              rk4_combine(ty[1], trate1[1], trate2[1], trate3[1], trate4[1], dt),
                              rk4_combine(ty[2], trate1[2], trate2[2], trate3[2], trate4[2], dt),
                              rk4_combine(ty[3], trate1[3], trate2[3], trate3[3], trate4[3], dt),
                              rk4_combine(ty[4], trate1[4], trate2[4], trate3[4], trate4[4], dt),
                              rk4_combine(ty[5], trate1[5], trate2[5], trate3[5], trate4[5], dt),
                              rk4_combine(ty[6], trate1[6], trate2[6], trate3[6], trate4[6], dt),
                              rk4_combine(ty[7], trate1[7], trate2[7], trate3[7], trate4[7], dt),
                              rk4_combine(ty[8], trate1[8], trate2[8], trate3[8], trate4[8], dt),
                              rk4_combine(ty[9], trate1[9], trate2[9], trate3[9], trate4[9], dt))
                        store_states(lane, R_TWIN, l, (tn[0], tn[1], tn[2], tn[3], tn[4]), True)
                        store_states(lane, R_TWIN + 5, l, (tn[5], tn[6], tn[7], tn[8], tn[9]), True)
                        tf0, tf1, tf2 = _twin_forces(tn, tgeo)
                        tath = (x0 * tf0 + x1 * tf1 + x2 * tf2) * inv_i
                        tad = (tf0 + tf1 + tf2) * inv_m + xd * tath
                        accel[(2 * (k - first_step) + 1) * LANES + l] = tad
                        lane[R_TWIN_BA2 * LANES + l] += tad * tad if sampled else 0.0
                        lane[R_TWIN_PITCH2 * LANES + l] += tath * tath if sampled else 0.0
                        ts0, ts1, ts2 = tn[4] - (tn[0] + x0 * tn[2]), tn[6] - (tn[0] + x1 * tn[2]), tn[8] - (tn[0] + x2 * tn[2])
                        lane[(R_TWIN_X2 + 0) * LANES + l] += ts0 * ts0 if sampled else 0.0
                        lane[(R_TWIN_X2 + 1) * LANES + l] += ts1 * ts1 if sampled else 0.0
                        lane[(R_TWIN_X2 + 2) * LANES + l] += ts2 * ts2 if sampled else 0.0
                        td0, td1, td2 = tn[4] - r02, tn[6] - r12, tn[8] - r22
                        lane[(R_TWIN_DTD2 + 0) * LANES + l] += td0 * td0 if sampled else 0.0
                        lane[(R_TWIN_DTD2 + 1) * LANES + l] += td1 * td1 if sampled else 0.0
                        lane[(R_TWIN_DTD2 + 2) * LANES + l] += td2 * td2 if sampled else 0.0
                # The quarter car's ride filters, on the driver-seat acceleration (rows 2 k) and the twin's (rows 2 k + 1).
                shock_peak_loop(lane, accel, prm, Q_FILTERS, R_FILT, R_SHOCKPEAK, first_step, n_steps, warmup_steps, 2)
                if comfort:
                    comfort_and_twin_loop(lane, accel, prm, Q_FILTERS, R_FILT, R_WK2, R_WK4, R_WKPEAK, R_AP2, R_TWIN_FILT,
                                          R_TWIN_WK2, R_TWIN_AP2, first_step, n_steps, warmup_steps)

    return block


_pitch_passive, _pitch_controlled = _pitch_block(False), _pitch_block(True)
# ... without seal friction (F_c = 0 on every axle of every point): the friction's exponential was about a quarter of
# the step; the same bits (docs/benchmarks.md). A batch with friction at no point runs these and compiles only them.
_pitch_passive_nf, _pitch_controlled_nf = _pitch_block(False, False), _pitch_block(True, False)


@jit
def advance_pitch_block(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort,
                        tables):
    """Advance every trajectory of a pitch-plane batch by ``n_steps``, in place.

    work : float64[P * G * N_PITCH_WORK * LANES]; hist : float64[P * G * n_hist * LANES], the ring
    buffer of the front road, random plus deterministic part (slot ``k mod n_hist`` holds step ``k``);
    tables : the deterministic roads' tables (:func:`hpsweep.road_input.pack_tables`); params : float64[P, N_PITCH_PARAM];
    keys : as :func:`hpsweep.core.kernel.advance_block`; normals : scratch float64[4 * (n_steps // 4 + 2) * LANES];
    accel : scratch float64[2 * n_steps * LANES] for the driver-seat acceleration of the model (rows ``2 k``) and of
    its linear twin (rows ``2 k + 1``); comfort : run the W_k / AP filters.
    """
    _pitch_passive(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort,
                   tables)


@jit
def advance_pitch_block_controlled(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals,
                                   accel, comfort, tables):
    """:func:`advance_pitch_block` with a controller on each axle (docs/model.md §7); passive axles (the neutral
    controller) give the passive kernel's numbers bit for bit."""
    _pitch_controlled(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort,
                      tables)


@jit
def advance_pitch_block_no_friction(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals,
                                    accel, comfort, tables):
    """:func:`advance_pitch_block` of a batch whose struts have no seal friction (``F_c = 0``): the same bits."""
    _pitch_passive_nf(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort,
                      tables)


@jit
def advance_pitch_block_controlled_no_friction(work, hist, params, keys, first_step, n_steps, warmup_steps, dt,
                                               n_hist, normals, accel, comfort, tables):
    """:func:`advance_pitch_block_controlled` of a batch whose struts have no seal friction: the same bits."""
    _pitch_controlled_nf(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel,
                         comfort, tables)
