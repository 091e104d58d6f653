"""Vectorisable elementary functions.

The PyPI build of llvmlite ships no vector math library, so ``x**y``,
``math.log`` and ``math.exp`` compile to scalar libm calls and a loop that
contains one is not SIMD-vectorised. The functions below use only
``+ - * /``, ``sqrt``, ``floor`` and comparisons (compiled to selects), which
LLVM vectorises, plus bit casts between float64 and int64 (register moves) to
read and write exponent fields. The results are within a few ulp of libm and
identical in SIMD and scalar code.

The ``*_f32`` functions are the float32 versions (``run.precision =
"float32"``): the same algorithms with float32 coefficients (fdlibm's
``e_logf.c``; a degree-7 Taylor polynomial for the exp), a few float32 ulp.
Their exponent-field work is written as LLVM intrinsics on 32-bit integers:
numba's own integer arithmetic widens to int64, and one 64-bit value in a
loop makes LLVM size its vectors for 64-bit elements (8 lanes per zmm instead
of 16).
"""

from __future__ import annotations

import math

import numpy as np

from ._numba import intrinsic, jit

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

_MANTISSA = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000  # bit pattern of 1.0: exponent field 1023
_TINY = 2.2250738585072014e-308  # smallest normal double
# 2**52 and its bit pattern: for an integer 0 <= j < 2**52, the double 2**52 + j has j in its mantissa field, so
# integers move between int64 and float64 with an add or an or and a bit cast. AVX2 has no vector conversion between
# int64 and float64 (AVX-512DQ has): numba's int()/float() there become four scalar conversions per vector, about a
# fifth of the gas law's power on AMD Zen 3 (docs/benchmarks.md).
_TWO_52 = 2.0**52
_TWO_52_BITS = 0x4330000000000000
_EXP_BIAS_52 = 2.0**52 + 1023.0  # 2**52 + the exponent bias


def _bitcast(source: str, target: str, doc: str):
    """An intrinsic that reinterprets a ``source`` scalar's bits as a ``target`` scalar (a free register move),
    built with numba's own type-to-LLVM mapping."""

    def typer(typingctx, x):
        from numba.core import types

        if x != getattr(types, source):
            return None

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(signature.return_type))

        return getattr(types, target)(getattr(types, source)), codegen

    typer.__doc__ = doc
    return intrinsic(typer)


@intrinsic
def to_int64(typingctx, x):
    """``int(x)`` of a float64 or float32 in the int64 range (an int64 as it is): truncation towards zero (one ``fptosi``), as
    Python's ``int`` does, without the call numba's ``int`` overload compiles to (a call in a lane loop blocks its
    vectorisation)."""
    from numba.core import types

    if x in (types.float64, types.float32):
        def codegen(context, builder, signature, args):
            return builder.fptosi(args[0], context.get_value_type(types.int64))
    elif x == types.int64:  # numba's math.floor of a float is an int64 already
        def codegen(context, builder, signature, args):
            return args[0]
    else:
        return None
    return types.int64(x), codegen


def _select_intrinsic(predicate: str, doc: str):
    """A two-float intrinsic ``b if b <predicate> a else a`` (one ``fcmp`` and one ``select`` in place: numba's ``max``
    and ``min`` are overloads that LLVM leaves as calls in the largest kernels, and a call blocks a lane loop's
    vectorisation; numba-level inlining of a jitted helper instead multiplies the kernels' compile time)."""

    def typer(typingctx, a, b):
        from numba.core import types

        if a != b or a not in (types.float64, types.float32):
            return None

        def codegen(context, builder, signature, args):
            x, y = args
            return builder.select(builder.fcmp_ordered(predicate, y, x), y, x)

        return a(a, b), codegen

    typer.__doc__ = doc
    return intrinsic(typer)


max2 = _select_intrinsic(">", "``max(a, b)`` of two floats of one type by Python's (and numba's) rule, ``b if b > a else a``.")
min2 = _select_intrinsic("<", "``min(a, b)`` of two floats of one type: ``b if b < a else a``.")


float_bits = _bitcast("float64", "int64", "The IEEE-754 bit pattern of a float64 as an int64.")
bits_float = _bitcast("int64", "float64", "The float64 whose IEEE-754 bit pattern is the int64 ``i``.")


@jit(inline="always")
def small_int_to_float(j):
    """The float64 of an int64 ``0 <= j < 2**52``, exactly, without an integer conversion: ``2**52 + j`` has ``j`` in
    its mantissa field."""
    return bits_float(j | _TWO_52_BITS) - _TWO_52


@jit(inline="always")
def log_positive(x):
    """Natural logarithm of a positive float ``x`` (a few ulp).

    Splits ``x = w * 2**m`` with ``w`` in [1/sqrt2, sqrt2] by reading the
    exponent field, then evaluates ``log w`` as fdlibm's ``__ieee754_log``
    does: ``t = f/(2+f)``, ``f = w - 1``, with its degree-7 minimax polynomial
    in ``t²`` (error < 2**-58.45 on this interval). Subnormal ``x`` is taken
    as the smallest normal number. ``log_positive(1.0) == 0.0``.
    """
    bits = float_bits(max2(x, _TINY))
    m = small_int_to_float(bits >> 52) - 1023.0  # the exponent field (1 .. 2046), unbiased
    w = bits_float((bits & _MANTISSA) | _ONE_BITS)  # in [1, 2)
    high = w > _SQRT_TWO
    w = w * 0.5 if high else w
    m = m + 1.0 if high else m
    f = w - 1.0
    t = f / (2.0 + f)
    z = t * t
    r = z * (_LG1 + z * (_LG2 + z * (_LG3 + z * (_LG4 + z * (_LG5 + z * (_LG6 + z * _LG7))))))
    hfsq = 0.5 * f * f
    return m * _LN2_HI - ((hfsq - (t * (hfsq + r) + m * _LN2_LO)) - f)


@jit(inline="always")
def exp_bounded(y):
    """``exp(y)`` (a few ulp for ``|y| < 708``; overflows to inf and underflows to 0 beyond).

    Cody-Waite reduction ``y = k ln2 + f``, ``|f| <= ln2/2``, a degree-13
    Taylor polynomial for ``exp(f)`` (truncation < 5e-18), then ``2**k`` as
    two powers of two written into the exponent field (two, so that ``k`` up
    to ±1150 stays representable and the product over- or underflows
    correctly). ``exp_bounded(0) == 1``.
    """
    y = min2(max2(y, -800.0), 800.0)
    k = np.floor(y * _INV_LN2 + 0.5)  # a float64 (math.floor would be an int64: a scalar conversion on AVX2)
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
    k1 = np.floor(0.5 * k)  # k >> 1, exactly
    k2 = k - k1
    # 2**k1 and 2**k2: k_i + 1023 (in 445 .. 1601) in the mantissa of 2**52 + k_i + 1023, shifted into the exponent
    return p * bits_float(float_bits(k1 + _EXP_BIAS_52) << 52) * bits_float(float_bits(k2 + _EXP_BIAS_52) << 52)


@jit(inline="always")
def pow_positive(x, e):
    """``x**e`` for positive normal ``x`` (about ``(1 + |e log x|) * 4e-16`` relative)."""
    return exp_bounded(e * log_positive(x))


@jit(inline="always")
def pow_1_75(x):
    """``x**1.75`` for ``x >= 0``, as ``x * sqrt(x) * sqrt(sqrt(x))`` (<= 2 ulp)."""
    r = math.sqrt(x)
    return x * r * math.sqrt(r)


# --- float32 --------------------------------------------------------------------------------------------------
def _float32_intrinsic(build, doc: str):
    """A float32 -> float32 intrinsic; ``build(builder, x, const, i32, f32)`` emits its body on the LLVM value ``x``
    (``const(n)``: an int32 constant; ``i32``, ``f32``: the LLVM types, from numba's own mapping)."""

    def typer(typingctx, x):
        from numba.core import types

        if x != types.float32:
            return None

        def codegen(context, builder, signature, args):
            def const(n):
                return context.get_constant(types.int32, n)

            return build(builder, args[0], const, context.get_value_type(types.int32),
                         context.get_value_type(types.float32))

        return types.float32(types.float32), codegen

    typer.__doc__ = doc
    return intrinsic(typer)


exponent_f32 = _float32_intrinsic(
    lambda b, x, c, i32, f32: b.sitofp(b.sub(b.lshr(b.bitcast(x, i32), c(23)), c(127)), f32),
    "The unbiased exponent ``e`` of a positive normal float32 ``x = w 2**e``, as a float32.")
mantissa_f32 = _float32_intrinsic(
    lambda b, x, c, i32, f32: b.bitcast(b.or_(b.and_(b.bitcast(x, i32), c(0x007FFFFF)), c(0x3F800000)), f32),
    "The significand ``w`` in [1, 2) of a positive normal float32 ``x = w 2**e``.")
pow2_f32 = _float32_intrinsic(
    lambda b, k, c, i32, f32: b.bitcast(b.shl(b.add(b.fptosi(k, i32), c(127)), c(23)), f32),
    "``2**k`` for an integral float32 ``k`` in [-126, 127].")

_F32 = np.float32
_HALF_F, _ONE_F, _TWO_F = _F32(0.5), _F32(1.0), _F32(2.0)
_SQRT_TWO_F = _F32(1.4142135)
_LN2_HI_F, _LN2_LO_F, _INV_LN2_F = _F32(6.9313812256e-01), _F32(9.0580006145e-06), _F32(1.4426950)
# fdlibm e_logf.c: log(1+f) = f - hfsq + t (hfsq + R(t²)), degree 4 in t² (error < 2**-34 on this interval).
_LG1_F, _LG2_F, _LG3_F, _LG4_F = _F32(0.66666662693), _F32(0.40000972152), _F32(0.28498786688), _F32(0.24279078841)
_TINY_F = _F32(1.1754944e-38)  # smallest normal float32
_EXP_LOW_F, _EXP_HIGH_F = _F32(-87.0), _F32(88.0)  # y is clamped here: 2**k stays a normal float32
_E2, _E3, _E4, _E5, _E6, _E7 = (_F32(1.0 / math.factorial(n)) for n in range(2, 8))


@jit(inline="always")
def log_positive_f32(x):
    """Natural logarithm of a positive float32 ``x`` (a few ulp): :func:`log_positive` in float32."""
    x = max2(x, _TINY_F)
    m = exponent_f32(x)
    w = mantissa_f32(x)
    high = w > _SQRT_TWO_F
    w = w * _HALF_F if high else w
    m = m + _ONE_F if high else m
    f = w - _ONE_F
    t = f / (_TWO_F + f)
    z = t * t
    r = z * (_LG1_F + z * (_LG2_F + z * (_LG3_F + z * _LG4_F)))
    hfsq = _HALF_F * f * f
    return m * _LN2_HI_F - ((hfsq - (t * (hfsq + r) + m * _LN2_LO_F)) - f)


@jit(inline="always")
def exp_bounded_f32(y):
    """``exp(y)`` of a float32 for ``-87 <= y <= 88`` (a few ulp): :func:`exp_bounded` in float32.

    Cody-Waite reduction, a degree-7 Taylor polynomial (truncation < 6e-9 for ``|f| <= ln2/2``) and ``2**k``
    written into the exponent field. Outside that range ``y`` is clamped (results between 1.6e-38 and
    1.7e38, never 0 or inf): one power of two instead of float64's two, 5-8 % of the float32 kernel, and
    the float32 gas law stays far inside (``|y| = r |ln u| < 5`` for any strut that has not collapsed).
    """
    y = min2(max2(y, _EXP_LOW_F), _EXP_HIGH_F)
    k = np.floor(y * _INV_LN2_F + _HALF_F)  # np.floor keeps float32 (math.floor would go through int64)
    f = (y - k * _LN2_HI_F) - k * _LN2_LO_F
    p = ((((((_E7 * f + _E6) * f + _E5) * f + _E4) * f + _E3) * f + _E2) * f + _ONE_F) * f + _ONE_F
    return p * pow2_f32(k)


@jit(inline="always")
def pow_positive_f32(x, e):
    """``x**e`` for a positive normal float32 ``x``: :func:`pow_positive` in float32."""
    return exp_bounded_f32(e * log_positive_f32(x))
