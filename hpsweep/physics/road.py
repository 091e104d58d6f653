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
