"""Fixed-step RK4 of any :class:`hpsweep.structure.Structure`: the kernel that reads a vehicle as data.

The state of a lane is the structure's coordinates ``q`` and rates ``q̇``; the rates are

    q̈ = M⁻¹ Q,    Q = -Σ_e g_eᵀ F_e(d_e, ḋ_e),    d_e = g_e·q - r_e,    ḋ_e = g_e·q̇,

with each element's force from its law (:data:`SPRING`: ``k d + c ḋ``; :data:`TYRE`: minus the tyre law's force on
what it carries, :func:`hpsweep.physics.strut.tyre_force_deviation` at ``d``; :data:`STRUT`: the strut law's spring
part less its damper part, :func:`hpsweep.physics.strut.strut_forces` at deflection ``d`` and stroke speed ``-ḋ``).
``M⁻¹`` is applied through its nonzero entries only (the factorisation is done once, by :func:`pack`), and each row
``g_e`` is ``ROW_WIDTH`` slots of (coordinate, coefficient): the cost grows with the connections, not with ``n²``.
Road inputs are given at the step ends and midpoints (the RK4 stage times), as the other kernels interpolate them.
Outputs are rows too (of ``q``, ``q̇`` or ``q̈``, less a road input); the kernel sums their squares over the sampled
steps.

Every loop over trajectories is innermost (``LANES`` of them), on flat rows at element-invariant offsets. The kernel
names no vehicle part: coordinates, elements and outputs are numbers. A lane whose strut collapsed, or whose state is
no longer finite, takes the status :func:`hpsweep.core.kernel.settle_status` gives and runs on unused (the quarter
car's failed-lane rule): its sums are not read.

This is the first part of issue 54's kernel: the laws' controller, the gas temperature, the in-kernel twin, the road
tracks and the comfort filters are not here yet, and no vehicle kind runs on it (the tests check it against the
quarter car's kernel and against the exact covariance of random structures).
"""

from __future__ import annotations

import numpy as np

from .._numba import jit, record_reader
from ..coefficients import StrutCoefficients, TyreCoefficients
from ..physics.strut import strut_forces, tyre_force_deviation
from .kernel import collapse_resolved, settle_status
from .noise import LANES
from .rk4 import rk4_combine

L = LANES
ROW_WIDTH = 6  # coordinates one element's (or output's) row may touch
SPRING, TYRE, STRUT = 0, 1, 2  # element laws
LAWS = {"spring": SPRING, "tyre": TYRE, "strut": STRUT}
QUANTITY = {"q": 0, "v": 1, "a": 2}
# Offsets read from the packed arrays are masked to this (numba's indexing wraps a negative index, and LLVM cannot
# bound an access whose index may be negative: "cannot identify array bounds", the lane loop stays scalar). Every
# index is far below it (pack checks).
INDEX_MASK = 0xFFFF
RECORD_SIZE = max(len(StrutCoefficients._fields), len(TyreCoefficients._fields))  # one law record's slots

_read_strut, _read_tyre = record_reader(StrutCoefficients), record_reader(TyreCoefficients)


def pack(structure, records=None, linear=False):
    """The flat arrays :func:`advance_structure` reads, from a :class:`hpsweep.structure.Structure`.

    records : ``{element index: StrutCoefficients or TyreCoefficients}``, the law coefficients of each strut and tyre
        element (a tyre's stiffness is its element's ``stiffness``)
    linear : every element by its linear ``k, c`` (the linear twin of the same structure): no records needed

    Returns a tuple ``(minv_row, minv_col, minv_val, law, idx, coef, k, c, input, rec, out_kind, out_idx, out_coef,
    out_input)`` (numpy arrays).
    """
    records = records or {}
    n = structure.n
    if n >= INDEX_MASK or len(structure.elements) >= INDEX_MASK or structure.n_inputs >= INDEX_MASK:
        raise ValueError(f"a structure of {n} coordinates, {len(structure.elements)} elements: too large for the kernel")
    minv = np.linalg.inv(structure.mass)
    # M is symmetric positive definite; its inverse's structural zeros (the blocks nothing couples) are exact zeros
    rows, cols = np.nonzero(minv)
    ne = len(structure.elements)
    law = np.zeros(ne, dtype=np.int64)
    rec = np.zeros(ne * RECORD_SIZE)
    inputs = np.full(ne, -1, dtype=np.int64)
    k, c = np.zeros(ne), np.zeros(ne)
    idx, coef = structure.element_rows(ROW_WIDTH)
    for i, e in enumerate(structure.elements):
        law[i] = SPRING if linear else LAWS[e.kind]
        k[i], c[i], inputs[i] = e.stiffness, e.damping, e.input
        if law[i] != SPRING:
            record = records.get(i)
            expected = StrutCoefficients if law[i] == STRUT else TyreCoefficients
            if not isinstance(record, expected):
                raise TypeError(f"element {i} ({e.label!r}, a {e.kind}) needs a {expected.__name__}, got {record!r}")
            rec[i * RECORD_SIZE: i * RECORD_SIZE + len(record)] = record
    names = list(structure.outputs)
    out_kind = np.array([QUANTITY[structure.outputs[o].quantity] for o in names], dtype=np.int64)
    out_idx, out_coef = structure.output_rows(ROW_WIDTH)
    out_input = np.array([structure.outputs[o].input for o in names], dtype=np.int64)
    return (rows.astype(np.int64), cols.astype(np.int64), minv[rows, cols].copy(), law, idx, coef, k, c, inputs, rec,
            out_kind, out_idx, out_coef, out_input)


@jit(inline="always")
def _row_value(x, idx, coef, e, l):
    """``g_e·x`` of lane ``l`` (``x`` rows of ``L`` lanes): for the scalar loops (statuses); the lane loops use
    :func:`_row_lanes`."""
    s = 0.0
    for j in range(ROW_WIDTH):
        s += coef[e, j] * x[idx[e, j] * L + l]
    return s


@jit(inline="always")
def _row_lanes(x, idx, coef, e, road, ro, out):
    """``out = g_e·x - road[ro:ro + L]`` over the ``L`` lanes: the row's slots read into scalars first (so the lane
    loop is flat, its loads at offsets fixed for the loop; a row's unused slots have coefficient 0)."""
    o0, o1, o2 = (idx[e, 0] & INDEX_MASK) * L, (idx[e, 1] & INDEX_MASK) * L, (idx[e, 2] & INDEX_MASK) * L
    o3, o4, o5 = (idx[e, 3] & INDEX_MASK) * L, (idx[e, 4] & INDEX_MASK) * L, (idx[e, 5] & INDEX_MASK) * L
    ro = ro & (INDEX_MASK * L)
    c0, c1, c2, c3, c4, c5 = coef[e, 0], coef[e, 1], coef[e, 2], coef[e, 3], coef[e, 4], coef[e, 5]
    for l in range(L):
        out[l] = (c0 * x[o0 + l] + c1 * x[o1 + l] + c2 * x[o2 + l] + c3 * x[o3 + l] + c4 * x[o4 + l] + c5 * x[o5 + l]
                  - road[ro + l])


@jit(inline="always")
def _rates(sq, sv, road, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, d, dd, oq, ov, coll):
    """The rates ``oq = q̇``, ``ov = q̈`` at the stage state ``sq, sv`` (rows of ``L`` lanes) on the road inputs
    ``road`` (one row per input, then a row of zeros: what an element without an input reads); ``force``: each
    element's force (scratch, kept: the step end's are the outputs'); ``gen``: the generalised forces, ``d, dd``: one
    element's deflection and rate (scratch); ``coll``: set where a strut collapsed."""
    zero_row = (road.shape[0] // L - 1) * L
    for i in range(n * L):
        oq[i] = sv[i]
        gen[i] = 0.0
    for e in range(law.shape[0]):
        lw, k, c, r = law[e], kk[e], cc[e], inputs[e]
        base = e * RECORD_SIZE
        _row_lanes(sq, idx, coef, e, road, r * L if r >= 0 else zero_row, d)
        _row_lanes(sv, idx, coef, e, road, zero_row, dd)
        fo = e * L
        if lw == SPRING:
            for l in range(L):
                force[fo + l] = k * d[l] + c * dd[l]
        elif lw == TYRE:
            ty = _read_tyre(rec, base)
            for l in range(L):
                force[fo + l] = -tyre_force_deviation(d[l], k, ty)
        else:
            sp = _read_strut(rec, base)
            for l in range(L):
                spring, damper, cl = strut_forces(d[l], -dd[l], sp)
                force[fo + l] = spring - damper
                coll[l] = coll[l] | cl
        for j in range(ROW_WIDTH):  # Q -= g_e F_e
            g = coef[e, j]
            if g != 0.0:
                go = (idx[e, j] & INDEX_MASK) * L
                for l in range(L):
                    gen[go + l] -= g * force[fo + l]
    for i in range(n * L):
        ov[i] = 0.0
    for m in range(mr.shape[0]):  # q̈ = M⁻¹ Q over M⁻¹'s nonzeros
        ao, bo, w = (mr[m] & INDEX_MASK) * L, (mc[m] & INDEX_MASK) * L, mv[m]
        for l in range(L):
            ov[ao + l] += w * gen[bo + l]


@jit
def advance_structure(state, status, sums, roads_end, roads_mid, first_step, n_steps, warmup_steps, dt, mr, mc, mv, law,
                      idx, coef, kk, cc, inputs, rec, out_kind, out_idx, out_coef, out_input):
    """Advance one group of ``L`` trajectories of a structure by ``n_steps`` RK4 steps, in place.

    state : float64[2 n L], ``q`` then ``q̇`` (row ``i``: coordinate ``i`` of the ``L`` lanes)
    status : float64[L], the lanes' status codes (:data:`hpsweep.core.layout.OK`, …)
    sums : float64[n_outputs L], each output's sum of squares over the sampled steps (``k >= warmup_steps``)
    roads_end : float64[(n_steps + 1) n_inputs L], the road inputs at the step ends ``t_first .. t_first+n_steps``
    roads_mid : float64[n_steps n_inputs L], at the midpoints
    first_step : the index of this call's first step (for the warm-up); dt : the step [s]
    the rest : :func:`pack`'s arrays
    """
    n = state.shape[0] // (2 * L)
    ni = roads_end.shape[0] // ((n_steps + 1) * L)  # road inputs
    ne = law.shape[0]
    h = 0.5 * dt
    q0, v0, sq, sv = np.empty(n * L), np.empty(n * L), np.empty(n * L), np.empty(n * L)
    kq, kv = np.empty((4, n * L)), np.empty((4, n * L))
    eq, ev = np.empty(n * L), np.empty(n * L)
    force, gen = np.empty(max(1, ne) * L), np.empty(n * L)
    d, dd, y = np.empty(L), np.empty(L), np.empty(L)
    coll = np.empty(L, dtype=np.bool_)
    total = np.empty(L)
    # the road inputs at the three stage times of a step, each followed by a row of zeros (see _rates)
    r_start, r_mid, r_stop = np.zeros((ni + 1) * L), np.zeros((ni + 1) * L), np.zeros((ni + 1) * L)
    for k in range(n_steps):
        for i in range(ni * L):
            r_start[i] = roads_end[k * ni * L + i]
            r_mid[i] = roads_mid[k * ni * L + i]
            r_stop[i] = roads_end[(k + 1) * ni * L + i]
        for i in range(n * L):
            q0[i] = state[i]
            v0[i] = state[n * L + i]
        for l in range(L):
            coll[l] = False
        _rates(q0, v0, r_start, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, d, dd, kq[0], kv[0], coll)
        for st in range(1, 4):
            a = dt if st == 3 else h
            for i in range(n * L):
                sq[i] = q0[i] + a * kq[st - 1, i]
                sv[i] = v0[i] + a * kv[st - 1, i]
            _rates(sq, sv, r_stop if st == 3 else r_mid, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen,
                   d, dd, kq[st], kv[st], coll)
        for i in range(n * L):
            state[i] = rk4_combine(q0[i], kq[0, i], kq[1, i], kq[2, i], kq[3, i], dt)
            state[n * L + i] = rk4_combine(v0[i], kv[0, i], kv[1, i], kv[2, i], kv[3, i], dt)
        # the rates at the step end: the accelerations the outputs read (the element forces there, too)
        for i in range(n * L):
            sq[i] = state[i]
            sv[i] = state[n * L + i]
        _rates(sq, sv, r_stop, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, d, dd, eq, ev, coll)
        for l in range(L):
            total[l] = 0.0
        for i in range(2 * n):
            for l in range(L):
                total[l] += state[i * L + l]
        for l in range(L):
            resolved = False
            if coll[l]:
                for e in range(ne):  # settle_status's rule, at the step start: a strut driven into its collapse
                    if law[e] == STRUT:
                        x = _row_value(q0, idx, coef, e, l) - (r_start[inputs[e] * L + l] if inputs[e] >= 0 else 0.0)
                        resolved = resolved | collapse_resolved(x, -_row_value(v0, idx, coef, e, l),
                                                                _read_strut(rec, e * RECORD_SIZE).alpha, dt)
            s_, _ = settle_status(status[l], coll[l], resolved, total[l])
            status[l] = s_
        weight = 1.0 if first_step + k >= warmup_steps else 0.0
        zero_row = ni * L
        for o in range(out_kind.shape[0]):
            kind, r = out_kind[o], out_input[o]
            src = sq if kind == 0 else (sv if kind == 1 else ev)
            _row_lanes(src, out_idx, out_coef, o, r_stop, r * L if r >= 0 else zero_row, y)
            for l in range(L):
                sums[o * L + l] += weight * (y[l] * y[l])
