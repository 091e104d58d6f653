"""Polytropic gas spring of the hydropneumatic strut (paper §2.1, eqs. 1-6)."""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81
"""Gravitational acceleration [m/s²] (docs/model.md §1.1)."""


def static_pressure(sprung_mass, piston_area):
    """Static equilibrium gas pressure ``p0 = m_s g / A1`` (eqs. 1-2).

    Parameters
    ----------
    sprung_mass : sprung mass carried by the strut, m_s [kg]
    piston_area : main piston area, A1 [m²]

    Returns
    -------
    p0 [Pa]; 9.22 MPa for the paper's data (the paper prints 9.21 MPa).
    """
    return sprung_mass * GRAVITY / piston_area


def gas_height(charge_pressure, charge_gas_height, static_pressure):
    """Static equilibrium reduced gas height ``H0 = H_c p_c / p0`` (docs/model.md §1.1).

    The accumulator is charged to ``p_c`` with its gas column at ``H_c`` (floating
    piston on its stop) and then loaded slowly (isothermally, ``p_c H_c = p0 H0``).
    Lower charge pressure -> smaller H0 -> stiffer; a heavier load (larger p0) ->
    smaller H0 too, so ``k_s = W r a / H0`` grows as ``m_s²`` with the same accumulator.

    Parameters
    ----------
    charge_pressure : initial charge pressure p_c [Pa], 0 < p_c < p0
    charge_gas_height : H_c [m], reduced gas height at charge (default 0.23720 m: H0 = 0.180 m at 7 MPa, 3120 kg)
    static_pressure : p0 = m_s g / A1 [Pa]

    Returns
    -------
    H0 [m]
    """
    return charge_gas_height * charge_pressure / static_pressure


def top_out_deflection(charge_gas_height, gas_height, area_ratio):
    """Deflection ``x_top = -(H_c - H0)/a`` at which the gas is back at its charge height (docs/model.md §4.1) [m].

    Beyond it (``x < x_top``, more extension) the floating piston rests on its stop and the gas
    no longer acts on the rod: -110 mm at 7 MPa and -208 mm at 5 MPa for the paper's strut.
    """
    return -(charge_gas_height - gas_height) / area_ratio


def gas_spring_force(deflection, weight, area_ratio, gas_height, polytropic_exponent):
    """Gas-spring force ``F = W / (1 - a x / H0)^r`` (eq. 6, sign as in docs/model.md §1.1).

    A numpy wrapper of :func:`hpsweep.physics.strut.gas_force_deviation`, the one
    implementation of the law (the kernels call it too), without the physical strut's
    top-out (docs/model.md §4.1).

    Parameters
    ----------
    deflection : suspension deflection x [m], compression positive
    weight : static load W = A1 p0 = m_s g [N]
    area_ratio : a = A1/A2 [-]
    gas_height : H0 [m]
    polytropic_exponent : r [-]

    Returns
    -------
    F_gas [N]; ``inf`` where the gas volume has collapsed (1 - a x/H0 <= 0).
    """
    from .strut import gas_force_array

    return gas_force_array(deflection, weight, area_ratio / gas_height, -polytropic_exponent)


def gas_spring_stiffness(deflection, weight, area_ratio, gas_height, polytropic_exponent):
    """Tangent stiffness ``dF/dx = W r (a/H0) (1 - a x/H0)^(-r-1)`` of eq. (6).

    Parameters as for :func:`gas_spring_force`. Returns k [N/m].
    """
    u = 1.0 - area_ratio * np.asarray(deflection, dtype=float) / gas_height
    with np.errstate(divide="ignore", invalid="ignore"):
        k = weight * polytropic_exponent * area_ratio / gas_height * np.power(np.where(u > 0, u, 1.0), -polytropic_exponent - 1.0)
    return np.where(u > 0.0, k, np.inf)


def linearised_stiffness(weight, area_ratio, gas_height, polytropic_exponent):
    """Stiffness at static equilibrium ``k_s = W r a / H0`` (docs/model.md §1.1).

    About 124 kN/m at 7 MPa for the paper's data (body mode near 1 Hz).
    Returns k_s [N/m].
    """
    return weight * polytropic_exponent * area_ratio / gas_height


def thermal_dynamic_stiffness(angular_frequency, isothermal_stiffness, heat_capacity_ratio, thermal_time_constant):
    """Small-amplitude dynamic stiffness of the thermal gas law ``k(ω) = k_iso (1 + jωγτ) / (1 + jωτ)`` [N/m], complex
    (docs/model.md §11; the thermal time-constant model of gas-charged accumulators, Pourmovahed & Otis 1990).

    Parameters
    ----------
    angular_frequency : ω [rad/s]
    isothermal_stiffness : k_iso = W a / H0 [N/m] (the polytropic stiffness with r = 1)
    heat_capacity_ratio : γ [-]
    thermal_time_constant : τ [s]; ``inf`` gives the adiabatic ``γ k_iso`` at every ω > 0

    Returns
    -------
    complex k [N/m]: ``k_iso`` at ω τ → 0 (isothermal), ``γ k_iso`` at ω τ → ∞ (adiabatic); its loss angle
    ``arg k`` peaks at ``ω τ = 1/√γ``, and a stroke ``X sin ωt`` loses ``π X² Im k`` per cycle.
    """
    w = np.asarray(angular_frequency, dtype=float)
    if np.isinf(thermal_time_constant):
        return isothermal_stiffness * heat_capacity_ratio * np.where(w > 0.0, 1.0, 1.0 / heat_capacity_ratio) + 0j
    wt = 1j * w * thermal_time_constant
    return isothermal_stiffness * (1.0 + heat_capacity_ratio * wt) / (1.0 + wt)
