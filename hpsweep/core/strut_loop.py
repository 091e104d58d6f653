"""The strut under a prescribed sinusoidal stroke, with compressible oil (paper eq. 12).

States: cylinder (chamber I) pressure ``p1`` [Pa] and floating-piston
travel ``h`` [m]. With rod travel ``x(t) = X sin(2 pi f t)`` (compression
positive) and ``Q`` the flow through the valves into the accumulator:

    (V1 / beta) dp1/dt = A1 dx/dt - Q                     oil compressed in the cylinder
    p1 - p_g(h)        = K sign(Q) |Q|^1.75                Blasius valves (K = C / A1^2.75)
    Q                  = A2 dh/dt + (V2 / beta) dp_g/dt    oil compressed on the accumulator side
    p_g(h)             = p0 / (1 - h / H0)^r               gas, eq. (5)

so ``dh/dt = Q / (A2 + V2 p_g'(h) / beta)``. The rod force is ``A1 p1``. As
``beta -> inf`` this tends to ``F_gas(x) + sign(dx/dt) C |dx/dt|^1.75``
(eqs. 6 and 13) with ``h = a x``. ``K`` is the compression law for ``Q > 0``
and the rebound law for ``Q < 0``.

Classical RK4 with a fixed step (:mod:`hpsweep.core.rk4`); the valve law has an infinite slope at
``Q = 0`` (flow reversal), where an explicit step chatters by a few pascals,
far below the megapascal pressures of the loop.
"""

from __future__ import annotations

import math

from .._numba import jit
from ..physics.strut import gas_temperature_rate, strut_forces_at
from .rk4 import rk4_combine

L_A1, L_A2, L_P0, L_H0, L_R, L_K_COM, L_K_REB, L_BETA, L_V1, L_V2, L_X, L_OMEGA = range(12)
N_LOOP_PARAM = 12
INV_EXPONENT = 1.0 / 1.75


@jit(inline="always")
def _rates(t, p1, h, prm):
    a1, a2, p0, h0, r = prm[L_A1], prm[L_A2], prm[L_P0], prm[L_H0], prm[L_R]
    beta = prm[L_BETA]
    xdot = prm[L_X] * prm[L_OMEGA] * math.cos(prm[L_OMEGA] * t)
    u = max(1.0 - h / h0, 1e-12)
    pg = p0 * u ** (-r)
    dp = p1 - pg
    k = prm[L_K_COM] if dp > 0.0 else prm[L_K_REB]
    q = math.copysign((abs(dp) / k) ** INV_EXPONENT, dp)
    dpg_dh = r * pg / (h0 * u)
    return beta / prm[L_V1] * (a1 * xdot - q), q / (a2 + prm[L_V2] * dpg_dh / beta)


@jit(inline="always")
def _stage(t, p1, h, a, dp, dh, prm):
    """RK4 stage: the rates at ``t + a``, ``y + a k``."""
    return _rates(t + a, p1 + a * dp, h + a * dh, prm)


@jit
def compressible_loop(prm, dt, n_steps, every, out):
    """Integrate from static equilibrium (``p1 = p0``, ``h = 0`` at ``x = 0``).

    Parameters
    ----------
    prm : float64[N_LOOP_PARAM] (indices ``L_*``): A1 [m²], A2 [m²], p0 [Pa],
        H0 [m], r [-], K_com and K_reb [Pa (s/m³)^1.75], beta [Pa], V1 and V2 [m³],
        stroke amplitude X [m], angular frequency omega [rad/s]
    dt : step [s]; n_steps : number of steps; every : record every ``every`` steps
    out : float64[n_steps // every + 1, 3]: rows ``t, p1, h`` at the recorded steps

    Returns the number of rows written (fewer if the gas collapsed: ``h >= H0``).
    """
    p1, h, t = prm[L_P0], 0.0, 0.0
    out[0, 0], out[0, 1], out[0, 2] = t, p1, h
    row = 1
    for k in range(1, n_steps + 1):
        d1p, d1h = _rates(t, p1, h, prm)
        d2p, d2h = _stage(t, p1, h, 0.5 * dt, d1p, d1h, prm)
        d3p, d3h = _stage(t, p1, h, 0.5 * dt, d2p, d2h, prm)
        d4p, d4h = _stage(t, p1, h, dt, d3p, d3h, prm)
        p1 = rk4_combine(p1, d1p, d2p, d3p, d4p, dt)
        h = rk4_combine(h, d1h, d2h, d3h, d4h, dt)
        t = k * dt
        if not (h < prm[L_H0]) or not math.isfinite(p1):
            return row
        if k % every == 0:
            out[row, 0], out[row, 1], out[row, 2] = t, p1, h
            row += 1
    return row


@jit
def thermal_stroke_harmonic(sp, omega, amplitude, steps_per_cycle, cycles, out):
    """The gas force's first harmonic under a stroke ``x = X sin ωt`` [m] (compression positive) from static
    equilibrium: the gas temperature ratio integrated through :func:`hpsweep.physics.strut.gas_temperature_rate` by
    the RK4 of :mod:`.rk4`, the force from :func:`hpsweep.physics.strut.strut_forces_at` (the kernel's laws;
    docs/model.md §11), ``steps_per_cycle`` steps a cycle. ``out[0], out[1]`` = ``(2/T) ∫ F sin ωt dt`` and ``(2/T) ∫
    F cos ωt dt`` [N] over the last of ``cycles`` cycles (the dynamic stiffness is ``(out[0] + j out[1]) / X``),
    ``out[2]`` = ``∮ F dx`` [J] over that cycle (the energy the gas takes)."""
    dt = 2.0 * math.pi / (omega * steps_per_cycle)
    theta = 1.0
    a, b, e = 0.0, 0.0, 0.0
    n = steps_per_cycle * cycles
    for k in range(n):
        t = k * dt
        k1 = gas_temperature_rate(amplitude * math.sin(omega * t), -amplitude * omega * math.cos(omega * t), theta, sp)
        th = t + 0.5 * dt
        xh, vh = amplitude * math.sin(omega * th), -amplitude * omega * math.cos(omega * th)
        k2 = gas_temperature_rate(xh, vh, theta + 0.5 * dt * k1, sp)
        k3 = gas_temperature_rate(xh, vh, theta + 0.5 * dt * k2, sp)
        te = t + dt
        k4 = gas_temperature_rate(amplitude * math.sin(omega * te), -amplitude * omega * math.cos(omega * te),
                                  theta + dt * k3, sp)
        theta = rk4_combine(theta, k1, k2, k3, k4, dt)
        if k >= n - steps_per_cycle:  # the last cycle: the force at the step's end, a rectangle rule (exact for harmonics)
            x, v = amplitude * math.sin(omega * te), -amplitude * omega * math.cos(omega * te)
            spring, _, _ = strut_forces_at(x, v, theta, sp)
            a += spring * math.sin(omega * te)
            b += spring * math.cos(omega * te)
            e += spring * (-v) * dt  # dx = -v dt: the gas's force on the body times the compression
    out[0] = 2.0 * a / steps_per_cycle
    out[1] = 2.0 * b / steps_per_cycle
    out[2] = e
