"""Frozen, validated parameter objects: the vehicle, the road, the run.

Every field is SI. Each object checks physically impossible values in
``__post_init__`` and raises :class:`ParameterError`, which names the
parameter, its value and what is allowed; the sweep layer adds the file.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError, ParameterWarning, is_number
from .physics import gas_spring, road as road_physics
from .physics.control import CONTROL_LAWS
from .physics.profile import OBSTACLES
from .coefficients import TyreCoefficients
from .physics.strut import static_tyre_deflection, tyre_coefficients

_is_number = is_number


def _positive(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if type(value) is float and 0.0 < value < math.inf:  # the common case first: a grid builds 10^6 of these
            continue
        if not (_is_number(value) and value > 0):
            raise ParameterError(f"{obj._section}.{name}", value, "must be a finite number > 0")


def _non_negative(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if type(value) is float and 0.0 <= value < math.inf:
            continue
        if not (_is_number(value) and value >= 0):
            raise ParameterError(f"{obj._section}.{name}", value, "must be a finite number >= 0")


SPRING_LAWS = ("hydropneumatic", "linear")
STRUT_KINDS = ("paper", "physical")
GAS_LAWS = ("polytropic", "thermal")
DEFAULT_THERMAL_TIME_CONSTANT = 1.0
"""tau [s] of the thermal law (docs/model.md §11): measured thermal time constants of gas-charged accumulators of a
few litres are of the order of seconds (Pourmovahed & Otis 1990); the strut's gas volume is about 1.1 L at 7 MPa."""
# H_c: the gas column at charge (docs/model.md §1.1), chosen so that H0 = 0.180 m exactly at 7 MPa under the
# paper's 3120 kg on A1 = 0.003318 m² (H0 = H_c p_c / p0).
DEFAULT_CHARGE_GAS_HEIGHT = 0.180 * gas_spring.static_pressure(3120.0, 0.003318) / 7.0e6
NOMINAL_LOAD = 3120.0 * gas_spring.GRAVITY  # [N] the paper's strut load: where fixed stops sit by default (§11)
RENAMED_KEYS = {  # old key -> the key that replaces it (docs/model.md §1.1)
    "reference_charge_pressure": "charge_gas_height",
    "reference_gas_height": "charge_gas_height",
}
# Largest accepted omega * dt of the stiffest linearised mode (docs/model.md §1.5): about 12 steps per period.
MAX_OMEGA_DT = 0.5
MAX_TYRE_SIZE = 10.0  # [m] the largest tyre radius or section height accepted
MAX_AXLE_POSITION = 50.0  # [m] the farthest an axle may be from the centre of gravity
MAX_OBSTACLE_HEIGHT, MAX_OBSTACLE_LENGTH = 10.0, 1000.0  # [m] the largest obstacle accepted
MAX_RATE_DT = 2.0  # rate dt of the fastest damped decay RK4 integrates (its real stability limit is 2.785)
MAX_HELD_RATE_DT = 1.0  # ... of a force held over the step (explicit: overshoots past 1, diverges past 2)
# With comfort metrics on, a step beyond this [s] no longer resolves the W_k weighting: its 12.5 Hz
# and 100 Hz corners are prewarped at most to 0.45 of the sampling rate (core.filters.discretise).
COMFORT_MAX_DT = 4.4e-3
MAX_SEEDS = 2**24  # trajectories per grid point: keeps the chunk plan and the noise keys small


def _param(default, unit: str, doc: str, **extra):
    """A dataclass field carrying its unit and one-line doc (the parameter registry)."""
    return field(default=default, metadata={"unit": unit, "doc": doc, **extra})


@functools.cache
def _unit_fields(cls, section: str) -> tuple[tuple[str, str, bool, bool], ...]:
    """``(name, unit, takes a unit string, has a plausible range)`` of the fields of a parameter class that take a
    unit string or have a plausible range: read from its metadata once per class, not at each of a grid's points."""
    from .units import PLAUSIBLE

    fields = ((f.name, f.metadata.get("unit"),
               bool(f.metadata.get("unit")) and f.metadata.get("toml_type", f.type.split("|")[0].strip()) == "float",
               f"{section}.{f.name}" in PLAUSIBLE) for f in dataclasses.fields(cls))
    return tuple(f for f in fields if f[2] or f[3])


def _read_units(obj, section: str) -> None:
    """A number given as a string with its unit (``"7 MPa"``, ``"45 km/h"``) in a float field of a frozen parameter
    dataclass, converted to the field's SI unit in place: the Python API takes the sweep file's unit strings, with the
    same conversion (:func:`hpsweep.units.to_si`) and a :class:`ParameterError` naming the key when it is no quantity
    of the field's dimension."""
    from .units import UnitError, plausibility_warning, to_si

    for name, unit, takes_unit, plausible in _unit_fields(type(obj), section):
        value = getattr(obj, name)
        if takes_unit and isinstance(value, str):
            try:
                object.__setattr__(obj, name, to_si(value, unit))
            except UnitError as e:
                raise ParameterError(f"{section}.{name}", value, str(e)) from None
        elif plausible and is_number(value):  # a bare number: SI, but probably meant so?
            remark = plausibility_warning(f"{section}.{name}", float(value), unit)
            if remark is not None:
                import warnings

                warnings.warn(remark, ParameterWarning, stacklevel=4)


def parameter_info(cls) -> dict[str, dict]:
    """``{field name: {"unit", "doc", "type"}}`` of a parameter class, from its field metadata."""
    return {f.name: {"unit": f.metadata.get("unit", ""), "doc": f.metadata.get("doc", ""),
                     "type": f.metadata.get("toml_type", f.type.split("|")[0].strip())} for f in dataclasses.fields(cls)}


_UNUSED_CONTROL = " is only used by a controlled strut"  # the remark on a controller key of a passive strut
CONTROL_KEYS = ("control_gain", "hybrid_weight", "scale_min", "scale_max", "valve_time_constant", "actuator_force_limit")
SEAT_FIELDS = ("seat_mass", "seat_stiffness", "seat_damping", "seat_travel")  # every kind's (docs/model.md §9)
SEAT_KEYS = SEAT_FIELDS[1:]  # ... that need model.seat_mass
SEAT_STOP_RATIO = 20.0  # the seat's end stops: an elastic bumper of this many times seat_stiffness (docs/model.md §9)


def _seated(obj) -> bool:
    return obj.seat_mass is not None and obj.seat_mass > 0


def _check_seat(obj, body_mass: float, inertias) -> None:
    """Raise :class:`ParameterError` for a bad seat of ``obj`` (a Model or a vehicle) on a body of ``body_mass`` [kg];
    ``inertias``: ``(key, inertia [kg m²], the driver's lever [m])`` that must keep most of their value without the
    seat's share."""
    if obj.seat_mass is None:
        for key in SEAT_KEYS:
            if getattr(obj, key) is not None:
                raise ParameterError(f"model.{key}", getattr(obj, key), "needs model.seat_mass (a suspended seat); "
                                     "without it the seat is rigid")
        return
    if not (is_number(obj.seat_mass) and 0 <= obj.seat_mass < 0.5 * body_mass):
        raise ParameterError("model.seat_mass", obj.seat_mass,
                             f"must be >= 0 (0: a rigid seat, so that a grid can compare both) and below half the "
                             f"body mass ({0.5 * body_mass:g} kg) [kg]")
    if not _seated(obj):
        return
    for key in ("seat_stiffness", "seat_damping"):
        v = getattr(obj, key)
        if v is None:
            raise ParameterError(f"model.{key}", v, "is required with model.seat_mass")
        if not (is_number(v) and (v > 0 if key == "seat_stiffness" else v >= 0)):
            raise ParameterError(f"model.{key}", v, "must be a finite number " +
                                 ("> 0 [N/m]" if key == "seat_stiffness" else ">= 0 [N s/m]"))
    if obj.seat_travel is not None and not (is_number(obj.seat_travel) and obj.seat_travel > 0):
        raise ParameterError("model.seat_travel", obj.seat_travel, "must be a finite number > 0 [m]")
    for key, inertia, r in inertias:
        if inertia - obj.seat_mass * r * r <= 0.1 * inertia:
            raise ParameterError(key, inertia, f"must exceed the seat's share m_s r² = {obj.seat_mass * r * r:g} "
                                 "kg m² by far (the seat mass is part of the body's inertia)")


def seat_modes(obj) -> dict[str, float]:
    """The seat's angular frequency [rad/s] on its spring, and on its stops (for the time-step check)."""
    if not _seated(obj):
        return {}
    w = math.sqrt(obj.seat_stiffness / obj.seat_mass)
    out = {"seat": w}
    if obj.seat_travel is not None:
        out["seat on its stops"] = w * math.sqrt(1.0 + SEAT_STOP_RATIO)
    return out


@dataclass(frozen=True)
class Model:
    """Quarter car with a hydropneumatic strut (paper §4 data as defaults; docs/model.md §1, §4)."""

    # Which laws
    spring: str = _param("hydropneumatic", "", 'force law: "hydropneumatic" (eq. 6) or "linear" (eqs. 15-16)')
    strut: str = _param("paper", "", '"paper" (docs/model.md §1) or "physical" (top-out, end stops, tyre lift-off; docs/model.md §4)')
    # The quarter car's masses and tyre
    sprung_mass: float = _param(3120.0, "kg", "sprung mass m_s")
    unsprung_mass: float = _param(615.0, "kg", "unsprung mass m_u")
    tyre_stiffness: float = _param(600e3, "N/m", "tyre stiffness K_t")
    tyre_section_height: float | None = _param(None, "m", "tyre deflection at which the rim meets the ground "
                                               "(default: a tyre that never bottoms; docs/model.md §4.3)")
    rim_stiffness_ratio: float = _param(10.0, "1", "the tyre's stiffness beyond its section height, as a multiple of K_t")
    tyre_radius: float | None = _param(None, "m", "rigid-wheel enveloping: the road is the hub path of a wheel of this "
                                       "radius (default: road.contact_length; docs/model.md §6)")
    # The gas spring (eq. 6, docs/model.md §1.1)
    piston_area: float = _param(0.003318, "m^2", "main piston area A1")
    area_ratio: float = _param(0.5216, "1", "a = A1/A2")
    polytropic_exponent: float = _param(1.4, "1", "r, 1.0 (isothermal) to 2.0; not published")
    gas_law: str = _param("polytropic", "", '"polytropic" (p V^r constant, eq. 6) or "thermal" (heat transfer to the '
                          'wall with time constant tau; docs/model.md §11)')
    heat_capacity_ratio: float = _param(1.4, "1", "gamma of the thermal law's gas (nitrogen: 1.4)")
    thermal_time_constant: float = _param(DEFAULT_THERMAL_TIME_CONSTANT, "s", 'tau of the thermal law (0+: isothermal, '
                                          '"inf": adiabatic)')
    charge_gas_height: float = _param(DEFAULT_CHARGE_GAS_HEIGHT, "m", "H_c, gas column at charge (H0 = H_c p_c / p0)")
    charge_pressure: float = _param(7.0e6, "Pa", "charge pressure p_c, in (0, p0)")
    # The Blasius damper (docs/model.md §1.2)
    c_compression: float = _param(2533.4, "N (s/m)^1.75", "compression coefficient")
    c_rebound: float = _param(6781.6, "N (s/m)^1.75", "rebound coefficient")
    damping_scale: float = _param(1.0, "1", "multiplies both coefficients")
    compression_scale: float = _param(1.0, "1", "multiplies C_com only")
    rebound_scale: float = _param(1.0, "1", "multiplies C_reb only")
    # The controlled strut (docs/model.md §7): a semi-active valve scaling the damper, or an active force
    control: str = _param("passive", "", '"passive", "skyhook", "groundhook", "hybrid" (semi-active valve) or '
                          '"active" (docs/model.md §7)')
    control_gain: float = _param(20e3, "N s/m", "c of the demanded force F_dem = -alpha c v_body + (1 - alpha) c v_wheel")
    hybrid_weight: float = _param(0.5, "1", 'alpha of "hybrid" and "active", 0 to 1 (skyhook is 1, groundhook 0)')
    scale_min: float = _param(0.3, "1", "lowest valve scale on the damping coefficients (semi-active)")
    scale_max: float = _param(6.0, "1", "highest valve scale (semi-active)")
    valve_time_constant: float = _param(0.010, "s", "first-order lag of the valve or of the actuator force (0: ideal)")
    actuator_force_limit: float | None = _param(None, "N", '|F_a| limit of "active" (default: none)')
    # The linear reference model (eqs. 15-16)
    linear_stiffness: float | None = _param(None, "N/m", 'K_s (spring = "linear"; default k_s of the gas spring)')
    linear_damping: float | None = _param(None, "N s/m", 'C_s (spring = "linear"; required there)')
    # The design stroke, and the physical strut's limits (docs/model.md §4)
    stroke_limit: float = _param(0.100, "m", "design stroke for stroke_exceedance")
    oil_bulk_modulus: float = _param(1.5e9, "Pa", "beta_e of the oil column at top-out (physical strut)")
    oil_volume: float = _param(1.5e-3, "m^3", "oil volume of the column at top-out (physical strut)")
    # End stops (docs/model.md §4.2)
    bump_stop_travel: float = _param(0.150, "m", "compression at which the bump stop engages (physical; < H0/a)")
    rebound_stop_travel: float = _param(0.150, "m", "extension at which the rebound stop engages (physical)")
    stop_stiffness: float = _param(2.0e6, "N/m", "end-stop stiffness (physical strut)")
    # The strut as built (docs/model.md §11): each off by default
    seal_friction: float = _param(0.0, "N", "Coulomb seal friction F_c: F_c tanh(v / v_eps) beside the damper (0: none)")
    friction_velocity: float = _param(0.01, "m/s", "v_eps, the friction's tanh velocity scale")
    blowoff_velocity_compression: float | None = _param(None, "m/s", "the compression blow-off valve opens beyond "
                                                        "this strut speed (default: no valve)")
    blowoff_velocity_rebound: float | None = _param(None, "m/s", "the rebound blow-off valve's opening speed "
                                                    "(default: no valve)")
    blowoff_slope_ratio: float = _param(0.1, "1", "r_b: the damper's slope beyond the blow-off knee over its slope there")
    levelling: bool = _param(True, "", "true: the stops sit about the equilibrium at every load (self-levelling); "
                             "false: fixed stops, placed for model.design_load", toml_type="bool")
    design_load: float | None = _param(None, "N", "the static load the stops are placed for when levelling = false "
                                       "(default: the nominal 3120 kg x g; unused with levelling)")
    # A suspended seat at the driver's point (docs/model.md §9): every vehicle kind; the ride metrics are then the seat's
    seat_mass: float | None = _param(None, "kg", "m_s of a suspended seat with its driver (default, or 0: a rigid seat)")
    seat_stiffness: float | None = _param(None, "N/m", "k_s of the seat's suspension (required with seat_mass)")
    seat_damping: float | None = _param(None, "N s/m", "c_s of the seat's suspension (required with seat_mass)")
    seat_travel: float | None = _param(None, "m", "the seat's travel to its end stops, +/- (default: no stops)")

    _section = "model"

    @property
    def seated(self) -> bool:
        """A suspended seat (docs/model.md §9): ``seat_mass`` given and > 0 (0 is the rigid seat, the seat keys unused)."""
        return _seated(self)

    def __post_init__(self):
        for key in ("blowoff_velocity_compression", "blowoff_velocity_rebound", "thermal_time_constant"):
            # "inf": a valve that never opens, a gas that exchanges no heat
            value = getattr(self, key)
            if isinstance(value, str) and value.strip().lower() in ("inf", "infinity"):
                object.__setattr__(self, key, math.inf)
        _read_units(self, "model")
        _check_seat(self, self.sprung_mass, ())
        if self.spring not in SPRING_LAWS:
            raise ParameterError("model.spring", self.spring, f"must be one of {', '.join(map(repr, SPRING_LAWS))}")
        if self.strut not in STRUT_KINDS:
            raise ParameterError("model.strut", self.strut, f"must be one of {', '.join(map(repr, STRUT_KINDS))}")
        _positive(
            self, "sprung_mass", "unsprung_mass", "tyre_stiffness", "piston_area", "area_ratio", "charge_gas_height",
            "stroke_limit", "oil_bulk_modulus", "oil_volume", "bump_stop_travel", "rebound_stop_travel", "stop_stiffness",
        )
        _non_negative(self, "c_compression", "c_rebound", "damping_scale", "compression_scale", "rebound_scale")
        self._check_as_built()
        self._check_control()
        self._check_tyre()
        r = self.polytropic_exponent
        if not (_is_number(r) and 1.0 <= r <= 2.0):
            raise ParameterError("model.polytropic_exponent", r, "must be between 1.0 (isothermal) and 2.0")
        p0 = self.static_pressure
        pc = self.charge_pressure
        if not (_is_number(pc) and 0.0 < pc < p0):
            raise ParameterError(
                "model.charge_pressure", pc,
                f"must lie in (0, p0) with p0 = m_s g / A1 = {p0 / 1e6:.3f} MPa the static pressure "
                "(at or above p0 the floating piston rests on its stop)",
            )
        if self.spring == "linear":
            if self.linear_damping is None:
                raise ParameterError("model.linear_damping", None, 'is required when spring = "linear" (N s/m, > 0)')
            _positive(self, "linear_damping")
            if self.linear_stiffness is not None:
                _positive(self, "linear_stiffness")
        else:
            for name in ("linear_stiffness", "linear_damping"):
                if getattr(self, name) is not None:
                    raise ParameterError(f"model.{name}", getattr(self, name), 'is only used with spring = "linear"')
            self._check_levelling()
            if self.strut == "physical" and not self.bump_stop_position < self.collapse_deflection:
                key, value = (("model.bump_stop_travel", self.bump_stop_travel) if self.levelling
                              else ("model.design_load", self.design_load))
                raise ParameterError(
                    key, value,
                    f"the bump stop at {self.bump_stop_position:.4g} m from the equilibrium must be < H0/a = "
                    f"{self.collapse_deflection:.4g} m (the gas collapses there) at charge pressure "
                    f"{pc / 1e6:g} MPa: the stop must engage first")

    def _check_as_built(self):
        """The seal friction, the blow-off valves and the levelling keys of docs/model.md §11."""
        _non_negative(self, "seal_friction")
        _positive(self, "friction_velocity", "blowoff_slope_ratio")
        for side in ("compression", "rebound"):
            key = f"blowoff_velocity_{side}"
            value = getattr(self, key)
            if value is not None and not ((_is_number(value) and value > 0) or value == math.inf):
                raise ParameterError(f"model.{key}", value, 'must be a number > 0 [m/s], or "inf" (no valve)')
            if value is not None and self.spring == "linear":
                raise ParameterError(f"model.{key}", value, 'is a valve of the Blasius damper: it needs spring = '
                                     '"hydropneumatic" (the linear damper has no knee)')
        if self.gas_law not in GAS_LAWS:
            raise ParameterError("model.gas_law", self.gas_law, f"must be one of {', '.join(map(repr, GAS_LAWS))}")
        if self.gas_law == "thermal" and self.spring == "linear":
            raise ParameterError("model.gas_law", self.gas_law, 'is a law of the gas spring: it needs spring = '
                                 '"hydropneumatic"')
        g = self.heat_capacity_ratio
        if not (_is_number(g) and 1.0 < g <= 5.0 / 3.0):
            raise ParameterError("model.heat_capacity_ratio", g, "must be in (1, 5/3] (a diatomic gas: 1.4)")
        tau = self.thermal_time_constant
        if not ((_is_number(tau) and tau > 0.0) or tau == math.inf):
            raise ParameterError("model.thermal_time_constant", tau, 'must be a number > 0 [s], or "inf" (adiabatic)')
        if self.blowoff_slope_ratio > 1.0:
            raise ParameterError("model.blowoff_slope_ratio", self.blowoff_slope_ratio,
                                 "must be in (0, 1]: an open valve makes the damper softer, not harder")
        if not isinstance(self.levelling, bool):
            raise ParameterError("model.levelling", self.levelling, "must be true or false")
        if self.design_load is not None:  # a self-levelling strut ignores it (a grid may compare both)
            _positive(self, "design_load")

    def _check_levelling(self):
        """Fixed stops (``levelling = false``): the equilibrium at this load must lie between them."""
        if self.levelling or self.strut != "physical" or self.spring != "hydropneumatic":
            return
        x_e = self.equilibrium_shift
        if not (-self.rebound_stop_travel < x_e < self.bump_stop_travel):
            stop = "bump" if x_e >= self.bump_stop_travel else "rebound"
            raise ParameterError("model.design_load", self.design_load if self.design_load is not None else
                                 self.nominal_load, f"places the stops for a load that moves the equilibrium at "
                                 f"{self.weight:.6g} N by {x_e * 1e3:.1f} mm, beyond the {stop} stop "
                                 f"({self.bump_stop_travel if stop == 'bump' else self.rebound_stop_travel:g} m): "
                                 "the strut would rest on it")

    def _check_control(self):
        if self.control not in CONTROL_LAWS:
            raise ParameterError("model.control", self.control, f"must be one of {', '.join(map(repr, CONTROL_LAWS))}")
        _non_negative(self, "control_gain", "valve_time_constant")
        _positive(self, "scale_min", "scale_max")
        w = self.hybrid_weight
        if not (_is_number(w) and 0.0 <= w <= 1.0):
            raise ParameterError("model.hybrid_weight", w, "must be from 0 (groundhook) to 1 (skyhook)")
        if self.scale_min > self.scale_max:
            raise ParameterError("model.scale_min", self.scale_min,
                                 f"must be <= model.scale_max = {self.scale_max!r} (the valve's range)")
        if self.actuator_force_limit is not None:
            _positive(self, "actuator_force_limit")
        if not self.controlled:
            changed = [f.name for f in dataclasses.fields(self) if f.name in CONTROL_KEYS
                       and getattr(self, f.name) != f.default]
            if changed:
                import warnings

                warnings.warn(f"model.{changed[0]} = {getattr(self, changed[0])!r}{_UNUSED_CONTROL}, "
                              f"and this one has model.control = {self.control!r}: it changes nothing (set control to "
                              '"skyhook", "groundhook", "hybrid" or "active", docs/model.md §7)', ParameterWarning,
                              stacklevel=4)

    def _check_tyre(self):
        for name in ("tyre_section_height", "tyre_radius"):
            if getattr(self, name) is not None:
                _positive(self, name)
                if getattr(self, name) > MAX_TYRE_SIZE:  # the enveloping window (and its cost) grows with the radius
                    raise ParameterError(f"model.{name}", getattr(self, name),
                                         f"must be at most {MAX_TYRE_SIZE:g} m (an off-road tyre is under 2 m)")
        r = self.rim_stiffness_ratio
        if not (_is_number(r) and r >= 1.0):
            raise ParameterError("model.rim_stiffness_ratio", r, "must be >= 1 (the rim is no softer than the tyre)")

    @property
    def rim_stiffness(self) -> float:
        """K_rim = (rim_stiffness_ratio - 1) K_t [N/m]: what the rim adds beyond the section height (docs/model.md §4.3)."""
        return (self.rim_stiffness_ratio - 1.0) * self.tyre_stiffness

    @property
    def static_tyre_deflection(self) -> float:
        """The tyre's static deflection [m] under (m_s + m_u) g, on the rim if the section height is less."""
        return static_tyre_deflection(self.tyre_static_load, self.tyre_stiffness, self.tyre_section_height,
                                      self.rim_stiffness)

    def tyre_law(self, physical: bool) -> TyreCoefficients:
        """The tyre law's coefficients ``(floor [N], d_rim [m], K_rim [N/m])`` (:func:`hpsweep.physics.strut.
        tyre_coefficients`): the physical strut's tyre can leave the ground, the paper's cannot."""
        floor = -self.tyre_static_load if physical else -math.inf
        return tyre_coefficients(floor, self.tyre_static_load, self.tyre_stiffness, self.tyre_section_height,
                                 self.rim_stiffness)

    @property
    def controlled(self) -> bool:
        """The strut has a controller (docs/model.md §7)."""
        return self.control != "passive"

    @property
    def frictional(self) -> bool:
        """The strut has seal friction (``F_c != 0``, docs/model.md §11): the kernels without its exponential run
        where no strut of a batch has it."""
        return self.seal_friction != 0.0

    @property
    def weight(self) -> float:
        """Static load on the strut W = m_s g [N]."""
        return self.sprung_mass * gas_spring.GRAVITY

    @property
    def static_pressure(self) -> float:
        """p0 = W / A1 [Pa]."""
        return gas_spring.static_pressure(self.sprung_mass, self.piston_area)

    @property
    def gas_height(self) -> float:
        """H0 at the charge pressure and the static load [m] (docs/model.md §1.1)."""
        return gas_spring.gas_height(self.charge_pressure, self.charge_gas_height, self.static_pressure)

    @property
    def collapse_deflection(self) -> float:
        """Compression H0/a at which the gas volume of eq. (6) vanishes [m]."""
        return self.gas_height / self.area_ratio

    @property
    def top_out_deflection(self) -> float:
        """x_top = -(H_c - H0)/a: the floating piston reaches its stop (docs/model.md §4.1) [m]; -inf for the linear spring."""
        if self.spring == "linear":
            return -math.inf
        return gas_spring.top_out_deflection(self.charge_gas_height, self.gas_height, self.area_ratio)

    @property
    def nominal_load(self) -> float:
        """The load [N] fixed stops are placed for: ``design_load``, else the nominal 3120 kg x g (docs/model.md §11)."""
        return self.design_load if self.design_load is not None else NOMINAL_LOAD

    @property
    def equilibrium_shift(self) -> float:
        """How far [m] (compression positive) this load's equilibrium lies from the one the stops were placed for:
        ``(H0(design_load) - H0(W)) / a`` with fixed stops (``levelling = false``), 0 for a self-levelling strut or a
        linear spring (docs/model.md §11)."""
        if self.levelling or self.spring != "hydropneumatic":
            return 0.0
        design = gas_spring.gas_height(self.charge_pressure, self.charge_gas_height, self.nominal_load / self.piston_area)
        return (design - self.gas_height) / self.area_ratio

    @property
    def bump_stop_position(self) -> float:
        """The bump stop's compression from this load's equilibrium [m]: ``bump_stop_travel`` less the shift."""
        return self.bump_stop_travel - self.equilibrium_shift

    @property
    def rebound_stop_position(self) -> float:
        """The rebound stop's extension from this load's equilibrium [m]: ``rebound_stop_travel`` plus the shift."""
        return self.rebound_stop_travel + self.equilibrium_shift

    @property
    def oil_stiffness(self) -> float:
        """Oil-column stiffness k_oil = beta_e A1² / V_oil [N/m] (docs/model.md §4.1)."""
        return self.oil_bulk_modulus * self.piston_area**2 / self.oil_volume

    @property
    def tyre_static_load(self) -> float:
        """Static tyre force (m_s + m_u) g [N]."""
        return (self.sprung_mass + self.unsprung_mass) * gas_spring.GRAVITY

    @property
    def gas_exponent(self) -> float:
        """The exponent of the gas's fastest stiffness [-]: the polytropic ``r``, or the thermal law's adiabatic
        ``gamma`` (its stiffness well above ``1 / tau``; docs/model.md §11)."""
        return self.heat_capacity_ratio if self.gas_law == "thermal" else self.polytropic_exponent

    @property
    def gas_stiffness(self) -> float:
        """Linearised gas-spring stiffness k_s = W r a / H0 [N/m] (the thermal law's: its adiabatic limit, r = gamma)."""
        return gas_spring.linearised_stiffness(self.weight, self.area_ratio, self.gas_height, self.gas_exponent)

    @property
    def compression_coefficient(self) -> float:
        """Effective C_com [N (s/m)^1.75]."""
        return self.c_compression * self.damping_scale * self.compression_scale

    @property
    def rebound_coefficient(self) -> float:
        """Effective C_reb [N (s/m)^1.75]."""
        return self.c_rebound * self.damping_scale * self.rebound_scale

    @property
    def effective_linear_stiffness(self) -> float:
        """K_s of the linear model [N/m] (defaults to k_s of the gas spring)."""
        return self.gas_stiffness if self.linear_stiffness is None else self.linear_stiffness

    def stiff_modes(self) -> dict[str, float]:
        """Angular frequency [rad/s] of the stiffest mode of each linearised regime (docs/model.md §1.5).

        Each regime replaces the strut by its tangent stiffness there: at equilibrium (gas or
        linear spring), and for the physical strut on each end stop (gas tangent at the stop
        plus the stop) and in top-out (oil column). The highest eigenfrequency of the two-mass
        system with the tyre is the one the time step must resolve.
        """
        k_eq = self.effective_linear_stiffness if self.spring == "linear" else self.gas_stiffness
        regimes = {"wheel hop / body (equilibrium)": k_eq}
        if self.strut == "physical":
            if self.spring == "linear":
                k_bump = k_reb = k_eq
            else:
                args = (self.weight, self.area_ratio, self.gas_height, self.gas_exponent)
                k_bump = float(gas_spring.gas_spring_stiffness(self.bump_stop_position, *args))
                k_reb = float(gas_spring.gas_spring_stiffness(max(-self.rebound_stop_position, self.top_out_deflection),
                                                              *args))
                regimes["oil column (top-out)"] = self.oil_stiffness
            regimes["bump stop"] = k_bump + self.stop_stiffness
            regimes["rebound stop"] = k_reb + self.stop_stiffness
        modes = {name: _two_mass_top_frequency(k, self.tyre_stiffness, self.sprung_mass, self.unsprung_mass)
                 for name, k in regimes.items()}
        if self.tyre_section_height is not None:  # the tyre on its rim: K_t x rim_stiffness_ratio
            modes["wheel hop on the rim"] = _two_mass_top_frequency(k_eq, self.tyre_stiffness * self.rim_stiffness_ratio,
                                                                    self.sprung_mass, self.unsprung_mass)
        return modes

    def damped_rates(self) -> dict[str, tuple[float, float, str, float]]:
        """The fastest decays the time step must keep stable: ``{mode: (rate [1/s], bound, key, value)}``, stable
        while ``rate dt <= bound``, with the key that sets the rate and its value (docs/model.md §1.5, §7; key None
        where nothing was raised above its default, so that the time step is what is too coarse).

        RK4 integrates a decay ``exp(-rate t)`` stably only inside its real stability interval (``rate dt`` < 2.785;
        bound :data:`MAX_RATE_DT`): the damper's slope ``1.75 C |v|^0.75`` at 1 m/s relative speed, times the valve's
        largest scale for a semi-active strut, over the two masses. An active force is held over the step (a
        zero-order hold), an explicit update that overshoots once ``rate dt`` passes 1 and diverges past 2 (bound
        :data:`MAX_HELD_RATE_DT`): ``alpha c / m_s`` on the body, ``(1 - alpha) c / m_u`` on the wheel.
        """
        reduced = 1.0 / self.sprung_mass + 1.0 / self.unsprung_mass
        if self.spring == "linear":
            slope, key, value = self.linear_damping, "model.linear_damping", self.linear_damping
        else:
            side = "rebound" if self.rebound_coefficient >= self.compression_coefficient else "compression"
            slope = 1.75 * max(self.rebound_coefficient, self.compression_coefficient)
            # the key that made it large: of the factors of that side's coefficient, the largest relative to its default
            factors = {f"{side}_scale": getattr(self, f"{side}_scale"), "damping_scale": self.damping_scale,
                       f"c_{side}": getattr(self, f"c_{side}") / getattr(_DEFAULTS, f"c_{side}")}
            name = max(factors, key=factors.get)
            # nothing raised above its default: the step is what is too coarse (check_time_step names dt then)
            key, value = (f"model.{name}", getattr(self, name)) if factors[name] > 1.0 else (None, None)
        rates = {"strut damping": (slope * reduced, MAX_RATE_DT, key, value)}
        if self.seal_friction > 0.0:  # the friction's slope at v = 0, F_c / v_eps, is a damper too (docs/model.md §11)
            rates["seal friction near rest"] = (self.seal_friction / self.friction_velocity * reduced, MAX_RATE_DT,
                                                "model.seal_friction", self.seal_friction)
        if self.gas_law == "thermal" and self.spring == "hydropneumatic" and self.thermal_time_constant < math.inf:
            rates["gas heat transfer"] = (1.0 / self.thermal_time_constant, MAX_RATE_DT, "model.thermal_time_constant",
                                          self.thermal_time_constant)
        if self.control in ("skyhook", "groundhook", "hybrid") and self.scale_max > 1.0:
            rates["strut damping at the valve's largest scale"] = (slope * self.scale_max * reduced, MAX_RATE_DT,
                                                                   "model.scale_max", self.scale_max)
        if self.control == "active":
            alpha, c = self.hybrid_weight, self.control_gain
            rates["the active force on the body"] = (alpha * c / self.sprung_mass, MAX_HELD_RATE_DT,
                                                     "model.control_gain", c)
            rates["the active force on the wheel"] = ((1.0 - alpha) * c / self.unsprung_mass, MAX_HELD_RATE_DT,
                                                      "model.control_gain", c)
        return rates

    def max_stable_dt(self) -> tuple[float, str, float]:
        """``(largest accepted dt [s], stiffest mode's name, its omega [rad/s])``: omega dt <= 0.5 (docs/model.md §1.5),
        the seat's modes included."""
        name, omega = max({**self.stiff_modes(), **seat_modes(self)}.items(), key=lambda item: item[1])
        return MAX_OMEGA_DT / omega, name, omega

    def replace(self, **changes) -> "Model":
        return dataclasses.replace(self, **changes)


class _Defaults:
    """The default values of Model's fields, read without making a Model (for damped_rates)."""

    def __getattr__(self, name):
        return Model.__dataclass_fields__[name].default


_DEFAULTS = _Defaults()


def _two_mass_top_frequency(k_strut: float, k_tyre: float, m_s: float, m_u: float) -> float:
    """Higher natural angular frequency [rad/s] of body (m_s) - strut (k_strut) - wheel (m_u) - tyre (k_tyre)."""
    a = k_strut / m_s
    b = (k_strut + k_tyre) / m_u
    c = k_strut * k_tyre / (m_s * m_u)  # determinant of the stiffness-over-mass matrix
    return math.sqrt(0.5 * (a + b) + math.sqrt(max(0.25 * (a + b) ** 2 - c, 0.0)))


def tyre_radius_of(model) -> float | None:
    """The rigid-wheel radius [m] that envelops the road of a quarter car or a vehicle (the same on every axle)."""
    return model.axles[0].tyre_radius if isinstance(model, PitchPlane) else model.tyre_radius


def check_enveloping(model, road: "Road") -> None:
    """Raise :class:`ParameterError` when a point asks for both kinds of tyre enveloping (docs/model.md §6), or gives
    a one-track vehicle (the quarter car, the pitch plane) the second track's keys of docs/model.md §9."""
    if not isinstance(model, FullVehicle):
        for key, default in (("obstacle_side", "both"), ("track_correlation", 1.0)):
            if getattr(road, key) != default:
                raise ParameterError(f"road.{key}", getattr(road, key), 'needs model.vehicle = "full" (two wheel '
                                     f"tracks); the {'quarter car' if isinstance(model, Model) else 'pitch plane'} "
                                     "rides one")
    if tyre_radius_of(model) is not None and road.contact_length > 0.0:
        raise ParameterError("road.contact_length", road.contact_length,
                             f"give either road.contact_length (a moving average) or model.tyre_radius = "
                             f"{tyre_radius_of(model)!r} (the hub path of a rigid wheel), not both")


def check_time_step(model: Model, dt: float, key: str = "run.dt", shock_cutoff: float | None = None) -> None:
    """Raise :class:`ParameterError` when ``dt`` [s] under-resolves the stiffest mode (docs/model.md §1.5), leaves a
    damped decay unstable (:meth:`Model.damped_rates`, naming the key that made it fast), or the ``shock_cutoff``
    [Hz] of peak_accel lies beyond what the sampling rate resolves."""
    limit, name, omega = model.max_stable_dt()
    if dt > limit:
        cause = _stiffening_parameter(model, name, omega)
        raise ParameterError(key, dt, f"too coarse for the stiffest mode ({name}, omega = {omega:.1f} rad/s, "
                                      f"{omega / (2 * math.pi):.1f} Hz): omega dt = {omega * dt:.2f} > {MAX_OMEGA_DT}; "
                                      f"the largest accepted dt is {limit:.4g} s" + (f"; {cause}" if cause else ""))
    for wheel in getattr(model, "axles", (model,)):  # a vehicle's every axle, or the quarter car
        for mode, (rate, bound, cause, value) in wheel.damped_rates().items():
            if rate * dt > bound:
                why = (f"its decay rate {rate:.4g} 1/s times dt is {rate * dt:.3g} > {bound:g} (the step would be "
                       f"unstable; the largest accepted dt is {bound / rate:.4g} s)")
                if cause is None:
                    raise ParameterError(key, dt, f"too coarse for {mode}: {why}")
                raise ParameterError(cause, value, f"makes {mode} too fast for {key} = {dt:g} s: {why}")
    if shock_cutoff is not None and shock_cutoff >= 0.45 / dt:
        raise ParameterError("run.shock_cutoff", shock_cutoff,
                             f"must be below 0.45 / dt = {0.45 / dt:g} Hz (the sampling rate resolves no more)")


def _stiffening_parameter(model, mode: str, omega: float) -> str | None:
    """Which non-default parameter makes ``mode`` (at ``omega`` [rad/s]) stiff: the one whose default value, the
    others kept, lowers that mode's frequency most (by a third at least). For a vehicle, the stiffest axle's."""
    if isinstance(model, PitchPlane):
        model = max(model.axles, key=lambda m: m.max_stable_dt()[2])
    defaults = Model()
    best = None
    for f in dataclasses.fields(Model):
        value, default = getattr(model, f.name), getattr(defaults, f.name)
        if value == default or not _is_number(value):
            continue
        try:
            relaxed = dataclasses.replace(model, **{f.name: default}).stiff_modes().get(mode)
        except (ParameterError, ValueError, ZeroDivisionError):
            continue
        if relaxed is not None and relaxed < omega / 1.5 and (best is None or relaxed < best[1]):
            best = (f.name, relaxed, value, default)
    if best is None:
        return None
    name, relaxed, value, default = best
    unit = Model.__dataclass_fields__[name].metadata.get("unit", "")
    return (f"model.{name} = {value!r} makes it stiff (at its default {default:g} {unit} the largest accepted dt "
            f"would be {MAX_OMEGA_DT / relaxed:.4g} s)")


VEHICLE_KINDS = ("quarter_car", "pitch_plane", "full")
MAX_AXLES = 3  # what the pitch-plane kernel has written out (hpsweep.core.pitch_kernel.MAX_AXLES)
MAX_FULL_AXLES = 6  # the whole vehicle's (hpsweep.core.body_kernel.MAX_AXLES; docs/model.md §9)
SEAT_STOP_RATIO = 20.0  # the seat's end stops: an elastic bumper of this many times seat_stiffness (docs/model.md §9)
# Model keys that a pitch-plane vehicle takes per axle (one value for all, or a list of one per axle).
AXLE_KEYS = tuple(f.name for f in dataclasses.fields(Model) if f.name != "sprung_mass" and f.name not in SEAT_FIELDS)


def default_axle_loads(body_mass: float, positions) -> np.ndarray:
    """Static axle loads [N] closest (least squares) to equal ones with ``sum = M g`` and zero moment about the CG.

    body_mass [kg], positions [m] from the CG (docs/model.md §5); with two axles this is the lever rule.
    """
    x = np.asarray(positions, dtype=float)
    n = x.size
    total = body_mass * gas_spring.GRAVITY
    equal = np.full(n, total / n)
    a = np.vstack([np.ones(n), x])
    b = np.array([total, 0.0])
    return equal + a.T @ np.linalg.lstsq(a @ a.T, b - a @ equal, rcond=None)[0]


@dataclass(frozen=True)
class PitchPlane:
    """A rigid body in bounce and pitch on ``len(axle_positions)`` struts (docs/model.md §5), one side of the vehicle.

    ``axle`` holds the strut and wheel keys of :class:`Model` (all but ``sprung_mass``): one value for
    every axle, or a tuple of one per axle. Each axle is a quarter-car Model whose ``sprung_mass`` is
    its static load over g, so ``p0,i = W_i / A1`` and ``H0,i = H_c p_c / p0,i`` (docs/model.md §1.1).
    """

    vehicle: str = _param("pitch_plane", "", '"quarter_car" (the paper\'s, default) or "pitch_plane" (docs/model.md §5)')
    body_mass: float = _param(9360.0, "kg", "sprung mass M of the side modelled (pitch plane; replaces sprung_mass)")
    pitch_inertia: float = _param(2.4e4, "kg m^2", "pitch moment of inertia I about the CG (pitch plane)")
    axle_positions: tuple[float, ...] = _param((1.6, 0.0, -1.6), "m", "x_i from the CG, forward positive, front first",
                                               toml_type="float_list")
    axle_loads: tuple[float, ...] | None = _param(None, "N", "static axle loads W_i (default: least squares to equal)",
                                                  toml_type="float_list")
    driver_position: float = _param(1.2, "m", "driver's seat x_d from the CG, forward positive (pitch plane)")
    seat_mass: float | None = _param(None, "kg", "m_s of a suspended seat with its driver (default, or 0: a rigid seat)")
    seat_stiffness: float | None = _param(None, "N/m", "k_s of the seat's suspension (required with seat_mass)")
    seat_damping: float | None = _param(None, "N s/m", "c_s of the seat's suspension (required with seat_mass)")
    seat_travel: float | None = _param(None, "m", "the seat's travel to its end stops, +/- (default: no stops)")
    axle: tuple = field(default=(), metadata={"toml": False})  # ((Model key, value or per-axle tuple), ...)

    _section = "model"
    _kind = "pitch_plane"  # model.vehicle
    _max_axles = MAX_AXLES
    _wheels_per_axle = 1  # struts per axle load: one (a side), two (both sides: FullVehicle)

    @classmethod
    def from_keys(cls, keys: dict) -> "PitchPlane":
        """From ``[model]`` keys: the vehicle's own keys, every other key a strut or wheel key of each axle."""
        own = {f.name for f in dataclasses.fields(cls) if f.metadata.get("toml", True)}
        return cls(**{k: v for k, v in keys.items() if k in own}, axle=tuple((k, v) for k, v in keys.items() if k not in own))

    def __post_init__(self):
        _read_units(self, "model")
        if self.vehicle != self._kind:
            raise ParameterError("model.vehicle", self.vehicle, f"must be one of {', '.join(map(repr, VEHICLE_KINDS))}")
        values = dict(self.axle.items() if isinstance(self.axle, dict) else self.axle)
        values = {k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in values.items()}
        object.__setattr__(self, "axle", tuple(sorted(values.items())))
        for key in ("body_mass", "pitch_inertia"):
            v = getattr(self, key)
            if not (is_number(v) and v > 0):
                raise ParameterError(f"model.{key}", v, "must be a finite number > 0")
        x = self.axle_positions
        if isinstance(x, list):
            x = tuple(x)
            object.__setattr__(self, "axle_positions", x)
        if not (isinstance(x, tuple) and 1 <= len(x) <= self._max_axles and all(is_number(v) for v in x)):
            raise ParameterError("model.axle_positions", x, f"must list 1 to {self._max_axles} positions [m]" + (
                ' (model.vehicle = "full" takes up to 6)' if self._max_axles < MAX_FULL_AXLES else ""))
        if any(b > a for a, b in zip(x, x[1:])):
            raise ParameterError("model.axle_positions", list(x), "must be front first (non-increasing)")
        if any(abs(v) > MAX_AXLE_POSITION for v in x):  # the road's ring buffer grows with the wheelbase
            raise ParameterError("model.axle_positions", list(x), f"must lie within {MAX_AXLE_POSITION:g} m of the centre "
                                                                  "of gravity (the longest trucks are 25 m)")
        if not is_number(self.driver_position):
            raise ParameterError("model.driver_position", self.driver_position, "must be a finite number [m]")
        for key, v in values.items():
            if key == "sprung_mass":
                raise ParameterError("model.sprung_mass", v, f'is replaced by model.body_mass when vehicle = "{self._kind}" '
                                     "(each strut carries its share of its axle load)")
            if key not in AXLE_KEYS:
                raise ParameterError(f"model.{key}", v, "is not a strut or wheel key")
            if isinstance(v, tuple) and len(v) != len(x):
                raise ParameterError(f"model.{key}", list(v), f"must be one value or a list of {len(x)} (one per axle)")
            if key == "tyre_radius" and isinstance(v, tuple) and len(set(v)) > 1:
                raise ParameterError("model.tyre_radius", list(v), "must be one value for every axle (the axles follow "
                                     "one road, enveloped once)")
        loads = self.loads
        total = self.body_mass * gas_spring.GRAVITY
        if self.axle_loads is not None:
            if isinstance(self.axle_loads, list):
                object.__setattr__(self, "axle_loads", tuple(self.axle_loads))
            if len(self.axle_loads) != len(x) or not all(is_number(v) and v > 0 for v in self.axle_loads):
                raise ParameterError("model.axle_loads", self.axle_loads, f"must list {len(x)} loads > 0 [N]")
            if abs(sum(loads) - total) > 1e-9 * total:
                raise ParameterError("model.axle_loads", list(self.axle_loads),
                                     f"must sum to M g = {total:.6g} N (they sum to {sum(loads):.6g} N)")
            moment = float(np.dot(loads, x))
            if abs(moment) > 1e-9 * total * max(1.0, max(abs(v) for v in x)):
                raise ParameterError("model.axle_loads", list(self.axle_loads),
                                     f"must have zero moment about the CG (sum x_i W_i = {moment:.6g} N m)")
        if min(loads) <= 0:
            raise ParameterError("model.axle_positions", list(x), "give a load > 0 at every axle (the default loads "
                                 f"would be {[round(float(w), 1) for w in loads]} N): place the CG between the axles")
        self.axles  # validates every axle's strut at its load
        if type(self) is PitchPlane:  # (the whole vehicle checks its seat after its own keys)
            _check_seat(self, self.body_mass, self._seat_inertias())

    def _seat_inertias(self) -> tuple:
        """The inertias the seat shares (:func:`_check_seat`)."""
        return (("model.pitch_inertia", self.pitch_inertia, self.driver_position),)

    @property
    def seated(self) -> bool:
        """A suspended seat (docs/model.md §9): ``seat_mass`` given and > 0 (0 is the rigid seat, the seat keys unused)."""
        return _seated(self)

    @property
    def n_axles(self) -> int:
        return len(self.axle_positions)

    @property
    def controlled(self) -> bool:
        """Some axle's strut has a controller (docs/model.md §7)."""
        return any(m.controlled for m in self.axles)

    @property
    def frictional(self) -> bool:
        """Some axle's strut has seal friction (docs/model.md §11)."""
        return any(m.frictional for m in self.axles)

    @functools.cached_property  # computed once (a frozen dataclass: cached_property bypasses __setattr__)
    def loads(self) -> np.ndarray:
        """Static axle loads W_i [N]."""
        return (np.asarray(self.axle_loads, dtype=float) if self.axle_loads is not None
                else default_axle_loads(self.body_mass, self.axle_positions))

    def axle_value(self, key: str, axle: int):
        """The value of strut or wheel ``key`` at ``axle`` (0 = front), or the Model default."""
        v = dict(self.axle).get(key, Model.__dataclass_fields__[key].default)
        return v[axle] if isinstance(v, tuple) else v

    @functools.cached_property
    def axles(self) -> tuple[Model, ...]:
        """The strut and wheel of each axle as a quarter-car Model carrying that axle's load (the whole vehicle's: half
        of it, one wheel's share; validated once)."""
        import warnings

        out = []
        with warnings.catch_warnings(record=True) as said:  # each remark once for the vehicle, not once per axle
            warnings.simplefilter("always", ParameterWarning)
            for i, w in enumerate(self.loads):
                kwargs = {k: (v[i] if isinstance(v, tuple) else v) for k, v in self.axle}
                try:
                    out.append(Model(**kwargs, sprung_mass=float(w) / (self._wheels_per_axle * gas_spring.GRAVITY)))
                except ParameterError as e:
                    raise ParameterError(e.key, e.value, f"{e.allowed} [at axle {i + 1} of {self.n_axles}, load "
                                         f"{w:.6g} N]") from None
        controlled = any(m.controlled for m in out)  # a passive axle beside a controlled one ignores the keys
        for message in dict.fromkeys(str(w.message) for w in said if issubclass(w.category, ParameterWarning)):
            if not (controlled and _UNUSED_CONTROL in message):
                warnings.warn(message, ParameterWarning, stacklevel=3)
        return tuple(out)

    def max_stable_dt(self) -> tuple[float, str, float]:
        """The smallest :meth:`Model.max_stable_dt` of the axles (wheel hop and stops dominate; the body modes are
        slower) and of the seat's modes."""
        candidates = [m.max_stable_dt() for m in self.axles]
        candidates += [(MAX_OMEGA_DT / w, name, w) for name, w in seat_modes(self).items()]
        return min(candidates)

    def delays(self, speed: float) -> np.ndarray:
        """``tau_i = (x_1 - x_i) / v`` [s] at speed ``v`` [m/s]."""
        x = np.asarray(self.axle_positions)
        return (x[0] - x) / speed

    def replace(self, **changes) -> "PitchPlane":
        return dataclasses.replace(self, **changes)


OBSTACLE_SIDES = ("both", "left", "right")
# n_c of the tracks' coherence rho / (1 + (n/n_c)^2): where the isotropic road (Kamash & Robson 1978) of waviness 2
# has its coherence 2 pi n B K_1(2 pi n B) fall to one half for a track B = 2 m (tests/test_full_vehicle.py computes it)
DEFAULT_COHERENCE_WAVENUMBER = 0.1
FULL_AXLE_KEYS = ("track_width", "anti_roll_stiffness")  # the whole vehicle's own keys given per axle


@dataclass(frozen=True)
class FullVehicle(PitchPlane):
    """The whole vehicle on two wheel tracks (docs/model.md §9): a rigid body in heave, pitch and roll on
    ``len(axle_positions)`` axles (1 to 6) of two wheels each, per-axle track width and anti-roll bar, and an optional
    suspended seat at the driver's point.

    Every strut and wheel key of :class:`Model` is one value or one per axle (both wheels of an axle alike); each
    wheel's strut carries half its axle's load. ``body_mass`` is the whole sprung mass, the seat's included (its weight
    reaches the struts either way); with a seat the rigid body is ``M - m_s`` with ``I - m_s x_d²`` and
    ``I_x - m_s y_d²``.
    """

    vehicle: str = _param("full", "", '"quarter_car", "pitch_plane" or "full" (docs/model.md §9)')
    body_mass: float = _param(18720.0, "kg", "the whole sprung mass M (seat included)")
    pitch_inertia: float = _param(4.8e4, "kg m^2", "pitch moment of inertia I_y about the CG")
    roll_inertia: float = _param(8.0e3, "kg m^2", "roll moment of inertia I_x about the CG (full vehicle)")
    driver_offset: float = _param(0.5, "m", "driver's seat y_d from the centre line, left positive (full vehicle)")
    track_width: float | tuple = _param(2.0, "m", "B_i, wheel centre to wheel centre across an axle: one value or one "
                                        "per axle (full vehicle)")
    anti_roll_stiffness: float | tuple = _param(0.0, "N m/rad", "k_arb,i of each axle's anti-roll bar (0: none): one "
                                                "value or one per axle (full vehicle)")

    _kind = "full"
    _max_axles = MAX_FULL_AXLES
    _wheels_per_axle = 2

    def __post_init__(self):
        for key in FULL_AXLE_KEYS:  # lists to tuples before the units are read (a tuple keeps its numbers)
            if isinstance(getattr(self, key), list):
                object.__setattr__(self, key, tuple(getattr(self, key)))
        for key in FULL_AXLE_KEYS:  # a unit string per axle, or one for all
            v = getattr(self, key)
            unit = FullVehicle.__dataclass_fields__[key].metadata["unit"]
            if isinstance(v, str) or (isinstance(v, tuple) and any(isinstance(u, str) for u in v)):
                from .units import UnitError, to_si

                try:
                    v = tuple(to_si(u, unit) if isinstance(u, str) else u for u in v) if isinstance(v, tuple) \
                        else to_si(v, unit)
                except UnitError as e:
                    raise ParameterError(f"model.{key}", getattr(self, key), str(e)) from None
                object.__setattr__(self, key, v)
        super().__post_init__()
        n = self.n_axles
        if not (is_number(self.roll_inertia) and self.roll_inertia > 0):
            raise ParameterError("model.roll_inertia", self.roll_inertia, "must be a finite number > 0 [kg m²]")
        for key, low in (("track_width", "> 0"), ("anti_roll_stiffness", ">= 0")):
            v = getattr(self, key)
            values = v if isinstance(v, tuple) else (v,)
            if isinstance(v, tuple) and len(v) != n:
                raise ParameterError(f"model.{key}", list(v), f"must be one value or a list of {n} (one per axle)")
            ok = all(is_number(u) and (u > 0 if low == "> 0" else u >= 0) for u in values)
            if not ok:
                raise ParameterError(f"model.{key}", list(v) if isinstance(v, tuple) else v, f"must be {low}" +
                                     (" [m]" if key == "track_width" else " [N m/rad]"))
            if key == "track_width" and max(values) > 2 * MAX_TYRE_SIZE:
                raise ParameterError(f"model.{key}", list(v) if isinstance(v, tuple) else v,
                                     "must be at most 20 m (a vehicle's track, not its length)")
        if not is_number(self.driver_offset):
            raise ParameterError("model.driver_offset", self.driver_offset, "must be a finite number [m]")
        # The driver sits on the body: within its wheels' footprint, with an overhang of one track width fore and aft
        # (a cab over the front axle), and within half the widest track of the centre line.
        b = max(self.track_widths)
        x = self.axle_positions
        if not x[-1] - b <= self.driver_position <= x[0] + b:
            raise ParameterError("model.driver_position", self.driver_position,
                                 f"must lie on the body: between {x[-1] - b:g} and {x[0] + b:g} m (the axles from "
                                 f"{x[-1]:g} to {x[0]:g} m, with an overhang of one track width, {b:g} m)")
        if abs(self.driver_offset) > b / 2:
            raise ParameterError("model.driver_offset", self.driver_offset,
                                 f"must lie on the body: within half the widest track, +/- {b / 2:g} m")
        _check_seat(self, self.body_mass, self._seat_inertias())

    def _seat_inertias(self) -> tuple:
        return (("model.pitch_inertia", self.pitch_inertia, self.driver_position),
                ("model.roll_inertia", self.roll_inertia, self.driver_offset))

    @property
    def track_widths(self) -> tuple[float, ...]:
        """B_i [m] of every axle."""
        v = self.track_width
        return tuple(float(u) for u in v) if isinstance(v, tuple) else (float(v),) * self.n_axles

    @property
    def anti_roll_stiffnesses(self) -> tuple[float, ...]:
        """k_arb,i [N m/rad] of every axle."""
        v = self.anti_roll_stiffness
        return tuple(float(u) for u in v) if isinstance(v, tuple) else (float(v),) * self.n_axles


@dataclass(frozen=True)
class Road:
    """ISO 8608 random road at a constant speed (docs/model.md §1.4)."""

    iso_class: str | None = _param("D", "", "ISO 8608 class A..H (or road.roughness)")
    roughness: float | None = _param(None, "m^3", "G_d(n0), instead of iso_class")
    speed: float = _param(12.5, "m/s", "vehicle speed v (45 km/h)")
    cutoff_frequency: float | None = _param(0.125, "Hz", "f0 (or road.cutoff_wavenumber)")
    cutoff_wavenumber: float | None = _param(None, "cycles/m", "n00, f0 = n00 v: the same terrain at every speed")
    # Deterministic inputs (docs/model.md §6), added to the random road (which they switch off unless it is given)
    profile: str | None = _param(None, "", "measured profile: CSV distance,elevation [m] or Parquet; relative to the sweep file")
    profile_offset: str | float = _param("random", "m", '"random" (per seed, from its own stream) or a start distance',
                                         toml_type="offset")
    obstacle: str | None = _param(None, "", '"half_round", "step" or "cosine_bump"')
    obstacle_height: float = _param(0.10, "m", "obstacle height (half_round: its radius)")
    obstacle_length: float = _param(0.50, "m", "cosine_bump length (half_round is 2 x height long)")
    obstacle_position: float | None = _param(None, "m", "obstacle start along the road (default: 1 m after the warm-up ends)")
    contact_length: float = _param(0.0, "m", "tyre enveloping: profile averaged over this length (0: point contact)")
    # The two wheel tracks of the whole vehicle (docs/model.md §9)
    track_correlation: float = _param(1.0, "1", "rho, the left and right tracks' correlation at long wavelengths, "
                                      "0 to 1 (full vehicle)")
    coherence_wavenumber: float = _param(DEFAULT_COHERENCE_WAVENUMBER, "cycles/m",
                                         'n_c of the coherence rho / (1 + (n/n_c)^2), or "inf": rho at every '
                                         "wavenumber (full vehicle; default: the isotropic road for a 2 m track)")
    obstacle_side: str = _param("both", "", '"both", "left" or "right": the wheels the obstacle is under (full vehicle)')

    _section = "road"

    def __post_init__(self):
        if isinstance(self.coherence_wavenumber, str) and self.coherence_wavenumber.strip().lower() in ("inf", "infinity"):
            object.__setattr__(self, "coherence_wavenumber", math.inf)
        _read_units(self, "road")
        if not (isinstance(self.track_correlation, (int, float)) and not isinstance(self.track_correlation, bool)
                and 0.0 <= self.track_correlation <= 1.0):
            raise ParameterError("road.track_correlation", self.track_correlation, "must be a number from 0 to 1")
        n_c = self.coherence_wavenumber
        if not (isinstance(n_c, (int, float)) and not isinstance(n_c, bool) and n_c > 0 and not math.isnan(n_c)):
            raise ParameterError("road.coherence_wavenumber", n_c, 'must be a number > 0 [cycles/m], or "inf"')
        if self.obstacle_side not in OBSTACLE_SIDES:
            raise ParameterError("road.obstacle_side", self.obstacle_side,
                                 f"must be one of {', '.join(map(repr, OBSTACLE_SIDES))}")
        if self.iso_class is not None and self.roughness is not None:
            raise ParameterError("road.roughness", self.roughness, "give either road.iso_class or road.roughness, not both")
        if self.iso_class is None and self.roughness is None and not self.deterministic_input:
            raise ParameterError("road.iso_class", None, "give road.iso_class (A..H), road.roughness (m³), "
                                 "road.profile or road.obstacle")
        if isinstance(self.iso_class, str) and self.iso_class.upper() != self.iso_class:
            object.__setattr__(self, "iso_class", self.iso_class.upper())  # classes in any case: "e" is E
        if self.iso_class is not None and self.iso_class not in road_physics.ISO_8608_ROUGHNESS:
            raise ParameterError("road.iso_class", self.iso_class, "must be one of the ISO 8608 classes A, B, C, D, E, F, G, H")
        if self.roughness is not None:
            _non_negative(self, "roughness")
        _positive(self, "speed")
        if (self.cutoff_frequency is None) == (self.cutoff_wavenumber is None):
            raise ParameterError(
                "road.cutoff_wavenumber" if self.cutoff_wavenumber is not None else "road.cutoff_frequency",
                self.cutoff_wavenumber if self.cutoff_wavenumber is not None else None,
                "give exactly one of road.cutoff_frequency (Hz) or road.cutoff_wavenumber (cycles/m)",
            )
        _positive(self, "cutoff_frequency" if self.cutoff_frequency is not None else "cutoff_wavenumber")
        if self.obstacle is not None and self.obstacle not in OBSTACLES:
            raise ParameterError("road.obstacle", self.obstacle, f"must be one of {', '.join(map(repr, OBSTACLES))}")
        _positive(self, "obstacle_height", "obstacle_length")
        for name, most in (("obstacle_height", MAX_OBSTACLE_HEIGHT), ("obstacle_length", MAX_OBSTACLE_LENGTH)):
            if getattr(self, name) > most:  # the obstacle's table grows with its extent
                raise ParameterError(f"road.{name}", getattr(self, name), f"must be at most {most:g} m (an obstacle a "
                                                                          "vehicle drives over, not terrain)")
        _non_negative(self, "contact_length")
        if self.obstacle_position is not None:
            _non_negative(self, "obstacle_position")
        if not (self.profile_offset == "random" or (_is_number(self.profile_offset) and self.profile_offset >= 0)):
            raise ParameterError("road.profile_offset", self.profile_offset, '"random" or a distance >= 0 (m)')
        if self.profile is not None and not isinstance(self.profile, str):
            raise ParameterError("road.profile", self.profile, "must be a file name")

    @property
    def deterministic_input(self) -> bool:
        """A measured profile or an obstacle is part of the road (docs/model.md §6)."""
        return self.profile is not None or self.obstacle is not None

    @property
    def random(self) -> bool:
        """The trajectories differ: a random road, or a profile sampled from random offsets."""
        return self.G0 > 0.0 or (self.profile is not None and self.profile_offset == "random")

    @property
    def G0(self) -> float:
        """Roughness G_d(n0) [m³] of the random road (0 when it is off)."""
        if self.iso_class is None and self.roughness is None:
            return 0.0
        return road_physics.ISO_8608_ROUGHNESS[self.iso_class] if self.roughness is None else self.roughness

    @property
    def f0(self) -> float:
        """Cut-off frequency [Hz]."""
        return self.cutoff_frequency if self.cutoff_frequency is not None else self.cutoff_wavenumber * self.speed

    @property
    def sigma(self) -> float:
        """Standard deviation of the elevation [m]."""
        return road_physics.road_sigma(self.G0, self.speed, self.f0)

    def replace(self, **changes) -> "Road":
        return dataclasses.replace(self, **changes)


PRECISIONS = ("float64", "float32")  # run.precision: the quarter car's integration (hpsweep.core.kernel)


@dataclass(frozen=True)
class Run:
    """Numerics and Monte Carlo size of a run (docs/model.md §1.5, §3.4)."""

    dt: float = _param(1e-3, "s", "RK4 time step; must divide duration and warm-up, omega dt <= 0.5")
    duration: float = _param(120.0, "s", "simulated time per trajectory, warm-up included")
    warmup: float = _param(20.0, "s", "initial time not sampled")
    seeds: int = _param(256, "1", f"trajectories per grid point, 1..{MAX_SEEDS:,}; not sweepable")
    seed: int = _param(2026, "1", "master seed; not sweepable")
    comfort: bool = _param(True, "", "W_k / VDV / crest factor / absorbed power columns (false: NaN, ~5 % faster)")
    shock_cutoff: float = _param(30.0, "Hz", "low-pass corner of peak_accel (2nd-order Butterworth)")
    precision: str = _param("float64", "", '"float64" or "float32" (quarter car only: about twice the speed, '
                            "metrics within 1e-5; README)")

    _section = "run"

    def __post_init__(self):
        _read_units(self, "run")
        _positive(self, "dt", "duration")
        _non_negative(self, "warmup")
        for name in ("seeds", "seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ParameterError(f"run.{name}", value, "must be an integer")
        if not isinstance(self.comfort, bool):
            raise ParameterError("run.comfort", self.comfort, "must be true or false")
        if not 1 <= self.seeds <= MAX_SEEDS:
            raise ParameterError("run.seeds", self.seeds, f"must be from 1 to {MAX_SEEDS:,} per grid point "
                                 "(split larger studies into several sweeps with different run.seed)")
        if not 0 <= self.seed < 2**63:
            raise ParameterError("run.seed", self.seed, "must be from 0 to 2^63 - 1")
        for name in ("duration", "warmup"):
            value = getattr(self, name)
            steps = value / self.dt
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise ParameterError(f"run.{name}", value, f"must be a whole number of steps dt = {self.dt!r} s")
        _positive(self, "shock_cutoff")
        if self.precision not in PRECISIONS:
            raise ParameterError("run.precision", self.precision, f"must be one of {', '.join(map(repr, PRECISIONS))}")
        if self.warmup >= self.duration:
            raise ParameterError("run.warmup", self.warmup, f"must be shorter than run.duration = {self.duration!r} s")
        if self.n_steps > 2**31:
            raise ParameterError("run.duration", self.duration, "gives more than 2^31 steps; use a larger dt")

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.dt)

    @property
    def warmup_steps(self) -> int:
        return round(self.warmup / self.dt)

    def replace(self, **changes) -> "Run":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class SpringStudy:
    """What to compute (the ``[spring]`` table of a sweep file; all SI).

    charge_pressures : [Pa] curves of Figs. 4-5 (None: the grid's
        ``model.charge_pressure`` values if swept, else 3, 5 and 7 MPa)
    deflection_min, deflection_max : [m] range of Figs. 4-5 (compression positive)
    amplitude : [m] stroke amplitude X of the loops, ``x = X sin(2 pi f t)``
    frequencies : [Hz] loop frequencies
    bulk_modulus : effective oil bulk modulus beta_e [Pa] (eq. 12)
    cylinder_oil_volume, accumulator_oil_volume : V_oil1, V_oil2 [m³] (eq. 12)
    cycles : cycles simulated per compressible loop; the last is reported

    The paper gives no values for beta_e and the oil volumes; the defaults are
    typical (mineral oil with some entrained air; about 0.3 m of cylinder
    stroke of oil and half as much on the accumulator side).
    """

    charge_pressures: tuple[float, ...] | None = None
    deflection_min: float = -0.15
    deflection_max: float = 0.15
    amplitude: float = 0.05
    frequencies: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    bulk_modulus: float = 1.5e9
    cylinder_oil_volume: float = 1.0e-3
    accumulator_oil_volume: float = 0.5e-3
    cycles: int = 3

    _section = "spring"

    def __post_init__(self):
        _positive(self, "amplitude", "bulk_modulus", "cylinder_oil_volume", "accumulator_oil_volume")
        for name in ("charge_pressures", "frequencies"):
            values = getattr(self, name)
            if values is None:
                continue
            if not isinstance(values, tuple) or not values or not all(_is_number(v) and v > 0 for v in values):
                raise ParameterError(f"spring.{name}", values, "must be a non-empty list of finite numbers > 0")
        for name in ("deflection_min", "deflection_max"):
            v = getattr(self, name)
            if not _is_number(v):
                raise ParameterError(f"spring.{name}", v, "must be a finite number (m)")
        if not self.deflection_min < 0.0 < self.deflection_max:
            raise ParameterError("spring.deflection_max", self.deflection_max,
                                 f"the range must contain 0: deflection_min = {self.deflection_min!r} < 0 < deflection_max")
        if not (isinstance(self.cycles, int) and not isinstance(self.cycles, bool) and 2 <= self.cycles <= 50):
            raise ParameterError("spring.cycles", self.cycles, "must be an integer from 2 to 50")


def _document_fields(cls) -> None:
    """Append every field of ``cls`` with its unit, default and meaning (the registry) to its docstring."""
    lines = ["", "", "Fields (SI units; sweep-file keys of the same names)", "-" * 52]
    for f in dataclasses.fields(cls):
        if f.name.startswith("_") or "doc" not in f.metadata:
            continue
        unit = f.metadata.get("unit", "")
        unit = f" [{unit}]" if unit not in ("", "1") else ""
        default = f.default if f.default is not dataclasses.MISSING else "required"
        lines.append(f"{f.name}{unit} = {default!r}")
        lines.append(f"    {f.metadata['doc']}")
    cls.__doc__ = (cls.__doc__ or cls.__name__).rstrip() + "\n".join(lines) + "\n"


for _cls in (Model, Road, Run, PitchPlane, FullVehicle):
    _document_fields(_cls)
