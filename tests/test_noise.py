"""The in-kernel road-noise streams: numpy's Philox bit for bit, Box-Muller normals (docs/model.md §3.4)."""

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from hpsweep.core import noise as N


@numba.njit
def _philox_block(counter, k0, k1):
    zero = np.uint64(0)
    return N.philox4x64(np.uint64(counter), zero, zero, zero, k0, k1)


@numba.njit
def _sincos(v):
    return N.sincos_turns(v)


@pytest.mark.parametrize("seed, index", [(2026, 0), (2026, 17), (0, 123456), (2**63 + 5, 3)])
def test_philox_matches_numpy_bit_for_bit(seed, index):
    # The stream of trajectory `index` is defined as numpy's Philox seeded with
    # SeedSequence(seed, spawn_key=(index,)); raw outputs 4b..4b+3 are block b+1.
    reference = np.random.Philox(np.random.SeedSequence(seed, spawn_key=(index,)))
    k0, k1 = N.stream_keys(seed, index, index + 1)[0]
    raw = reference.random_raw(4 * 40).reshape(40, 4)
    ours = np.array([_philox_block(b + 1, k0, k1) for b in range(40)], dtype=np.uint64)
    np.testing.assert_array_equal(ours, raw)
    # Far into the stream (a two-hour run at dt = 1 ms is 1.8e6 blocks).
    # Philox.advance adds to the counter (blocks of four outputs); 40 blocks were drawn above.
    reference.advance(10**7)
    np.testing.assert_array_equal(np.array(_philox_block(10**7 + 41, k0, k1), dtype=np.uint64), reference.random_raw(4))


@pytest.mark.parametrize("seed", [0, 2026, 2**32 - 1, 2**32 + 5, 2**70 + 3, 2**130 + 11])  # 1 to 5 words of entropy
def test_stream_keys_are_numpys_seed_sequence_bit_for_bit(seed):
    # stream_keys computes SeedSequence's hash for all trajectories at once; the reference is numpy's own object per
    # trajectory, over index ranges of one 32-bit word, across 2**32 (two words) and beyond.
    for first, stop in ((0, 300), (2**31 - 3, 2**31 + 3), (2**32 - 4, 2**32 + 4), (2**40, 2**40 + 2)):
        reference = [np.random.SeedSequence(seed, spawn_key=(s,)).generate_state(2, np.uint64) for s in range(first, stop)]
        np.testing.assert_array_equal(N.stream_keys(seed, first, stop), np.array(reference, dtype=np.uint64))
    assert N.stream_keys(seed, 7, 7).shape == (0, 2)


def test_box_muller_matches_libm_formula():
    n = 4096
    normals = N.trajectory_normals(2026, 5, 4 * n)
    raw = np.random.Philox(np.random.SeedSequence(2026, spawn_key=(5,))).random_raw(4 * n).reshape(n, 4)
    shift = np.uint64(11)
    for pair in (0, 1):
        u = 1.0 - (raw[:, 2 * pair] >> shift).astype(float) * 2.0**-53
        v = (raw[:, 2 * pair + 1] >> shift).astype(float) * 2.0**-53
        r = np.sqrt(-2.0 * np.log(u))
        # |n| < 8.6 and log, sqrt, cos, sin are each within ~2 ulp: 1e-14 absolute is ~10 ulp of the largest.
        np.testing.assert_allclose(normals[2 * pair::4], r * np.cos(2 * np.pi * v), rtol=0, atol=1e-14)
        np.testing.assert_allclose(normals[2 * pair + 1::4], r * np.sin(2 * np.pi * v), rtol=0, atol=1e-14)


@settings(max_examples=400, deadline=None)
@given(st.floats(0.0, 1.0, exclude_max=True))
def test_sincos_turns_matches_libm(v):
    c, s = _sincos(v)
    # Ours: fdlibm kernels on [-pi/4, pi/4] after an exact reduction in turns,
    # the one inexact step being (4v - q) * pi/2: within ~2 ulp of 1 (4.4e-16).
    # The reference rounds its argument 2*pi*v (up to half an ulp of 2*pi*v,
    # i.e. 2*pi*v * 1.1e-16), which moves sin/cos by as much.
    bound = 4.5e-16 + 2 * math.pi * v * 1.2e-16
    assert abs(c - math.cos(2 * math.pi * v)) <= bound
    assert abs(s - math.sin(2 * math.pi * v)) <= bound


def test_normals_are_standard_and_independent():
    n_seeds, n = 32, 8192
    x = np.stack([N.trajectory_normals(7, s, n, start=N.FIRST_STEP_NORMAL) for s in range(n_seeds)])
    flat = x.reshape(-1)
    m = flat.size
    # 4-sigma bounds from the sampling distribution of each statistic under N(0, 1):
    # SE(mean) = 1/sqrt(m), SE(var) = sqrt(2/m), SE(4th moment) = sqrt(96/m), SE(correlation) = 1/sqrt(n).
    assert abs(flat.mean()) < 4 / math.sqrt(m)
    assert abs(flat.var() - 1.0) < 4 * math.sqrt(2 / m)
    assert abs((flat**4).mean() - 3.0) < 4 * math.sqrt(96 / m)
    assert stats.kstest(flat, "norm").pvalue > 1e-3
    lag1 = np.mean([np.corrcoef(row[:-1], row[1:])[0, 1] for row in x])  # within a stream
    assert abs(lag1) < 4 / math.sqrt(n * n_seeds)
    neighbours = [np.corrcoef(x[s], x[s + 1])[0, 1] for s in range(n_seeds - 1)]  # across streams
    assert max(abs(c) for c in neighbours) < 4 / math.sqrt(n)
    # The four Box-Muller outputs of a block are uncorrelated (pairs share u or v only within a pair).
    blocks = x[:, : n // 4 * 4].reshape(n_seeds, -1, 4).reshape(-1, 4)
    corr = np.corrcoef(blocks.T)
    assert np.max(np.abs(corr - np.eye(4))) < 4 / math.sqrt(blocks.shape[0])


def test_trajectory_normals_any_window():
    whole = N.trajectory_normals(1, 2, 103)
    for start in (0, 1, 3, 4, 50):
        np.testing.assert_array_equal(N.trajectory_normals(1, 2, 103 - start, start=start), whole[start:])
