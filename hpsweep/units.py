"""Quantities with units in sweep files, and the plausibility of bare numbers.

A sweep-file value may be a bare number, taken in the key's SI unit, or a string with a unit, converted with
pint (``"45 km/h"``, ``"7 MPa"``, ``"150 mm"``); everything past this module is SI. pint is imported only when a
file has such a string (its import takes about half a second). A bare number far outside the physical range of
its key gets a warning that names the unit the user probably meant (``road.speed = 45`` is 162 km/h).
"""

from __future__ import annotations

import functools
import math
import re

from .errors import InputError

# The registry's unit strings (hpsweep.params' field metadata) as pint reads them.
_PINT_UNIT = {"1": "dimensionless", "cycles/m": "1/m", "N (s/m)^1.75": "N*(s/m)**1.75", "N s/m": "N*s/m",
              "kg m^2": "kg*m**2"}
_CYCLES = re.compile(r"\bcycles?\b")  # a wavenumber's "cycles/m": cycles are a count here, not pint's 2 pi rad
# A quantity is one number, then a unit made of names, products, quotients, brackets and small powers: no second
# number (pint reads "12.5 m/s 2" as a product), no comma or semicolon, no power tower (pint evaluates "9**9**9").
_NUMBER = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)")
_UNIT_TOKEN = re.compile(r"\s*(?:(?P<name>[^\W\d]\w*)|(?P<power>(?:\^|\*\*)[+-]?\d{1,2}(?:\.\d{1,3})?)|(?P<op>[*/()])"
                         r"|(?P<one>1(?=\s*/)))")
# Angles on a key counted in cycles (a wavenumber in cycles/m, a frequency in Hz): ISO 8608 writes the angular
# wavenumber in rad/m, and 1 rad/m is 1/(2 pi) cycles/m, 60 rpm is 1 Hz. pint's radian is dimensionless (1 rad/m
# would silently read as 1 cycle/m), so an angle in such a value is converted as a part of a turn.
_ANGLES = re.compile(r"\b(rad|radians?|deg|degrees?|rpm|rps|revolutions?|rev|turns?)\b")
_CYCLE_UNITS = {"cycles/m": "turn/m", "Hz": "turn/s"}


class UnitError(InputError):
    """A quantity that cannot be read, or whose unit has the wrong dimension; the message says which."""


@functools.cache
def _registry():
    import pint

    return pint.UnitRegistry()


def pint_unit(unit: str) -> str:
    """A registry unit string (``"N (s/m)^1.75"``) in pint's syntax."""
    return _PINT_UNIT.get(unit, unit)


def to_si(text: str, unit: str) -> float:
    """The value of the quantity ``text`` (``"45 km/h"``) in the SI unit ``unit`` of its key (``"m/s"``).

    The result is rounded to 15 significant digits, so that ``"150 mm"`` is exactly ``0.15`` and ``"45 km/h"``
    exactly ``12.5``: a value written with a unit runs exactly as its SI decimal would. Raises
    :class:`UnitError` for text that is no quantity, or one of another dimension than ``unit``.
    """
    import pint

    _check_form(text)
    registry = _registry()
    angular = unit in _CYCLE_UNITS and _ANGLES.search(text) is not None
    try:
        quantity = registry.Quantity(_CYCLES.sub("1", text.strip()))
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, ValueError, TypeError,
            AttributeError, SyntaxError) as e:
        hint = _unit_suggestion(text, unit)
        raise UnitError(f"is neither a number nor a quantity with a unit such as \"12.5 m/s\" ({e})"
                        + (f"; did you mean \"{hint}\"?" if hint else "")) from None
    target = registry.Unit(pint_unit(unit))
    if not isinstance(quantity, registry.Quantity):  # a bare number written as a string: "12.5"
        quantity = registry.Quantity(float(quantity), "dimensionless")
    if quantity.dimensionality != target.dimensionality:
        given = f"{quantity.units:~}" or "no unit"
        hint = _unit_suggestion(text, unit)
        raise UnitError(f"{given} is {_dimension(quantity.dimensionality)}, but this key takes "
                        f"{_dimension(target.dimensionality)} in {unit if unit != '1' else 'no unit (a plain number)'}"
                        + (f"; did you mean \"{hint}\"?" if hint else ""))
    value = float(quantity.to(registry.Unit(_CYCLE_UNITS[unit]) if angular else target).magnitude)
    if not math.isfinite(value):
        raise UnitError(f"is {value} in {unit}: not a finite value")
    return float(f"{value:.15g}")


# Units a sweep file's keys are commonly given in, by the SI unit of the key: what a misspelt unit is matched against.
_COMMON_UNITS = {
    "Pa": ("Pa", "kPa", "MPa", "bar"), "N": ("N", "kN"), "m": ("m", "mm", "cm", "km"), "m/s": ("m/s", "km/h", "mm/s"),
    "kg": ("kg", "t", "g"), "s": ("s", "ms", "min", "h"), "Hz": ("Hz",), "N/m": ("N/m", "kN/m", "N/mm"),
    "N s/m": ("N s/m", "kN s/m"), "m^2": ("m^2", "cm^2", "mm^2"), "m^3": ("m^3", "L", "cm^3"),
    "kg m^2": ("kg m^2",), "N m/rad": ("N m/rad", "kN m/rad"), "cycles/m": ("cycles/m", "rad/m"),
}


def _unit_suggestion(text: str, unit: str) -> str | None:
    """``text`` with its unit replaced by the key's common unit it most likely means (``"7 Mpa"`` -> ``"7 MPa"``,
    ``"50 kmh"`` -> ``"50 km/h"``): equal ignoring case, spaces and slashes, else the closest such spelling; None
    where nothing is close."""
    import difflib

    number = _NUMBER.match(text)
    if number is None:
        return None
    given = text[number.end():].strip()

    def squash(u):
        return "".join(ch for ch in u.lower() if ch.isalnum() or ch == "^")

    candidates = {squash(u): u for u in _COMMON_UNITS.get(unit, ())}
    match = candidates.get(squash(given))
    if match is None:
        close = difflib.get_close_matches(squash(given), list(candidates), n=1, cutoff=0.6)
        match = candidates[close[0]] if close else None
    return f"{text[:number.end()].strip()} {match}" if match and match != given else None


def _check_form(text: str) -> None:
    """Refuse text that is not one number and a unit (module comment at ``_NUMBER``), before pint evaluates it."""
    number = _NUMBER.match(text)
    if number is None:
        raise UnitError("is neither a number nor a quantity with a unit such as \"12.5 m/s\" (it must start with "
                        "the number)")
    at, rest, previous = number.end(), text, "number"
    while at < len(rest):
        token = _UNIT_TOKEN.match(rest, at)
        if token is None or token.end() == at:
            if rest[at:].strip() == "":
                break
            what = rest[at:].strip()[0]
            hint = (" (a decimal comma? write 4.5, not 4,5)" if what == "," else " (one value per key)" if what == ";"
                    else " (one number, then its unit)" if what.isdigit() or what in "+-." else "")
            raise UnitError(f"is not one number and a unit: {what!r} at {rest[at:].strip()!r}{hint}")
        kind = token.lastgroup
        if kind == "power" and previous not in ("name", ")"):
            raise UnitError(f"is not one number and a unit: a power {token.group('power')!r} may only follow a unit")
        previous = token.group("op") if kind == "op" else kind
        at = token.end()


_DIMENSIONS = {"[length] / [time]": "a speed", "[mass] / [length] / [time] ** 2": "a pressure", "[length]": "a length",
               "[mass]": "a mass", "[time]": "a time", "1 / [time]": "a frequency", "1 / [length]": "a wavenumber",
               "[mass] / [time] ** 2": "a stiffness (force per length)", "[length] ** 2": "an area",
               "[length] ** 3": "a volume", "[mass] * [length] / [time] ** 2": "a force",
               "[mass] / [time]": "a damping coefficient (force per speed)", "dimensionless": "a plain number",
               "[length] ** 2 * [mass]": "a moment of inertia", "[length] ** 2 / [time]": "a kinematic viscosity",
               "[mass] / [length] ** 3": "a density", "[length] / [time] ** 2": "an acceleration",
               "[length] ** 2 * [mass] / [time] ** 3": "a power"}


def _dimension(dimensionality) -> str:
    text = str(dimensionality) or "dimensionless"
    return f"{_DIMENSIONS[text]} ({text})" if text in _DIMENSIONS else text


# Bare numbers outside these ranges [SI] are probably in another unit: (low, high, units the user may have meant).
PLAUSIBLE = {
    "road.speed": (0.2, 40.0, ("km/h",)),
    "model.charge_pressure": (2e5, 4e7, ("MPa", "bar")),
    "model.oil_bulk_modulus": (1e8, 5e9, ("MPa", "GPa")),
    "model.sprung_mass": (20.0, 1e5, ("t",)),
    "model.body_mass": (20.0, 1e5, ("t",)),
    "model.unsprung_mass": (2.0, 1e4, ("t",)),
    "model.tyre_stiffness": (1e4, 1e8, ("kN/m", "N/mm")),
    "model.stop_stiffness": (1e4, 1e9, ("kN/m", "N/mm")),
    "model.linear_stiffness": (1e3, 1e8, ("kN/m", "N/mm")),
    "model.stroke_limit": (1e-3, 1.0, ("mm", "cm")),
    "model.bump_stop_travel": (1e-3, 1.0, ("mm", "cm")),
    "model.rebound_stop_travel": (1e-3, 1.0, ("mm", "cm")),
    "model.charge_gas_height": (1e-2, 2.0, ("mm", "cm")),
    "model.piston_area": (1e-5, 0.1, ("mm^2", "cm^2")),
    "road.obstacle_height": (1e-3, 1.0, ("mm", "cm")),
    "road.contact_length": (0.0, 2.0, ("mm", "cm")),
    "run.dt": (1e-6, 0.02, ("ms",)),
}


@functools.lru_cache(maxsize=None)
def _scale(other: str, unit: str) -> float:
    """One ``other`` in ``unit`` (every unit of :data:`PLAUSIBLE` is a plain multiple): parsed once, not per value."""
    return to_si(f"1 {other}", unit)


def plausibility_warning(key: str, value: float, unit: str) -> str | None:
    """A remark when the bare number ``value`` of ``key`` (in its SI ``unit``) lies far outside the key's physical
    range and reads as plausible in one of the units users write it in; None otherwise."""
    if key not in PLAUSIBLE:
        return None
    low, high, others = PLAUSIBLE[key]
    if low <= value <= high:
        return None
    for other in others:
        meant = value * _scale(other, unit)
        if low <= meant <= high:
            shown = value / _scale(others[0], unit)
            return (f"{key} = {value:g} {unit} ({shown:.4g} {others[0]}) lies outside the usual {low:g} to {high:g} {unit}: "
                    f"did you mean \"{value:g} {other}\"? (bare numbers are SI)")
    return None
