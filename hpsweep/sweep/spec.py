"""Sweep files (docs/model.md §3.1): parse, validate every key before any work, expand the grid.

Every failure is a :class:`SweepError` whose message names the file, the key,
the value and what is allowed; the CLI prints it and exits with status 2.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import itertools
import json
import math
import operator
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import RESULTS_VERSION
from ..errors import InputError
from ..params import (AXLE_KEYS, COMFORT_MAX_DT, RENAMED_KEYS, Model, ParameterError, PitchPlane, Road, Run, SpringStudy,
                      check_enveloping, check_time_step, parameter_info, tyre_radius_of)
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
POINTS_PER_CHUNK = 8  # grid points per chunk; they share their seeds' road noise (common random numbers)
SEEDS_PER_CHUNK = 32  # seeds per chunk: 2 kernel lane groups, ~0.1-1 s of work at 120 s
# Plans of more than MANY_PARTS parts (many seeds of short runs) get seed blocks sized by work instead: a multiple of
# SEEDS_PER_CHUNK holding about PART_STEPS trajectory-steps (about half a second of one core), so that the cost of a
# run does not grow with its number of parts. Every plan of at most MANY_PARTS parts is what it always was.
MANY_PARTS = 512
PART_STEPS = 2e7
MAX_PART_ROWS = 65536  # rows of one part at most (points x seeds), when a huge grid packs points into parts


class SweepError(InputError):
    """Bad sweep input; the message is complete and meant for the user."""


# The [model] keys of the pitch-plane vehicle (docs/model.md §5) besides the strut and wheel keys of Model.
VEHICLE_INFO = {k: v for k, v in parameter_info(PitchPlane).items() if k != "axle"}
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


def _check_type(file: str, key: str, value, kind: str):
    """``value`` of ``key`` checked against ``kind`` (and converted): a number of a key with a unit may also be
    given as a quantity string (``"45 km/h"``), which comes back in the key's SI unit."""
    unit = _unit(key)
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


def _check_model_value(file: str, key: str, name: str, value, kind: str, pitch_plane: bool):
    """A [model] value (``name``, given as ``key``): for the pitch-plane vehicle a strut or wheel key may list one
    value per axle (a tuple)."""
    if name in VEHICLE_INFO and name != "vehicle" and not pitch_plane:
        raise SweepError(f'{file}: {key} = {value!r}: is only used with model.vehicle = "pitch_plane" (docs/model.md §5)')
    if isinstance(value, list) and kind != "float_list":
        if not pitch_plane:
            raise SweepError(f"{file}: {key} = {value!r}: a list (one value per axle) needs model.vehicle = "
                             '"pitch_plane"; the quarter car takes one value')
        if name not in AXLE_KEYS or not value:
            raise SweepError(f"{file}: {key} = {value!r}: must be one value" + (" or a non-empty list of one per axle"
                                                                                if name in AXLE_KEYS else ""))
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


@dataclass(frozen=True)
class Point:
    """One grid point: its index, swept values (by column name) and parameters."""

    index: int
    values: dict
    model: Model
    road: Road
    run: Run


# Distinct models, roads or runs of a grid kept once validated; a section swept over more values (a grid of 10^6
# speeds has 10^6 roads) is remade on demand from its grid values, which costs microseconds and no memory.
STORED_SECTIONS = 4096
REMADE_CACHE = 1024  # ... of which the last ones asked for are kept (a chunk asks for its points' sections in turn)


class GridPoints(Sequence):
    """The points of a sweep's grid, in ``itertools.product`` order of its keys (the last key varies fastest), made on
    demand from the grid's values: a grid of 10^6 points holds its 10^6 values, not 10^6 :class:`Point` objects.

    Each distinct section (the ``[model]``, ``[road]`` or ``[run]`` of some points: one combination of that section's
    grid values) is one object, built by the same code wherever and whenever it is asked for; ``run_changes``
    replaces fields of every run (``seeds = 1`` on a deterministic road). :func:`_validate_points` builds every
    distinct section once before any work.
    """

    def __init__(self, grid: dict, sections: dict, geometry: DampingGeometry | None, pitch_plane: bool,
                 run_changes: dict | None = None):
        self.grid = grid
        self._given = sections
        self._geometry = geometry
        self._pitch_plane = pitch_plane
        self._run_changes = dict(run_changes or {})
        keys = list(grid)
        sizes = [len(grid[k]) for k in keys]
        self._len = math.prod(sizes)
        strides = [math.prod(sizes[i + 1:]) for i in range(len(keys))]
        self._digits = [(k, strides[i], sizes[i]) for i, k in enumerate(keys)]  # point index -> value index of key k
        self._keys = {}  # section -> [(grid key, stride of its value index in the section's combination, size)]
        for section in SECTIONS:
            own = [(k, n) for k, n in zip(keys, sizes) if k.startswith(section + ".")]
            self._keys[section] = [(k, math.prod(m for _, m in own[i + 1:]), n) for i, (k, n) in enumerate(own)]
        self._stride = dict(zip(keys, strides))
        self._stored: dict[str, list | None] = dict.fromkeys(SECTIONS)
        self._remade: dict = {}
        self._templates: dict = {}

    def __getstate__(self):  # what a worker needs: the rule and the kept sections, not the cache of remade ones
        return {**self.__dict__, "_remade": {}}

    def __len__(self) -> int:
        return self._len

    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(self._len)))
        index = operator.index(index)
        if index < 0:
            index += self._len
        if not 0 <= index < self._len:
            raise IndexError(f"grid point {index} out of range (the grid has {self._len})")
        model = self.of("model", index)
        n_axles = model.n_axles if self._pitch_plane else None
        values = {}
        for key, value in self.chosen(index).items():
            values.update(axle_columns(key, self.grid[key], value, n_axles))
        return Point(index, values, model, self.of("road", index), self.of("run", index))

    def __eq__(self, other):
        if not isinstance(other, GridPoints):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other))

    __hash__ = None

    def __repr__(self) -> str:
        return f"GridPoints({self._len} points of {', '.join(self.grid) or 'no grid'})"

    def chosen(self, index: int) -> dict:
        """``{grid key: value}`` of point ``index``."""
        return {k: self.grid[k][(index // stride) % size] for k, stride, size in self._digits}

    def combinations(self, section: str) -> int:
        """How many distinct ``section`` objects the grid has (the product of its keys' value counts)."""
        return math.prod(n for _, _, n in self._keys[section])

    def combination(self, section: str, index: int) -> int:
        """Which of :meth:`combinations` point ``index`` has."""
        return sum(((index // self._stride[k]) % n) * stride for k, stride, n in self._keys[section])

    def first_index(self, combos: dict[str, int]) -> int:
        """The first point with the section combinations ``combos`` (``{section: combination}``)."""
        return sum((combo // stride) % n * self._stride[k]
                   for section, combo in combos.items() for k, stride, n in self._keys[section])

    def section_values(self, section: str, combo: int) -> dict:
        """``{grid key: value}`` of combination ``combo`` of ``section``."""
        return {k: self.grid[k][(combo // stride) % n] for k, stride, n in self._keys[section]}

    def build(self, section: str, combo: int):
        """Combination ``combo`` of ``section`` made (and validated: :class:`ParameterError`) from its values."""
        chosen = self.section_values(section, combo)
        if section == "model":  # the orifice geometry's coefficients depend on the values
            kwargs = _section_kwargs(section, self._given[section], chosen, self._geometry)
        else:  # what follows from the keys given (the road's alternatives) is the same at every combination
            if section not in self._templates:
                self._templates[section] = _section_kwargs(section, self._given[section], chosen, self._geometry)
            kwargs = {**self._templates[section], **{k.split(".", 1)[1]: v for k, v in chosen.items()}}
        obj = PitchPlane.from_keys(kwargs) if section == "model" and self._pitch_plane else SECTIONS[section](**kwargs)
        return obj.replace(**self._run_changes) if section == "run" and self._run_changes else obj

    def section(self, section: str, combo: int):
        """Combination ``combo`` of ``section``: kept, or remade from its values."""
        stored = self._stored[section]
        if stored is not None:
            return stored[combo]
        key = (section, combo)
        obj = self._remade.get(key)
        if obj is None:
            if len(self._remade) >= REMADE_CACHE:
                self._remade.clear()
            obj = self._remade[key] = self.build(section, combo)
        return obj

    def of(self, section: str, index: int):
        """The ``section`` object of point ``index`` (without making the point)."""
        return self.section(section, self.combination(section, index))

    def with_runs(self, **changes) -> "GridPoints":
        """These points with ``changes`` to every run (``seeds = 1``), the kept sections kept (runs changed alike)."""
        out = GridPoints(self.grid, self._given, self._geometry, self._pitch_plane, {**self._run_changes, **changes})
        out._stored = {**self._stored}
        if self._stored["run"] is not None:
            out._stored["run"] = [r.replace(**changes) for r in self._stored["run"]]
        return out

    def given(self, section: str, name: str) -> bool:
        """Whether ``section.name`` is given in its section or swept (then every point has a value of it)."""
        return name in self._given[section] or f"{section}.{name}" in self.grid

    def distinct(self, section: str):
        """Every distinct ``section`` object of the grid, in combination order (made on demand when not kept)."""
        return (self.section(section, c) for c in range(self.combinations(section)))

    def keep(self, section: str, objects: list) -> None:
        """Keep the validated ``objects`` of ``section`` (all its combinations, in order)."""
        self._stored[section] = list(objects)

    def run_groups(self) -> list[list[int]]:
        """The point indices of each distinct run, in order of first appearance (points of one run share a kernel
        pass: the chunk plan groups them)."""
        if not self._keys["run"]:
            return [list(range(self._len))]
        index = np.arange(self._len, dtype=np.int64)
        combo = sum((index // self._stride[k]) % n * stride for k, stride, n in self._keys["run"])
        order = np.argsort(combo, kind="stable")
        counts = np.bincount(combo, minlength=self.combinations("run"))
        return [group.tolist() for group in np.split(order, np.cumsum(counts)[:-1]) if len(group)]


@dataclass(frozen=True)
class Chunk:
    """A unit of work and of storage: some points of one run group x a block of seeds."""

    id: str
    points: tuple[int, ...]
    first_seed: int
    stop_seed: int

    @property
    def trajectories(self) -> int:
        return len(self.points) * (self.stop_seed - self.first_seed)


_CHUNK_ID = re.compile(r"p(\d{5,})-(\d{5,})_s(\d{7,})-(\d{7,})")


@dataclass(frozen=True)
class ChunkPlan:
    """Which chunks a sweep has, as a rule: point groups x blocks of ``seeds_per_chunk`` seeds.

    Memory and the manifest stay small for any seed count; :meth:`chunk` turns a
    chunk id back into its chunk, or None when the id is not in the plan.
    """

    groups: tuple[tuple[int, ...], ...]
    seeds: int
    seeds_per_chunk: int
    points_per_chunk: int = 8

    @functools.cached_property
    def _by_first(self) -> dict[int, tuple[int, ...]]:  # a chunk id's points in O(1), for plans of 10^5 groups
        return {g[0]: g for g in self.groups}

    @staticmethod
    def chunk_id(points: tuple[int, ...], first_seed: int, stop_seed: int) -> str:
        return f"p{points[0]:05d}-{points[-1]:05d}_s{first_seed:07d}-{stop_seed - 1:07d}"

    @property
    def blocks(self) -> int:
        return -(-self.seeds // self.seeds_per_chunk)

    def __len__(self) -> int:
        return len(self.groups) * self.blocks

    def __iter__(self):
        for points in self.groups:
            for s in range(0, self.seeds, self.seeds_per_chunk):
                stop = min(s + self.seeds_per_chunk, self.seeds)
                yield Chunk(self.chunk_id(points, s, stop), points, s, stop)

    def chunk(self, chunk_id: str) -> Chunk | None:
        m = _CHUNK_ID.fullmatch(chunk_id)
        if m is None:
            return None
        first, last, s, end = map(int, m.groups())
        points = self._by_first.get(first)
        if points is None or points[-1] != last or s % self.seeds_per_chunk or s >= self.seeds:
            return None
        stop = min(s + self.seeds_per_chunk, self.seeds)
        if end != stop - 1 or chunk_id != self.chunk_id(points, s, stop):
            return None
        return Chunk(chunk_id, points, s, stop)

    def rule(self) -> dict:
        return {"groups": [list(g) for g in self.groups], "seeds": self.seeds, "seeds_per_chunk": self.seeds_per_chunk}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: resolved sections, grid, points and chunk plan."""

    path: str
    name: str
    title: str
    sections: dict  # resolved "model"/"road"/"run" key -> value (given keys and overrides only)
    grid: dict  # "section.key" -> list of values
    points: GridPoints  # a sequence of Point, made on demand
    seeds: int
    seed: int
    spring: SpringStudy = SpringStudy()  # [spring]: used by `hpsweep spring` only, not part of the hash
    orifices: DampingGeometry | None = None  # [model.orifices]: damping from geometry
    orifices_table: dict | None = None  # ... as given (resolved TOML, hash)
    profiles: dict | None = None  # measured profile path -> sha256 of its bytes (part of the hash)
    warnings: tuple[str, ...] = ()  # non-fatal remarks for the user (e.g. Reynolds number range)

    def base_model(self) -> Model:
        """The ``[model]`` section alone (no grid values), damping geometry applied; a vehicle's front axle."""
        keys = _with_geometry(self.sections["model"], self.orifices)
        if self.n_axles is not None:
            return PitchPlane.from_keys(keys).axles[0]
        return Model(**keys)

    @property
    def n_axles(self) -> int | None:
        """Axles of the pitch-plane vehicle (the same at every point), None for the quarter car."""
        model = self.points[0].model
        return model.n_axles if isinstance(model, PitchPlane) else None

    @property
    def swept_columns(self) -> list[str]:
        """The Parquet columns of the swept values, in grid order (per-axle keys: one column per axle)."""
        return list(self.column_keys)

    @property
    def column_keys(self) -> dict[str, str]:
        """``{swept column: its grid key}``, in grid order."""
        columns = {}
        for key, values in self.grid.items():
            columns.update(dict.fromkeys(axle_columns(key, values, values[0], self.n_axles), key))
        return columns

    def resolved(self) -> dict:
        """Everything that determines the results, as plain JSON-able data."""
        out = {
            "name": self.name,
            "title": self.title,
            **{s: self.sections[s] for s in SECTIONS},
            "grid": self.grid,
            "chunking": {"points_per_chunk": self.plan.points_per_chunk, "seeds_per_chunk": self.plan.seeds_per_chunk},
            "results_version": RESULTS_VERSION,
        }
        if self.orifices_table is not None:
            out["model_orifices"] = self.orifices_table
        if self.profiles:
            out["profiles"] = self.profiles
        return out

    def resolved_toml(self) -> str:
        """The resolved sweep written back as TOML (stored in the results' metadata)."""
        lines = [f"name = {json.dumps(self.name)}", f"title = {json.dumps(self.title)}"]
        for section in (*SECTIONS, "grid"):
            data = self.grid if section == "grid" else self.sections[section]
            lines.append(f"\n[{section}]")
            for key, value in data.items():
                k = json.dumps(key) if section == "grid" else key
                lines.append(f"{k} = {json.dumps(value)}")
            if section == "model" and self.orifices_table is not None:
                lines.append("\n[model.orifices]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in self.orifices_table.items()]
        return "\n".join(lines) + "\n"

    @functools.cached_property  # a grid of 10^6 points is 20 MB of JSON: made once
    def hash(self) -> str:
        blob = json.dumps(self.resolved(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    @functools.cached_property  # computed once per sweep (works on a frozen dataclass: it bypasses __setattr__)
    def plan(self) -> "ChunkPlan":
        """The chunk plan: points sharing a run, in groups of :func:`points_per_chunk`, x seed blocks."""
        groups = self.points.run_groups()

        def grouped(size):
            return tuple(tuple(indices[i : i + size]) for indices in groups for i in range(0, len(indices), size))

        point_groups = grouped(POINTS_PER_CHUNK)
        per_seeds = seeds_per_chunk(point_groups, self.points, self.seeds)
        per_points = points_per_chunk(point_groups, self.points, self.seeds, per_seeds)
        if per_points != POINTS_PER_CHUNK:
            point_groups = grouped(per_points)
        return ChunkPlan(point_groups, self.seeds, per_seeds, per_points)

    def chunks(self):
        """Every chunk of :attr:`plan`, in order (a generator: the plan is a rule, not a list)."""
        return iter(self.plan)

    @property
    def trajectories(self) -> int:
        return len(self.points) * self.seeds

    @property
    def precision(self) -> str:
        """The float type the trajectories are integrated in (``run.precision``, not sweepable: one per sweep)."""
        return self.points[0].run.precision if self.points else "float64"


def points_per_chunk(point_groups, points, seeds: int, per_seeds: int) -> int:
    """Grid points per chunk (a rule of the sweep, part of its hash): :data:`POINTS_PER_CHUNK`, or, for a plan of more
    than :data:`MANY_PARTS` parts whose chunks already hold every seed (:func:`seeds_per_chunk`), a multiple of it
    whose chunks hold about :data:`PART_STEPS` trajectory-steps and at most :data:`MAX_PART_ROWS` rows: a huge grid
    of short runs in parts of about a second, not of a few milliseconds."""
    if len(point_groups) * -(-seeds // per_seeds) <= MANY_PARTS or per_seeds < seeds:
        return POINTS_PER_CHUNK
    steps = max(points.of("run", g[0]).n_steps for g in point_groups) * seeds  # trajectory-steps of one point of a chunk
    k = min(int(PART_STEPS // (POINTS_PER_CHUNK * steps)), MAX_PART_ROWS // (POINTS_PER_CHUNK * seeds))
    return POINTS_PER_CHUNK * max(1, k)


def seeds_per_chunk(point_groups, points, seeds: int) -> int:
    """Seeds per chunk of a plan (a rule of the sweep, part of its hash): :data:`SEEDS_PER_CHUNK`, or for a plan of
    more than :data:`MANY_PARTS` parts the multiple of it whose chunks hold about :data:`PART_STEPS`
    trajectory-steps (the costliest point group decides) and at most :data:`MAX_PART_ROWS` rows (runs of a few
    hundred steps: a part's rows, not its work, bound the memory of the process that writes it)."""
    blocks = -(-seeds // SEEDS_PER_CHUNK)
    if len(point_groups) * blocks <= MANY_PARTS:
        return SEEDS_PER_CHUNK
    steps = max(len(g) * points.of("run", g[0]).n_steps for g in point_groups)  # trajectory-steps of one seed of a chunk
    k = min(int(PART_STEPS // (SEEDS_PER_CHUNK * steps)), MAX_PART_ROWS // (SEEDS_PER_CHUNK * max(map(len, point_groups))))
    return SEEDS_PER_CHUNK * min(max(1, k), blocks)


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
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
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


def load_sweep(path: str | Path, *, seeds: int | None = None, duration: float | None = None,
               dt: float | None = None, warmup: float | None = None) -> Sweep:
    """Read and fully validate a sweep file; CLI overrides replace ``[run]`` keys."""
    path = Path(path)
    file = str(path)
    if path.is_dir():
        raise SweepError(f"{file}: is a folder, not a sweep file (give the .toml file itself)")
    if not path.is_file():
        raise SweepError(f"{file}: no such sweep file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a byte-order mark is not TOML, but harmless
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{file}: TOML syntax error: {e}") from None
    except UnicodeDecodeError:
        raise SweepError(f"{file}: not a UTF-8 text file") from None
    except OSError as e:
        raise SweepError(f"{file}: cannot be read ({e.strerror or e})") from None
    return sweep_from_dict(data, file, seeds=seeds, duration=duration, dt=dt, warmup=warmup)


def make_sweep(name: str = "sweep", title: str | None = None, *, model: dict | None = None, road: dict | None = None,
               run: dict | None = None, grid: dict | None = None, spring: dict | None = None) -> Sweep:
    """A sweep from keywords, validated exactly as a sweep file with the same tables would be (and with the same
    hash): ``make_sweep("p", model={"charge_pressure": "5 MPa"}, grid={"road.speed": ["30 km/h", "50 km/h"]})``.
    Values are SI numbers or quantity strings; paths are relative to the current folder."""
    data = {"name": name, **({"title": title} if title is not None else {})}
    data.update({k: v for k, v in (("model", model), ("road", road), ("run", run), ("grid", grid), ("spring", spring))
                 if v is not None})
    return sweep_from_dict(data)


def sweep_from_dict(data: dict, file: str = "<sweep>", *, seeds=None, duration=None, dt=None, warmup=None) -> Sweep:
    """A sweep from the tables of a sweep file as a dict (what ``tomllib`` gives), validated as :func:`load_sweep`
    validates a file; ``file`` names it in messages, and relative profile paths are taken from its folder."""
    for key in data:
        if key not in TOP_LEVEL:
            raise SweepError(f"{file}: unknown top-level key or section {key!r}{_did_you_mean(key, TOP_LEVEL)}; "
                             f"allowed: {', '.join(TOP_LEVEL)}")
    name = data.get("name", Path(file).stem)
    title = data.get("title", name)
    for key, value in (("name", name), ("title", title)):
        _check_type(file, key, value, "str")
    if not name or "/" in name or name.startswith((".", "_")):
        raise SweepError(f"{file}: name = {name!r}: must be a non-empty folder name (no '/', not starting with '.' or '_')")

    sections = {}
    geometry = geometry_table = None
    model_table = data.get("model", {})
    vehicle = model_table.get("vehicle", "quarter_car") if isinstance(model_table, dict) else "quarter_car"
    pitch_plane = vehicle == "pitch_plane"
    for section, types in FIELD_TYPES.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise SweepError(f"{file}: {section} = {table!r}: must be a [{section}] table")
        if section == "model" and "orifices" in table:
            table = dict(table)
            geometry, geometry_table = _parse_geometry(file, table.pop("orifices"))
            for key in ("c_compression", "c_rebound"):
                if key in table:
                    raise SweepError(f"{file}: model.{key} = {table[key]!r}: give the damping either as coefficients "
                                     "(model.c_compression, model.c_rebound) or as [model.orifices] geometry, not both")
        resolved = {}
        for key, value in table.items():
            if section == "model" and key in RENAMED_KEYS:
                raise SweepError(f"{file}: model.{key} = {value!r}: this key was replaced by model.{RENAMED_KEYS[key]} "
                                 "[m], the accumulator's gas height at its charge pressure (H0 = H_c p_c / p0, docs/model.md §1.1)")
            if key not in types:
                raise SweepError(f"{file}: unknown key {section}.{key}{_did_you_mean(key, types)}; "
                                 f"allowed in [{section}]: {', '.join(types)}")
            if section == "model":
                resolved[key] = _check_model_value(file, f"model.{key}", key, value, types[key], pitch_plane)
            else:
                resolved[key] = _check_type(file, f"{section}.{key}", value, types[key])
        sections[section] = resolved
    if "vehicle" in sections["model"] and vehicle not in ("quarter_car", "pitch_plane"):
        raise SweepError(f"{file}: model.vehicle = {vehicle!r}: must be 'quarter_car' or 'pitch_plane'")
    if vehicle == "quarter_car":
        sections["model"].pop("vehicle", None)  # the default: the quarter car's sweep hash stays what it was
    if pitch_plane and sections["run"].get("precision", "float64") != "float64":
        raise SweepError(f"{file}: run.precision = {sections['run']['precision']!r}: the pitch-plane vehicle "
                         "(model.vehicle = 'pitch_plane') integrates in float64 only; leave run.precision out")
    overrides = {"seeds": seeds, "duration": duration, "warmup": warmup, "dt": dt}
    for key, value in overrides.items():
        if value is not None:
            sections["run"][key] = _check_type(f"{file} (command line)", f"run.{key}", value, FIELD_TYPES["run"][key])

    given_overrides = {k for k, v in overrides.items() if v is not None}
    base_dir = Path(file).parent
    if "profile" in sections["road"]:
        sections["road"]["profile"] = _resolve_profile(base_dir, sections["road"]["profile"])
    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise SweepError(f"{file}: grid = {grid_table!r}: must be a [grid] table of \"section.key\" = [values]")
    grid = {}
    all_keys = [f"{s}.{k}" for s, t in FIELD_TYPES.items() for k in t]
    for key, values in grid_table.items():
        section, _, name_ = key.partition(".")
        if section not in FIELD_TYPES or name_ not in FIELD_TYPES[section]:
            raise SweepError(f"{file}: grid key {key!r} names no parameter{_did_you_mean(key, all_keys)}; "
                             "grid keys are \"section.key\" with section model, road or run")
        if key in NOT_SWEEPABLE:
            raise SweepError(f"{file}: grid key {key!r} cannot be swept: {NOT_SWEEPABLE[key]}")
        if geometry is not None and key in ("model.c_compression", "model.c_rebound"):
            raise SweepError(f"{file}: grid key {key!r}: the damping comes from [model.orifices]; sweep "
                             "model.damping_scale, model.compression_scale or model.rebound_scale instead")
        if key in {f"run.{k}" for k, v in overrides.items() if v is not None}:
            raise SweepError(f"{file}: grid key {key!r} is swept, so it cannot also be set on the command line")
        if name_ in data.get(section, {}):
            raise SweepError(f"{file}: {key} = {data[section][name_]!r} is given in [{section}] and swept in [grid]; "
                             "give it in one place only")
        if not isinstance(values, list) or not values:
            raise SweepError(f"{file}: grid.{key} = {values!r}: must be a non-empty list of values")
        kind = FIELD_TYPES[section][name_]
        if kind == "float" and all(type(v) is float or type(v) is int for v in values):
            # Plain numbers (a machine-made grid of 10^6): the first checked as any value is, the rest converted.
            (_check_model_value(file, f"grid.{key}[0]", name_, values[0], kind, pitch_plane) if section == "model"
             else _check_type(file, f"grid.{key}[0]", values[0], kind))
            grid[key] = [float(v) for v in values]
        elif section == "model":
            grid[key] = [_check_model_value(file, f"grid.{key}[{i}]", name_, v, FIELD_TYPES[section][name_],
                                            pitch_plane)
                         for i, v in enumerate(values)]
        else:
            grid[key] = [_check_type(file, f"grid.{key}[{i}]", v, FIELD_TYPES[section][name_]) for i, v in enumerate(values)]
        if key == "road.profile":
            grid[key] = [_resolve_profile(base_dir, v) for v in grid[key]]
        if len(set(grid[key])) != len(grid[key]):  # as numbers: 0.0 == -0.0, 1 == 1.0
            raise SweepError(f"{file}: grid.{key} = {values!r}: values must be distinct")

    points = GridPoints(grid, sections, geometry, pitch_plane)
    _validate_points(file, data, points, overrides, given_overrides)
    _check_control_keys(file, sections["model"], grid, points)
    profiles = _check_profiles(file, points)
    warnings = _plausibility_warnings(file, data)
    if not any(road.random for road in points.distinct("road")) and points[0].run.seeds != 1:
        warnings += (f"{file}: the road is deterministic (no random road, no random profile offset): one trajectory "
                     f"per point; run.seeds = {points[0].run.seeds} is not used",)
        points = points.with_runs(seeds=1)
    run = points[0].run
    spring = _parse_spring(file, data.get("spring", {}))
    if geometry is not None:
        areas = sorted({m.piston_area for m in points.distinct("model")})
        warnings += tuple(f"{file}: model.orifices: {problem}" for a in areas
                         for problem in geometry.blasius_range_problems(a, REYNOLDS_CHECK_SPEEDS))
    coarse = sorted({r.dt for r in points.distinct("run") if r.comfort and r.dt > COMFORT_MAX_DT})
    if coarse:
        warnings += (f"{file}: run.dt = {coarse[-1]!r} s is coarser than {COMFORT_MAX_DT * 1e3:g} ms: the ISO 2631-1 W_k "
                     "weighting (corners up to 100 Hz) is then only approximate; use a smaller dt for the comfort metrics "
                     "or run.comfort = false",)
    return Sweep(file, name, title, sections, grid, points, run.seeds, run.seed, spring, geometry,
                 geometry_table, profiles, warnings)


def _validate_points(file: str, data: dict, points: GridPoints, overrides: dict, given_overrides: set) -> None:
    """Build every distinct model, road and run of the grid once (each checks its own values) and keep them where they
    are few; check what depends on two sections (the time step against each model's stiffest mode, the two kinds of
    tyre enveloping) per distinct pair. A failure names the first grid point that has it."""

    def fail(e: ParameterError, index: int):
        chosen = points.chosen(index)
        where = f"grid point {index} ({', '.join(f'{k} = {v!r}' for k, v in chosen.items())})" if chosen else ""
        source = "grid." + e.key if e.key in chosen else e.key
        if e.key.startswith("run.") and not any(k.startswith("run.") for k in chosen):
            where = ""  # [run] is the same at every point: no grid point to name
        if e.key.startswith("run.") and given_overrides:
            flags = ", ".join(f"--{k} {overrides[k]!r}" for k in given_overrides)
            source = f"{e.key}" + (" (from the command line)" if e.key.split(".", 1)[1] in given_overrides else "")
            raise SweepError(f"{file}: {source} = {e.value!r}: {e.allowed} [with {flags} given on the command "
                             "line]") from None
        hints = "".join(f"; {h.removeprefix(f'{file}: ')}" for h in _plausibility_warnings(file, data))
        raise SweepError(f"{file}: {source} = {e.value!r}: {e.allowed}" + (f" [at {where}]" if where else "")
                         + hints) from None

    for section in SECTIONS:
        count = points.combinations(section)
        kept = []
        for combo in range(count):
            try:
                obj = points.build(section, combo)
            except ParameterError as e:
                fail(e, points.first_index({section: combo}))
            if count <= STORED_SECTIONS:
                kept.append(obj)
        if count <= STORED_SECTIONS:
            points.keep(section, kept)
    models, runs = range(points.combinations("model")), range(points.combinations("run"))
    pairs = itertools.product(models, runs)
    if len(models) * len(runs) <= STORED_SECTIONS:  # few: in point order, so that the first failing point is named
        pairs = sorted(pairs, key=lambda mr: points.first_index({"model": mr[0], "run": mr[1]}))
    checked = set()
    for m, r in pairs:
        model, run = points.section("model", m), points.section("run", r)
        step = (model, run.dt, run.shock_cutoff)
        if step in checked:
            continue
        checked.add(step)
        try:
            check_time_step(model, run.dt, shock_cutoff=run.shock_cutoff)
        except ParameterError as e:
            fail(e, points.first_index({"model": m, "run": r}))
    # Enveloping: a model with a rigid-wheel radius and a road with a contact length; the first of each make the first
    # point that has both.
    radius = next((m for m in models if tyre_radius_of(points.section("model", m)) is not None), None)
    if radius is not None:
        length = next((r for r in range(points.combinations("road")) if points.section("road", r).contact_length > 0.0),
                      None)
        if length is not None:
            try:
                check_enveloping(points.section("model", radius), points.section("road", length))
            except ParameterError as e:
                fail(e, points.first_index({"model": radius, "road": length}))
    if points._pitch_plane:
        axles = points.section("model", 0).n_axles
        for m in models:
            n_axles = points.section("model", m).n_axles
            if n_axles != axles:
                raise SweepError(f"{file}: model.axle_positions: every grid point must have the same number of axles "
                                 f"(point 0 has {axles}, point {points.first_index({'model': m})} has {n_axles}): the "
                                 "metric columns depend on it")


CONTROL_KEYS = ("control_gain", "hybrid_weight", "scale_min", "scale_max", "valve_time_constant", "actuator_force_limit")


def _check_control_keys(file: str, model: dict, grid: dict, points) -> None:
    """A controller key (docs/model.md §7) in a sweep where no grid point has a controlled strut is a mistake: it would
    change nothing. Passive points of a sweep that also has controlled ones ignore the keys."""
    given = [(f"model.{k}", model[k]) for k in CONTROL_KEYS if k in model]
    given += [(f"grid.model.{k}", grid[f"model.{k}"]) for k in CONTROL_KEYS if f"model.{k}" in grid]
    if not given or any(m.controlled for m in points.distinct("model")):
        return
    key, value = given[0]
    controls = model.get("control", grid.get("model.control", "passive"))
    raise SweepError(f"{file}: {key} = {value!r}: is only used by a controlled strut, and every grid point has "
                     f"model.control = {controls!r}; set model.control to \"skyhook\", \"groundhook\", \"hybrid\" "
                     "or \"active\" (docs/model.md §7), or remove the key")


def _resolve_profile(base_dir: Path, value: str) -> str:
    """A profile path relative to the sweep file's folder, made absolute (the resolved sweep must not depend on cwd)."""
    path = Path(value).expanduser()
    return str(path if path.is_absolute() else (base_dir / path).resolve())


def _check_profiles(file: str, points) -> dict:
    """Read every profile once (exit 2 naming file and row when malformed) and check each run fits on it."""
    from ..physics.profile import ProfileError, read_profile
    from ..road_input import profile_needed

    read, hashes = {}, {}
    if not points.given("road", "profile"):
        return hashes
    for p in points:
        road, run = p.road, p.run
        if road.profile is None:
            continue
        if road.profile not in read:
            try:
                read[road.profile] = read_profile(road.profile)
            except ProfileError as e:
                raise SweepError(f"{file}: road.profile: {e}") from None
            from ..road_input import snapshot_profile

            snapshot_profile(road.profile, read[road.profile])  # these bytes, and no others, run
            hashes[road.profile] = read[road.profile].sha256
        profile = read[road.profile]
        model = p.model
        span = model.axle_positions[0] - model.axle_positions[-1] if isinstance(model, PitchPlane) else 0.0
        radius = tyre_radius_of(model)
        needed = profile_needed(road, run, span, radius)
        start = 0.0 if road.profile_offset == "random" else float(road.profile_offset)
        if start + needed > profile.length:
            where = f" [at grid point {p.index}]" if p.values else ""
            axles = f" + front to rear axle {span:g} m" if span else ""
            window = f"model.tyre_radius {radius:g} m" if radius is not None else f"contact length {road.contact_length:g} m"
            raise SweepError(f"{file}: road.profile = {road.profile!r} is {profile.length:.1f} m long; the run needs "
                             f"{start + needed:.1f} m (offset {start:g} m + speed x duration {road.speed * run.duration:.1f} m "
                             f"+ the tyre's window at both ends ({window}){axles}){where}")
    return hashes
