"""Fixed-step RK4 for a rigid body on n wheels: the whole vehicle on two tracks (docs/model.md §9).

States per lane: body heave ``z``, pitch ``th`` (nose up), roll ``ph`` (left side up) with their rates, a seat
``z_s, ż_s`` (at rest without one) and per wheel ``z_u, ż_u``, up to :data:`FULL_MAX_WHEELS` (on two tracks wheel
``2 i`` is axle ``i``'s left wheel, ``2 i + 1`` its right; a one-track body, the pitch plane's or the quarter car's
with a seat, has one wheel per axle on the left track and no bars). Wheel ``w`` at ``(x_w, y_w)`` has the strut of
:mod:`hpsweep.physics.strut` and the controller of :mod:`hpsweep.physics.control` (the quarter car's laws, the same
functions) between the body point ``z + x_w th + y_w ph`` and its wheel, and reads its track's road delayed by its
axle's ``D_i`` steps from a per-lane ring buffer of each track (linearly interpolated, also inside the RK4 stages).

Unlike the quarter car's and the pitch plane's written-out lane loops, the wheels are a loop (their number is a
parameter): every inner loop runs over the ``LANES`` trajectories of a group on small per-wheel scratch rows, so LLVM
vectorises it across trajectories whatever the wheel count. The controller always runs: the neutral controller of a
passive strut gives ``spring - 1 damper + 0``, the passive force bit for bit (:func:`hpsweep.core.kernel.controlled_force`).

The two tracks (docs/model.md §9): ``z_L = s + d``, ``z_R = s - d`` with the half-sum ``s = s_z z_1 + s_y y_1`` and
half-difference ``d = d_z z_2 + d_y y_2`` of two independent road processes ``z_1, z_2`` (the quarter car's
recursion) and their first-order filters ``y_1, y_2``, each updated exactly (:func:`hpsweep.physics.road.coherence_filter`).
Noise streams 0-3 drive ``z_1, z_2, y_1, y_2``: stream 0 is the one-track vehicles' road stream, stream ``j`` starts at
block ``j STREAM_BLOCK`` of the same Philox stream.

Unit-free; :mod:`hpsweep.full_vehicle` packs and validates.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit, record_reader
from ..physics.control import controller_update
from ..physics.strut import gas_temperature_rate, strut_forces, strut_forces_at, tyre_force_deviation
from .filters import comfort_and_twin_loop, shock_peak_loop
from .kernel import controlled_force, collapse_resolved, linear_strut_force, road_update, settle_status, table_value
from .layout import (BOTTOMED_OUT, FULL_MAX_AXLES, FULL_MAX_WHEELS, FULL_PARAMS, FULL_WORK, N_STREAMS,  # noqa: F401
                     NON_FINITE, OK, WHEEL)
from .noise import FIRST_STEP_NORMAL, LANES, PRE_ROAD_BLOCK, STREAM_BLOCK, fill_normals  # noqa: F401
from .rk4 import rk4_combine
from ..vecmath import max2, min2, to_int64

L = LANES
MW = FULL_MAX_WHEELS
P = FULL_PARAMS
P_INV_M, P_INV_IY, P_INV_IX, P_N_WHEELS, P_N_ARB = P.inv_m, P.inv_iy, P.inv_ix, P.n_wheels, P.n_arb
P_DX, P_DY = P.driver_x, P.driver_y
P_INV_SEAT, P_SEAT_K, P_SEAT_C, P_SEAT_TRAVEL, P_SEAT_STOP_K = P.inv_seat, P.seat_k, P.seat_c, P.seat_travel, P.seat_stop_k
P_PHI, P_Q, P_SIGMA, P_STREAMS, P_SPEED = P.phi, P.q, P.sigma, P.streams, P.speed
P_CZ0, P_CY, P_CZ1, P_CH, P_SZ, P_SY, P_DZ, P_DY_ = P.c_z0, P.c_y, P.c_z1, P.c_h, P.s_z, P.s_y, P.d_z, P.d_y
P_PROF, P_RPROF, P_OBS, P_OBS_LEFT, P_OBS_RIGHT = P.prof_base, P.rprof_base, P.obs_base, P.obs_left, P.obs_right
P_ARB, P_INV_TRACK, P_WHEELS, P_FILTERS = P.arb, P.inv_track, P.wheels, P.filters
N_FULL_PARAM = P.size
WS = WHEEL.size
W_X, W_Y, W_SIDE, W_INV_MU, W_KT, W_TYRE, W_LIFT, W_DELAY = (WHEEL.x, WHEEL.y, WHEEL.side, WHEEL.inv_mu, WHEEL.kt,
                                                              WHEEL.tyre, WHEEL.lift, WHEEL.delay)
W_STROKE, W_TOP, W_STOP_C, W_STOP_R, W_INV_TYRE = WHEEL.stroke, WHEEL.top, WHEEL.stop_c, WHEEL.stop_r, WHEEL.inv_tyre
W_STRUT, W_CONTROL, W_TWIN_K, W_TWIN_C = WHEEL.strut, WHEEL.control, WHEEL.twin_k, WHEEL.twin_c
R = FULL_WORK
R_Z, R_ZS, R_ZU, R_VU, R_SPRING, R_DAMPER, R_SCALE, R_FORCE = R.z, R.zs, R.zu, R.vu, R.spring, R.damper, R.scale, R.force
R_TEMP = R.temp
R_ROAD, R_OFFSET, R_BA2, R_PITCH2, R_ROLL2, R_SEAT_X2, R_SEAT_STOP = (R.road, R.offset, R.ba2, R.pitch2, R.roll2,
                                                                    R.seat_x2, R.seat_stop)
R_X2, R_DTD2, R_PEAK, R_EXCEED, R_LIFT, R_STOP, R_TOP, R_TYRE2, R_RIM = (R.x2, R.dtd2, R.peak, R.exceed, R.lift, R.stop,
                                                                       R.top, R.tyre2, R.rim)
R_SCALE_SUM, R_DPOWER, R_APOWER, R_FORCE2 = R.scale_sum, R.dpower, R.apower, R.force2
R_FILT, R_WK2, R_WK4, R_WKPEAK, R_AP2, R_SHOCKPEAK = R.filt, R.wk2, R.wk4, R.wkpeak, R.ap2, R.shockpeak
R_TWIN_FILT, R_TWIN_WK2, R_TWIN_AP2, R_STATUS = R.twin_filt, R.twin_wk2, R.twin_ap2, R.status
R_TWIN, R_TWIN_ZU, R_TWIN_VU, R_TWIN_BA2, R_TWIN_PITCH2, R_TWIN_ROLL2 = (R.twin, R.twin_zu, R.twin_vu, R.twin_ba2,
                                                                        R.twin_pitch2, R.twin_roll2)
R_TWIN_X2, R_TWIN_DTD2 = R.twin_x2, R.twin_dtd2
N_FULL_WORK = R.size
N_BODY = 8  # body states: z, ż, θ, θ̇, φ, φ̇, z_s, ż_s
TH = MW * L  # where each strut's gas temperature ratio starts in the wheels' z_u scratch rows (see _rates_law)
assert R.zs == R_Z + 6 and R.vs == R_Z + 7, "the body's eight states are consecutive rows"
del R, P

_read_strut, _read_tyre, _read_control = (record_reader(WHEEL.record(slot)) for slot in ("strut", "tyre", "control"))


def _wheel_lanes_law(fsal, thermal):
    """One wheel's strut, tyre and controller over the ``L`` lanes (the rates of :func:`_rates_law`): ``fsal`` reads
    the strut's parts from the work rows, else the strut law runs at the lanes' states, with the gas temperature of
    ``szu[TH + ...]`` where ``thermal``, at ``T = T_w`` otherwise. Both compile-time constants: the polytropic loop
    reads no temperature (reading one costs this loop its vectorisation: 314 against 185 ns per wheel-step of the
    whole vehicle, measured), so each law gets its own loop and a wheel picks one."""

    @jit(inline="always")
    def lanes(sb, szu, svu, rd, r0, lane, parts_s, parts_d, ozu, ovu, fz, my, mx, coll, w, x, y, kt, inv_mu, ty, sp):
        o = w * L
        for l in range(L):
            zu, vu = szu[o + l], svu[o + l]
            if fsal:
                spring, damper, c = lane[(R_SPRING + w) * L + l], lane[(R_DAMPER + w) * L + l], False
            else:
                p = sb[l] + x * sb[2 * L + l] + y * sb[4 * L + l]
                pv = sb[L + l] + x * sb[3 * L + l] + y * sb[5 * L + l]
                if thermal:
                    spring, damper, c = strut_forces_at(zu - p, pv - vu, szu[TH + o + l], sp)
                else:
                    spring, damper, c = strut_forces(zu - p, pv - vu, sp)
                parts_s[o + l] = spring
                parts_d[o + l] = damper
            f = controlled_force(spring, damper, lane[(R_SCALE + w) * L + l], lane[(R_FORCE + w) * L + l])
            ozu[o + l] = vu
            ovu[o + l] = (tyre_force_deviation(zu - rd[r0 + o + l], kt, ty) - f) * inv_mu
            fz[l] += f
            my[l] += x * f
            mx[l] += y * f
            coll[l] = coll[l] | c

    return lanes


_wheel_lanes_fsal, _wheel_lanes, _wheel_lanes_thermal = (_wheel_lanes_law(True, False), _wheel_lanes_law(False, False),
                                                         _wheel_lanes_law(False, True))


def _rates_law(fsal, linear=False):
    """The rates of every state at a stage: ``fsal`` (a compile-time constant) reads each strut's spring and damper
    parts from the work rows (the step's first stage: they were computed at this state at the end of the last step),
    else evaluates the strut law and keeps the parts in ``parts_s, parts_d``. ``linear``: the linear twin's laws
    instead (docs/model.md §1.6): the strut ``k x - c v``, a tyre ``K_t (z_r - z_u)`` that never leaves the ground, the
    seat without stops (the anti-roll bars are linear already), and no gas temperature."""

    @jit(inline="always")
    def rates(sb, szu, svu, rd, r0, prm, nw, n_axles, lane, parts_s, parts_d, ob, ozu, ovu, fz, my, mx, coll):
        """Rates ``ob`` (body), ``ozu, ovu`` (wheels) at the body state ``sb[N_BODY L]`` and wheel states ``szu, svu``
        ``[nw L]`` on the roads ``rd[r0 + w L + l]``; ``fz, my, mx``: scratch sums of the forces and moments;
        ``coll``: set where a strut collapsed. Each strut's gas temperature ratio rides in ``szu``'s second half
        (``szu[TH + w L + l]``, its rate in ``ozu``'s; :func:`_wheel_lanes_law`)."""
        for l in range(L):
            fz[l] = 0.0
            my[l] = 0.0
            mx[l] = 0.0
        for w in range(nw):
            base = P_WHEELS + w * WS
            x, y, inv_mu, kt = prm[base + W_X], prm[base + W_Y], prm[base + W_INV_MU], prm[base + W_KT]
            ty = _read_tyre(prm, base + W_TYRE)
            sp = _read_strut(prm, base + W_STRUT)
            tk, tc = prm[base + W_TWIN_K], prm[base + W_TWIN_C]
            o = w * L
            if linear:
                for l in range(L):
                    zu, vu = szu[o + l], svu[o + l]
                    p = sb[l] + x * sb[2 * L + l] + y * sb[4 * L + l]
                    pv = sb[L + l] + x * sb[3 * L + l] + y * sb[5 * L + l]
                    f = linear_strut_force(zu - p, pv - vu, tk, tc)
                    ozu[o + l] = vu
                    ovu[o + l] = (kt * (rd[r0 + o + l] - zu) - f) * inv_mu
                    fz[l] += f
                    my[l] += x * f
                    mx[l] += y * f
                continue
            thermal = sp.inv_tau > 0.0 or sp.gm1 > 0.0  # the thermal gas law (docs/model.md §11)
            if fsal:
                _wheel_lanes_fsal(sb, szu, svu, rd, r0, lane, parts_s, parts_d, ozu, ovu, fz, my, mx, coll, w, x, y, kt,
                                  inv_mu, ty, sp)
            elif thermal:
                _wheel_lanes_thermal(sb, szu, svu, rd, r0, lane, parts_s, parts_d, ozu, ovu, fz, my, mx, coll, w, x, y,
                                     kt, inv_mu, ty, sp)
            else:
                _wheel_lanes(sb, szu, svu, rd, r0, lane, parts_s, parts_d, ozu, ovu, fz, my, mx, coll, w, x, y, kt,
                             inv_mu, ty, sp)
            if thermal:
                for l in range(L):
                    p = sb[l] + x * sb[2 * L + l] + y * sb[4 * L + l]
                    pv = sb[L + l] + x * sb[3 * L + l] + y * sb[5 * L + l]
                    ozu[TH + o + l] = gas_temperature_rate(szu[o + l] - p, pv - svu[o + l], szu[TH + o + l], sp)
            else:  # the polytropic law's: T = T_w throughout
                for l in range(L):
                    ozu[TH + o + l] = 0.0
        for i in range(n_axles):  # the anti-roll bars: T_i = -k_i (φ - (z_uL - z_uR) / B_i), on the body and wheels
            k, ib = prm[P_ARB + i], prm[P_INV_TRACK + i]
            gl = ib * prm[P_WHEELS + 2 * i * WS + W_INV_MU]
            gr = ib * prm[P_WHEELS + (2 * i + 1) * WS + W_INV_MU]
            ol, orr = 2 * i * L, (2 * i + 1) * L
            for l in range(L):
                t = -k * (sb[4 * L + l] - (szu[ol + l] - szu[orr + l]) * ib)
                mx[l] += t
                ovu[ol + l] -= t * gl
                ovu[orr + l] += t * gr
        xd, yd, inv_m, inv_iy, inv_ix = prm[P_DX], prm[P_DY], prm[P_INV_M], prm[P_INV_IY], prm[P_INV_IX]
        ks, cs, kst, trav, inv_seat = prm[P_SEAT_K], prm[P_SEAT_C], prm[P_SEAT_STOP_K], prm[P_SEAT_TRAVEL], prm[P_INV_SEAT]
        if linear:
            kst = 0.0
        for l in range(L):  # the seat on the driver's point (at rest, with no forces, without one), and the body
            pd = sb[l] + xd * sb[2 * L + l] + yd * sb[4 * L + l]
            pdv = sb[L + l] + xd * sb[3 * L + l] + yd * sb[5 * L + l]
            u = sb[6 * L + l] - pd
            fs = ks * u + cs * (sb[7 * L + l] - pdv) + kst * (max2(u - trav, 0.0) + min2(u + trav, 0.0))
            ob[l] = sb[L + l]
            ob[L + l] = (fz[l] + fs) * inv_m
            ob[2 * L + l] = sb[3 * L + l]
            ob[3 * L + l] = (my[l] + xd * fs) * inv_iy
            ob[4 * L + l] = sb[5 * L + l]
            ob[5 * L + l] = (mx[l] + yd * fs) * inv_ix
            ob[6 * L + l] = sb[7 * L + l]
            ob[7 * L + l] = -fs * inv_seat

    return rates


_rates_fsal, _rates, _twin_rates = _rates_law(True), _rates_law(False), _rates_law(False, linear=True)


def _rk4_law(first, rest, thermal):
    """One classical RK4 step (:mod:`hpsweep.core.rk4`) of the body and its wheels from the start state ``b0, zu0, vu0``
    to ``nbody, nzu, nvu``, stage 1 through ``first`` (the model's FSAL rates, or the twin's), stages 2-4
    through ``rest``: one source for the model and its linear twin. ``thermal`` (a compile-time constant): integrate
    the gas temperatures (``zu``'s second half, from ``TH``) too (the model; the twin has none), where ``hot`` (some
    strut has the thermal law; the polytropic law's stay at 1)."""

    @jit(inline="always")
    def rk4(b0, zu0, vu0, rd, prm, nw, n_axles, lane, ps, pd_, sb, szu, svu, kb, kzu, kvu, fz, my, mx, coll, h, dt, nbody,
            nzu, nvu, hot):
        first(b0, zu0, vu0, rd, 0, prm, nw, n_axles, lane, ps, pd_, kb[0], kzu[0], kvu[0], fz, my, mx, coll)
        for st in range(1, 4):
            a = dt if st == 3 else h
            _offset_states(sb, b0, a, kb[st - 1], 0, N_BODY * L)
            _offset_states(szu, zu0, a, kzu[st - 1], 0, nw * L)
            _offset_states(svu, vu0, a, kvu[st - 1], 0, nw * L)
            if thermal and hot:
                _offset_states(szu, zu0, a, kzu[st - 1], TH, nw * L)
            r0 = (2 if st == 3 else 1) * MW * L
            rest(sb, szu, svu, rd, r0, prm, nw, n_axles, lane, ps, pd_, kb[st], kzu[st], kvu[st], fz, my, mx, coll)
        for i in range(N_BODY * L):
            nbody[i] = rk4_combine(b0[i], kb[0, i], kb[1, i], kb[2, i], kb[3, i], dt)
        for i in range(nw * L):
            nzu[i] = rk4_combine(zu0[i], kzu[0, i], kzu[1, i], kzu[2, i], kzu[3, i], dt)
            nvu[i] = rk4_combine(vu0[i], kvu[0, i], kvu[1, i], kvu[2, i], kvu[3, i], dt)
        if thermal and hot:
            for i in range(TH, TH + nw * L):
                nzu[i] = rk4_combine(zu0[i], kzu[0, i], kzu[1, i], kzu[2, i], kzu[3, i], dt)

    return rk4


_model_rk4, _twin_rk4 = _rk4_law(_rates_fsal, _rates, True), _rk4_law(_twin_rates, _twin_rates, False)


@jit
def _collapse_resolved_in_lane(b0, zu0, vu0, prm, nw, dt, l):
    """Whether some strut of lane ``l`` at the body state ``b0`` and wheel states ``zu0, vu0`` (a step's start) could
    collapse in a step ``dt`` the integration resolves (:func:`hpsweep.core.kernel.collapse_resolved`, the rule of
    :func:`settle_status`). Read only where a strut collapsed: not in the vectorised loops."""
    for w in range(nw):
        base = P_WHEELS + w * WS
        x, y = prm[base + W_X], prm[base + W_Y]
        p = b0[l] + x * b0[2 * L + l] + y * b0[4 * L + l]
        pv = b0[L + l] + x * b0[3 * L + l] + y * b0[5 * L + l]
        if collapse_resolved(zu0[w * L + l] - p, pv - vu0[w * L + l], _read_strut(prm, base + W_STRUT).alpha, dt):
            return True
    return False


@jit(inline="always")
def _offset_states(out, base, a, k, start, n):
    """``out = base + a k`` over the ``n`` entries from ``start``."""
    for i in range(start, start + n):
        out[i] = base[i] + a * k[i]


@jit(inline="always")
def _slots(position, n_hist):
    """Ring-buffer offsets (in lanes) of the two samples around fractional step ``position``, and the weight of the second."""
    i0 = to_int64(math.floor(position))
    return (i0 % n_hist) * L, ((i0 + 1) % n_hist) * L, position - i0


@jit(inline="always")
def _track_deterministic(ring_l, ring_r, at, tables, prm, lane, s):
    """The deterministic road of the front axle at distance ``s`` [m] (docs/model.md §6, §9) written to both rings at
    ``at``: each track's profile at the lane's offset + ``s`` plus the obstacle at ``s`` on its sides."""
    obstacle = table_value(tables, int(prm[P_OBS]), prm[P_OBS + 1], prm[P_OBS + 2], prm[P_OBS + 3], s)
    ol, orr = obstacle * prm[P_OBS_LEFT], obstacle * prm[P_OBS_RIGHT]
    for l in range(L):
        off = lane[R_OFFSET * L + l] + s
        ring_l[at + l] = table_value(tables, int(prm[P_PROF]), prm[P_PROF + 1], prm[P_PROF + 2], prm[P_PROF + 3], off) + ol
        ring_r[at + l] = table_value(tables, int(prm[P_RPROF]), prm[P_RPROF + 1], prm[P_RPROF + 2], prm[P_RPROF + 3],
                                     off) + orr


@jit
def add_track_history(ring_l, ring_r, tables, prm, offsets, dt, n_pre, n_hist):
    """Add the deterministic road under the front axle at ``t = -j dt``, ``j = 0 .. n_pre``, to both rings
    (``[n_hist L]``, slot ``-j mod n_hist``) of one lane group; ``offsets[N_FULL_WORK L]``: a work block whose offset row
    holds each lane's profile distance at t = 0 [m]. The kernel's arithmetic."""
    v = prm[P_SPEED]
    det_l, det_r = np.empty(L), np.empty(L)
    for j in range(n_pre + 1):
        _track_deterministic(det_l, det_r, 0, tables, prm, offsets, v * (-j * dt))
        slot = ((-j) % n_hist) * L
        for l in range(L):
            ring_l[slot + l] = ring_l[slot + l] + det_l[l]
            ring_r[slot + l] = ring_r[slot + l] + det_r[l]


@jit
def start_strut_parts(prm, deflection, spring_out, damper_out):
    """The FSAL strut parts at rest: spring and damper part of :func:`hpsweep.physics.strut.strut_forces` at
    ``deflection[w L + l]`` [m] and zero velocity with wheel ``w``'s coefficients, for the ``deflection.size // L`` wheels."""
    for w in range(deflection.size // L):
        sp = _read_strut(prm, P_WHEELS + w * WS + W_STRUT)
        for l in range(L):
            spring, damper, _ = strut_forces(deflection[w * L + l], 0.0, sp)
            spring_out[w * L + l] = spring
            damper_out[w * L + l] = damper


@jit
def advance_full_block(work, hist, params, keys, first_step, n_steps, warmup_steps, dt, n_hist, normals, accel, comfort,
                       tables):
    """Advance every trajectory of a whole-vehicle batch by ``n_steps``, in place.

    work : float64[P * G * N_FULL_WORK * LANES]; hist : float64[P * G * 2 * n_hist * LANES], each group's ring buffers
    of the left then the right track, random plus deterministic part (slot ``k mod n_hist`` holds step ``k``);
    params : float64[P, N_FULL_PARAM]; keys : as :func:`hpsweep.core.kernel.advance_block`; normals : scratch
    float64[N_STREAMS * 4 * (n_steps // 4 + 2) * LANES]; accel : scratch float64[2 * n_steps * LANES] (the seat's
    acceleration in rows ``2 k``); tables : :func:`hpsweep.road_input.pack_tables`'s; comfort : run the W_k / AP filters.
    """
    n_points = params.shape[0]
    n_groups = work.shape[0] // (n_points * N_FULL_WORK * L)
    stop = first_step + n_steps
    first_normal = FIRST_STEP_NORMAL + first_step
    first_block = first_normal // 4
    n_blocks = (first_normal + n_steps - 1) // 4 + 1 - first_block
    nb = 4 * n_blocks * L  # one stream's normals
    offset = first_normal - 4 * first_block
    h = 0.5 * dt
    inv_dt = 1.0 / dt
    n_streams = 1
    for p in range(n_points):
        n_streams = max(n_streams, int(params[p, P_STREAMS]))
    # scratch rows of one group: the step's start state, the stage state, four stages' rates, the end state and rates
    b0, sb, nbody, be = np.empty(N_BODY * L), np.empty(N_BODY * L), np.empty(N_BODY * L), np.empty(N_BODY * L)
    kb = np.empty((4, N_BODY * L))
    # each wheel's z_u, then (from TH) its strut's gas temperature ratio, in one row (see _rates_law)
    zu0, vu0, szu, svu, nzu, nvu = (np.empty(2 * MW * L), np.empty(MW * L), np.empty(2 * MW * L), np.empty(MW * L),
                                    np.empty(2 * MW * L), np.empty(MW * L))
    kzu, kvu = np.empty((4, 2 * MW * L)), np.empty((4, MW * L))
    ezu, evu, ps, pd_ = np.empty(2 * MW * L), np.empty(MW * L), np.empty(MW * L), np.empty(MW * L)
    rd = np.empty(3 * MW * L)  # the road under each wheel at t_k, t_k + dt/2, t_k + dt
    fz, my, mx = np.empty(L), np.empty(L), np.empty(L)
    coll = np.empty(L, dtype=np.bool_)
    alive = np.empty(L, dtype=np.bool_)
    total = np.empty(L)
    for g in range(n_groups):
        gk = keys[g * 2 * L:(g + 1) * 2 * L]
        for j in range(n_streams):
            fill_normals(gk, first_block + j * STREAM_BLOCK, normals[j * nb:(j + 1) * nb])
        for p in range(n_points):
            prm = params[p]
            b = (p * n_groups + g) * (N_FULL_WORK * L)
            lane = work[b: b + N_FULL_WORK * L]
            hb = (p * n_groups + g) * (2 * n_hist * L)
            ring_l = hist[hb: hb + n_hist * L]
            ring_r = hist[hb + n_hist * L: hb + 2 * n_hist * L]
            n_axles = int(prm[P_N_ARB])  # the anti-roll bars' axles: wheels 2 i, 2 i + 1
            nw = int(prm[P_N_WHEELS])
            streams = int(prm[P_STREAMS])
            phi, q, v = prm[P_PHI], prm[P_Q], prm[P_SPEED]
            c_z0, c_y, c_z1, c_h = prm[P_CZ0], prm[P_CY], prm[P_CZ1], prm[P_CH]
            s_z, s_y, d_z, d_y = prm[P_SZ], prm[P_SY], prm[P_DZ], prm[P_DY_]
            deterministic = prm[P_PROF + 1] > 2.0 or prm[P_RPROF + 1] > 2.0 or prm[P_OBS + 1] > 2.0
            seated = prm[P_INV_SEAT] > 0.0
            xd, yd = prm[P_DX], prm[P_DY]
            trav = prm[P_SEAT_TRAVEL]
            hot = False  # some strut with the thermal gas law (docs/model.md §11)
            for w in range(nw):
                sp = _read_strut(prm, P_WHEELS + w * WS + W_STRUT)
                hot = hot or sp.inv_tau > 0.0 or sp.gm1 > 0.0
            for k in range(first_step, stop):
                sampled = k >= warmup_steps
                row = (offset + k - first_step) * L
                new = ((k + 1) % n_hist) * L
                # The tracks at the step end: the random part's recursions, plus the deterministic part.
                if deterministic:
                    _track_deterministic(ring_l, ring_r, new, tables, prm, lane, v * ((k + 1) * dt))
                else:
                    for l in range(L):
                        ring_l[new + l] = 0.0
                        ring_r[new + l] = 0.0
                if streams == 1:  # identical tracks: the one-track road
                    for l in range(L):
                        z1 = road_update(lane[R_ROAD * L + l], normals[row + l], phi, q)
                        lane[R_ROAD * L + l] = z1
                        ring_l[new + l] = z1 + ring_l[new + l]
                        ring_r[new + l] = z1 + ring_r[new + l]
                elif streams == 2:  # n_c = inf: s = s_z z_1, d = d_z z_2
                    for l in range(L):
                        z1 = road_update(lane[R_ROAD * L + l], normals[row + l], phi, q)
                        z2 = road_update(lane[(R_ROAD + 1) * L + l], normals[nb + row + l], phi, q)
                        lane[R_ROAD * L + l] = z1
                        lane[(R_ROAD + 1) * L + l] = z2
                        s, d = s_z * z1, d_z * z2
                        ring_l[new + l] = (s + d) + ring_l[new + l]
                        ring_r[new + l] = (s - d) + ring_r[new + l]
                else:
                    for l in range(L):
                        z1o, z2o = lane[R_ROAD * L + l], lane[(R_ROAD + 1) * L + l]
                        y1o, y2o = lane[(R_ROAD + 2) * L + l], lane[(R_ROAD + 3) * L + l]
                        z1 = road_update(z1o, normals[row + l], phi, q)
                        z2 = road_update(z2o, normals[nb + row + l], phi, q)
                        y1 = c_z0 * z1o + c_y * y1o + c_z1 * z1 + c_h * normals[2 * nb + row + l]
                        y2 = c_z0 * z2o + c_y * y2o + c_z1 * z2 + c_h * normals[3 * nb + row + l]
                        lane[R_ROAD * L + l] = z1
                        lane[(R_ROAD + 1) * L + l] = z2
                        lane[(R_ROAD + 2) * L + l] = y1
                        lane[(R_ROAD + 3) * L + l] = y2
                        s, d = s_z * z1 + s_y * y1, d_z * z2 + d_y * y2
                        ring_l[new + l] = (s + d) + ring_l[new + l]
                        ring_r[new + l] = (s - d) + ring_r[new + l]
                # The road under each wheel at the stage times, and each wheel's controller at the step start.
                for w in range(nw):
                    base = P_WHEELS + w * WS
                    dly = prm[base + W_DELAY]
                    ring = ring_l if prm[base + W_SIDE] < 0.5 else ring_r
                    a0, c0, w0 = _slots(k - dly, n_hist)
                    a1, c1, w1 = _slots(k + 0.5 - dly, n_hist)
                    a2, c2, w2 = _slots(k + 1.0 - dly, n_hist)
                    o = w * L
                    for l in range(L):
                        rd[o + l] = ring[a0 + l] * (1.0 - w0) + ring[c0 + l] * w0
                        rd[MW * L + o + l] = ring[a1 + l] * (1.0 - w1) + ring[c1 + l] * w1
                        rd[2 * MW * L + o + l] = ring[a2 + l] * (1.0 - w2) + ring[c2 + l] * w2
                    x, y = prm[base + W_X], prm[base + W_Y]
                    cp = _read_control(prm, base + W_CONTROL)
                    for l in range(L):
                        pv = lane[(R_Z + 1) * L + l] + x * lane[(R_Z + 3) * L + l] + y * lane[(R_Z + 5) * L + l]
                        sv, fa = controller_update(lane[(R_SCALE + w) * L + l], lane[(R_FORCE + w) * L + l], pv,
                                                   lane[(R_VU + w) * L + l], lane[(R_DAMPER + w) * L + l], cp)
                        lane[(R_SCALE + w) * L + l] = sv
                        lane[(R_FORCE + w) * L + l] = fa
                # RK4 (hpsweep.core.rk4): stage 1 from the FSAL parts, stages 2-4 through the strut law.
                for i in range(N_BODY * L):
                    b0[i] = lane[R_Z * L + i]
                for i in range(nw * L):
                    zu0[i] = lane[R_ZU * L + i]
                    vu0[i] = lane[R_VU * L + i]
                    zu0[TH + i] = lane[R_TEMP * L + i]
                for l in range(L):
                    coll[l] = False
                _model_rk4(b0, zu0, vu0, rd, prm, nw, n_axles, lane, ps, pd_, sb, szu, svu, kb, kzu, kvu, fz, my, mx, coll, h,
                           dt, nbody, nzu, nvu, hot)
                # The rates at the step end: the FSAL parts of the next step and the accelerations sampled now.
                _rates(nbody, nzu, nvu, rd, 2 * MW * L, prm, nw, n_axles, lane, ps, pd_, be, ezu, evu, fz, my, mx, coll)
                for l in range(L):
                    total[l] = 0.0
                for i in range(N_BODY):
                    for l in range(L):
                        total[l] += nbody[i * L + l]
                for w in range(nw):
                    for l in range(L):
                        total[l] += nzu[w * L + l] + nvu[w * L + l] + ps[w * L + l]
                if hot:
                    for i in range(nw * L):
                        total[i % L] += nzu[TH + i]
                for l in range(L):
                    resolved = _collapse_resolved_in_lane(b0, zu0, vu0, prm, nw, dt, l) if coll[l] else False
                    s_, ok_ = settle_status(lane[R_STATUS * L + l], coll[l], resolved, total[l])
                    lane[R_STATUS * L + l] = s_
                    alive[l] = ok_
                for i in range(N_BODY):
                    for l in range(L):
                        lane[(R_Z + i) * L + l] = nbody[i * L + l] if alive[l] else 0.0
                # The seat's (or the driver's point's) acceleration, pitch and roll.
                for l in range(L):
                    use = alive[l] & sampled
                    if seated:
                        ad = be[7 * L + l]
                    else:
                        ad = be[L + l] + xd * be[3 * L + l] + yd * be[5 * L + l]
                    accel[(2 * (k - first_step)) * L + l] = ad if alive[l] else 0.0
                    lane[R_BA2 * L + l] += ad * ad if use else 0.0
                    lane[R_PITCH2 * L + l] += be[3 * L + l] * be[3 * L + l] if use else 0.0
                    lane[R_ROLL2 * L + l] += be[5 * L + l] * be[5 * L + l] if use else 0.0
                    u = nbody[6 * L + l] - (nbody[l] + xd * nbody[2 * L + l] + yd * nbody[4 * L + l])
                    lane[R_SEAT_X2 * L + l] += u * u if (use & seated) else 0.0
                    lane[R_SEAT_STOP * L + l] += 1.0 if (use & seated & (abs(u) > trav)) else 0.0
                if hot:  # each strut's gas temperature (the polytropic law's stays 1)
                    for i in range(nw * L):
                        lane[R_TEMP * L + i] = nzu[TH + i] if alive[i % L] else 1.0
                # Each wheel: its state, FSAL parts and metrics.
                for w in range(nw):
                    base = P_WHEELS + w * WS
                    x, y, kt = prm[base + W_X], prm[base + W_Y], prm[base + W_KT]
                    ty = _read_tyre(prm, base + W_TYRE)
                    st0, top0, sc0, sr0 = prm[base + W_STROKE], prm[base + W_TOP], prm[base + W_STOP_C], -prm[base + W_STOP_R]
                    li0, it0 = prm[base + W_LIFT], prm[base + W_INV_TYRE]
                    o = w * L
                    for l in range(L):
                        ok = alive[l]
                        use = ok & sampled
                        zn, vn = nzu[o + l], nvu[o + l]
                        lane[(R_ZU + w) * L + l] = zn if ok else 0.0
                        lane[(R_VU + w) * L + l] = vn if ok else 0.0
                        lane[(R_SPRING + w) * L + l] = ps[o + l] if ok else 0.0
                        lane[(R_DAMPER + w) * L + l] = pd_[o + l] if ok else 0.0
                        s = zn - (nbody[l] + x * nbody[2 * L + l] + y * nbody[4 * L + l])
                        t = zn - rd[2 * MW * L + o + l]
                        lane[(R_X2 + w) * L + l] += s * s if use else 0.0
                        lane[(R_DTD2 + w) * L + l] += t * t if use else 0.0
                        i = (R_PEAK + w) * L + l
                        lane[i] = abs(s) if (use & (abs(s) > lane[i])) else lane[i]
                        lane[(R_EXCEED + w) * L + l] += 1.0 if (use & (abs(s) > st0)) else 0.0
                        lane[(R_LIFT + w) * L + l] += 1.0 if (use & (t > li0)) else 0.0
                        lane[(R_STOP + w) * L + l] += 1.0 if (use & ((s > sc0) | (s < sr0))) else 0.0
                        lane[(R_TOP + w) * L + l] += 1.0 if (use & (s < top0)) else 0.0
                        yv = tyre_force_deviation(t, kt, ty) * it0
                        lane[(R_TYRE2 + w) * L + l] += yv * yv if use else 0.0
                        lane[(R_RIM + w) * L + l] += 1.0 if (use & (t < ty.d_rim)) else 0.0
                        sv, fa = lane[(R_SCALE + w) * L + l], lane[(R_FORCE + w) * L + l]
                        wv = (nbody[L + l] + x * nbody[3 * L + l] + y * nbody[5 * L + l]) - vn
                        lane[(R_DPOWER + w) * L + l] += (sv * pd_[o + l]) * wv if use else 0.0
                        lane[(R_SCALE_SUM + w) * L + l] += sv if use else 0.0
                        s_old = zu0[o + l] - (b0[l] + x * b0[2 * L + l] + y * b0[4 * L + l])
                        lane[(R_APOWER + w) * L + l] += fa * ((s_old - s) * inv_dt) if use else 0.0
                        lane[(R_FORCE2 + w) * L + l] += fa * fa if use else 0.0
                # The linear twin on the same roads (a control variate, docs/model.md §1.6): RK4 through the linear laws.
                # It never fails, so it runs on in a failed lane (whose columns are NaN).
                for i in range(N_BODY * L):
                    b0[i] = lane[R_TWIN * L + i]
                for i in range(nw * L):
                    zu0[i] = lane[R_TWIN_ZU * L + i]
                    vu0[i] = lane[R_TWIN_VU * L + i]
                _twin_rk4(b0, zu0, vu0, rd, prm, nw, n_axles, lane, ps, pd_, sb, szu, svu, kb, kzu, kvu, fz, my, mx, coll, h,
                          dt, nbody, nzu, nvu, False)
                for i in range(N_BODY * L):
                    lane[R_TWIN * L + i] = nbody[i]
                for i in range(nw * L):
                    lane[R_TWIN_ZU * L + i] = nzu[i]
                    lane[R_TWIN_VU * L + i] = nvu[i]
                _twin_rates(nbody, nzu, nvu, rd, 2 * MW * L, prm, nw, n_axles, lane, ps, pd_, be, ezu, evu, fz, my, mx,
                            coll)
                for l in range(L):
                    if seated:
                        ad = be[7 * L + l]
                    else:
                        ad = be[L + l] + xd * be[3 * L + l] + yd * be[5 * L + l]
                    accel[(2 * (k - first_step) + 1) * L + l] = ad
                    lane[R_TWIN_BA2 * L + l] += ad * ad if sampled else 0.0
                    lane[R_TWIN_PITCH2 * L + l] += be[3 * L + l] * be[3 * L + l] if sampled else 0.0
                    lane[R_TWIN_ROLL2 * L + l] += be[5 * L + l] * be[5 * L + l] if sampled else 0.0
                for w in range(nw):
                    base = P_WHEELS + w * WS
                    x, y = prm[base + W_X], prm[base + W_Y]
                    o = w * L
                    for l in range(L):
                        s = nzu[o + l] - (nbody[l] + x * nbody[2 * L + l] + y * nbody[4 * L + l])
                        t = nzu[o + l] - rd[2 * MW * L + o + l]
                        lane[(R_TWIN_X2 + w) * L + l] += s * s if sampled else 0.0
                        lane[(R_TWIN_DTD2 + w) * L + l] += t * t if sampled else 0.0
            # The quarter car's ride filters on the seat's acceleration (rows 2 k) and the twin's (rows 2 k + 1).
            shock_peak_loop(lane, accel, prm, P_FILTERS, R_FILT, R_SHOCKPEAK, first_step, n_steps, warmup_steps, 2)
            if comfort:
                comfort_and_twin_loop(lane, accel, prm, P_FILTERS, R_FILT, R_WK2, R_WK4, R_WKPEAK, R_AP2, R_TWIN_FILT,
                                      R_TWIN_WK2, R_TWIN_AP2, first_step, n_steps, warmup_steps)
