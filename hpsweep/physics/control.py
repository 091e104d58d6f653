"""The controlled strut's laws: demanded force, semi-active valve, active actuator, valve lag (docs/model.md §7).

One jitted scalar function per equation, used by the quarter-car kernel, the pitch-plane kernel and
the trace alike (the strut laws of :mod:`hpsweep.physics.strut` beside them). Sign conventions are
those of the strut: ``v = ż_s - ż_u`` (rebound positive) and the damper's force on the body is
``-s F_d(v)``, with ``s`` the valve's scale on both damping coefficients (``s = 1``: the passive strut).

The controller's coefficients ``cp`` are a :class:`~hpsweep.coefficients.ControlCoefficients` record, built by
:func:`control_coefficients` and read by name. A passive strut is packed as
:data:`~hpsweep.coefficients.NEUTRAL_CONTROL`, a semi-active valve with ``s_min = s_max = 1`` and no gain: its scale
stays exactly 1 and its actuator force exactly 0, so a passive point run by the controlled kernel
gives the passive kernel's numbers bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit
from ..coefficients import NEUTRAL_CONTROL, ControlCoefficients
from ..vecmath import max2, min2

CONTROL_LAWS = ("passive", "skyhook", "groundhook", "hybrid", "active")
SEMI_ACTIVE_LAWS = ("skyhook", "groundhook", "hybrid")
_TINY_FORCE = 1e-300  # [N] keeps |F_dem| / |F_d| finite at v = 0 (where the valve is at s_min anyway)


def control_laws(ftype):
    """The laws below in the float type ``ftype`` (one source for float64 and float32, as the strut laws).

    Returns ``(demanded_force, semi_active_scale, actuator_target, first_order_lag, controller_update,
    semi_active_demand)``.
    """
    zero, one, tiny = ftype(0.0), ftype(1.0), ftype(_TINY_FORCE if ftype == np.float64 else 1e-30)

    @jit(inline="always")
    def demanded_force(v_body, v_wheel, gain, alpha):
        """``F_dem = -alpha c ż_s + (1 - alpha) c ż_u`` [N] on the body: skyhook (alpha = 1), groundhook (0), hybrid.

        v_body [m/s] the body point above the strut, v_wheel [m/s] its wheel, gain ``c`` [N s/m], alpha [-].
        """
        return -(alpha * gain) * v_body + ((one - alpha) * gain) * v_wheel

    @jit(inline="always")
    def semi_active_demand(v_body, v_wheel, damper, gain, alpha):
        """The semi-active hybrid's demand on the body [N] (docs/model.md §11): each component only where the damper
        can produce it, ``F_sky = -c ż_s`` when ``ż_s v > 0`` else 0, ``F_gnd = c ż_u`` when ``ż_u v < 0`` else 0,
        ``F_dem = alpha F_sky + (1 - alpha) F_gnd``. ``damper = F_d(v)`` carries the sign of ``v``, and the damper's
        force on the body is ``-F_d``: a component it can produce has the sign of ``-F_d``. Skyhook (alpha = 1) and
        groundhook (0) are :func:`demanded_force` to the bit where the valve follows it."""
        sky = -gain * v_body
        ground = gain * v_wheel
        sky = sky if sky * damper < zero else zero
        ground = ground if ground * damper < zero else zero
        return alpha * sky + (one - alpha) * ground

    @jit(inline="always")
    def semi_active_scale(f_dem, damper, s_min, s_max):
        """The valve scale ``s*`` a semi-active damper is commanded to [-].

        ``damper`` is the passive damper law ``F_d(v)`` [N] (its force on the body is ``-F_d``). Where
        ``F_dem`` and ``-F_d`` have the same sign the valve delivers as much of ``F_dem`` as it can,
        ``clip(|F_dem| / |F_d|, s_min, s_max)``; elsewhere it can only dissipate, and opens to ``s_min``.
        """
        same_sign = f_dem * damper < zero
        ratio = abs(f_dem) / max2(abs(damper), tiny)
        return min2(max2(ratio, s_min), s_max) if same_sign else s_min

    @jit(inline="always")
    def actuator_target(f_dem, force_limit):
        """The ideal actuator's force on the body, ``clip(F_dem, +-F_max)`` [N] (``F_max = inf``: no limit)."""
        return min2(max2(f_dem, -force_limit), force_limit)

    @jit(inline="always")
    def first_order_lag(y, target, decay):
        """``y <- y* + (y - y*) exp(-dt / tau)``: the exact step of a first-order lag towards a held ``y*``
        (``decay = 0``: an ideal valve that reaches ``y*`` within the step)."""
        return target + (y - target) * decay

    @jit(inline="always")
    def controller_update(scale, force, v_body, v_wheel, damper, cp):
        """One controller step at the start of an integration step: the valve scale [-] and the actuator force [N]
        to hold over the step (zero-order hold), from their values over the last step and the state now.

        ``damper`` is ``F_d(v)`` [N] at the current state with the passive coefficients. A semi-active
        controller (demand :func:`semi_active_demand`) keeps the actuator force at 0; an active one (demand
        :func:`demanded_force`, any sign it likes) keeps the valve at its passive scale.
        """
        is_semi = cp.semi > zero
        f_semi = semi_active_demand(v_body, v_wheel, damper, cp.gain, cp.alpha)
        f_dem = demanded_force(v_body, v_wheel, cp.gain, cp.alpha)
        s_target = semi_active_scale(f_semi, damper, cp.s_min, cp.s_max) if is_semi else scale
        f_target = zero if is_semi else actuator_target(f_dem, cp.force_limit)
        return first_order_lag(scale, s_target, cp.decay), first_order_lag(force, f_target, cp.decay)

    return demanded_force, semi_active_scale, actuator_target, first_order_lag, controller_update, semi_active_demand


(demanded_force, semi_active_scale, actuator_target, first_order_lag, controller_update,
 semi_active_demand) = control_laws(np.float64)
CONTROL_LAWS_F32 = control_laws(np.float32)
"""The same laws in float32 (``run.precision = "float32"``)."""


def valve_decay(time_constant: float, dt: float) -> float:
    """``exp(-dt / tau)`` of the valve (or actuator) lag [-]; 0 (ideal) when ``tau < dt`` (docs/model.md §7)."""
    return 0.0 if time_constant < dt else math.exp(-dt / time_constant)


def initial_scale(model) -> float:
    """The valve's scale at t = 0, ``clip(1, s_min, s_max)`` [-] (1 for a passive or active strut)."""
    if model.control in SEMI_ACTIVE_LAWS:
        return min(max(1.0, model.scale_min), model.scale_max)
    return 1.0


def control_coefficients(model, dt: float) -> ControlCoefficients:
    """The :class:`~hpsweep.coefficients.ControlCoefficients` of a :class:`hpsweep.params.Model`'s controller at step
    ``dt`` [s]; a passive strut gets :data:`~hpsweep.coefficients.NEUTRAL_CONTROL`."""
    law = model.control
    if law == "passive":
        return NEUTRAL_CONTROL
    alpha = {"skyhook": 1.0, "groundhook": 0.0}.get(law, model.hybrid_weight)
    limit = math.inf if model.actuator_force_limit is None else model.actuator_force_limit
    decay = valve_decay(model.valve_time_constant, dt)
    if law == "active":
        return ControlCoefficients(semi=0.0, gain=model.control_gain, alpha=alpha, s_min=1.0, s_max=1.0,
                                   force_limit=limit, decay=decay)
    return ControlCoefficients(semi=1.0, gain=model.control_gain, alpha=alpha, s_min=model.scale_min,
                               s_max=model.scale_max, force_limit=limit, decay=decay)
