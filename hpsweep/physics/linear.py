"""Linear reference quarter car (eqs. 15-16) and its exact stationary RMS.

With the road of docs/model.md §1.4 as a fifth state, the linear model is the Itô system
``dX = A X dt + B dW`` in ``X = (z_s, ż_s, z_u, ż_u, z_r)``; its stationary
covariance ``P`` solves the Lyapunov equation ``A P + P Aᵀ + B Bᵀ = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from ..structure import Element, Output, Structure
from .road import REFERENCE_WAVENUMBER


def quarter_car(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping) -> Structure:
    """The linear quarter car of eqs. 15-16 as a :class:`hpsweep.structure.Structure`: coordinates ``(z_s, z_u)``, the
    strut along ``z_u - z_s`` (force ``K_s x - C_s v`` on the body), the tyre along ``z_u`` from the road (input 0);
    outputs ``ba_rms`` (``z̈_s``), ``sws_rms`` (``z_u - z_s``), ``dtd_rms`` (``z_u - z_r``).

    Parameters
    ----------
    sprung_mass, unsprung_mass : m_s, m_u [kg]; tyre_stiffness : K_t [N/m]
    stiffness, damping : K_s [N/m], C_s [N s/m]
    """
    return Structure(("zs", "zu"), np.diag([sprung_mass, unsprung_mass]),
                     (Element("strut", ((0, -1.0), (1, 1.0)), stiffness, damping, wheel=0, label="strut"),
                      Element("tyre", ((1, 1.0),), tyre_stiffness, input=0, wheel=0, label="tyre")),
                     n_inputs=1, outputs={"ba_rms": Output("a", ((0, 1.0),)), "sws_rms": Output("q", ((0, -1.0), (1, 1.0))),
                                          "dtd_rms": Output("q", ((1, 1.0),), input=0)})


def state_space(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed, cutoff_frequency):
    """Matrices ``(A, B)`` of the linear quarter car (:func:`quarter_car`'s linear system) driven by the road
    process, ``X = (z_s, ż_s, z_u, ż_u, z_r)``.

    Parameters
    ----------
    sprung_mass, unsprung_mass : m_s, m_u [kg]
    tyre_stiffness : K_t [N/m]
    stiffness, damping : K_s [N/m], C_s [N s/m] (suspension force K_s x - C_s v)
    roughness : G0 [m³]; speed : v [m/s]; cutoff_frequency : f0 [Hz]
    """
    car, road, _, _ = quarter_car(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping).linear_system(
        "interleaved")
    a = np.zeros((5, 5))
    a[:4, :4], a[:4, 4] = car, road[:, 0]
    a[4, 4] = -2.0 * math.pi * cutoff_frequency
    b = np.zeros((5, 1))
    b[4, 0] = 2.0 * math.pi * REFERENCE_WAVENUMBER * math.sqrt(roughness * speed / 2.0)
    return a, b


def stationary_covariance(a, b):
    """Solve ``A P + P Aᵀ + B Bᵀ = 0`` by its Kronecker form (numpy only)."""
    n = a.shape[0]
    eye = np.eye(n)
    # np.kron(eye, a) + np.kron(a, eye), the same products, built by broadcasting: np.kron's own overhead was a
    # third of the linear twin's cost (its damping's fixed point solves this some 20 times per grid point)
    lhs = (eye[:, None, :, None] * a[None, :, None, :] + a[:, None, :, None] * eye[None, :, None, :]).reshape(n * n, n * n)
    p = np.linalg.solve(lhs, -(b @ b.T).reshape(-1))
    p = p.reshape(n, n)
    return 0.5 * (p + p.T)


def stationary_rms(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed, cutoff_frequency):
    """Exact stationary RMS of the linear model: ``{"ba_rms", "sws_rms", "dtd_rms"}``.

    ``ba`` = body acceleration [m/s²], ``sws`` = suspension deflection z_u - z_s [m],
    ``dtd`` = dynamic tyre deflection z_u - z_r [m].
    """
    a, b = state_space(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed, cutoff_frequency)
    p = stationary_covariance(a, b)
    ks, cs, ms = stiffness, damping, sprung_mass
    rows = {
        # m_s z̈_s = K_s (z_u - z_s) - C_s (ż_s - ż_u)
        "ba_rms": np.array([-ks, -cs, ks, cs, 0.0]) / ms,
        "sws_rms": np.array([-1.0, 0.0, 1.0, 0.0, 0.0]),
        "dtd_rms": np.array([0.0, 0.0, 1.0, 0.0, -1.0]),
    }
    return {k: float(math.sqrt(c @ p @ c)) for k, c in rows.items()}


def weighted_mean_square(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed,
                         cutoff_frequency, sections):
    """Exact stationary mean square of the body acceleration passed through analogue ``sections``.

    The filter (e.g. ISO 2631-1 W_k, :func:`hpsweep.physics.comfort.wk_sections`) is appended to the
    state vector and driven by the body acceleration [m/s²]; the Lyapunov equation of the augmented
    system gives the output's variance.
    Returns the mean square in the filter's output units squared (W for absorbed power).
    """
    from .comfort import cascade_state_space

    a, b = state_space(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed, cutoff_frequency)
    accel = np.array([[-stiffness, -damping, stiffness, damping, 0.0]]) / sprung_mass
    af, bf, cf, df = cascade_state_space(sections)
    n, nf = a.shape[0], af.shape[0]
    big_a = np.block([[a, np.zeros((n, nf))], [bf @ accel, af]])
    big_b = np.vstack([b, np.zeros((nf, b.shape[1]))])
    p = stationary_covariance(big_a, big_b)
    h = np.hstack([df @ accel, cf])
    return float((h @ p @ h.T)[0, 0])
