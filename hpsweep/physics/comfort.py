"""Human-response frequency weightings of vertical whole-body vibration (analogue definitions).

- ISO 2631-1:1997, Annex A: the W_k weighting (seated, vertical) as the product of
  band-limiting (Butterworth high-pass f1 = 0.4 Hz and low-pass f2 = 100 Hz),
  acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and upward step
  (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91) filters (Table A.1, eqs. A.1-A.4).
  The weighted RMS, the vibration dose value ``VDV = (∫ a_w^4 dt)^(1/4)`` (§6.3.2)
  and the crest factor ``max |a_w| / a_w,rms`` (§6.2.1) are computed from ``a_w``.
- Absorbed power (Pradko & Lee, 1966; the 6-watt ride criterion of military
  vehicle mobility, e.g. NATO Reference Mobility Model): the vertical filter
  ``H(s) = 14.5 s (s + 44) / ((s + 63)(s² + 24 s + 750))`` applied to the
  acceleration in ft/s², whose output squared and averaged is the absorbed power
  in watts. This third-order form is the one implemented in Project Chrono's
  ``ChAbsorbed_Power_Vertical`` (bilinear form there; the analogue form is recovered
  from its coefficients); its peak sensitivity lies at 4-8 Hz like Pradko and Lee's
  tabulated coefficients.

Each function returns the complex analogue response at frequency ``f`` [Hz];
:mod:`hpsweep.core.filters` discretises them at the simulation rate.
"""

from __future__ import annotations

import math

import numpy as np

FEET_PER_METRE = 1.0 / 0.3048

# ISO 2631-1 Table A.1, weighting W_k.
WK_F1, WK_F2 = 0.4, 100.0  # band-limiting corners [Hz]
WK_F3, WK_F4, WK_Q4 = 12.5, 12.5, 0.63  # acceleration-velocity transition [Hz], [-]
WK_F5, WK_Q5, WK_F6, WK_Q6 = 2.37, 0.91, 3.35, 0.91  # upward step [Hz], [-]

# Absorbed power, vertical: H(s) = AP_GAIN s (s + AP_ZERO) / ((s + AP_POLE) (s² + AP_D1 s + AP_D0)), s in rad/s.
AP_GAIN, AP_ZERO, AP_POLE, AP_D1, AP_D0 = 14.5, 44.0, 63.0, 24.0, 750.0
ABSORBED_POWER_LIMIT = 6.0  # [W], the usual ride-limiting criterion for vehicle occupants

def _w(f):
    return 2.0 * math.pi * f


# Sections are analogue (numerator, denominator) coefficient triples in powers s^0, s^1, s^2,
# with the frequency at which the discretisation is prewarped [Hz] (None: plain bilinear).


def wk_sections():
    """W_k as four analogue biquads ``((B0, B1, B2), (A0, A1, A2), prewarp_hz)`` (ISO 2631-1 eqs. A.1-A.4)."""
    w1, w2, w3, w4, w5, w6 = (_w(f) for f in (WK_F1, WK_F2, WK_F3, WK_F4, WK_F5, WK_F6))
    return (
        ((0.0, 0.0, 1.0), (w1 * w1, math.sqrt(2.0) * w1, 1.0), WK_F1),  # high-pass, eq. (A.1)
        ((1.0, 0.0, 0.0), (1.0, math.sqrt(2.0) / w2, 1.0 / w2**2), WK_F2),  # low-pass, eq. (A.2)
        ((1.0, 1.0 / w3, 0.0), (1.0, 1.0 / (WK_Q4 * w4), 1.0 / w4**2), WK_F4),  # a-v transition, eq. (A.3)
        ((w5**2 / w6**2, w5 / (WK_Q5 * w6**2), 1.0 / w6**2), (1.0, 1.0 / (WK_Q6 * w6), 1.0 / w6**2), WK_F6),  # step, eq. (A.4)
    )


def absorbed_power_sections():
    """The vertical absorbed-power filter as two analogue sections (input m/s², output sqrt(W)).

    The filter is defined on ft/s²; the conversion is folded into the gain here, once.
    """
    gain = AP_GAIN * FEET_PER_METRE
    return (
        ((0.0, gain * AP_ZERO, gain), (AP_D0, AP_D1, 1.0), None),
        ((1.0, 0.0, 0.0), (AP_POLE, 1.0, 0.0), None),
    )


def shock_lowpass_sections(cutoff_hz: float):
    """Second-order Butterworth low-pass at ``cutoff_hz`` [Hz] for ``peak_accel`` (docs/model.md §6), prewarped at its corner.

    Shock criteria for obstacle crossing (e.g. 2.5 g at the driver, NATO Reference Mobility Model practice) are
    read from the acceleration low-passed at about 30 Hz, which removes the structural ringing a rigid-body
    model does not have anyway and the one-step spikes of a point contact.
    """
    w = _w(cutoff_hz)
    return (((1.0, 0.0, 0.0), (1.0, math.sqrt(2.0) / w, 1.0 / w**2), cutoff_hz),)


def analogue_response(sections, f):
    """Complex response of a cascade of analogue sections at frequency ``f`` [Hz]."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for (b0, b1, b2), (a0, a1, a2), _ in sections:
        h = h * (b0 + b1 * s + b2 * s * s) / (a0 + a1 * s + a2 * s * s)
    return h


def wk_weighting(f):
    """|W_k(f)| of ISO 2631-1 Annex A [-] (e.g. 0.482 at 1 Hz, 1.054 at 6.3 Hz; Table 3)."""
    return np.abs(analogue_response(wk_sections(), f))


def absorbed_power_coefficient(f):
    """Absorbed power per mean-square acceleration at frequency ``f`` [W / (m/s²)²]."""
    return np.abs(analogue_response(absorbed_power_sections(), f)) ** 2


def cascade_state_space(sections):
    """State-space ``(A, B, C, D)`` of a cascade of analogue sections (controllable canonical form).

    Used to get exact stationary weighted RMS values of the linear model
    (:func:`hpsweep.physics.linear.weighted_mean_square`).
    """
    blocks = []
    for (b0, b1, b2), (a0, a1, a2), _ in sections:
        if a2 != 0.0:
            n0, n1, n2, d0, d1 = b0 / a2, b1 / a2, b2 / a2, a0 / a2, a1 / a2
            blocks.append((np.array([[0.0, 1.0], [-d0, -d1]]), np.array([[0.0], [1.0]]),
                           np.array([[n0 - n2 * d0, n1 - n2 * d1]]), np.array([[n2]])))
        else:  # first order (B0 + B1 s) / (A0 + A1 s); no s^2 terms
            d0, n0, n1 = a0 / a1, b0 / a1, b1 / a1
            blocks.append((np.array([[-d0]]), np.array([[1.0]]), np.array([[n0 - n1 * d0]]), np.array([[n1]])))
    a, b, c, d = blocks[0]
    for a2_, b2_, c2_, d2_ in blocks[1:]:
        n1, n2 = a.shape[0], a2_.shape[0]
        a = np.block([[a, np.zeros((n1, n2))], [b2_ @ c, a2_]])
        b = np.vstack([b, b2_ @ d])
        c = np.hstack([d2_ @ c, c2_])
        d = d2_ @ d
    return a, b, c, d
