"""Vectorisable elementary functions.

The PyPI build of llvmlite ships no vector math library, so ``x**y``,
``math.log`` and ``math.exp`` compile to scalar libm calls and a loop that
contains one is not SIMD-vectorised. The functions below use only
``+ - * /``, ``sqrt``, ``floor`` and comparisons (compiled to selects), which
LLVM vectorises. Range reduction is done with exact multiplications by powers
of two, so the results are within a few ulp of libm over the stated domain and
identical in SIMD and scalar code.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit

_SQRT_HALF = 0.7071067811865476
_SQRT_TWO = 1.4142135623730951
_LN2_HI = 6.93147180369123816490e-01  # ln 2 split for Cody-Waite reduction
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.4426950408889634

# fdlibm e_log.c minimax coefficients, log(1+f) = f - hfsq + t (hfsq + R(t²)).
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01

# Powers of two used by the binary range reductions.
_BITS = np.array([32.0, 16.0, 8.0, 4.0, 2.0, 1.0])
_UP = np.array([2.0**32, 2.0**16, 2.0**8, 2.0**4, 2.0**2, 2.0**1])
_DOWN = 1.0 / _UP


@jit(inline="always")
def log_positive(x):
    """Natural logarithm of ``x`` for ``2**-63 <= x < 2**64`` (a few ulp).

    Reduces ``x = w * 2**m`` with ``w`` in [1/sqrt2, sqrt2] by exact scalings,
    then evaluates ``log w`` as fdlibm's ``__ieee754_log`` does:
    ``t = f/(2+f)``, ``f = w - 1``, with its degree-7 minimax polynomial in
    ``t²`` (error < 2**-58.45 on this interval). ``log_positive(1.0) == 0.0``.
    """
    m = 0.0
    for i in range(6):
        small = x < _DOWN[i]
        x = x * _UP[i] if small else x
        m = m - _BITS[i] if small else m
    for i in range(6):
        large = x >= _UP[i]
        x = x * _DOWN[i] if large else x
        m = m + _BITS[i] if large else m
    low = x < _SQRT_HALF
    x = x * 2.0 if low else x
    m = m - 1.0 if low else m
    high = x > _SQRT_TWO
    x = x * 0.5 if high else x
    m = m + 1.0 if high else m
    f = x - 1.0
    t = f / (2.0 + f)
    z = t * t
    r = z * (_LG1 + z * (_LG2 + z * (_LG3 + z * (_LG4 + z * (_LG5 + z * (_LG6 + z * _LG7))))))
    hfsq = 0.5 * f * f
    return m * _LN2_HI - ((hfsq - (t * (hfsq + r) + m * _LN2_LO)) - f)


@jit(inline="always")
def exp_bounded(y):
    """``exp(y)`` for ``|y| < 63 ln 2 ≈ 43.6`` (a few ulp); ``exp_bounded(0) == 1``.

    Cody-Waite reduction ``y = k ln2 + f``, ``|f| <= ln2/2``, a degree-13
    Taylor polynomial for ``exp(f)`` (truncation < 5e-18), then ``2**k`` as a
    product of exact powers of two chosen by the bits of ``|k|``.
    """
    k = math.floor(y * _INV_LN2 + 0.5)
    f = (y - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0
    p = p * f + 1.0 / 479001600.0
    p = p * f + 1.0 / 39916800.0
    p = p * f + 1.0 / 3628800.0
    p = p * f + 1.0 / 362880.0
    p = p * f + 1.0 / 40320.0
    p = p * f + 1.0 / 5040.0
    p = p * f + 1.0 / 720.0
    p = p * f + 1.0 / 120.0
    p = p * f + 1.0 / 24.0
    p = p * f + 1.0 / 6.0
    p = p * f + 0.5
    p = p * f + 1.0
    p = p * f + 1.0
    negative = k < 0.0
    kk = abs(k)
    for i in range(6):
        bit = kk >= _BITS[i]
        kk = kk - _BITS[i] if bit else kk
        factor = _DOWN[i] if negative else _UP[i]
        p = p * factor if bit else p
    return p


@jit(inline="always")
def pow_positive(x, e):
    """``x**e`` for ``x > 0`` with ``|e log x| < 43`` (about 1e-15 relative)."""
    return exp_bounded(e * log_positive(x))


@jit(inline="always")
def pow_1_75(x):
    """``x**1.75`` for ``x >= 0``, as ``x * sqrt(x) * sqrt(sqrt(x))`` (<= 2 ulp)."""
    r = math.sqrt(x)
    return x * r * math.sqrt(r)
