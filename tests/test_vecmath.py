"""The vectorisable elementary functions against numpy's libm."""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hpsweep.vecmath import (exp_bounded, exp_bounded_f32, log_positive, log_positive_f32, pow_1_75, pow_positive,
                                  pow_positive_f32)


@settings(max_examples=300, deadline=None)
@given(st.floats(2.0**-300, 2.0**300), st.floats(-2.5, 2.5))
def test_pow_positive_matches_libm(x, e):
    assume(abs(e * math.log(x)) < 700.0)  # results stay normal numbers
    # Error budget: log is ~1 ulp (2.2e-16 relative); multiplying by e and
    # exponentiating turns that into an absolute error |e log x| * 2.2e-16 in
    # the exponent, i.e. a relative error below (1 + |e log x|) * 4.4e-16.
    bound = (1.0 + abs(e * math.log(x))) * 4.4e-16 + 4.4e-16
    assert abs(pow_positive(x, e) / x**e - 1.0) <= bound


@settings(max_examples=300, deadline=None)
@given(st.floats(2.2250738585072014e-308, 1.7976931348623157e308))
def test_log_positive_matches_libm(x):
    # fdlibm's polynomial after an exact exponent split: within 2 ulp of |log x| (or 2 ulp of 1).
    assert abs(log_positive(x) - math.log(x)) <= 4.5e-16 * max(1.0, abs(math.log(x)))


@settings(max_examples=300, deadline=None)
@given(st.floats(-708.0, 709.0))
def test_exp_bounded_matches_libm(y):
    # Cody-Waite reduction + degree-13 Taylor (truncation < 5e-18): a few ulp.
    assert abs(exp_bounded(y) / math.exp(y) - 1.0) <= 6.7e-16


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-150, 1e3))
def test_pow_1_75_matches_libm(v):
    # Two correctly rounded square roots and two products: at most ~4 roundings.
    assert abs(pow_1_75(v) / v**1.75 - 1.0) <= 9e-16


def test_exp_overflow_and_underflow():
    # Beyond the double range exp saturates like libm instead of wrapping the exponent field.
    assert exp_bounded(710.0) == math.inf and exp_bounded(1e6) == math.inf
    assert exp_bounded(-800.0) == 0.0 and exp_bounded(-1e6) == 0.0
    assert log_positive(5e-324) == log_positive(2.2250738585072014e-308)  # subnormals: clamped to the smallest normal


def test_exact_at_one():
    # Static equilibrium needs u**-r == 1 exactly, so that F(0) == 0 exactly.
    assert log_positive(1.0) == 0.0
    assert exp_bounded(0.0) == 1.0
    assert pow_positive(1.0, -1.4) == 1.0
    assert pow_1_75(0.0) == 0.0
    assert np.isfinite(pow_positive(1e-9, -1.4))


# --- float32 (run.precision = "float32") -----------------------------------------------------------------------
EPS32 = float(np.finfo(np.float32).eps)  # 1.19e-7


def _f32(fn, *columns):
    """``fn`` over float32 arrays, one call per element (the functions are scalar jitted code)."""
    return np.array([fn(*(np.float32(c[i]) for c in columns)) for i in range(len(columns[0]))])


def test_float32_functions_compute_in_float32():
    # Typed float32 -> float32 (numba boxes the result as a Python float): no float64 constant promoted them.
    from numba import types

    for fn, args in ((log_positive_f32, (2.0,)), (exp_bounded_f32, (2.0,)), (pow_positive_f32, (2.0, -1.4))):
        fn(*map(np.float32, args))
        assert all(sig.return_type == types.float32 for sig in fn.nopython_signatures), fn


def test_log_positive_f32_matches_libm():
    # fdlibm's e_logf polynomial after an exact exponent split: within 2 float32 ulp of max(1, |log x|),
    # against float64 libm on the float32 inputs (measured: 0.64 ulp over 1e-37 .. 1e38).
    x = np.geomspace(1.2e-38, 3e38, 20001).astype(np.float32)
    got = _f32(log_positive_f32, x)
    exact = np.log(x.astype(float))
    assert np.all(np.abs(got - exact) <= 2 * EPS32 * np.maximum(1.0, np.abs(exact)))


def test_exp_bounded_f32_matches_libm_and_clamps():
    # Cody-Waite + degree-7 Taylor (truncation < 6e-9): within 2 float32 ulp (measured 0.77) on [-87, 88].
    y = np.linspace(-87.0, 88.0, 20001).astype(np.float32)
    got = _f32(exp_bounded_f32, y)
    assert np.all(np.abs(got / np.exp(y.astype(float)) - 1.0) <= 2 * EPS32)
    # Outside it is clamped (documented): finite and positive, never 0 or inf.
    assert exp_bounded_f32(np.float32(100.0)) == exp_bounded_f32(np.float32(88.0))
    assert exp_bounded_f32(np.float32(-100.0)) == exp_bounded_f32(np.float32(-87.0)) > 0.0


def test_pow_positive_f32_matches_libm():
    # As in float64: the log's error is multiplied by |e log x| in the exponent.
    rng = np.random.default_rng(7)
    x = np.exp(rng.uniform(-20.0, 20.0, 5000)).astype(np.float32)
    e = rng.uniform(-2.0, 2.0, 5000).astype(np.float32)
    got = _f32(pow_positive_f32, x, e)
    exact = x.astype(float) ** e.astype(float)
    bound = (1.0 + np.abs(e * np.log(x.astype(float)))) * 2 * EPS32 + 2 * EPS32
    assert np.all(np.abs(got / exact - 1.0) <= bound)


def test_float32_exact_at_one():
    # The float32 strut's static equilibrium: u**-r == 1 exactly at u = 1.
    assert log_positive_f32(np.float32(1.0)) == 0.0
    assert exp_bounded_f32(np.float32(0.0)) == 1.0
    assert pow_positive_f32(np.float32(1.0), np.float32(-1.4)) == 1.0


def test_max2_min2_and_to_int64_are_the_builtins_bit_for_bit():
    """The inlined ``max2``/``min2``/``to_int64`` the kernels use in place of numba's ``max``, ``min`` and ``int``
    (whose overloads LLVM left as calls in the largest lane loops): the same results as the builtins in numba, NaN
    placement, signed zeros and truncation towards zero included."""
    from hpsweep._numba import jit
    from hpsweep.vecmath import max2, min2, to_int64

    @jit
    def both(a, b):
        return max2(a, b), max(a, b), min2(a, b), min(a, b)

    @jit
    def ints(x):
        return to_int64(x), int(x)

    values = [0.0, -0.0, 1.5, -2.5, math.inf, -math.inf, math.nan, 1e300, -1e-300]
    for a in values:
        for b in values:
            m2, m, n2, n = both(a, b)
            assert np.array([m2, n2]).tobytes() == np.array([m, n]).tobytes(), (a, b)
    for x in (0.0, -0.0, 0.99, -0.99, 2.5, -2.5, 1e15 + 0.5, -7.0):
        assert ints(x)[0] == ints(x)[1] == int(x)


def test_the_float64_power_and_the_noise_need_no_scalar_int_float_conversion():
    # AVX2 has no vector conversion between int64 and float64: on 61f2a00 numba's float()/math.floor in log_positive
    # and exp_bounded compiled to 19 scalar vcvt instructions in a vectorised loop of pow_positive (AMD Zen 3), a fifth
    # of the power's time. The exponent fields now move through 2**52's mantissa: no scalar conversion on any x86-64.
    import platform
    import re

    import pytest

    from hpsweep._numba import jit
    from hpsweep.core.noise import box_muller

    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("an x86-64 instruction count")

    @jit(cache=False)
    def powers(x, out):
        for i in range(x.size):
            out[i] = pow_positive(x[i], -1.4)

    @jit(cache=False)
    def normals(w, out):
        for i in range(w.size // 2):
            out[2 * i], out[2 * i + 1] = box_muller(w[2 * i], w[2 * i + 1])

    x = np.linspace(0.5, 2.0, 64)
    powers(x, np.empty_like(x))
    w = np.arange(64, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    normals(w, np.empty(64))
    for fn in (powers, normals):
        asm = fn.inspect_asm(fn.signatures[0])
        assert not re.findall(r"\bvcvtt?s[id]2s[id]q?\b|\bcvtt?s[id]2s[id]q?\b", asm), fn.__name__


def test_the_exponent_field_arithmetic_is_exact_at_its_edges():
    # log's exponent, exp's two powers of two and the noise's 53-bit integers: the same values as the integer
    # conversions they replace, at every edge of their ranges (so no result moved: the golden frames are bit for bit).
    from hpsweep._numba import jit
    from hpsweep.core.noise import top53_to_float

    for x in (2.2250738585072014e-308, 5e-324, 0.5, 1.0, 1.0 - 2**-53, 2.0, 1.7976931348623157e308):
        exact = math.log(max(x, 2.2250738585072014e-308))  # subnormals are taken as the smallest normal number
        assert abs(log_positive(x) - exact) <= 4.5e-16 * max(1.0, abs(exact)), x
    assert exp_bounded(800.0) == math.inf and exp_bounded(-800.0) == 0.0
    for y in (-708.3, -707.9, -1.0, -0.5, 0.5, 1.0, 708.0, 709.7):  # k = y / ln 2 odd and even, both signs
        assert abs(exp_bounded(y) / math.exp(y) - 1.0) <= 6.7e-16, y

    @jit(cache=False)
    def tops(w, out):
        for i in range(w.size):
            out[i] = top53_to_float(w[i])

    w = np.array([0, 1, 2**11 - 1, 2**11, 2**32 - 1, 2**32, 2**63, 2**64 - 1, 2**64 - 2**11, 0x9E3779B97F4A7C15],
                 dtype=np.uint64)
    w = np.concatenate([w, np.random.default_rng(5).integers(0, 2**64, 10_000, dtype=np.uint64, endpoint=False)])
    out = np.empty(w.size)
    tops(w, out)
    assert (out == (w >> np.uint64(11)).astype(np.float64)).all()
