"""Digital filters at the simulation rate: bilinear (Tustin) biquads, shared by kernel and tests.

A section is five coefficients ``b0, b1, b2, a1, a2`` of
``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``, run in transposed
direct form II (two states). A first-order section is a biquad with zero
second-order terms. Coefficients are data (:func:`discretise`); one inline
step (:func:`biquad_step`) serves the batch kernel and :func:`filter_signal`.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit
from ..physics.comfort import absorbed_power_sections, shock_lowpass_sections, wk_sections
from .layout import N_COEF
from .noise import LANES


def discretise(sections, dt: float) -> np.ndarray:
    """Bilinear transform of analogue sections ``((B0, B1, B2), (A0, A1, A2), prewarp_hz)``.

    ``s = K (z - 1)/(z + 1)`` with ``K = 2/dt``, or ``K = w / tan(w dt / 2)``
    when prewarped at ``w = 2 pi prewarp_hz`` (exact response at that
    frequency). A prewarp frequency at or above 0.45 of the sampling rate is
    lowered to it, so coarse steps still give a stable filter (the weighting
    is then only approximate near the Nyquist frequency). Returns
    ``float64[len(sections), 5]``.
    """
    out = np.empty((len(sections), N_COEF))
    nyquist = 0.5 / dt
    for i, ((b0, b1, b2), (a0, a1, a2), prewarp) in enumerate(sections):
        if prewarp is None:
            k = 2.0 / dt
        else:
            w = 2.0 * math.pi * min(prewarp, 0.9 * nyquist)
            k = w / math.tan(w * dt / 2.0)
        if b2 == 0.0 and a2 == 0.0:  # first order: its own transform (the second-order one would add a pole and
            # a zero at z = -1 that cancel only in exact arithmetic and leave a mode that never decays)
            nb, na = (b0 + b1 * k, b0 - b1 * k, 0.0), (a0 + a1 * k, a0 - a1 * k, 0.0)
        else:
            nb = (b0 + b1 * k + b2 * k * k, 2.0 * (b0 - b2 * k * k), b0 - b1 * k + b2 * k * k)
            na = (a0 + a1 * k + a2 * k * k, 2.0 * (a0 - a2 * k * k), a0 - a1 * k + a2 * k * k)
        out[i] = (nb[0] / na[0], nb[1] / na[0], nb[2] / na[0], na[1] / na[0], na[2] / na[0])
    return out


def digital_response(coefficients: np.ndarray, f, dt: float):
    """Complex response of a discretised cascade at frequency ``f`` [Hz]."""
    z1 = np.exp(-2j * np.pi * np.asarray(f, dtype=float) * dt)  # z^-1
    h = np.ones_like(z1)
    for b0, b1, b2, a1, a2 in coefficients:
        h = h * (b0 + b1 * z1 + b2 * z1 * z1) / (1.0 + a1 * z1 + a2 * z1 * z1)
    return h


@jit(inline="always")
def biquad_step(x, b0, b1, b2, a1, a2, s1, s2):
    """One sample through a section: returns ``(y, s1', s2')``."""
    y = b0 * x + s1
    return y, b1 * x - a1 * y + s2, b2 * x - a2 * y


def digital_state_space(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of a cascade of biquads ``coefficients[n, 5]`` as the kernel runs it (transposed direct form
    II, :func:`biquad_step`): ``y = C s + D x``, ``s' = A s + B x``, state ``s[2n]`` (two per
    section). Found by running the kernel's own section step on unit inputs: it is linear. (Compiled: its Python
    source would round the products the kernel contracts into FMAs, and move the estimates' CIs by 1e-10.)"""
    n = 2 * coefficients.shape[0]
    step_section = biquad_step

    def step(state, x):
        out = np.empty(n)
        y = x
        for j, (b0, b1, b2, a1, a2) in enumerate(coefficients):
            y, out[2 * j], out[2 * j + 1] = step_section(y, b0, b1, b2, a1, a2, state[2 * j], state[2 * j + 1])
        return y, out

    columns = [step(e, 0.0) for e in np.eye(n)]
    y0, s0 = step(np.zeros(n), 1.0)
    return (np.column_stack([c[1] for c in columns]), s0, np.array([c[0] for c in columns]), y0)


@jit
def filter_signal(coefficients, x, out):
    """Filter ``x`` through the cascade ``coefficients[n, 5]`` from zero state into ``out``."""
    n = coefficients.shape[0]
    state = np.zeros((n, 2))
    for k in range(x.shape[0]):
        y = x[k]
        for i in range(n):
            c = coefficients[i]
            y, state[i, 0], state[i, 1] = biquad_step(y, c[0], c[1], c[2], c[3], c[4], state[i, 0], state[i, 1])
        out[k] = y


# --- the ride filters over one lane group's stored accelerations (quarter car and pitch plane) -----------------
def comfort_filters(dt: float, shock_cutoff: float = 30.0) -> np.ndarray:
    """W_k, absorbed-power and shock low-pass sections at step ``dt`` [s] (input m/s²), ``float64[N_SECTIONS, 5]``."""
    return np.vstack([discretise(wk_sections(), dt), discretise(absorbed_power_sections(), dt),
                      discretise(shock_lowpass_sections(shock_cutoff), dt)])


# Sections, in the order of comfort_filters: 0-3 ISO 2631-1 W_k, 4-5 absorbed power, 6 shock low-pass.
# ``lane`` is a group's flat work block, ``filt_row`` its first filter-state row (two rows per section),
# ``coef_base`` the offset of section 0's coefficients in ``prm``.


@jit(inline="always")
def _coefficients(prm, coef_base, j):
    c = coef_base + j * N_COEF
    return prm[c], prm[c + 1], prm[c + 2], prm[c + 3], prm[c + 4]


@jit(inline="always")
def _section(lane, filt_row, coef, j, l, x):
    """Section ``j`` of lane ``l``: returns its output and updates its two states in ``lane``."""
    r = (filt_row + 2 * j) * LANES + l
    y, lane[r], lane[r + LANES] = biquad_step(x, coef[0], coef[1], coef[2], coef[3], coef[4], lane[r], lane[r + LANES])
    return y


@jit(inline="always")
def shock_peak_loop(lane, accel, prm, coef_base, filt_row, peak_row, first_step, n_steps, warmup_steps, stride=1):
    """peak_accel: the largest |acceleration| after the low-pass of section 6, over rows ``k * stride`` of
    ``accel[., LANES]`` (step ``k``)."""
    c6 = _coefficients(prm, coef_base, 6)
    for k in range(n_steps):
        sampled = first_step + k >= warmup_steps
        for l in range(LANES):
            y = abs(_section(lane, filt_row, c6, 6, l, accel[(k * stride) * LANES + l]))
            i = peak_row * LANES + l
            lane[i] = y if (sampled and y > lane[i]) else lane[i]


@jit(inline="always")
def _comfort_coefficients(prm, coef_base):
    """Sections 0-5 (W_k, absorbed power) as scalars: LLVM cannot prove that stores into the work array leave
    ``prm`` alone, so loads in the loop would be repeated and block SIMD."""
    return (_coefficients(prm, coef_base, 0), _coefficients(prm, coef_base, 1), _coefficients(prm, coef_base, 2),
            _coefficients(prm, coef_base, 3), _coefficients(prm, coef_base, 4), _coefficients(prm, coef_base, 5))


@jit(inline="always")
def _comfort_sections(lane, filt_row, c, l, x0):
    """Sample ``x0`` of lane ``l`` through the W_k cascade (sections 0-3) and the absorbed-power one (4-5) with the
    coefficients ``c`` (:func:`_comfort_coefficients`): ``(a_w, AP output)``."""
    aw = _section(lane, filt_row, c[0], 0, l, x0)
    aw = _section(lane, filt_row, c[1], 1, l, aw)
    aw = _section(lane, filt_row, c[2], 2, l, aw)
    aw = _section(lane, filt_row, c[3], 3, l, aw)
    ap = _section(lane, filt_row, c[4], 4, l, x0)
    ap = _section(lane, filt_row, c[5], 5, l, ap)
    return aw, ap


@jit(inline="always")
def _comfort_sums(lane, wk2_row, wk4_row, wkpeak_row, ap2_row, l, aw, ap, sampled):
    """Add a sample's a_w², a_w⁴, max |a_w| and absorbed-power output² to lane ``l``'s sums (when ``sampled``)."""
    aw2 = aw * aw
    i = wk2_row * LANES + l
    lane[i] = lane[i] + (aw2 if sampled else 0.0)
    i = wk4_row * LANES + l
    lane[i] = lane[i] + (aw2 * aw2 if sampled else 0.0)
    i = wkpeak_row * LANES + l
    lane[i] = abs(aw) if (sampled and abs(aw) > lane[i]) else lane[i]
    i = ap2_row * LANES + l
    lane[i] = lane[i] + (ap * ap if sampled else 0.0)


@jit(inline="always")
def _twin_comfort_sums(lane, wk2_row, ap2_row, l, aw, ap, sampled):
    """The linear twin's share of :func:`_comfort_sums`: a_w² and the absorbed-power output² only (the mean squares
    its exact values exist for, docs/model.md §1.6)."""
    i = wk2_row * LANES + l
    lane[i] = lane[i] + (aw * aw if sampled else 0.0)
    i = ap2_row * LANES + l
    lane[i] = lane[i] + (ap * ap if sampled else 0.0)


@jit(inline="always")
def comfort_loop(lane, accel, prm, coef_base, filt_row, wk2_row, wk4_row, wkpeak_row, ap2_row,
                 first_step, n_steps, warmup_steps, stride=1):
    """W_k (sum a_w², sum a_w⁴, max |a_w|) and absorbed power (sum of output²) over rows ``k * stride`` of
    ``accel[., LANES]`` (step ``k``).

    Runs from t = 0 (transients die in the warm-up). The sections are written out because a loop
    over sections would be the innermost loop, and LLVM vectorises innermost loops only.
    """
    c = _comfort_coefficients(prm, coef_base)
    for k in range(n_steps):
        sampled = first_step + k >= warmup_steps
        for l in range(LANES):
            aw, ap = _comfort_sections(lane, filt_row, c, l, accel[(k * stride) * LANES + l])
            _comfort_sums(lane, wk2_row, wk4_row, wkpeak_row, ap2_row, l, aw, ap, sampled)


@jit(inline="always")
def comfort_and_twin_loop(lane, accel, prm, coef_base, filt_row, wk2_row, wk4_row, wkpeak_row, ap2_row,
                          twin_filt_row, twin_wk2_row, twin_ap2_row, first_step, n_steps, warmup_steps):
    """:func:`comfort_loop` over the model's rows ``2 k`` of ``accel[2 n_steps, LANES]`` and the linear twin's share
    over its rows ``2 k + 1``, through the same sections in one pass over the scratch (as fast as two passes:
    measured within 1 %, the loop is bound by its arithmetic, not by the sections' latency). Each signal takes exactly
    :func:`comfort_loop`'s operations."""
    c = _comfort_coefficients(prm, coef_base)
    for k in range(n_steps):
        sampled = first_step + k >= warmup_steps
        for l in range(LANES):
            aw, ap = _comfort_sections(lane, filt_row, c, l, accel[(2 * k) * LANES + l])
            taw, tap = _comfort_sections(lane, twin_filt_row, c, l, accel[(2 * k + 1) * LANES + l])
            _comfort_sums(lane, wk2_row, wk4_row, wkpeak_row, ap2_row, l, aw, ap, sampled)
            _twin_comfort_sums(lane, twin_wk2_row, twin_ap2_row, l, taw, tap, sampled)
