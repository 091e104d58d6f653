"""The named coefficient records of the wheel laws: one definition of every coefficient and its order.

A wheel (the quarter car's, or one axle's of a vehicle) is a strut, a tyre and a controller. Each law
reads its coefficients from a record below by name (``sp.c_reb``); the packers build the records by
name (:func:`hpsweep.physics.strut.strut_coefficients`, ...), the kernels' parameter layouts
(:mod:`hpsweep.core.layout`) size their slots from them, and the kernels read a record back from the
flat parameter vector with a reader generated from its fields (:func:`hpsweep._numba.record_reader`).
Adding a coefficient is one field here, its value in the packer and its use in the law: no offset is
written by hand anywhere. Numba compiles a record as a named tuple: the same code as a plain tuple.

No numba and no numpy here, so the registries that size themselves from these import cheaply.
"""

from __future__ import annotations

from typing import NamedTuple


class StrutCoefficients(NamedTuple):
    """The strut law's coefficients (:func:`hpsweep.physics.strut.strut_forces`; docs/model.md §1.1-1.3, §4).

    The paper's strut is the physical one with its limits moved to infinity (``u_top = inf``, ``x_top = -inf``,
    ``k_oil = 0``, ``k_stop = 0``, stop travels ``inf``); the linear spring has zero gas coefficients.
    """

    w: float  # static load W on the strut [N] (0: linear spring)
    alpha: float  # a / H0, the area ratio over the static gas height [1/m]
    neg_r: float  # -r, minus the polytropic exponent [-]
    u_top: float  # H_c / H0, the relative gas volume at top-out [-] (inf: no top-out)
    x_top: float  # top-out deflection [m] (-inf: none)
    k_oil: float  # the oil column's stiffness beyond top-out [N/m]
    k_stop: float  # elastomer end-stop stiffness [N/m]
    s_c: float  # bump-stop travel [m] (inf: no stop)
    s_r: float  # rebound-stop travel [m] (inf: no stop)
    c_reb: float  # rebound coefficient C_reb [N (s/m)^1.75]
    c_com: float  # compression coefficient C_com [N (s/m)^1.75]
    k_lin: float  # linear spring stiffness K_lin [N/m] (0: gas spring)
    c_lin: float  # linear damping C_lin [N s/m]
    vb_reb: float  # rebound blow-off velocity v_b [m/s] (inf: no blow-off valve)
    vb_com: float  # compression blow-off velocity [m/s] (inf: none)
    kb_reb: float  # the rebound force's slope beyond v_b, r_b F_d'(v_b) [N s/m] (0: none)
    kb_com: float  # the compression force's slope beyond its v_b [N s/m] (0: none)
    f_c: float  # seal friction F_c [N] (0: none)
    inv_v_eps: float  # 1 / v_eps, the friction's tanh scale [s/m]
    inv_tau: float  # 1 / tau, the gas's thermal time constant's inverse [1/s] (0: the polytropic law)
    gm1: float  # gamma - 1 of the thermal law's gas [-] (0: the polytropic law, whose gas temperature ratio stays 1)


class TyreCoefficients(NamedTuple):
    """The tyre law's coefficients (:func:`hpsweep.physics.strut.tyre_force_deviation`; docs/model.md §4.3)."""

    floor: float  # the least force deviation [N]: -(m_s + m_u) g where the wheel can lift off, -inf for the paper's tyre
    d_rim: float  # tyre deflection z_u - z_r at which the rim touches [m] (-inf: never)
    k_rim: float  # the rim's stiffness beyond that [N/m]


class ControlCoefficients(NamedTuple):
    """A controller's coefficients (:func:`hpsweep.physics.control.controller_update`; docs/model.md §7)."""

    semi: float  # 1: semi-active valve, 0: active actuator
    gain: float  # c, the demand's gain [N s/m]
    alpha: float  # the sky (1) to ground (0) weight [-]
    s_min: float  # the valve's least scale [-]
    s_max: float  # the valve's largest scale [-]
    force_limit: float  # F_max, the actuator's force limit [N] (inf: none)
    decay: float  # exp(-dt / tau) of the valve's or actuator's lag [-] (0: ideal)


NEUTRAL_CONTROL = ControlCoefficients(semi=1.0, gain=0.0, alpha=1.0, s_min=1.0, s_max=1.0, force_limit=float("inf"),
                                      decay=0.0)
"""The controller of a passive strut: a valve pinned at scale 1 with no gain, so its scale stays exactly 1 and its
actuator force exactly 0 (the controlled kernel then gives the passive kernel's numbers bit for bit)."""

RECORDS = (StrutCoefficients, TyreCoefficients, ControlCoefficients)
