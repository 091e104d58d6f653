"""Linear reference quarter car (eqs. 15-16) and its exact stationary RMS.

With the road of docs/model.md §1.4 as a fifth state, the linear model is the Itô system
``dX = A X dt + B dW`` in ``X = (z_s, ż_s, z_u, ż_u, z_r)``; its stationary
covariance ``P`` solves the Lyapunov equation ``A P + P Aᵀ + B Bᵀ = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from .road import REFERENCE_WAVENUMBER


def body_on_wheels(body_mass, unsprung_masses, tyre_stiffnesses, stiffnesses, dampings, positions=(0.0,),
                   pitch_inertia=None, driver=0.0):
    """``(A, B, rows)`` of a rigid body on ``n`` linear wheels, ``dx/dt = A x + B r``: the one state-space builder
    of the linear twins and the exact references (docs/model.md §1.6, §5).

    State ``x = (z, ż, θ, θ̇, z_u,1, ż_u,1, …)``, without ``θ, θ̇`` where ``pitch_inertia`` is None (heave only:
    one wheel at the body's centre is the quarter car, ``x = (z_s, ż_s, z_u, ż_u)``); ``r`` the road height under
    each wheel [m]. Strut ``i`` at ``positions[i]`` [m, forward] puts ``K_i x_i - C_i v_i`` on the body with
    ``x_i = z_u,i - (z + x_i θ)`` and ``v_i = ż + x_i θ̇ - ż_u,i``; its tyre ``K_t,i (z_r,i - z_u,i)`` never leaves
    the ground.

    Parameters
    ----------
    body_mass : M [kg]; unsprung_masses : m_u,i [kg]; tyre_stiffnesses : K_t,i [N/m]
    stiffnesses, dampings : K_i [N/m], C_i [N s/m] of each strut
    positions : x_i [m] from the centre of gravity; pitch_inertia : I [kg m²] or None; driver : x_d [m]

    Returns ``rows``: the state rows of the body's acceleration at the driver ``z̈ + x_d θ̈`` (``"ba_rms"``), the
    pitch acceleration (``"pitch_rms"``, with pitch), each strut's deflection ``"sws_rms_a1"``, … and each wheel's
    height ``"zu_a1"``, ….
    """
    n = len(positions)
    body = 4 if pitch_inertia is not None else 2
    size = body + 2 * n
    a, b = np.zeros((size, size)), np.zeros((size, n))
    heave, pitch = np.zeros(size), np.zeros(size)
    rows = {}
    for i, x in enumerate(positions):
        zu, vu = body + 2 * i, body + 2 * i + 1
        deflection, velocity = np.zeros(size), np.zeros(size)
        deflection[[zu, 0]], velocity[[1, vu]] = (1.0, -1.0), (1.0, -1.0)
        if pitch_inertia is not None:
            deflection[2], velocity[3] = -x, x
        force = stiffnesses[i] * deflection - dampings[i] * velocity  # on the body, up
        heave += force / body_mass
        if pitch_inertia is not None:
            pitch += x * force / pitch_inertia
        tyre = np.zeros(size)
        tyre[zu] = tyre_stiffnesses[i]
        a[zu, vu] = 1.0
        a[vu] = -(force + tyre) / unsprung_masses[i]
        b[vu, i] = tyre_stiffnesses[i] / unsprung_masses[i]
        rows[f"sws_rms_a{i + 1}"] = deflection
        rows[f"zu_a{i + 1}"] = np.eye(size)[zu]
    a[0, 1], a[1] = 1.0, heave
    if pitch_inertia is None:
        return a, b, {"ba_rms": heave, **rows}
    a[2, 3], a[3] = 1.0, pitch
    return a, b, {"ba_rms": heave + driver * pitch, "pitch_rms": pitch, **rows}


def state_space(sprung_mass, unsprung_mass, tyre_stiffness, stiffness, damping, roughness, speed, cutoff_frequency):
    """Matrices ``(A, B)`` of the linear quarter car (:func:`body_on_wheels` with one wheel) driven by the road
    process, ``X = (z_s, ż_s, z_u, ż_u, z_r)``.

    Parameters
    ----------
    sprung_mass, unsprung_mass : m_s, m_u [kg]
    tyre_stiffness : K_t [N/m]
    stiffness, damping : K_s [N/m], C_s [N s/m] (suspension force K_s x - C_s v)
    roughness : G0 [m³]; speed : v [m/s]; cutoff_frequency : f0 [Hz]
    """
    car, road, _ = body_on_wheels(sprung_mass, (unsprung_mass,), (tyre_stiffness,), (stiffness,), (damping,))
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
