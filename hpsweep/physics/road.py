"""Stochastic road of ISO 8608 as first-order filtered white noise (eq. 19, docs/model.md §1.4)."""

from __future__ import annotations

import math

import numpy as np

REFERENCE_WAVENUMBER = 0.1
"""ISO 8608 reference spatial frequency n0 [cycles/m]."""

ISO_8608_ROUGHNESS = {c: 16e-6 * 4.0**k for k, c in enumerate("ABCDEFGH")}
"""Geometric-mean roughness G_d(n0) of the ISO 8608 classes [m³] (A: 16e-6 ... H: 262144e-6)."""


def road_psd(frequency, roughness, speed, cutoff_frequency):
    """One-sided elevation PSD in time frequency ``G(f) = G0 n0² v / (f² + f0²)`` (docs/model.md §1.4).

    Parameters
    ----------
    frequency : f [Hz]
    roughness : G0 = G_d(n0) [m³]
    speed : vehicle speed v [m/s]
    cutoff_frequency : f0 [Hz]

    Returns
    -------
    G(f) [m²/Hz]; equals ISO 8608's G_d(n0) (n/n0)^-2 for f >> f0.
    """
    f = np.asarray(frequency, dtype=float)
    return roughness * REFERENCE_WAVENUMBER**2 * speed / (f * f + cutoff_frequency**2)


def road_sigma(roughness, speed, cutoff_frequency):
    """Standard deviation of the road elevation ``sqrt(pi G0 n0² v / (2 f0))`` [m].

    Class D at 12.5 m/s with f0 = 0.125 Hz gives 40.1 mm.
    """
    return math.sqrt(math.pi * roughness * REFERENCE_WAVENUMBER**2 * speed / (2.0 * cutoff_frequency))


def road_update_coefficients(sigma, cutoff_frequency, dt):
    """Exact discrete update ``z_{k+1} = phi z_k + q xi_k`` of the road process (docs/model.md §1.4).

    Parameters
    ----------
    sigma : stationary standard deviation of z_r [m]
    cutoff_frequency : f0 [Hz]
    dt : time step [s]

    Returns
    -------
    (phi, q): ``phi = exp(-2 pi f0 dt)`` [-], ``q = sigma sqrt(1 - exp(-4 pi f0 dt))`` [m];
    exact for any dt (no Euler error), so the road has variance sigma² at every step.
    """
    phi = math.exp(-2.0 * math.pi * cutoff_frequency * dt)
    q = sigma * math.sqrt(-math.expm1(-4.0 * math.pi * cutoff_frequency * dt))
    return phi, q


# --- two wheel tracks (docs/model.md §9) ------------------------------------------------------------------------------
def track_coherence(wavenumber, correlation, coherence_wavenumber):
    """The left and right tracks' normalised cross-spectral density ``c(n) = rho / (1 + (n/n_c)²)`` [-] at
    wavenumber ``n`` [cycles/m] (``coherence_wavenumber = inf``: ``rho`` at every wavenumber; docs/model.md §9)."""
    n = np.asarray(wavenumber, dtype=float)
    return correlation / (1.0 + (n / coherence_wavenumber) ** 2)


def track_mixing(correlation: float, coherence_wavenumber: float) -> tuple[float, float, float, float]:
    """``(s_z, s_y, d_z, d_y)``: the half-sum ``s = s_z z_1 + s_y y_1`` and half-difference ``d = d_z z_2 + d_y y_2``
    of the tracks ``z_L = s + d``, ``z_R = s - d`` from two independent road processes ``z_1, z_2`` and their
    low-passes ``y = z / (1 + j n/n_c)`` (:func:`coherence_filter`): the filters
    ``H±(n) = (j n/n_c + sqrt(1 ± rho)) / (sqrt 2 (j n/n_c + 1)) = (1 + (sqrt(1 ± rho) - 1) / (1 + j n/n_c)) / sqrt 2``
    (docs/model.md §9). For ``n_c = inf`` they are the constants ``sqrt((1 ± rho)/2)`` (``rho = 1``: ``s = z_1``)."""
    a, b = math.sqrt(1.0 + correlation), math.sqrt(1.0 - correlation)
    if math.isinf(coherence_wavenumber):
        return math.sqrt(0.5 * (1.0 + correlation)), 0.0, math.sqrt(0.5 * (1.0 - correlation)), 0.0
    r = math.sqrt(0.5)
    return r, (a - 1.0) * r, r, (b - 1.0) * r


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small matrix: scaling and squaring of a 24-term Taylor series (to rounding for the
    norms here)."""
    norm = float(np.abs(a).sum(axis=1).max())
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    x = a / 2.0**squarings
    out, term = np.eye(a.shape[0]), np.eye(a.shape[0])
    for i in range(1, 25):
        term = term @ x / i
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def coherence_filter(sigma: float, cutoff_frequency: float, coherence_wavenumber: float, speed: float, dt: float
                     ) -> tuple[float, float, float, float, float, float]:
    """The exact update of a road process ``z`` and its low-pass ``y`` (``ẏ = w (z - y)``, ``w = 2 pi n_c v``) over
    one step ``dt`` [s], given ``z``'s own update (:func:`road_update_coefficients`):
    ``y_k+1 = c_z0 z_k + c_y y_k + c_z1 z_k+1 + c_h eta_k`` with a standard normal ``eta_k`` independent of ``z``'s
    innovation: the joint Gaussian transition of ``(z, y)`` conditioned on ``z_k+1`` (Van Loan's discretisation, no
    Euler error). Also ``(g, e)``: the stationary ``y = g z + e eta``, to start from.

    sigma [m], cutoff_frequency f0 [Hz], coherence_wavenumber n_c [cycles/m], speed v [m/s], dt [s].
    """
    alpha, w = 2.0 * math.pi * cutoff_frequency, 2.0 * math.pi * coherence_wavenumber * speed
    a = np.array([[-alpha, 0.0], [w, -w]])
    qc = np.array([[2.0 * alpha * sigma**2, 0.0], [0.0, 0.0]])  # z's diffusion: stationary variance sigma²
    van_loan = np.block([[-a, qc], [np.zeros((2, 2)), a.T]]) * dt
    e = _expm(van_loan)
    f = e[2:, 2:].T  # the transition
    qd = f @ e[:2, 2:]  # the noise covariance over the step
    phi = f[0, 0]
    gain = qd[1, 0] / qd[0, 0]  # E[y innovation | z innovation]
    c_h = math.sqrt(max(qd[1, 1] - qd[1, 0] ** 2 / qd[0, 0], 0.0))
    p12 = sigma**2 * w / (alpha + w)  # stationary: cov(z, y) = var(y) = sigma² w / (alpha + w)
    g = p12 / sigma**2
    return f[1, 0] - gain * phi, f[1, 1], gain, c_h, g, math.sqrt(max(p12 - g * p12, 0.0))
