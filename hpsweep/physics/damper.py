"""Asymmetric Blasius (1.75-power) damper of the strut (paper §2.2, docs/model.md §1.2)."""

from __future__ import annotations

BLASIUS_EXPONENT = 1.75
"""Velocity exponent of turbulent (Blasius) orifice flow, eq. (9) [-]."""


def damper_force(velocity, c_compression, c_rebound):
    """Damper force ``F_d`` (docs/model.md §1.2, eqs. 13 and 17-18 with the sign made explicit).

    ``F_d = +C_reb v^1.75`` in rebound (``v >= 0``), ``-C_com |v|^1.75`` in
    compression. The suspension force on the body is ``F_gas - W - F_d``.

    Parameters
    ----------
    velocity : relative velocity v = dz_s/dt - dz_u/dt [m/s], rebound positive
    c_compression : C_com [N (s/m)^1.75]
    c_rebound : C_reb [N (s/m)^1.75]

    Returns
    -------
    F_d [N]. A numpy wrapper of :func:`hpsweep.physics.strut.blasius_damper_force`, the kernels' law.
    """
    from .strut import damper_force_array

    return damper_force_array(velocity, c_rebound, c_compression)
