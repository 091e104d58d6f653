"""The strut and tyre force laws as jitted scalar functions: one implementation for every caller.

The batch kernel, the trace kernel and the spring study all evaluate these
(docs/model.md §1.1-1.3 and §4); :func:`strut_force_curve` is the numpy entry point.
Each law is branch-free (selects, ``min``/``max``) so the kernel's lane loop
stays SIMD-vectorised, and the paper's strut is the physical one with its
limits moved to infinity: ``u_top = inf``, ``x_top = -inf``, ``k_oil = 0``,
``k_stop = 0``, stop travels ``inf``, tyre floor ``-inf``. Those limits then
leave every intermediate result bit-identical to the law without them.

The coefficients are the named records of :mod:`hpsweep.coefficients` (``sp``: a
:class:`~hpsweep.coefficients.StrutCoefficients`, ``tyre``: a :class:`~hpsweep.coefficients.TyreCoefficients`),
built by :func:`strut_coefficients` and :func:`tyre_coefficients` and read by name.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import jit
from ..coefficients import StrutCoefficients, TyreCoefficients
from ..vecmath import exp_bounded, exp_bounded_f32, max2, min2, pow_1_75, pow_positive, pow_positive_f32


def strut_laws(ftype, pow_positive, pow_1_75, exp_bounded):
    """The force laws below in the float type ``ftype`` (``np.float64`` or ``np.float32``), one source for both.

    Every constant is an ``ftype`` scalar (numba freezes closure constants with their type), so float32
    arguments give float32 arithmetic throughout; ``pow_positive``, ``pow_1_75`` and ``exp_bounded`` are that
    type's :mod:`hpsweep.vecmath` functions. Returns ``(gas_force_deviation, stop_force, blasius_damper_force,
    strut_forces, tyre_force_deviation, strut_forces_at, gas_temperature_rate, strut_forces_frictionless)``.
    """
    zero, one, two = ftype(0.0), ftype(1.0), ftype(2.0)

    @jit(inline="always")
    def gas_force_deviation(x, w, alpha, neg_r, u_top, x_top, k_oil, theta):
        """``F_gas(x) - W`` [N]: eq. (6) (docs/model.md §1.1) with the top-out of docs/model.md §4.1, times the gas's
        temperature ratio ``theta = T / T_w`` (1 for the polytropic law; the thermal law of docs/model.md §11 has
        ``neg_r = -1``: ``p = p0 theta / u``).

        ``u = 1 - a x / H0`` is the relative gas volume. Beyond the top-out point
        (``u > u_top``, ``x < x_top``) the gas stays at its charge state and the oil
        column decompresses with stiffness ``k_oil``; the rod force never pulls
        (``F_gas >= 0``). Returns ``(deviation, collapsed)``; on collapse
        (``u <= 0``) the gas is evaluated at ``u = 1`` to stay finite and the caller
        stops the trajectory.
        """
        u = one - alpha * x
        collapsed = u <= zero
        u = one if collapsed else u
        gas = w * (pow_positive(min2(u, u_top), neg_r) * theta - one) + k_oil * min2(zero, x - x_top)
        return max2(gas, -w), collapsed

    @jit(inline="always")
    def gas_temperature_rate(x, v, theta, sp):
        """``d theta / dt`` [1/s] of the gas's temperature ratio ``theta = T / T_w`` (docs/model.md §11, the thermal
        time-constant model): ``(1 - theta) / tau - (gamma - 1) theta (dV/dt) / V`` with ``V / V0 = u = 1 - a x / H0``
        and ``du/dt = (a / H0) v`` (``v`` rebound positive); in top-out (``u > u_top``) the gas volume is fixed. Exact
        0 for the polytropic law (``inv_tau = gm1 = 0``)."""
        u = one - sp.alpha * x
        u = one if u <= zero else u
        expansion = sp.alpha * v / u if u < sp.u_top else zero
        return (one - theta) * sp.inv_tau - sp.gm1 * theta * expansion

    @jit(inline="always")
    def stop_force(x, k_stop, s_c, s_r):
        """Elastomer end stops ``k_stop (max(0, x - s_c) + min(0, x + s_r))`` [N] (docs/model.md §4.2), up on the body."""
        return k_stop * (max2(zero, x - s_c) + min2(zero, x + s_r))

    @jit(inline="always")
    def blasius_damper_force(v, c_reb, c_com, vb_reb, vb_com, kb_reb, kb_com):
        """``F_d = +C_reb v^1.75`` (v >= 0, rebound), ``-C_com |v|^1.75`` (compression) [N] (docs/model.md §1.2), with
        the blow-off valves of docs/model.md §11: beyond ``v_b`` [m/s] the force grows linearly,
        ``F_d(v_b) + k_b (|v| - v_b)``, ``k_b = r_b F_d'(v_b)`` [N s/m]. ``v_b = inf``, ``k_b = 0``: no valve, the
        Blasius law bit for bit."""
        rebound = v >= zero
        coefficient = c_reb if rebound else -c_com
        speed = abs(v)
        knee = vb_reb if rebound else vb_com
        slope = kb_reb if rebound else -kb_com
        return coefficient * pow_1_75(min2(speed, knee)) + slope * max2(speed - knee, zero)

    @jit(inline="always")
    def seal_friction_force(v, f_c, inv_v_eps):
        """Seal friction ``F_c tanh(v / v_eps)`` [N] in the damper's direction (docs/model.md §11), as
        ``sign(v) (1 - e) / (1 + e)``, ``e = exp(-2 |v| / v_eps)``: the vectorised exponential of
        :mod:`hpsweep.vecmath`, exact 0 at ``F_c = 0``."""
        e = exp_bounded(-two * abs(v) * inv_v_eps)
        t = (one - e) / (one + e)
        return f_c * (t if v >= zero else -t)

    def strut_law(friction):
        """:func:`strut_forces_at` with (``friction``, a compile-time constant) or without the seal friction: the
        kernels' fast path for a strut without it (``F_c = 0``: the same bits, without its exponential)."""

        @jit(inline="always")
        def strut_forces_at(x, v, theta, sp):
            """Spring and damper parts of the strut at deflection ``x`` [m], velocity ``v`` [m/s] and the gas's
            temperature ratio ``theta`` [-] (1 for the polytropic law; :func:`gas_temperature_rate`).

            The spring part is ``F_gas - W + F_stop + K_lin x - F_f`` (one of gas and linear
            spring has zero coefficients; ``F_f`` the seal friction, which a valve does not scale), the damper part
            ``F_d + C_lin v`` (the valve's); the suspension force on the body is ``spring - damper``
            (docs/model.md §1.3, §11). Returns ``(spring, damper, collapsed)``.
            """
            gas, collapsed = gas_force_deviation(x, sp.w, sp.alpha, sp.neg_r, sp.u_top, sp.x_top, sp.k_oil, theta)
            spring = gas + stop_force(x, sp.k_stop, sp.s_c, sp.s_r) + sp.k_lin * x
            if friction:
                spring = spring - seal_friction_force(v, sp.f_c, sp.inv_v_eps)
            damper = (blasius_damper_force(v, sp.c_reb, sp.c_com, sp.vb_reb, sp.vb_com, sp.kb_reb, sp.kb_com)
                      + sp.c_lin * v)
            return spring, damper, collapsed

        return strut_forces_at

    strut_forces_at, frictionless_at = strut_law(True), strut_law(False)

    @jit(inline="always")
    def strut_forces(x, v, sp):
        """:func:`strut_forces_at` with the gas at its wall temperature (``theta = 1``): the polytropic law's strut,
        the quarter car's and the pitch plane's (docs/model.md §1.3). Returns ``(spring, damper, collapsed)``."""
        return strut_forces_at(x, v, one, sp)

    @jit(inline="always")
    def strut_forces_frictionless(x, v, sp):
        """:func:`strut_forces` of a strut without seal friction (``F_c = 0``, checked by the caller): the same bits
        without the friction's exponential (``spring - 0 tanh(.)`` is ``spring``)."""
        return frictionless_at(x, v, one, sp)

    @jit(inline="always")
    def tyre_force_deviation(d, kt, tyre):
        """Tyre force on the wheel minus its static value [N], ``d = z_u - z_r`` [m] (docs/model.md §4.3):
        ``max(-K_t d + K_rim (max(d_rim - d, 0) - max(d_rim, 0)), floor)``.

        ``tyre``: a :class:`~hpsweep.coefficients.TyreCoefficients` (:func:`tyre_coefficients`): ``floor = -(m_s + m_u) g`` for a tyre
        that can leave the ground (it pushes, never pulls), ``-inf`` for the paper's linear tyre; the rim
        touches the ground at ``d = d_rim`` (the tyre compressed by its section height) and adds ``K_rim``
        beyond it. ``d_rim = -inf``, ``K_rim = 0``: a tyre that never bottoms, bit for bit ``max(-K_t d, floor)``.
        """
        rim = tyre.k_rim * (max2(tyre.d_rim - d, zero) - max2(tyre.d_rim, zero))
        return max2(-kt * d + rim, tyre.floor)

    return (gas_force_deviation, stop_force, blasius_damper_force, strut_forces, tyre_force_deviation, strut_forces_at,
            gas_temperature_rate, strut_forces_frictionless)


def static_tyre_deflection(load: float, stiffness: float, section_height: float | None, rim_stiffness: float) -> float:
    """The tyre's static deflection [m] under ``load`` [N]: ``load / K_t``, or on the rim when that exceeds the
    section height ``h``: ``h + (load - K_t h) / (K_t + K_rim)`` (docs/model.md §4.3)."""
    linear = load / stiffness
    if section_height is None or linear <= section_height:
        return linear
    return section_height + (load - stiffness * section_height) / (stiffness + rim_stiffness)


def tyre_coefficients(floor: float, load: float, stiffness: float, section_height: float | None,
                      rim_stiffness: float) -> TyreCoefficients:
    """The :class:`~hpsweep.coefficients.TyreCoefficients` ``(floor, d_rim, K_rim)`` of :func:`tyre_force_deviation`: ``d_rim = δ0 - h`` [m] with ``δ0`` the static
    deflection (:func:`static_tyre_deflection`), so that the rim touches when the tyre is compressed by its section
    height ``h`` [m]; ``(floor, -inf, 0)`` without a section height."""
    if section_height is None:
        return TyreCoefficients(floor=floor, d_rim=-math.inf, k_rim=0.0)
    return TyreCoefficients(floor=floor, d_rim=static_tyre_deflection(load, stiffness, section_height, rim_stiffness)
                            - section_height, k_rim=rim_stiffness)


# float64, the default precision: the names every caller imports.
(gas_force_deviation, stop_force, blasius_damper_force, strut_forces, tyre_force_deviation, strut_forces_at,
 gas_temperature_rate, strut_forces_frictionless) = strut_laws(np.float64, pow_positive, pow_1_75, exp_bounded)
STRUT_LAWS_F32 = strut_laws(np.float32, pow_positive_f32, pow_1_75, exp_bounded_f32)
"""The same laws in float32 (``run.precision = "float32"``), in the order :func:`strut_laws` returns them."""


@jit
def _gas_force_loop(x, w, alpha, neg_r, out):
    for i in range(x.size):
        deviation, collapsed = gas_force_deviation(x[i], w, alpha, neg_r, math.inf, -math.inf, 0.0, 1.0)
        out[i] = math.inf if collapsed else w + deviation


@jit
def _damper_force_loop(v, c_reb, c_com, out):
    for i in range(v.size):
        out[i] = blasius_damper_force(v[i], c_reb, c_com, math.inf, math.inf, 0.0, 0.0)


def _elementwise(loop, values, *args):
    x = np.asarray(values, dtype=float)
    flat = np.ascontiguousarray(x).ravel()
    out = np.empty_like(flat)
    loop(flat, *args, out)
    return out.reshape(x.shape) if x.shape else float(out[0])


def gas_force_array(deflection, weight, alpha, neg_r):
    """``W + (F_gas - W)`` of :func:`gas_force_deviation` over an array, ``inf`` where the gas collapsed [N]."""
    return _elementwise(_gas_force_loop, deflection, float(weight), float(alpha), float(neg_r))


def damper_force_array(velocity, c_reb, c_com):
    """:func:`blasius_damper_force` over an array [N]."""
    return _elementwise(_damper_force_loop, velocity, float(c_reb), float(c_com))


@jit
def _strut_force_loop(x, v, sp, spring, damper, collapsed):
    for i in range(x.size):
        spring[i], damper[i], collapsed[i] = strut_forces(x[i], v[i], sp)


def strut_coefficients(model) -> StrutCoefficients:
    """The :class:`~hpsweep.coefficients.StrutCoefficients` of a :class:`hpsweep.params.Model`'s strut, by name."""
    inf = math.inf
    hydro = model.spring == "hydropneumatic"
    physical = model.strut == "physical"
    top = physical and hydro
    thermal = hydro and model.gas_law == "thermal"
    return StrutCoefficients(
        w=model.weight if hydro else 0.0,
        alpha=model.area_ratio / model.gas_height if hydro else 0.0,
        neg_r=-1.0 if thermal else -model.polytropic_exponent,
        u_top=model.charge_gas_height / model.gas_height if top else inf,
        x_top=model.top_out_deflection if top else -inf,
        k_oil=model.oil_stiffness if top else 0.0,
        k_stop=model.stop_stiffness if physical else 0.0,
        s_c=model.bump_stop_position if physical else inf,
        s_r=model.rebound_stop_position if physical else inf,
        c_reb=model.rebound_coefficient if hydro else 0.0,
        c_com=model.compression_coefficient if hydro else 0.0,
        k_lin=0.0 if hydro else model.effective_linear_stiffness,
        c_lin=0.0 if hydro else model.linear_damping,
        **blowoff_coefficients(model), f_c=model.seal_friction, inv_v_eps=1.0 / model.friction_velocity,
        inv_tau=1.0 / model.thermal_time_constant if thermal else 0.0,
        gm1=model.heat_capacity_ratio - 1.0 if thermal else 0.0,
    )


def blowoff_coefficients(model) -> dict:
    """The blow-off valves' knees ``vb_reb, vb_com`` [m/s] and slopes ``kb_reb, kb_com = r_b F_d'(v_b)`` [N s/m],
    ``F_d' = 1.75 C v^0.75`` (docs/model.md §11); ``inf`` and 0 for a side without a valve (none, ``inf``, or a
    linear spring)."""
    hydro = model.spring == "hydropneumatic"
    out = {}
    for side, c in (("reb", model.rebound_coefficient), ("com", model.compression_coefficient)):
        vb = getattr(model, "blowoff_velocity_" + {"reb": "rebound", "com": "compression"}[side])
        if vb is None or not hydro or math.isinf(vb):
            out[f"vb_{side}"], out[f"kb_{side}"] = math.inf, 0.0
        else:
            out[f"vb_{side}"], out[f"kb_{side}"] = vb, model.blowoff_slope_ratio * 1.75 * c * vb**0.75
    return out


def strut_force_curve(model, deflection, velocity=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(spring, damper, collapsed)`` of :func:`strut_forces` over arrays (numpy entry point).

    Parameters
    ----------
    model : :class:`hpsweep.params.Model`
    deflection : x [m], compression positive
    velocity : v [m/s], rebound positive (broadcast against ``deflection``)

    Returns
    -------
    spring part ``F_gas - W + F_stop (+ K_lin x)`` [N], damper part [N], and the collapse flags.
    """
    x, v = np.broadcast_arrays(np.asarray(deflection, dtype=float), np.asarray(velocity, dtype=float))
    x, v = np.ascontiguousarray(x).ravel(), np.ascontiguousarray(v).ravel()
    spring, damper = np.empty_like(x), np.empty_like(x)
    collapsed = np.empty(x.shape, dtype=np.bool_)
    _strut_force_loop(x, v, strut_coefficients(model), spring, damper, collapsed)
    shape = np.broadcast(np.asarray(deflection), np.asarray(velocity)).shape
    return spring.reshape(shape), damper.reshape(shape), collapsed.reshape(shape)
