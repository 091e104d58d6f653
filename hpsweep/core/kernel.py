"""Fixed-step RK4 for the quarter car, batched across trajectories (docs/model.md §1.3, §1.5).

Layout
------
A batch is ``P`` parameter points x ``S`` seeds, the seeds in groups of
``LANES``. The time loop runs inside the (point, group) loops and the
innermost loop runs over the lanes of one group: the point's parameters are
loop-invariant scalars and the road noise of a step is one row shared by
every point (common random numbers), so LLVM vectorises across trajectories.
The noise is computed in the kernel from counter-based streams
(:mod:`hpsweep.core.noise`), vectorised across the lanes as well.

Unit-free arrays only; :mod:`hpsweep.engine` packs and validates.

The suspension force ``F`` at the current state is carried between steps
(first-same-as-last): it is the k1 stage of the next step and the body
acceleration sample of this one, so a step costs four force evaluations.
"""

from __future__ import annotations

import numpy as np

from .._numba import jit, record_reader
from .filters import N_COEF, comfort_and_twin_loop, shock_peak_loop  # noqa: F401
from .layout import (BOTTOMED_OUT, N_AP_SECTIONS, N_COMFORT_SECTIONS, N_SECTIONS, N_SHOCK_SECTIONS,  # noqa: F401
                     N_WK_SECTIONS, NON_FINITE, OK, PARAMS, STATUS_NAMES, WORK)
from .rk4 import rk4_combine, rk4_combine_f32
from .noise import FIRST_STEP_NORMAL, LANES, fill_normals, stream_keys
from ..physics.control import CONTROL_LAWS_F32, controller_update
from ..physics.strut import STRUT_LAWS_F32, strut_forces, strut_forces_frictionless, tyre_force_deviation
from ..vecmath import max2, min2, to_int64

P_INV_MS, P_INV_MU, P_KT = PARAMS.inv_ms, PARAMS.inv_mu, PARAMS.kt
P_TYRE, P_INV_TYRE = PARAMS.tyre, PARAMS.inv_tyre
P_STRUT, P_CONTROL = PARAMS.strut, PARAMS.control
P_TWIN_K, P_TWIN_C = PARAMS.twin_k, PARAMS.twin_c
P_STROKE, P_LIFT, P_TOP, P_STOP_C, P_STOP_R = PARAMS.stroke, PARAMS.lift, PARAMS.top, PARAMS.stop_c, PARAMS.stop_r
P_PHI, P_Q, P_SIGMA, P_SPEED = PARAMS.phi, PARAMS.q, PARAMS.sigma, PARAMS.speed
P_PROF_BASE, P_PROF_N, P_PROF_S0, P_PROF_INV_DS = PARAMS.prof_base, PARAMS.prof_n, PARAMS.prof_s0, PARAMS.prof_inv_ds
P_OBS_BASE, P_OBS_N, P_OBS_S0, P_OBS_INV_DS = PARAMS.obs_base, PARAMS.obs_n, PARAMS.obs_s0, PARAMS.obs_inv_ds
P_FILTERS = PARAMS.filters
N_PARAM = PARAMS.size
assert (P_PROF_N, P_PROF_S0, P_PROF_INV_DS, P_OBS_BASE, P_OBS_N, P_OBS_S0, P_OBS_INV_DS) == tuple(
    range(P_PROF_BASE + 1, P_PROF_BASE + 8)), "deterministic_lanes reads the table slots in this order"

W_ZS, W_VS, W_ZU, W_VU, W_ZR, W_F = WORK.zs, WORK.vs, WORK.zu, WORK.vu, WORK.zr, WORK.f
W_DAMPER, W_SCALE, W_FORCE = WORK.damper, WORK.scale, WORK.force
W_SCALE_SUM, W_DPOWER, W_APOWER, W_FORCE2 = WORK.scale_sum, WORK.dpower, WORK.apower, WORK.force2
W_TWIN, W_TWIN_BA2, W_TWIN_X2, W_TWIN_DTD2 = WORK.twin, WORK.twin_ba2, WORK.twin_x2, WORK.twin_dtd2
W_TWIN_FILT, W_TWIN_WK2, W_TWIN_AP2 = WORK.twin_filt, WORK.twin_wk2, WORK.twin_ap2
W_FILT = WORK.filt
W_BA2, W_X2, W_DTD2, W_PEAK, W_EXCEED, W_LIFT = WORK.ba2, WORK.x2, WORK.dtd2, WORK.peak, WORK.exceed, WORK.lift
W_STOP, W_TOP, W_TYRE2, W_RIM = WORK.stop, WORK.top, WORK.tyre2, WORK.rim
W_WK2, W_WK4, W_WKPEAK, W_AP2, W_SHOCKPEAK = WORK.wk2, WORK.wk4, WORK.wkpeak, WORK.ap2, WORK.shockpeak
W_OFFSET, W_DET, W_STATUS = WORK.offset, WORK.det, WORK.status
N_WORK = WORK.size
# LANES (trajectories per group) is a compile-time constant so row offsets are known to LLVM.
SUB_STEPS = 64  # steps of noise generated at a time: 64 x 16 lanes x 8 B = 8 KiB, in L1
NORMALS_SCRATCH = (SUB_STEPS // 4 + 2) * 4 * LANES  # the sub-block may straddle block boundaries

# --- trace channels --------------------------------------------------------------
TRACE_CHANNELS = {"z_s": "m", "z_u": "m", "z_r": "m", "x": "m", "v": "m/s", "a_s": "m/s^2", "a_u": "m/s^2",
                  "spring_force": "N", "damper_force": "N", "tyre_force": "N", "v_s": "m/s", "v_u": "m/s",
                  "valve_scale": "1", "actuator_force": "N"}  # the trace's columns in order, each with its unit
N_TRACE = len(TRACE_CHANNELS)


@jit(inline="always")
def passive_force(spring, damper, scale, force):
    """The passive suspension force on the body from the strut's spring and damper parts [N] (docs/model.md §1.3):
    ``spring - damper`` (``scale`` and ``force`` are not used)."""
    return spring - damper


@jit(inline="always")
def controlled_force(spring, damper, scale, force):
    """The controlled suspension force on the body [N] (docs/model.md §7): ``spring - s damper + F_a`` with the valve
    scale ``s`` [-] and the actuator force ``F_a`` [N] held over the step; with ``s = 1`` and ``F_a = 0`` it is
    :func:`passive_force` bit for bit (``1 x`` and ``x + 0`` are exact)."""
    return spring - scale * damper + force


def _steppers(ftype, strut_forces, tyre_force_deviation, rk4_combine, controlled=False):
    """:func:`settle_status`, :func:`strut_force`, :func:`rk4_step` and :func:`collapse_resolved` in the float type ``ftype``, from that
    type's strut laws (:func:`hpsweep.physics.strut.strut_laws`) and RK4 update (one source for both precisions).

    ``controlled`` (a compile-time constant) chooses the suspension force: ``F_gas - W + F_stop - F_d``
    (passive) or ``F_gas - W + F_stop - s F_d + F_a`` with the valve scale ``s`` and the actuator force
    ``F_a`` held over the step (docs/model.md §7); with ``s = 1``, ``F_a = 0`` both give the same bits."""
    half, inf = ftype(0.5), ftype(np.inf)
    ok, bottomed_out, non_finite = ftype(OK), ftype(BOTTOMED_OUT), ftype(NON_FINITE)

    @jit(inline="always")
    def settle_status(st, collapsed, resolved, total):
        """A lane's status after a step, and whether it is still alive: ``BOTTOMED_OUT`` when a strut collapsed in a
        step that resolved it (``resolved``: :func:`collapse_resolved` of the struts at the step start),
        ``NON_FINITE`` when a strut collapsed in a step that did not (the integration blew up: a step too long for
        the motion, docs/model.md §1.5) or ``total`` (the sum of the new states) is not finite; a failed status
        stays."""
        st = (bottomed_out if resolved else non_finite) if (collapsed & (st == ok)) else st
        st = non_finite if ((not abs(total) < inf) & (st == ok)) else st
        return st, st == ok

    @jit(inline="always")
    def collapse_resolved(x, v, alpha, dt):
        """Whether a strut at deflection ``x`` [m] (compression positive) and stroke speed ``v`` [m/s] at a step's start
        can collapse in a step ``dt`` [s] the integration resolves: its gas volume already under half the static
        one (``u = 1 - a x / H0 < 1/2``, ``alpha = a / H0`` [1/m], docs/model.md §1.1) and its speed moving it by
        less than half the gas column in the step (``|alpha v dt| < 1/2``). What tells a strut driven into its
        collapse from an integration that jumped there (:func:`settle_status`)."""
        return (alpha * x > half) & (abs(alpha * v * dt) < half)

    combine = controlled_force if controlled else passive_force

    @jit(inline="always")
    def strut_force(zs, vs, zu, vu, scale, force, fp):
        """Suspension force on the body (docs/model.md §1.3, §4, §7), its spring and damper parts and the collapse flag."""
        spring, damper, collapsed = strut_forces(zu - zs, vs - vu, fp)
        return combine(spring, damper, scale, force), spring, damper, collapsed

    @jit(inline="always")
    def _stage(zs, vs, zu, vu, a, dzs, dvs, dzu, dvu, zr, scale, force, inv_ms, inv_mu, kt, tyre, fp):
        """RK4 stage at ``y + a k``: the rates there ``(ż_s, z̈_s, ż_u, z̈_u)``, and the collapse flag."""
        zs_a, vs_a, zu_a, vu_a = zs + a * dzs, vs + a * dvs, zu + a * dzu, vu + a * dvu
        f, _, _, collapsed = strut_force(zs_a, vs_a, zu_a, vu_a, scale, force, fp)
        return vs_a, f * inv_ms, vu_a, (tyre_force_deviation(zu_a - zr, kt, tyre) - f) * inv_mu, collapsed

    @jit(inline="always")
    def rk4_step(zs, vs, zu, vu, f, scale, force, zr0, zrm, zr1, dt, inv_ms, inv_mu, kt, tyre, fp):
        """One classical RK4 step of the four vehicle states (docs/model.md §1.5; :mod:`hpsweep.core.rk4`).

        ``f`` is the suspension force at the current state (FSAL), ``scale`` and ``force`` the valve scale
        and actuator force held over the step (ignored by the passive kernel), ``zr0, zrm, zr1`` the road
        at the stage times t, t+dt/2, t+dt. Returns the new state, the suspension force there with its
        spring and damper parts, and whether any stage collapsed the gas.
        """
        h = half * dt
        k1 = (vs, f * inv_ms, vu, (tyre_force_deviation(zu - zr0, kt, tyre) - f) * inv_mu)
        v2, a2s, u2, a2u, c2 = _stage(zs, vs, zu, vu, h, k1[0], k1[1], k1[2], k1[3], zrm, scale, force, inv_ms, inv_mu,
                                      kt, tyre, fp)
        v3, a3s, u3, a3u, c3 = _stage(zs, vs, zu, vu, h, v2, a2s, u2, a2u, zrm, scale, force, inv_ms, inv_mu, kt, tyre,
                                      fp)
        v4, a4s, u4, a4u, c4 = _stage(zs, vs, zu, vu, dt, v3, a3s, u3, a3u, zr1, scale, force, inv_ms, inv_mu, kt, tyre,
                                      fp)
        zs_n = rk4_combine(zs, k1[0], v2, v3, v4, dt)
        vs_n = rk4_combine(vs, k1[1], a2s, a3s, a4s, dt)
        zu_n = rk4_combine(zu, k1[2], u2, u3, u4, dt)
        vu_n = rk4_combine(vu, k1[3], a2u, a3u, a4u, dt)
        f_n, spring_n, damper_n, c5 = strut_force(zs_n, vs_n, zu_n, vu_n, scale, force, fp)
        return zs_n, vs_n, zu_n, vu_n, f_n, spring_n, damper_n, c2 | c3 | c4 | c5

    return settle_status, strut_force, rk4_step, collapse_resolved


settle_status, strut_force, rk4_step, collapse_resolved = _steppers(np.float64, strut_forces, tyre_force_deviation, rk4_combine)
_, controlled_strut_force, controlled_rk4_step, _ = _steppers(np.float64, strut_forces, tyre_force_deviation, rk4_combine,
                                                           controlled=True)
_STEPPERS_F32 = _steppers(np.float32, STRUT_LAWS_F32[3], STRUT_LAWS_F32[4], rk4_combine_f32)
_CONTROLLED_STEPPERS_F32 = _steppers(np.float32, STRUT_LAWS_F32[3], STRUT_LAWS_F32[4], rk4_combine_f32, controlled=True)
# ... of a strut without seal friction (F_c = 0): the same bits without the friction's exponential (about a quarter
# of the quarter car's step, docs/benchmarks.md). Kernels of their own (the *_no_friction entry points below): a
# batch with no friction at any point runs them, and compiles only them.
_FREE = [_steppers(ftype, law, tyre, combine, controlled=c)[2]
         for ftype, law, tyre, combine in ((np.float64, strut_forces_frictionless, tyre_force_deviation, rk4_combine),
                                           (np.float32, STRUT_LAWS_F32[7], STRUT_LAWS_F32[4], rk4_combine_f32))
         for c in (False, True)]
_RK4_FREE, _CONTROLLED_RK4_FREE, _RK4_FREE_F32, _CONTROLLED_RK4_FREE_F32 = _FREE


@jit(inline="always")
def store_states(lane, row, l, values, alive):
    """Write the tuple ``values`` to rows ``row, row + 1, ...`` of lane ``l``. A failed lane (not ``alive``) is
    frozen at zero (the pitch plane's kernel; the quarter car's lets a failed lane run on, unused)."""
    for i in range(len(values)):
        lane[(row + i) * LANES + l] = values[i] if alive else 0.0


def new_work(n_points: int, n_groups: int) -> np.ndarray:
    """A zeroed work array ``[P, G, N_WORK, LANES]`` (pass its flat view to :func:`advance_block`)."""
    return np.zeros((n_points, n_groups, N_WORK, LANES))


def work_rows(work: np.ndarray, n_seeds: int) -> np.ndarray:
    """The work array as ``[N_WORK, P, seeds]``: row ``W_*`` of every trajectory, padding lanes dropped."""
    n_points, n_groups = work.shape[:2]
    return work.transpose(2, 0, 1, 3).reshape(N_WORK, n_points, n_groups * LANES)[:, :, :n_seeds]


def seed_group_keys(seed: int, first_seed: int, stop_seed: int) -> tuple[int, np.ndarray]:
    """``(lane groups, their noise keys)`` of trajectories ``first_seed .. stop_seed-1`` under master seed ``seed``, in
    the kernels' flat ``[G, 2, LANES]`` order (:func:`group_keys`). Padding lanes get key (0, 0): a valid stream whose
    results are discarded."""
    n_seeds = stop_seed - first_seed
    n_groups = -(-n_seeds // LANES)
    keys = np.zeros((n_groups * LANES, 2), dtype=np.uint64)
    keys[:n_seeds] = stream_keys(seed, first_seed, stop_seed)
    return n_groups, group_keys(keys)


def group_keys(keys: np.ndarray) -> np.ndarray:
    """Noise keys ``[seeds, 2]`` (padded to whole groups) in the kernel's flat ``[G, 2, LANES]`` order."""
    n_groups = keys.shape[0] // LANES
    return np.ascontiguousarray(keys.reshape(n_groups, LANES, 2).transpose(0, 2, 1)).reshape(-1)


@jit(inline="always")
def road_update(z, xi, phi, q):
    """Exact update of the road process over one step (docs/model.md §1.4)."""
    return phi * z + q * xi


@jit(inline="always")
def table_value(tables, base, n, s0, inv_ds, s):
    """Linear interpolation of the uniform table ``tables[base : base + n]`` (first sample at ``s0`` [m],
    spacing ``1 / inv_ds`` [m]) at distance ``s`` [m]; held at the end values outside the table."""
    u = min2(max2((s - s0) * inv_ds, 0.0), n - 1.0)
    j, last = to_int64(u), to_int64(n) - 2
    j = last if last < j else j  # min(int(u), int(n) - 2), with no call in a lane loop
    f = u - j
    a = tables[base + j]
    return a + f * (tables[base + j + 1] - a)


@jit(inline="always")
def deterministic_road(tables, prm, offset, t):
    """Profile (at ``offset + v t``) plus obstacle (at ``v t``) [m] at time ``t`` [s] (docs/model.md §6)."""
    s = prm[P_SPEED] * t
    profile = table_value(tables, int(prm[P_PROF_BASE]), prm[P_PROF_N], prm[P_PROF_S0], prm[P_PROF_INV_DS], offset + s)
    return profile + table_value(tables, int(prm[P_OBS_BASE]), prm[P_OBS_N], prm[P_OBS_S0], prm[P_OBS_INV_DS], s)


@jit
def deterministic_road_series(tables, prm, offset, dt, out):
    """:func:`deterministic_road` at ``t = k dt`` for ``k = 0 .. out.size - 1`` (for traces and tests)."""
    for k in range(out.size):
        out[k] = deterministic_road(tables, prm, offset, k * dt)


@jit
def road_recursion(z, xi, phi, q):
    """Road heights ``z[1:]`` from ``z[0]`` and innovations ``xi`` (same arithmetic as the batch)."""
    for k in range(xi.size):
        z[k + 1] = road_update(z[k], xi[k], phi, q)


@jit(inline="always")
def linear_strut_force(deflection, velocity, k, c):
    """The linear twin's strut force on the body [N] (docs/model.md §1.6): ``k x - c v`` at deflection ``x`` [m] and
    strut velocity ``v`` (body minus wheel) [m/s], stiffness ``k`` [N/m], damping ``c`` [N s/m]; both kernels' twins."""
    return k * deflection - c * velocity


@jit(inline="always")
def twin_rates(zs, vs, zu, vu, zr, inv_ms, inv_mu, kt, k, c):
    """Rates ``(ż_s, z̈_s, ż_u, z̈_u)`` of the linear twin (docs/model.md §1.6): strut ``k x - c v``, a tyre that never
    leaves the ground."""
    f = linear_strut_force(zu - zs, vs - vu, k, c)
    return vs, f * inv_ms, vu, (kt * (zr - zu) - f) * inv_mu


@jit(inline="always")
def twin_step(zs, vs, zu, vu, zr0, zrm, zr1, dt, inv_ms, inv_mu, kt, k, c):
    """One RK4 step of the linear twin on the model's road (the same stage times and road values as :func:`rk4_step`):
    the linear map :func:`hpsweep.twin.rk4_linear_map` describes exactly."""
    h = 0.5 * dt
    v1, a1, u1, b1 = twin_rates(zs, vs, zu, vu, zr0, inv_ms, inv_mu, kt, k, c)
    v2, a2, u2, b2 = twin_rates(zs + h * v1, vs + h * a1, zu + h * u1, vu + h * b1, zrm, inv_ms, inv_mu, kt, k, c)
    v3, a3, u3, b3 = twin_rates(zs + h * v2, vs + h * a2, zu + h * u2, vu + h * b2, zrm, inv_ms, inv_mu, kt, k, c)
    v4, a4, u4, b4 = twin_rates(zs + dt * v3, vs + dt * a3, zu + dt * u3, vu + dt * b3, zr1, inv_ms, inv_mu, kt, k, c)
    return (rk4_combine(zs, v1, v2, v3, v4, dt), rk4_combine(vs, a1, a2, a3, a4, dt),
            rk4_combine(zu, u1, u2, u3, u4, dt), rk4_combine(vu, b1, b2, b3, b4, dt))


def twin_map_for(ftype):
    """:func:`twin_map` with its 24 numbers rounded to ``ftype`` (found in float64 either way). Not inlined: it runs
    once per point and sub-block, outside the lane loop, and its six inlined RK4 steps added 2-4 s (a quarter) to the
    kernel's first compile in every variant that inlined it."""

    @jit
    def twin_map(dt, inv_ms, inv_mu, kt, k, c):
        """The linear twin's RK4 step as its linear map (docs/model.md §1.6): ``x' = x + (M - I) x + N0 r0 + N1 r1``
        over a road linear from ``r0`` to ``r1`` (midpoint ``(r0 + r1) / 2``), as the 24 numbers
        ``(M - I row by row, N0, N1)``, found by taking the float64 :func:`twin_step` from the unit states and roads
        (the map :func:`hpsweep.twin.rk4_linear_map` computes). Arguments as :func:`twin_step`'s, float64. A step is
        then 24 multiply-adds (:func:`twin_map_step`), not the RK4's four rate evaluations. ``M - I`` (entries of order
        ``dt``), not ``M`` (near 1), is what is rounded to ``ftype``: float32's rounding of ``M`` itself moved the
        twin's damping per step, and its mean squares, by 5e-5 relative."""
        cols = (twin_step(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dt, inv_ms, inv_mu, kt, k, c),
                twin_step(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, dt, inv_ms, inv_mu, kt, k, c),
                twin_step(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, dt, inv_ms, inv_mu, kt, k, c),
                twin_step(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, dt, inv_ms, inv_mu, kt, k, c))
        n0 = twin_step(0.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, dt, inv_ms, inv_mu, kt, k, c)
        n1 = twin_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0, dt, inv_ms, inv_mu, kt, k, c)
        m = (cols[0][0] - 1.0, cols[1][0], cols[2][0], cols[3][0], cols[0][1], cols[1][1] - 1.0, cols[2][1],
             cols[3][1], cols[0][2], cols[1][2], cols[2][2] - 1.0, cols[3][2], cols[0][3], cols[1][3], cols[2][3],
             cols[3][3] - 1.0,
             n0[0], n0[1], n0[2], n0[3], n1[0], n1[1], n1[2], n1[3])
        return (ftype(m[0]), ftype(m[1]), ftype(m[2]), ftype(m[3]), ftype(m[4]), ftype(m[5]), ftype(m[6]),
                ftype(m[7]), ftype(m[8]), ftype(m[9]), ftype(m[10]), ftype(m[11]), ftype(m[12]), ftype(m[13]),
                ftype(m[14]), ftype(m[15]), ftype(m[16]), ftype(m[17]), ftype(m[18]), ftype(m[19]), ftype(m[20]),
                ftype(m[21]), ftype(m[22]), ftype(m[23]))

    return twin_map


twin_map = twin_map_for(np.float64)
twin_map_f32 = twin_map_for(np.float32)
TWIN_MAPS = {np.float64: twin_map, np.float32: twin_map_f32}


@jit(inline="always")
def twin_map_step(zs, vs, zu, vu, r0, r1, m):
    """One step of the linear twin through its map ``m`` (:func:`twin_map`): the RK4 step :func:`twin_step` on a road
    from ``r0`` to ``r1``, to rounding."""
    return (zs + (m[0] * zs + m[1] * vs + m[2] * zu + m[3] * vu + m[16] * r0 + m[20] * r1),
            vs + (m[4] * zs + m[5] * vs + m[6] * zu + m[7] * vu + m[17] * r0 + m[21] * r1),
            zu + (m[8] * zs + m[9] * vs + m[10] * zu + m[11] * vu + m[18] * r0 + m[22] * r1),
            vu + (m[12] * zs + m[13] * vs + m[14] * zu + m[15] * vu + m[19] * r0 + m[23] * r1))


def _lane_loop(ftype, settle_status, collapse_resolved, rk4_step, tyre_force_deviation, controller_update, lanes=LANES, controlled=False):
    """The lane loop :func:`_advance_group` in the float type ``ftype`` over ``lanes`` lanes, from that type's
    step functions (:func:`_steppers`): one source for both precisions and for the passive and the controlled
    strut (``controlled``, a compile-time constant: the controller of :mod:`hpsweep.physics.control` runs at the
    start of each step). Its ``lane`` block (``[N_WORK, lanes]``), noise, deterministic road and ``accel``
    (``[2 n_steps, lanes]``: the model's and the twin's rows) are ``ftype`` arrays; the parameters are read from the
    float64 ``prm`` and rounded once."""
    # accel rows per step: the model's acceleration, and the linear twin's beside it (interleaved, so that LLVM sees
    # two stores a constant distance apart: at a distance of n_steps rows the loop no longer vectorised, 6.5x slower)
    stride = 2
    zero, half, one = ftype(0.0), ftype(0.5), ftype(1.0)
    read_tyre, read_strut, read_control = (record_reader(PARAMS.record(slot), ftype) for slot in ("tyre", "strut",
                                                                                                 "control"))
    twin_map = TWIN_MAPS[ftype]

    @jit(inline="always")
    def advance_group(lane, xi, dets, accel, prm, first_step, n_steps, warmup_steps, dt):
        """Advance the ``lanes`` trajectories of one point by ``n_steps``.

        ``lane`` is their ``[N_WORK, lanes]`` block (a group of the work array, or the float32 block of two),
        ``xi`` the ``[n_steps, lanes]`` road innovations and ``accel`` receives
        the body acceleration at each step end (input of :func:`_filter_group`),
        all flat. Every index below is a non-negative constant offset plus a loop
        counter, so numba emits no wraparound select and LLVM sees plain affine
        addresses.
        """
        inv_ms = ftype(prm[P_INV_MS])
        inv_mu = ftype(prm[P_INV_MU])
        kt = ftype(prm[P_KT])
        tyre = read_tyre(prm, P_TYRE)
        rim_d = tyre.d_rim
        inv_tyre = ftype(prm[P_INV_TYRE])
        fp = read_strut(prm, P_STRUT)
        cp = read_control(prm, P_CONTROL)
        stroke = ftype(prm[P_STROKE])
        lift = ftype(prm[P_LIFT])
        x_top = ftype(prm[P_TOP])
        stop_c = ftype(prm[P_STOP_C])
        stop_r = -ftype(prm[P_STOP_R])
        phi = ftype(prm[P_PHI])
        q = ftype(prm[P_Q])
        tm = twin_map(dt, prm[P_INV_MS], prm[P_INV_MU], prm[P_KT], prm[P_TWIN_K], prm[P_TWIN_C])  # float64 dt
        dt = ftype(dt)
        inv_dt = one / dt
        tk, tc = ftype(prm[P_TWIN_K]), ftype(prm[P_TWIN_C])
        for k in range(n_steps):
            w = one if first_step + k >= warmup_steps else zero  # a step's weight in the sums: 0 in the warm-up
            for l in range(lanes):
                zr0 = lane[W_ZR * lanes + l]
                zr1 = road_update(zr0, xi[k * lanes + l], phi, q)
                det1 = dets[k * lanes + l]
                tot0 = zr0 + lane[W_DET * lanes + l]  # random + deterministic road, at the step start and end
                tot1 = zr1 + det1
                zs0, vs0 = lane[W_ZS * lanes + l], lane[W_VS * lanes + l]
                zu0, vu0 = lane[W_ZU * lanes + l], lane[W_VU * lanes + l]
                if controlled:  # the controller reads the state at the step start; s and F_a are held over the step
                    spring0, damper0 = lane[W_F * lanes + l], lane[W_DAMPER * lanes + l]
                    scale, force = controller_update(lane[W_SCALE * lanes + l], lane[W_FORCE * lanes + l], vs0, vu0,
                                                     damper0, cp)
                    f0 = controlled_force(spring0, damper0, scale, force)
                else:
                    scale, force = one, zero
                    f0 = lane[W_F * lanes + l]
                zs, vs, zu, vu, f, spring, damper, collapsed = rk4_step(
                    zs0, vs0, zu0, vu0, f0, scale, force, tot0, half * (tot0 + tot1), tot1,
                    dt, inv_ms, inv_mu, kt, tyre, fp,
                )
                st, _ = settle_status(lane[W_STATUS * lanes + l], collapsed,
                                      collapse_resolved(zu0 - zs0, vs0 - vu0, fp.alpha, dt), zs + vs + zu + vu + f)
                # A failed trajectory runs on, unused: its status stays failed and the engine reports NaN for every
                # metric of it, so nothing it sums or filters after its failure is read (NaN arithmetic is full speed
                # on x86). Freezing it at zero and keeping it out of the sums put selects on the state's own
                # dependency chain and on every sum: 41 of the step's 186 cycles (docs/benchmarks.md).
                lane[W_ZS * lanes + l] = zs
                lane[W_VS * lanes + l] = vs
                lane[W_ZU * lanes + l] = zu
                lane[W_VU * lanes + l] = vu
                if controlled:
                    lane[W_F * lanes + l] = spring
                    lane[W_DAMPER * lanes + l] = damper
                    lane[W_SCALE * lanes + l] = scale
                    lane[W_FORCE * lanes + l] = force
                else:
                    lane[W_F * lanes + l] = f
                lane[W_ZR * lanes + l] = zr1
                lane[W_DET * lanes + l] = det1
                lane[W_STATUS * lanes + l] = st
                a_s = f * inv_ms
                accel[(k * stride) * lanes + l] = a_s
                x = zu - zs
                d = zu - tot1
                ax = abs(x)
                i = W_BA2 * lanes + l
                lane[i] = lane[i] + w * (a_s * a_s)
                i = W_X2 * lanes + l
                lane[i] = lane[i] + w * (x * x)
                i = W_DTD2 * lanes + l
                lane[i] = lane[i] + w * (d * d)
                i = W_PEAK * lanes + l
                lane[i] = max2(lane[i], w * ax)  # ax >= 0 and the peak starts at 0
                i = W_EXCEED * lanes + l
                lane[i] = lane[i] + (w if (ax > stroke) else zero)
                i = W_LIFT * lanes + l
                lane[i] = lane[i] + (w if (d > lift) else zero)
                i = W_STOP * lanes + l
                lane[i] = lane[i] + (w if ((x > stop_c) | (x < stop_r)) else zero)
                i = W_TOP * lanes + l
                lane[i] = lane[i] + (w if (x < x_top) else zero)
                # The damper's power at the step end, with the scale held over the step. Accumulated before the tyre
                # load: after it, LLVM contracted the tyre load's square differently and moved its last bit in 11 of
                # the 60 trajectories the golden test then had.
                v = vs - vu
                i = W_DPOWER * lanes + l
                lane[i] = lane[i] + w * ((scale * damper) * v)
                load = tyre_force_deviation(d, kt, tyre) * inv_tyre
                i = W_TYRE2 * lanes + l
                lane[i] = lane[i] + w * (load * load)
                i = W_RIM * lanes + l
                lane[i] = lane[i] + (w if (d < rim_d) else zero)
                if controlled:  # the passive valve is 1 (the engine fills its column); the actuator's work over the
                    # step is the held force times the strut's travel
                    i = W_SCALE_SUM * lanes + l
                    lane[i] = lane[i] + w * scale
                    i = W_APOWER * lanes + l
                    lane[i] = lane[i] + w * (force * (((zs - zu) - (zs0 - zu0)) * inv_dt))
                    i = W_FORCE2 * lanes + l
                    lane[i] = lane[i] + w * (force * force)
                # the linear twin on the same road, in this float type (a control variate, docs/model.md §1.6)
                t0, t1 = W_TWIN * lanes + l, (W_TWIN + 1) * lanes + l
                t2, t3 = (W_TWIN + 2) * lanes + l, (W_TWIN + 3) * lanes + l
                tzs, tvs, tzu, tvu = twin_map_step(lane[t0], lane[t1], lane[t2], lane[t3], tot0, tot1, tm)
                lane[t0], lane[t1], lane[t2], lane[t3] = tzs, tvs, tzu, tvu
                tx = tzu - tzs
                ta = linear_strut_force(tx, tvs - tvu, tk, tc) * inv_ms
                td = tzu - tot1
                i = W_TWIN_BA2 * lanes + l
                lane[i] = lane[i] + w * (ta * ta)
                i = W_TWIN_X2 * lanes + l
                lane[i] = lane[i] + w * (tx * tx)
                i = W_TWIN_DTD2 * lanes + l
                lane[i] = lane[i] + w * (td * td)
                accel[(k * stride) * lanes + (lanes + l)] = ta  # beside the model's: the twin's comfort filters read it

    return advance_group


_advance_group = _lane_loop(np.float64, settle_status, collapse_resolved, rk4_step, tyre_force_deviation, controller_update)
_advance_group_controlled = _lane_loop(np.float64, settle_status, collapse_resolved, controlled_rk4_step, tyre_force_deviation,
                                       controller_update, controlled=True)
_advance_group_nf = _lane_loop(np.float64, settle_status, collapse_resolved, _RK4_FREE, tyre_force_deviation,
                               controller_update)
_advance_group_controlled_nf = _lane_loop(np.float64, settle_status, collapse_resolved, _CONTROLLED_RK4_FREE,
                                          tyre_force_deviation, controller_update, controlled=True)
PAIR = 2 * LANES  # float32 lanes per lane-loop iteration: two groups side by side, two zmm vectors of 16
_advance_pair_f32 = _lane_loop(np.float32, _STEPPERS_F32[0], _STEPPERS_F32[3], _STEPPERS_F32[2], STRUT_LAWS_F32[4], CONTROL_LAWS_F32[4],
                               PAIR)
_advance_pair_f32_controlled = _lane_loop(np.float32, _STEPPERS_F32[0], _STEPPERS_F32[3], _CONTROLLED_STEPPERS_F32[2], STRUT_LAWS_F32[4],
                                          CONTROL_LAWS_F32[4], PAIR, controlled=True)
_advance_pair_f32_nf = _lane_loop(np.float32, _STEPPERS_F32[0], _STEPPERS_F32[3], _RK4_FREE_F32, STRUT_LAWS_F32[4],
                                  CONTROL_LAWS_F32[4], PAIR)
_advance_pair_f32_controlled_nf = _lane_loop(np.float32, _STEPPERS_F32[0], _STEPPERS_F32[3], _CONTROLLED_RK4_FREE_F32,
                                             STRUT_LAWS_F32[4], CONTROL_LAWS_F32[4], PAIR, controlled=True)
_read_tyre, _read_strut, _read_control = (record_reader(PARAMS.record(slot)) for slot in ("tyre", "strut", "control"))
# Rows the float32 lane loop carries between sub-blocks (stored exactly in the float64 work array), and its
# partial sums over one sub-block (added to the float64 accumulators after it; W_PEAK is a maximum).
_STATE_ROWS = (W_ZS, W_VS, W_ZU, W_VU, W_ZR, W_F, W_DAMPER, W_SCALE, W_FORCE, W_DET, W_STATUS,
               W_TWIN, W_TWIN + 1, W_TWIN + 2, W_TWIN + 3)
_SUM_ROWS = (W_BA2, W_X2, W_DTD2, W_EXCEED, W_LIFT, W_STOP, W_TOP, W_TYRE2, W_RIM, W_SCALE_SUM, W_DPOWER, W_APOWER, W_FORCE2,
             W_TWIN_BA2, W_TWIN_X2, W_TWIN_DTD2)
# float32 scratch of advance_block: a lane block, xi, dets, and the model's and the twin's accelerations (interleaved)
SCRATCH_F32 = (N_WORK + 4 * SUB_STEPS) * PAIR


@jit  # compiled on its own: inlined, LLVM sees that its four arrays are views of one scratch and does not vectorise
def _pair_lane_loop(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt):
    _advance_pair_f32(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt)


@jit  # the same, for the controlled strut
def _pair_lane_loop_controlled(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt):
    _advance_pair_f32_controlled(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt)


@jit  # the same, without seal friction
def _pair_lane_loop_nf(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt):
    _advance_pair_f32_nf(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt)


@jit  # the same, controlled, without seal friction
def _pair_lane_loop_controlled_nf(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt):
    _advance_pair_f32_controlled_nf(lane32, xi32, dets32, accel32, prm, first_step, n_steps, warmup_steps, dt)


@jit(inline="always")
def _pair_rows(out, a, b, n_rows):
    """Rows ``[n_rows, LANES]`` of two groups side by side in float32: ``out[n_rows, PAIR]``."""
    for r in range(n_rows):
        for l in range(LANES):
            out[r * PAIR + l] = np.float32(a[r * LANES + l])
            out[r * PAIR + LANES + l] = np.float32(b[r * LANES + l])


@jit(inline="always")
def _load_pair(lane32, lane_a, lane_b):
    """The two groups' states into the float32 block, their partial sums and peak zeroed."""
    for r in _STATE_ROWS:
        for l in range(LANES):
            lane32[r * PAIR + l] = np.float32(lane_a[r * LANES + l])
            lane32[r * PAIR + LANES + l] = np.float32(lane_b[r * LANES + l])
    for r in _SUM_ROWS + (W_PEAK,):
        for l in range(PAIR):
            lane32[r * PAIR + l] = np.float32(0.0)


@jit(inline="always")
def _store_half(lane32, lane, half):
    """Half ``half`` (0 or 1) of the float32 block back into its group: states (exactly), sums added, peak."""
    c = half * LANES
    for r in _STATE_ROWS:
        for l in range(LANES):
            lane[r * LANES + l] = np.float64(lane32[r * PAIR + c + l])
    for r in _SUM_ROWS:
        for l in range(LANES):
            lane[r * LANES + l] += np.float64(lane32[r * PAIR + c + l])
    for l in range(LANES):
        i = W_PEAK * LANES + l
        lane[i] = max(lane[i], np.float64(lane32[W_PEAK * PAIR + c + l]))


@jit(inline="always")
def _half_rows(out, pair, half, n_rows):
    """Half ``half`` of rows ``pair[n_rows, PAIR]`` as float64 ``out[n_rows, LANES]``."""
    for r in range(n_rows):
        for l in range(LANES):
            out[r * LANES + l] = np.float64(pair[r * PAIR + half * LANES + l])


@jit(inline="always")
def deterministic_lanes(out, at, tables, prm, first_slot, offsets, offsets_at, s):
    """The deterministic road of docs/model.md §6 for every lane of a group: the profile at ``offsets[offsets_at + l] + s``
    plus the obstacle at ``s`` [m], into ``out[at + l]``. ``first_slot`` is the parameter slot ``prof_base`` of the
    kernel's layout, followed by ``prof_n, prof_s0, prof_inv_ds, obs_base, obs_n, obs_s0, obs_inv_ds``
    (:data:`PARAMS`, ``pitch_kernel.PITCH_PARAMS``). Both kernels call it outside their RK4 loops: table lookups
    are gathers, which would keep LLVM from vectorising those loops."""
    f = first_slot
    obstacle = table_value(tables, int(prm[f + 4]), prm[f + 5], prm[f + 6], prm[f + 7], s)  # the same for every lane
    for l in range(LANES):
        profile = table_value(tables, int(prm[f]), prm[f + 1], prm[f + 2], prm[f + 3], offsets[offsets_at + l] + s)
        out[at + l] = profile + obstacle


@jit(inline="always")
def _fill_deterministic(dets, lane, prm, tables, first_step, n_steps, dt):
    """The deterministic road at the step ends of a sub-block, ``dets[n_steps, LANES]`` (docs/model.md §6), read by the
    RK4 loop like the noise."""
    v = prm[P_SPEED]
    for k in range(n_steps):
        s1 = v * ((first_step + k + 1) * dt)  # distance travelled at the step end
        deterministic_lanes(dets, k * LANES, tables, prm, P_PROF_BASE, lane, W_OFFSET * LANES, s1)


@jit(inline="always")
def _sub_block_noise(keys, g, k, count, normals):
    """The innovations of steps ``k .. k + count - 1`` of group ``g``, ``[count, LANES]`` flat: a view of
    ``normals`` (``NORMALS_SCRATCH``), where they are generated."""
    first_normal = FIRST_STEP_NORMAL + k
    first_block = first_normal // 4
    n_blocks = (first_normal + count - 1) // 4 + 1 - first_block
    fill_normals(keys[g * 2 * LANES : (g + 1) * 2 * LANES], first_block, normals[: 4 * n_blocks * LANES])
    offset = first_normal - 4 * first_block
    return normals[offset * LANES : (offset + count) * LANES]


@jit(inline="always")
def _group_block(work, p, g, n_groups):
    """The ``[N_WORK, LANES]`` block of group ``g`` of point ``p`` in the flat work array."""
    b0 = (p * n_groups + g) * (N_WORK * LANES)
    return work[b0 : b0 + N_WORK * LANES]


@jit(inline="always")
def _has_deterministic_road(prm):
    """Whether the point has a measured profile or an obstacle (its tables are more than the two zeros)."""
    return prm[P_PROF_N] > 2.0 or prm[P_OBS_N] > 2.0


@jit(inline="always")
def _deterministic_or_zero(det, lane, prm, tables, first_step, n_steps, dt):
    """``det[n_steps, LANES]``: the deterministic road of the sub-block (docs/model.md §6), or zeros without one."""
    if _has_deterministic_road(prm):
        _fill_deterministic(det, lane, prm, tables, first_step, n_steps, dt)
    else:
        det[:] = 0.0


@jit(inline="always")
def _filter_group(lane, acc, prm, first_step, n_steps, warmup_steps, comfort):
    """The filters over a sub-block's float64 accelerations, the model's in row ``2 k`` of ``acc[2 n_steps, LANES]``
    and the linear twin's in row ``2 k + 1`` at step ``k`` (both precisions): the shock low-pass of the model's, and
    with ``comfort`` the W_k and absorbed-power sections of both in one pass."""
    shock_peak_loop(lane, acc, prm, P_FILTERS, W_FILT, W_SHOCKPEAK, first_step, n_steps, warmup_steps, 2)
    if comfort:
        comfort_and_twin_loop(lane, acc, prm, P_FILTERS, W_FILT, W_WK2, W_WK4, W_WKPEAK, W_AP2, W_TWIN_FILT, W_TWIN_WK2,
                              W_TWIN_AP2, first_step, n_steps, warmup_steps)


def _block(advance_group):
    """The body of :func:`advance_block` around the lane loop ``advance_group`` (passive or controlled)."""

    @jit(inline="always")
    def block(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets):
        n_points = params.shape[0]
        n_groups = work.shape[0] // (n_points * N_WORK * LANES)
        stop = first_step + n_steps
        for g in range(n_groups):
            k = first_step
            while k < stop:
                count = min(SUB_STEPS, stop - k)
                xi = _sub_block_noise(keys, g, k, count, normals)
                for p in range(n_points):
                    lane = _group_block(work, p, g, n_groups)
                    det = dets[: count * LANES]
                    _deterministic_or_zero(det, lane, params[p], tables, k, count, dt)
                    acc = accel[: 2 * count * LANES]  # step by step, the model's acceleration and the twin's
                    advance_group(lane, xi, det, acc, params[p], k, count, warmup_steps, dt)
                    _filter_group(lane, acc, params[p], k, count, warmup_steps, comfort)
                k += count

    return block


_block_passive, _block_controlled = _block(_advance_group), _block(_advance_group_controlled)
_block_passive_nf, _block_controlled_nf = _block(_advance_group_nf), _block(_advance_group_controlled_nf)


@jit
def advance_block(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets):
    """Advance every trajectory of a batch by ``n_steps`` steps, in place.

    Parameters
    ----------
    work : float64[P * G * N_WORK * LANES], flat ``[P, G, N_WORK, LANES]``.
        Trajectory ``s = g * LANES + l`` of point ``p`` keeps its state,
        accumulators and status in rows ``0 .. N_WORK-1`` of lane ``l`` of
        group ``g``. One flat array with compile-time row offsets lets LLVM
        prove that the lanes are independent and vectorise across them (with
        separate arrays it gives up: "too many memory checks needed").
    params : float64[P, N_PARAM]
    keys : uint64[G * 2 * LANES], flat ``[G, 2, LANES]``: the noise-stream
        keys of the seeds (:mod:`hpsweep.core.noise`); lane ``l`` of group
        ``g`` is seed ``g * LANES + l``, shared by every point (common random numbers)
    first_step : index of the first step to take (the stream position)
    n_steps : number of steps
    warmup_steps : a step with index ``< warmup_steps`` ends inside the
        warm-up and is not sampled
    dt : time step [s]
    normals : float64[NORMALS_SCRATCH], scratch for one group's innovations (two groups' in :func:`advance_block_f32`)
    accel : float64[2 * SUB_STEPS * LANES], scratch for one group's body accelerations and its twin's
    comfort : run the ISO 2631-1 W_k and absorbed-power filters (a second, short loop)
    tables : float64[...], the deterministic road tables of every point (``P_PROF_*``, ``P_OBS_*`` index them)
    dets : float64[SUB_STEPS * LANES], scratch for one group's deterministic road at the step ends (two groups'
        in :func:`advance_block_f32`)

    The innovations of ``SUB_STEPS`` steps of a group are generated once
    into the L1-resident scratch and then used by every point.
    """
    _block_passive(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets)


@jit
def advance_block_controlled(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                             dets):
    """:func:`advance_block` for batches with a controlled strut (docs/model.md §7): the controller of
    :mod:`hpsweep.physics.control` runs at the start of each step. A passive point (packed with the neutral
    controller) gives the same numbers as in :func:`advance_block`, bit for bit."""
    _block_controlled(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets)


@jit
def advance_block_no_friction(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                              dets):
    """:func:`advance_block` for batches whose struts have no seal friction (``F_c = 0`` at every point): the same
    bits without the friction's exponential."""
    _block_passive_nf(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets)


@jit
def advance_block_controlled_no_friction(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel,
                                         comfort, tables, dets):
    """:func:`advance_block_controlled` without seal friction (:func:`advance_block_no_friction`)."""
    _block_controlled_nf(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                         dets)


def _block_f32(pair_lane_loop):
    """The body of :func:`advance_block_f32` around the float32 lane loop ``pair_lane_loop``."""

    @jit(inline="always")
    def block(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets,
              scratch32):
        n_points = params.shape[0]
        n_groups = work.shape[0] // (n_points * N_WORK * LANES)
        stop = first_step + n_steps
        lane32 = scratch32[: N_WORK * PAIR]
        xi32 = scratch32[N_WORK * PAIR : (N_WORK + SUB_STEPS) * PAIR]
        dets32 = scratch32[(N_WORK + SUB_STEPS) * PAIR : (N_WORK + 2 * SUB_STEPS) * PAIR]
        accel32 = scratch32[(N_WORK + 2 * SUB_STEPS) * PAIR : SCRATCH_F32]
        for g0 in range(0, n_groups, 2):
            g1 = min(g0 + 1, n_groups - 1)
            k = first_step
            while k < stop:
                count = min(SUB_STEPS, stop - k)
                xi_a = _sub_block_noise(keys, g0, k, count, normals[:NORMALS_SCRATCH])
                xi_b = _sub_block_noise(keys, g1, k, count, normals[NORMALS_SCRATCH:])
                _pair_rows(xi32, xi_a, xi_b, count)  # once for every point
                for p in range(n_points):
                    lane_a, lane_b = _group_block(work, p, g0, n_groups), _group_block(work, p, g1, n_groups)
                    if _has_deterministic_road(params[p]):
                        det_a, det_b = dets[: count * LANES], dets[SUB_STEPS * LANES : (SUB_STEPS + count) * LANES]
                        _fill_deterministic(det_a, lane_a, params[p], tables, k, count, dt)
                        _fill_deterministic(det_b, lane_b, params[p], tables, k, count, dt)
                        _pair_rows(dets32, det_a, det_b, count)
                    else:
                        dets32[: count * PAIR] = np.float32(0.0)
                    _load_pair(lane32, lane_a, lane_b)
                    pair_lane_loop(lane32, xi32, dets32, accel32, params[p], k, count, warmup_steps, dt)
                    acc = accel[: 2 * count * LANES]
                    for half in range(2 if g1 > g0 else 1):
                        lane = lane_a if half == 0 else lane_b
                        _store_half(lane32, lane, half)
                        _half_rows(acc, accel32, half, 2 * count)  # the model's and the twin's rows
                        _filter_group(lane, acc, params[p], k, count, warmup_steps, comfort)
                k += count

    return block


_block_f32_passive, _block_f32_controlled = _block_f32(_pair_lane_loop), _block_f32(_pair_lane_loop_controlled)
_block_f32_passive_nf, _block_f32_controlled_nf = _block_f32(_pair_lane_loop_nf), _block_f32(_pair_lane_loop_controlled_nf)


@jit
def advance_block_f32(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables, dets,
                      scratch32):
    """:func:`advance_block` in float32 (``run.precision = "float32"``), two groups at a time; ``scratch32`` is
    ``float32[SCRATCH_F32]``, the other arguments are :func:`advance_block`'s. A separate entry point, so that
    a float64 run neither compiles nor loads it.

    A group's 16 float32 lanes fill one zmm vector; a lane loop over two groups (:data:`PAIR`) gives
    LLVM's interleave two independent vectors, as the float64 loop has. Per sub-block the two groups'
    states go into a float32 block and back (exactly: they are float32 values), the innovations and the
    deterministic road are rounded to float32, the sums of squares, counts and peak are accumulated in
    float32 over at most ``SUB_STEPS`` steps and then added to the float64 accumulators, and the
    filters run in float64 on the body accelerations, as in float64. Everything in the lane loop is
    float32: one float64 value there would make LLVM size its vectors for float64. An odd last group
    is paired with itself and stored once.
    """
    _block_f32_passive(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                       dets, scratch32)


@jit
def advance_block_f32_controlled(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort,
                                 tables, dets, scratch32):
    """:func:`advance_block_f32` for batches with a controlled strut (:func:`advance_block_controlled`)."""
    _block_f32_controlled(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                          dets, scratch32)


@jit
def advance_block_f32_no_friction(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort,
                                  tables, dets, scratch32):
    """:func:`advance_block_f32` without seal friction (:func:`advance_block_no_friction`)."""
    _block_f32_passive_nf(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort, tables,
                          dets, scratch32)


@jit
def advance_block_f32_controlled_no_friction(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel,
                                             comfort, tables, dets, scratch32):
    """:func:`advance_block_f32_controlled` without seal friction (:func:`advance_block_no_friction`)."""
    _block_f32_controlled_nf(work, params, keys, first_step, n_steps, warmup_steps, dt, normals, accel, comfort,
                             tables, dets, scratch32)


@jit
def trace(y0, road_ends, road_mids, prm, dt, out):
    """Integrate one trajectory and record its time histories (for figures and tests).

    Parameters
    ----------
    y0 : float64[4], initial ``z_s, ż_s, z_u, ż_u``
    road_ends : float64[n+1], road at the step ends t_0 .. t_n
    road_mids : float64[n], road at the step midpoints
    prm : float64[N_PARAM]
    dt : time step [s]
    out : float64[n+1, N_TRACE], rows of :data:`TRACE_CHANNELS` at t_0 .. t_n

    The controlled strut's step (docs/model.md §7), which for a passive point (the neutral controller)
    is the passive one bit for bit. Row ``k`` holds the state at ``t_k`` with the damper force, valve
    scale and actuator force held over the step that ended there (row 0: their starting values).
    Returns the status code; rows after a failure are NaN.
    """
    inv_ms = prm[P_INV_MS]
    inv_mu = prm[P_INV_MU]
    kt = prm[P_KT]
    tyre_law = _read_tyre(prm, P_TYRE)
    fp = _read_strut(prm, P_STRUT)
    cp = _read_control(prm, P_CONTROL)
    zs, vs, zu, vu = y0[0], y0[1], y0[2], y0[3]
    scale, force = min(max(1.0, cp.s_min), cp.s_max), 0.0  # the valve starts at clip(1, s_min, s_max), the force at 0
    f, spring, damper, collapsed = controlled_strut_force(zs, vs, zu, vu, scale, force, fp)
    status = BOTTOMED_OUT if collapsed else OK
    n = road_mids.shape[0]
    for k in range(n + 1):
        if k > 0 and status == OK:
            scale, force = controller_update(scale, force, vs, vu, damper, cp)
            f = controlled_force(spring, damper, scale, force)
            resolved = collapse_resolved(zu - zs, vs - vu, fp.alpha, dt)  # settle_status's rule, at the step start
            zs, vs, zu, vu, f, spring, damper, collapsed = controlled_rk4_step(
                zs, vs, zu, vu, f, scale, force, road_ends[k - 1], road_mids[k - 1], road_ends[k], dt, inv_ms, inv_mu,
                kt, tyre_law, fp)
            if collapsed:
                status = BOTTOMED_OUT if resolved else NON_FINITE
            elif not abs(zs + vs + zu + vu + f) < np.inf:
                status = NON_FINITE
        if status != OK:
            out[k, :] = np.nan
            continue
        out[k, 0] = zs
        out[k, 1] = zu
        out[k, 2] = road_ends[k]
        out[k, 3] = zu - zs
        out[k, 4] = vs - vu
        out[k, 5] = f * inv_ms
        tyre = tyre_force_deviation(zu - road_ends[k], kt, tyre_law)
        out[k, 6] = (tyre - f) * inv_mu
        out[k, 7] = spring
        out[k, 8] = scale * damper
        out[k, 9] = tyre
        out[k, 10] = vs
        out[k, 11] = vu
        out[k, 12] = scale
        out[k, 13] = force
    return status
