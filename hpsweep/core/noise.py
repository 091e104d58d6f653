"""Road noise: one counter-based stream per trajectory, common to every grid point (docs/model.md §3.4).

Trajectory (seed index) ``s`` under master seed ``seed`` draws the raw 64-bit
stream of ``numpy.random.Philox(numpy.random.SeedSequence(seed, spawn_key=(s,)))``
(Philox4x64-10, Salmon et al. 2011): its key is
``SeedSequence(seed, spawn_key=(s,)).generate_state(2, uint64)`` and raw
outputs ``4b .. 4b+3`` are the Philox block of counter ``(b + 1, 0, 0, 0)``.
Because the block is a pure function of (key, counter), the kernel computes
the noise itself, vectorised across trajectories, in any order and any
chunking, with no generator state to carry.

Each block of four raw outputs becomes four standard normals by the
Box-Muller transform, ``(w0, w1) -> n0, n1`` and ``(w2, w3) -> n2, n3``:
``n0 = sqrt(-2 ln u) cos(2 pi v)``, ``n1 = sqrt(-2 ln u) sin(2 pi v)`` with
``u = 1 - (w0 >> 11) 2**-53`` in (0, 1] and ``v = (w1 >> 11) 2**-53`` in [0, 1).
Normal ``0`` is the stationary initial road height (in units of sigma),
normal ``4 + k`` the innovation of step ``k`` (normals 1-3 are unused, so
steps start on a block boundary).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit
from ..vecmath import log_positive, small_int_to_float

LANES = 16  # trajectories per group (the kernel's SIMD width); see core.kernel
FIRST_STEP_NORMAL = 4  # index of the normal of step 0 in a trajectory's stream
PRE_ROAD_BLOCK = 2**60  # noise block index of a vehicle's front road before t = 0 (far from any run's steps)
STREAM_BLOCK = 2**56  # the whole vehicle's noise stream j (docs/model.md §9) starts at block j * STREAM_BLOCK

# Philox4x64 constants (Random123; numpy/random/src/philox/philox.h).
_M0 = np.uint64(0xD2E7470EE14C6C93)
_M1 = np.uint64(0xCA5A826395121157)
_W0 = np.uint64(0x9E3779B97F4A7C15)
_W1 = np.uint64(0xBB67AE8584CAA73B)
_2W0, _3W0, _4W0, _5W0, _6W0, _7W0, _8W0, _9W0 = (np.uint64((i * 0x9E3779B97F4A7C15) % 2**64) for i in range(2, 10))
_2W1, _3W1, _4W1, _5W1, _6W1, _7W1, _8W1, _9W1 = (np.uint64((i * 0xBB67AE8584CAA73B) % 2**64) for i in range(2, 10))
_LOW32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_TWO_M53 = 2.0**-53
_LOW21 = np.uint64(0x1FFFFF)
_TWO_21 = 2.0**21

# fdlibm __kernel_sin / __kernel_cos minimax coefficients on [-pi/4, pi/4].
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_HALF_PI = 1.5707963267948966


# numpy's SeedSequence hash (numpy/random/bit_generator.pyx, after M. E. O'Neill's seed_seq_fe): the constants of
# its pool mixing and of generate_state.
_POOL_SIZE = 4
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_MASK32 = 0xFFFFFFFF


def _words(n: int) -> list[int]:
    """``n`` as 32-bit words, least significant first (SeedSequence's coercion of an integer)."""
    out = [n & _MASK32]
    while n > _MASK32:
        n >>= 32
        out.append(n & _MASK32)
    return out


def _seed_sequence_keys(seed: int, index: np.ndarray, n_index_words: int) -> np.ndarray:
    """``SeedSequence(seed, spawn_key=(s,)).generate_state(2, uint64)`` of every ``s`` in ``index`` (each of
    ``n_index_words`` 32-bit words), vectorised over ``s``: the hash constants evolve with the number of mixing
    steps only, never with the data, so every trajectory takes the same steps on its own words."""
    u32 = np.uint32
    hash_const = [_INIT_A]

    def hashmix(value):
        value = np.asarray(value, dtype=u32) ^ u32(hash_const[0])
        hash_const[0] = (hash_const[0] * _MULT_A) & _MASK32
        value = value * u32(hash_const[0])
        return value ^ (value >> u32(16))

    def mix(x, y):
        result = u32(_MIX_MULT_L) * x - u32(_MIX_MULT_R) * y
        return result ^ (result >> u32(16))

    run = _words(seed)
    run += [0] * (_POOL_SIZE - len(run))  # a spawn key follows: the run entropy fills the pool first
    index = index.astype(np.uint64)
    spawn = [(index >> np.uint64(32 * w) & np.uint64(_MASK32)).astype(u32) for w in range(n_index_words)]
    entropy = [*run, *spawn]
    with np.errstate(over="ignore"):  # arithmetic modulo 2**32, as the reference's
        mixer = [hashmix(entropy[i]) for i in range(_POOL_SIZE)]
        for i_src in range(_POOL_SIZE):
            for i_dst in range(_POOL_SIZE):
                if i_src != i_dst:
                    mixer[i_dst] = mix(mixer[i_dst], hashmix(mixer[i_src]))
        for i_src in range(_POOL_SIZE, len(entropy)):
            for i_dst in range(_POOL_SIZE):
                mixer[i_dst] = mix(mixer[i_dst], hashmix(entropy[i_src]))
        state = np.empty((len(index), 4), u32)
        h = _INIT_B
        for i in range(4):  # generate_state: four 32-bit words, two uint64 (little-endian pairs)
            value = np.broadcast_to(mixer[i % _POOL_SIZE], (len(index),)) ^ u32(h)
            h = (h * _MULT_B) & _MASK32
            value = value * u32(h)
            state[:, i] = value ^ (value >> u32(16))
    return state.astype("<u4").view("<u8").astype(np.uint64).reshape(len(index), 2)


def stream_keys(seed: int, first: int, stop: int) -> np.ndarray:
    """Philox keys of trajectories ``first .. stop-1``: ``uint64[stop - first, 2]``, each
    ``SeedSequence(seed, spawn_key=(s,)).generate_state(2, uint64)``.

    Computed for all trajectories at once with numpy's published SeedSequence hash (tested bit for bit against
    ``numpy.random.SeedSequence``): one SeedSequence object per trajectory cost 8 us each, a third of the work of a
    0.5 s trajectory.
    """
    if seed < 0 or first < 0 or stop >= 2**64:
        raise ValueError("seeds and trajectory indices are non-negative (and below 2**64)")
    s = np.arange(first, max(stop, first), dtype=np.uint64)
    short = s < np.uint64(2**32)  # a trajectory index of one 32-bit word, or two
    out = np.empty((len(s), 2), dtype=np.uint64)
    for where, n_words in ((short, 1), (~short, 2)):
        if where.any():
            out[where] = _seed_sequence_keys(seed, s[where], n_words)
    return out


@jit(inline="always")
def _mulhilo(m, x):
    """High and low 64-bit halves of the 128-bit product ``m * x`` from 32-bit pieces (SIMD-friendly)."""
    m_lo, m_hi = m & _LOW32, m >> _S32
    x_lo, x_hi = x & _LOW32, x >> _S32
    ll = m_lo * x_lo
    lh = m_lo * x_hi
    hl = m_hi * x_lo
    mid = (ll >> _S32) + (lh & _LOW32) + (hl & _LOW32)
    hi = m_hi * x_hi + (lh >> _S32) + (hl >> _S32) + (mid >> _S32)
    return hi, m * x


@jit(inline="always")
def _philox_round(c0, c1, c2, c3, k0, k1):
    hi0, lo0 = _mulhilo(_M0, c0)
    hi1, lo1 = _mulhilo(_M1, c2)
    return hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0


@jit(inline="always")
def philox4x64(c0, c1, c2, c3, k0, k1):
    """The Philox4x64-10 block of counter ``(c0, c1, c2, c3)`` under key ``(k0, k1)``.

    The ten rounds are written out: a round loop would be the innermost loop
    and LLVM only vectorises innermost loops (here: the one over lanes).
    """
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0, k1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _W0, k1 + _W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _2W0, k1 + _2W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _3W0, k1 + _3W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _4W0, k1 + _4W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _5W0, k1 + _5W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _6W0, k1 + _6W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _7W0, k1 + _7W1)
    c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0 + _8W0, k1 + _8W1)
    return _philox_round(c0, c1, c2, c3, k0 + _9W0, k1 + _9W1)


@jit(inline="always")
def sincos_turns(v):
    """``(cos 2 pi v, sin 2 pi v)`` for ``v`` in [0, 1) (a few ulp).

    Quadrant reduction in turns is exact (``4v - q``); fdlibm's kernel
    polynomials on [-pi/4, pi/4]; the quadrant is applied with selects.
    """
    t = 4.0 * v
    q = np.floor(t + 0.5)  # a float64: numba's math.floor is an int64 (scalar conversions on AVX2)
    x = (t - q) * _HALF_PI
    z = x * x
    s = x + x * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    quadrant = q - 4.0 * np.floor(q * 0.25)  # 0, 1, 2, 3
    odd = quadrant == 1.0 or quadrant == 3.0
    cos_, sin_ = (s, c) if odd else (c, s)
    cos_ = -cos_ if (quadrant == 1.0 or quadrant == 2.0) else cos_
    sin_ = -sin_ if quadrant >= 2.0 else sin_
    return cos_, sin_


@jit(inline="always")
def top53_to_float(w):
    """``float(w >> 11)`` of a uint64 ``w``, exactly, as two halves of 32 and 21 bits: AVX2 has no vector conversion
    from 64-bit integers (numba's ``float`` there is four scalar conversions per vector)."""
    return (small_int_to_float(np.int64(w >> _S32)) * _TWO_21) + small_int_to_float(np.int64((w >> _S11) & _LOW21))


@jit(inline="always")
def box_muller(w_radius, w_angle):
    """Two independent standard normals from two raw 64-bit outputs."""
    u = 1.0 - top53_to_float(w_radius) * _TWO_M53  # (0, 1]: the logarithm stays finite
    v = top53_to_float(w_angle) * _TWO_M53
    r = math.sqrt(abs(-2.0 * log_positive(u)))  # abs: provably >= 0, so LLVM emits vsqrtpd, not a libm call
    c, s = sincos_turns(v)
    return r * c, r * s


@jit
def fill_normals(keys, first_block, out):
    """Normals ``4 first_block ..`` of one group of trajectories, written into ``out``.

    Parameters
    ----------
    keys : uint64[2 * LANES], flat ``[2, LANES]``: the Philox keys of the group
    first_block : index of the first block (normals ``4 first_block .. +3``)
    out : float64[4 * n_blocks * LANES], flat ``[4 n_blocks, LANES]``; row
        ``4 j + i`` holds normal ``4 (first_block + j) + i`` of every lane
    """
    n_blocks = out.shape[0] // (4 * LANES)
    zero = np.uint64(0)
    for j in range(n_blocks):
        c0 = np.uint64(first_block + j + 1)
        row = out[4 * j * LANES : 4 * (j + 1) * LANES]
        for l in range(LANES):
            w0, w1, w2, w3 = philox4x64(c0, zero, zero, zero, keys[l], keys[LANES + l])
            n0, n1 = box_muller(w0, w1)
            n2, n3 = box_muller(w2, w3)
            row[l] = n0
            row[LANES + l] = n1
            row[2 * LANES + l] = n2
            row[3 * LANES + l] = n3


def trajectory_normals(seed: int, index: int, count: int, start: int = 0) -> np.ndarray:
    """Normals ``start .. start+count-1`` of trajectory ``index`` (same arithmetic as the kernel)."""
    keys = np.zeros((2, LANES), dtype=np.uint64)
    keys[:, 0] = stream_keys(seed, index, index + 1)[0]
    first_block = start // 4
    n_blocks = -(-(start + count) // 4) - first_block
    out = np.empty((4 * n_blocks, LANES))
    fill_normals(keys.reshape(-1), first_block, out.reshape(-1))
    return out[start - 4 * first_block : start - 4 * first_block + count, 0].copy()
