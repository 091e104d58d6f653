"""Quantities with units in sweep files, and the plausibility of bare numbers.

A sweep-file value may be a bare number, taken in the key's SI unit, or a string with a unit, converted with
pint (``"45 km/h"``, ``"7 MPa"``, ``"150 mm"``); everything past this module is SI. pint is imported only when a
file has such a string (its import takes about half a second). A bare number far outside the physical range of
its key gets a warning that names the unit the user probably meant (``road.speed = 45`` is 162 km/h).
"""

from __future__ import annotations

import functools
import re

from .errors import InputError

# The registry's unit strings (hpsweep.params' field metadata) as pint reads them.
_PINT_UNIT = {"1": "dimensionless", "cycles/m": "1/m", "N (s/m)^1.75": "N*(s/m)**1.75", "N s/m": "N*s/m",
              "kg m^2": "kg*m**2"}
_CYCLES = re.compile(r"\bcycles?\b")  # a wavenumber's "cycles/m": cycles are a count here, not pint's 2 pi rad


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

    registry = _registry()
    try:
        quantity = registry.Quantity(_CYCLES.sub("1", text.strip()))
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, ValueError, TypeError,
            AttributeError, SyntaxError) as e:
        raise UnitError(f"is neither a number nor a quantity with a unit such as \"12.5 m/s\" ({e})") from None
    target = registry.Unit(pint_unit(unit))
    if not isinstance(quantity, registry.Quantity):  # a bare number written as a string: "12.5"
        quantity = registry.Quantity(float(quantity), "dimensionless")
    if quantity.dimensionality != target.dimensionality:
        given = f"{quantity.units:~}" or "no unit"
        raise UnitError(f"{given} is {_dimension(quantity.dimensionality)}, but this key takes "
                        f"{_dimension(target.dimensionality)} in {unit if unit != '1' else 'no unit (a plain number)'}")
    value = float(quantity.to(target).magnitude)
    return float(f"{value:.15g}")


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
