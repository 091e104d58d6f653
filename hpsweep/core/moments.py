"""Moments of a block of per-trajectory values: the sufficient statistics every pooled estimate is made of.

Two small kernels that write into preallocated outputs (docs/model.md §1.5): the count, mean and sum of squared
deviations of each column over its finite values, and the mean vector and co-moment matrix of the rows that are
finite in every column (the control-variate fit, §1.6). Each column's sums run in row order, with no reassociation
(``fastmath`` off), so a column's moments are the same bits whatever other columns share the block.
"""

from __future__ import annotations

import numpy as np

from .._numba import jit


@jit(fastmath=False)
def column_moments(v, count, mean, m2, m3):
    """Per column ``j`` of ``v`` [n, k], over its finite values: ``count[j]``, ``mean[j]`` (NaN without any),
    ``m2[j]`` and ``m3[j]``, the sums of squared and cubed deviations from that mean (two passes: no cancellation)."""
    n, k = v.shape
    for j in range(k):
        c = 0
        s = 0.0
        for i in range(n):
            x = v[i, j]
            if np.isfinite(x):
                c += 1
                s += x
        count[j] = c
        if c == 0:
            mean[j] = np.nan
            m2[j] = 0.0
            m3[j] = 0.0
            continue
        mu = s / c
        q = 0.0
        r = 0.0
        for i in range(n):
            x = v[i, j]
            if np.isfinite(x):
                d = x - mu
                q += d * d
                r += d * d * d
        mean[j] = mu
        m2[j] = q
        m3[j] = r


@jit(fastmath=False)
def joint_moments(v, mean, comoment):
    """Over the rows of ``v`` [n, k] finite in every column: ``mean`` [k] (NaN without any), ``comoment`` [k, k]
    (sums of products of deviations, symmetric); returns how many rows that is."""
    n, k = v.shape
    keep = np.zeros(n, np.bool_)
    c = 0
    for a in range(k):
        mean[a] = 0.0
        for b in range(k):
            comoment[a, b] = 0.0
    for i in range(n):
        ok = True
        for a in range(k):
            if not np.isfinite(v[i, a]):
                ok = False
                break
        if ok:
            keep[i] = True
            c += 1
            for a in range(k):
                mean[a] += v[i, a]
    if c == 0:
        for a in range(k):
            mean[a] = np.nan
        return 0
    for a in range(k):
        mean[a] /= c
    d = np.empty(k)
    for i in range(n):
        if keep[i]:
            for a in range(k):
                d[a] = v[i, a] - mean[a]
            for a in range(k):
                for b in range(a + 1):
                    comoment[a, b] += d[a] * d[b]
    for a in range(k):
        for b in range(a):
            comoment[b, a] = comoment[a, b]
    return c
