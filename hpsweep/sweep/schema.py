"""The sweep file's schema (docs/model.md §3.1): its sections and keys, their types and units, and the checks of
one value; every failure a :class:`SweepError` naming the file, the key, the value and what is allowed."""

from __future__ import annotations

import difflib
import json
import math


from ..errors import InputError
from ..params import (AXLE_KEYS, FULL_AXLE_KEYS, FullVehicle, Model, ParameterError, PitchPlane, Road, Run,
                      SpringStudy, parameter_info)
from ..physics.orifice import DampingGeometry, Orifice

SECTIONS = {"model": Model, "road": Road, "run": Run}
TOP_LEVEL = ("name", "title", "model", "road", "run", "grid", "spring")
SPRING_STUDY_TYPES = {"charge_pressures": "float_list", "frequencies": "float_list", "cycles": "int"}
ORIFICE_KEYS = {"diameter": "float", "length": "float", "count": "int", "area": "float"}
GEOMETRY_KEYS = ("oil_density", "oil_viscosity", "compression", "rebound", "tube")
# Rod speeds [m/s] at which a geometry's Reynolds numbers are checked against the Blasius range:
# RMS damper speed on a class D road (~0.3 m/s in the paper's configuration) up to peaks of 1 m/s.
REYNOLDS_CHECK_SPEEDS = (0.3, 1.0)
NOT_SWEEPABLE = {"run.seeds": "the number of trajectories is one per sweep", "run.seed": "the master seed is one per sweep",
                 "run.comfort": "the metric set is one per sweep",
                 "run.precision": "the precision is one per sweep (compare two sweeps)",
                 "model.vehicle": "the vehicle model (and with it the metric columns) is one per sweep"}
class SweepError(InputError):
    """Bad sweep input; the message is complete and meant for the user."""


# The [model] keys of the vehicles (docs/model.md §5, §9) besides the strut and wheel keys of Model; those of the whole
# vehicle only; the vehicle classes by model.vehicle.
VEHICLE_INFO = {k: v for cls in (PitchPlane, FullVehicle) for k, v in parameter_info(cls).items() if k != "axle"}
FULL_ONLY = tuple(k for k in parameter_info(FullVehicle) if k not in parameter_info(PitchPlane))
VEHICLE_CLASSES = {"pitch_plane": PitchPlane, "full": FullVehicle}
PARAMETER_INFO = {name: {**parameter_info(cls), **(VEHICLE_INFO if name == "model" else {})}
                  for name, cls in SECTIONS.items()}
FIELD_TYPES = {name: {k: v["type"] for k, v in info.items()} for name, info in PARAMETER_INFO.items()}


def _did_you_mean(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unit(key: str) -> str | None:
    """The SI unit of sweep key ``key`` (``"road.speed"``, ``"grid.road.speed[0]"``, ``"model.unsprung_mass[1]"``)
    from the parameter registry; None for keys without one (strings, counts)."""
    parts = key.removeprefix("grid.").removeprefix("design.space.").split("[", 1)[0].split(".")
    if len(parts) != 2 or parts[0] not in PARAMETER_INFO or parts[1] not in PARAMETER_INFO[parts[0]]:
        return None
    return PARAMETER_INFO[parts[0]][parts[1]]["unit"] or None


_EXAMPLES = {"m/s": "45 km/h", "Pa": "7 MPa", "m": "150 mm", "kg": "3.12 t", "N/m": "600 kN/m", "s": "1 ms",
             "Hz": "30 Hz", "m^2": "33.18 cm^2", "m^3": "1.5 L", "cycles/m": "0.01 cycles/m", "N": "30 kN"}


def _example(unit: str) -> str:
    return _EXAMPLES.get(unit, f"1 {unit}")


def parse_value(file: str, key: str, value, kind: str = "float"):
    """A sweep-file value of ``key`` checked and converted as :func:`load_sweep` does (units included)."""
    return _check_type(file, key, value, kind)


def _plausibility_warnings(file: str, data: dict) -> tuple[str, ...]:
    """Remarks on bare numbers of ``data`` (the parsed TOML) far outside their key's physical range
    (:data:`hpsweep.units.PLAUSIBLE`): the unit the user probably meant."""
    from ..errors import is_number
    from ..units import PLAUSIBLE, plausibility_warning

    found = []
    given = [(f"{section}.{k}", v) for section in SECTIONS for k, v in (data.get(section) or {}).items()
             if isinstance(data.get(section), dict)]
    grid = data.get("grid") if isinstance(data.get("grid"), dict) else {}
    for k, values in grid.items():
        if isinstance(values, list) and k in PLAUSIBLE:  # only values outside the key's range can make a remark
            low, high, _ = PLAUSIBLE[k]
            given += [(k, v) for v in values if not (is_number(v) and low <= v <= high)]
    by_key: dict[str, list] = {}  # one remark per key, however many grid values share it
    for key, value in given:
        if key in PLAUSIBLE and is_number(value):
            remark = plausibility_warning(key, float(value), _unit(key))
            if remark:
                by_key.setdefault(key, [remark, 0])[1] += 1
    for key, (remark, count) in by_key.items():
        found.append(f"{file}: {remark}" + (f" ({count - 1} more values of {key} alike)" if count > 1 else ""))
    return tuple(found)


# keys whose value may be infinite, written inf (TOML) or "inf": a constant track correlation, a blow-off valve that
# never opens, an adiabatic gas (so that a grid can compare it with one that does)
INFINITE_KEYS = ("road.coherence_wavenumber", "model.blowoff_velocity_compression", "model.blowoff_velocity_rebound",
                 "model.thermal_time_constant")


def _check_type(file: str, key: str, value, kind: str):
    """``value`` of ``key`` checked against ``kind`` (and converted): a number of a key with a unit may also be
    given as a quantity string (``"45 km/h"``), which comes back in the key's SI unit."""
    unit = _unit(key)
    if key.removeprefix("grid.").split("[", 1)[0] in INFINITE_KEYS and (
            value == float("inf") or (isinstance(value, str) and value.strip().lower() in ("inf", "infinity"))):
        return float("inf")  # no coherence drop, no valve (docs/model.md §9, §11); a float: the grid's column is one type
    if isinstance(value, str) and unit and (kind == "float" or (kind == "offset" and value != "random")):
        from ..units import UnitError, to_si

        try:
            return to_si(value, unit)
        except UnitError as e:
            raise SweepError(f"{file}: {key} = {value!r}: {e}") from None
    if kind == "float_list" and isinstance(value, list) and unit:
        return tuple(_check_type(file, f"{key}[{i}]", v, "float") for i, v in enumerate(value))
    ok = {
        "float": isinstance(value, (int, float)) and not isinstance(value, bool),
        "offset": value == "random" or (isinstance(value, (int, float)) and not isinstance(value, bool)),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "str": isinstance(value, str),
        "bool": isinstance(value, bool),
        "float_list": isinstance(value, list) and bool(value),
    }[kind]
    if not ok:
        want = {"float": "a number" + (f' [{unit}], or a quantity such as "{_example(unit)}"' if unit else ""), "int": "an integer", "str": "a string", "bool": "true or false",
                "offset": '"random" or a number', "float_list": "a non-empty list of numbers"}[kind]
        raise SweepError(f"{file}: {key} = {value!r}: must be {want}")
    if kind == "float_list":
        return tuple(_check_type(file, f"{key}[{i}]", v, "float") for i, v in enumerate(value))
    if key.removeprefix("grid.").split("[", 1)[0] == "road.iso_class":
        return value.upper()  # ISO classes in any case; the resolved sweep (and its hash) has them upper case
    return float(value) if kind == "float" or (kind == "offset" and value != "random") else value


def _check_model_value(file: str, key: str, name: str, value, kind: str, vehicle: str):
    """A [model] value (``name``, given as ``key``) of the ``vehicle`` (model.vehicle): for a vehicle a strut or wheel
    key may list one value per axle (a tuple), as may the whole vehicle's track width and anti-roll bar."""
    if name in VEHICLE_INFO and name != "vehicle" and vehicle not in VEHICLE_CLASSES:
        raise SweepError(f'{file}: {key} = {value!r}: is only used with model.vehicle = "pitch_plane" or "full" '
                         "(docs/model.md §5, §9)")
    if name in FULL_ONLY and vehicle != "full":
        raise SweepError(f'{file}: {key} = {value!r}: is only used with model.vehicle = "full" (docs/model.md §9)')
    if isinstance(value, list) and kind != "float_list":
        if vehicle not in VEHICLE_CLASSES:
            raise SweepError(f"{file}: {key} = {value!r}: a list (one value per axle) needs model.vehicle = "
                             '"pitch_plane" or "full"; the quarter car takes one value')
        per_axle = name in AXLE_KEYS or name in FULL_AXLE_KEYS
        if not per_axle or not value:
            raise SweepError(f"{file}: {key} = {value!r}: must be one value" + (" or a non-empty list of one per axle"
                                                                                if per_axle else ""))
        return tuple(_check_type(file, f"{key}[{i}]", v, kind) for i, v in enumerate(value))
    return _check_type(file, key, value, kind)


def _lists_axles(key: str, values) -> bool:
    """Whether grid key ``key`` with ``values`` gives one column per axle: a [model] key with a per-axle value, or
    a key whose values are lists by nature (``axle_positions``, ``axle_loads``)."""
    section, name = key.split(".", 1)
    return section == "model" and (any(isinstance(v, tuple) for v in values) or FIELD_TYPES["model"][name] == "float_list")


def axle_columns(key: str, values, value, n_axles: int | None) -> dict:
    """Parquet columns of ``value``, one of grid key ``key``'s ``values``: ``{name: value}``, or ``name_a1 ..
    name_aN`` (a scalar repeated on every axle) when the key lists axles."""
    name = key.split(".", 1)[1]
    if n_axles is None or not _lists_axles(key, values):
        return {name: value}
    return {f"{name}_a{a + 1}": (value[a] if isinstance(value, tuple) else value) for a in range(n_axles)}


def _with_geometry(model_kwargs: dict, geometry: DampingGeometry | None) -> dict:
    """``[model]`` values with C_com, C_reb from the orifice geometry (eq. 13, this piston area), if any."""
    if geometry is None:
        return model_kwargs
    area = model_kwargs.get("piston_area", Model.piston_area)
    if isinstance(area, tuple):  # a pitch-plane vehicle with one piston area per axle
        c_com, c_reb = (tuple(c) for c in zip(*(geometry.coefficients(a) for a in area)))
    else:
        c_com, c_reb = geometry.coefficients(area)
    return {**model_kwargs, "c_compression": c_com, "c_rebound": c_reb}


def _section_kwargs(section: str, given: dict, chosen: dict, geometry: DampingGeometry | None) -> dict:
    """The keyword arguments of one section of one grid point: the file's ``[section]``, the grid values ``chosen``
    for it, and what follows from them (the orifice geometry's coefficients, the road's alternatives)."""
    kwargs = dict(given)
    kwargs.update({k.split(".", 1)[1]: v for k, v in chosen.items() if k.startswith(section + ".")})
    if section == "model":
        kwargs = _with_geometry(kwargs, geometry)
    if section == "road":
        # Giving one of a pair of alternatives replaces the default of the other.
        if "roughness" in kwargs and "iso_class" not in kwargs:
            kwargs["iso_class"] = None
        # A profile or an obstacle switches the random road off unless it is given too (docs/model.md §6).
        if ("profile" in kwargs or "obstacle" in kwargs) and "iso_class" not in kwargs and "roughness" not in kwargs:
            kwargs["iso_class"] = None
        if "cutoff_wavenumber" in kwargs and "cutoff_frequency" not in kwargs:
            kwargs["cutoff_frequency"] = None
    return kwargs


def _toml_value(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float) and not math.isfinite(value):  # TOML's own inf and nan (JSON has none)
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return json.dumps(value)


def _check_table(file: str, where: str, table, allowed, shape: str) -> None:
    """``table`` must be a TOML table whose keys are all in ``allowed`` (else one message, with a suggestion)."""
    if not isinstance(table, dict):
        raise SweepError(f"{file}: {where} = {table!r}: must be {shape}")
    for key in table:
        if key not in allowed:
            raise SweepError(f"{file}: unknown key {where}.{key}{_did_you_mean(key, allowed)}; "
                             f"allowed: {', '.join(allowed)}")


def _parse_orifice(file: str, where: str, table) -> tuple[Orifice, dict]:
    _check_table(file, where, table, ORIFICE_KEYS, "a table such as {diameter = 3e-3, length = 5e-3, count = 2}")
    for key in ("diameter", "length"):
        if key not in table:
            raise SweepError(f"{file}: {where}.{key} is missing: every orifice needs a diameter and a length (m)")
    values = {k: _check_type(file, f"{where}.{k}", v, ORIFICE_KEYS[k]) for k, v in table.items()}
    try:
        return Orifice(**values), values
    except ParameterError as e:
        raise SweepError(f"{file}: {where}.{e.key} = {e.value!r}: {e.allowed}") from None


def _parse_geometry(file: str, table) -> tuple[DampingGeometry, dict]:
    where = "model.orifices"
    _check_table(file, where, table, GEOMETRY_KEYS, "a [model.orifices] table")
    kwargs, resolved = {}, {}
    for key in ("oil_density", "oil_viscosity"):
        if key in table:
            kwargs[key] = resolved[key] = _check_type(file, f"{where}.{key}", table[key], "float")
    for key in ("compression", "rebound"):
        value = table.get(key)
        if not isinstance(value, list) or not value:
            raise SweepError(f"{file}: {where}.{key} = {value!r}: must be a non-empty list of orifice tables, "
                             "e.g. [{diameter = 3e-3, length = 5e-3, count = 2}]")
        parsed = [_parse_orifice(file, f"{where}.{key}[{i}]", v) for i, v in enumerate(value)]
        kwargs[key] = tuple(o for o, _ in parsed)
        resolved[key] = [r for _, r in parsed]
    if "tube" in table:
        kwargs["tube"], resolved["tube"] = _parse_orifice(file, f"{where}.tube", table["tube"])
    try:
        return DampingGeometry(**kwargs), resolved
    except ParameterError as e:
        raise SweepError(f"{file}: {where}.{e.key} = {e.value!r}: {e.allowed}") from None


def _parse_spring(file: str, table) -> SpringStudy:
    _check_table(file, "spring", table, list(SpringStudy.__dataclass_fields__), "a [spring] table")
    kwargs = {}
    for key, value in table.items():
        kind = SPRING_STUDY_TYPES.get(key, "float")
        if kind == "float_list":
            if not isinstance(value, list) or not value:
                raise SweepError(f"{file}: spring.{key} = {value!r}: must be a non-empty list of numbers")
            kwargs[key] = tuple(_check_type(file, f"spring.{key}[{i}]", v, "float") for i, v in enumerate(value))
        else:
            kwargs[key] = _check_type(file, f"spring.{key}", value, kind)
    try:
        return SpringStudy(**kwargs)
    except ParameterError as e:
        raise SweepError(f"{file}: {e.key} = {e.value!r}: {e.allowed}") from None
