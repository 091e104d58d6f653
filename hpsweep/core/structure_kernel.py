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
    out_idx = np.zeros((len(names), ROW_WIDTH), dtype=np.int64)
    out_coef = np.zeros((len(names), ROW_WIDTH))
    out_input = np.array([structure.outputs[o].input for o in names], dtype=np.int64)
    for j, o in enumerate(names):
        row = structure.outputs[o].row
        if len(row) > ROW_WIDTH:
            raise ValueError(f"output {o!r} touches {len(row)} coordinates, more than {ROW_WIDTH}")
        for s, (i, v) in enumerate(row):
            out_idx[j, s], out_coef[j, s] = i, v
    return (rows.astype(np.int64), cols.astype(np.int64), minv[rows, cols].copy(), law, idx, coef, k, c, inputs, rec,
            out_kind, out_idx, out_coef, out_input)


@jit(inline="always")
def _row_value(x, idx, coef, e, l):
    """``g_e·x`` of lane ``l`` (``x`` rows of ``L`` lanes)."""
    s = 0.0
    for j in range(ROW_WIDTH):
        s += coef[e, j] * x[idx[e, j] * L + l]
    return s


@jit(inline="always")
def _rates(sq, sv, road, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, oq, ov, coll):
    """The rates ``oq = q̇``, ``ov = q̈`` at the stage state ``sq, sv`` (rows of ``L`` lanes) on the road inputs
    ``road`` (one row per input); ``force``: each element's force (scratch, kept: the step end's are the outputs');
    ``gen``: the generalised forces (scratch); ``coll``: set where a strut collapsed."""
    for i in range(n * L):
        oq[i] = sv[i]
        gen[i] = 0.0
    for e in range(law.shape[0]):
        lw, k, c, r = law[e], kk[e], cc[e], inputs[e]
        base = e * RECORD_SIZE
        if lw == SPRING:
            for l in range(L):
                d = _row_value(sq, idx, coef, e, l) - (road[r * L + l] if r >= 0 else 0.0)
                force[e * L + l] = k * d + c * _row_value(sv, idx, coef, e, l)
        elif lw == TYRE:
            ty = _read_tyre(rec, base)
            for l in range(L):
                d = _row_value(sq, idx, coef, e, l) - (road[r * L + l] if r >= 0 else 0.0)
                force[e * L + l] = -tyre_force_deviation(d, k, ty)
        else:
            sp = _read_strut(rec, base)
            for l in range(L):
                d = _row_value(sq, idx, coef, e, l) - (road[r * L + l] if r >= 0 else 0.0)
                spring, damper, cl = strut_forces(d, -_row_value(sv, idx, coef, e, l), sp)
                force[e * L + l] = spring - damper
                coll[l] = coll[l] | cl
        for j in range(ROW_WIDTH):  # Q -= g_e F_e
            i, g = idx[e, j], coef[e, j]
            if g != 0.0:
                for l in range(L):
                    gen[i * L + l] -= g * force[e * L + l]
    for i in range(n * L):
        ov[i] = 0.0
    for m in range(mr.shape[0]):  # q̈ = M⁻¹ Q over M⁻¹'s nonzeros
        a, b, w = mr[m], mc[m], mv[m]
        for l in range(L):
            ov[a * L + l] += w * gen[b * L + l]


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
    coll = np.empty(L, dtype=np.bool_)
    total = np.empty(L)
    for k in range(n_steps):
        r_start = roads_end[k * ni * L:(k + 1) * ni * L]
        r_mid = roads_mid[k * ni * L:(k + 1) * ni * L]
        r_stop = roads_end[(k + 1) * ni * L:(k + 2) * ni * L]
        for i in range(n * L):
            q0[i] = state[i]
            v0[i] = state[n * L + i]
        for l in range(L):
            coll[l] = False
        _rates(q0, v0, r_start, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, kq[0], kv[0], coll)
        for st in range(1, 4):
            a = dt if st == 3 else h
            for i in range(n * L):
                sq[i] = q0[i] + a * kq[st - 1, i]
                sv[i] = v0[i] + a * kv[st - 1, i]
            _rates(sq, sv, r_stop if st == 3 else r_mid, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen,
                   kq[st], kv[st], coll)
        for i in range(n * L):
            state[i] = rk4_combine(q0[i], kq[0, i], kq[1, i], kq[2, i], kq[3, i], dt)
            state[n * L + i] = rk4_combine(v0[i], kv[0, i], kv[1, i], kv[2, i], kv[3, i], dt)
        # the rates at the step end: the accelerations the outputs read (the element forces there, too)
        _rates(state[:n * L], state[n * L:], r_stop, n, mr, mc, mv, law, idx, coef, kk, cc, inputs, rec, force, gen, eq,
               ev, coll)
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
        for o in range(out_kind.shape[0]):
            kind, r = out_kind[o], out_input[o]
            for l in range(L):
                if kind == 0:
                    y = _row_value(state, out_idx, out_coef, o, l)
                elif kind == 1:
                    y = _row_value(state[n * L:], out_idx, out_coef, o, l)
                else:
                    y = _row_value(ev, out_idx, out_coef, o, l)
                y -= r_stop[r * L + l] if r >= 0 else 0.0
                sums[o * L + l] += weight * (y * y)
