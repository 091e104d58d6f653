"""Sweep files (docs/model.md §3.1): parse, validate every key before any work, expand the grid.

The sweep is made here from the rooms beside it: the file's schema and units (:mod:`.schema`), the grid's points
(:mod:`.grid`) and the chunk plan (:mod:`.plan`); their names are re-exported, so ``hpsweep.sweep.spec`` stays the
one module callers import.

Every failure is a :class:`SweepError` whose message names the file, the key,
the value and what is allowed; the CLI prints it and exits with status 2.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path


from .._version import RESULTS_VERSION
from ..engine import kind_of
from ..params import (COMFORT_MAX_DT, RENAMED_KEYS, FullVehicle, Model, ParameterError, SpringStudy, check_enveloping,
                      CONTROL_KEYS, check_time_step, tyre_radius_of)
from ..physics.orifice import DampingGeometry

from .grid import STORED_SECTIONS, GridPoints, Point  # noqa: F401 (re-exported, as the names below)
from .plan import (MANY_PARTS, MAX_PART_ROWS, PART_STEPS, POINTS_PER_CHUNK, SEEDS_PER_CHUNK, Chunk,  # noqa: F401
                   ChunkPlan, points_per_chunk, seeds_per_chunk)
from .schema import (FIELD_TYPES, NOT_SWEEPABLE, VEHICLE_CLASSES, PARAMETER_INFO, REYNOLDS_CHECK_SPEEDS, SECTIONS,  # noqa: F401
                     TOP_LEVEL, SweepError, _check_model_value, _check_type, _did_you_mean, _parse_geometry,
                     _parse_spring, _plausibility_warnings, _toml_value, _with_geometry, axle_columns, parse_value)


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
        vehicle = self.points._vehicle
        return vehicle.from_keys(keys).axles[0] if vehicle is not None else Model(**keys)

    @property
    def n_axles(self) -> int | None:
        """Axles of a vehicle (the same at every point), None for the quarter car."""
        model = self.points[0].model
        return kind_of(model).n_axles(model)

    @property
    def wheels(self) -> int | tuple[str, ...] | None:
        """What the metric columns follow from (:meth:`hpsweep.kinds.VehicleKind.wheels`)."""
        model = self.points[0].model
        return kind_of(model).wheels(model)

    @property
    def metric_columns(self) -> tuple[str, ...]:
        """The metric columns of the rows (:meth:`hpsweep.kinds.VehicleKind.columns`; the same at every point)."""
        model = self.points[0].model
        return kind_of(model).columns(model)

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
                lines.append(f"{k} = {_toml_value(value)}")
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


SETTABLE_SECTIONS = ("model", "road", "run", "design")
"""The tables a ``--set SECTION.KEY=VALUE`` may change (``design``: a design file's own keys, e.g. ``budget``)."""


def apply_settings(data: dict, settings, file: str) -> dict:
    """``data`` (a parsed sweep or design file) with the command line's ``--set SECTION.KEY=VALUE`` settings applied,
    in order: each sets ``[SECTION] KEY`` and takes the key out of ``[grid]`` (a swept key becomes that one value) and
    out of ``[design.space]`` (a designed one becomes fixed). ``VALUE`` is read as a TOML value where it is one (``45``,
    ``true``, ``[5, 7]``, ``"7 MPa"``) and as a string otherwise (``7 MPa``, ``thermal``), so units work as in the file.
    A malformed setting is a :class:`SweepError` naming it; the keys themselves are then validated as the file's are.
    """
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for setting in settings or ():
        key, sep, text = str(setting).partition("=")
        key, text = key.strip(), text.strip()
        section, dot, name = key.partition(".")
        if not sep or not dot or not name or not text:
            raise SweepError(f"{file}: --set {setting!r}: must be SECTION.KEY=VALUE, e.g. --set road.speed=\"50 km/h\" "
                             "or --set model.charge_pressure=5e6")
        if section not in SETTABLE_SECTIONS:
            raise SweepError(f"{file}: --set {setting!r}: unknown section {section!r}{_did_you_mean(section, SETTABLE_SECTIONS)}; "
                             f"allowed: {', '.join(SETTABLE_SECTIONS)}")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text  # a bare quantity or word: "7 MPa", thermal
        table = data.get(section)
        if table is not None and not isinstance(table, dict):
            raise SweepError(f"{file}: --set {setting!r}: {section} is not a table in the file")
        table = dict(table or {})
        if section == "design" and "." in name:
            raise SweepError(f"{file}: --set {setting!r}: only design's own keys (budget, seed, ...) can be set; "
                             "[design.space] and the objectives are the file's")
        table[name] = value
        data[section] = table
        if isinstance(data.get("grid"), dict):
            data["grid"] = {k: v for k, v in data["grid"].items() if k != key}
            if not data["grid"]:
                del data["grid"]
        design = data.get("design")
        if section != "design" and isinstance(design, dict) and isinstance(design.get("space"), dict):
            data["design"] = {**design, "space": {k: v for k, v in design["space"].items() if k != key}}
    return data


def read_tables(path: str | Path, settings=(), error: type[SweepError] = SweepError) -> dict:
    """The tables of a design or calibration file (TOML) with the command line's ``settings`` applied
    (:func:`apply_settings`); an unreadable file, bad TOML or a bad setting is an ``error`` naming the file."""
    file = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as e:
        raise error(f"{file}: not valid TOML ({e})") from None
    except OSError as e:
        raise error(f"{file}: cannot be read ({e.strerror or e})") from None
    try:
        return apply_settings(data, settings, file)
    except SweepError as e:
        raise error(str(e)) from None


def load_sweep(path: str | Path, *, seeds: int | None = None, duration: float | None = None,
               dt: float | None = None, warmup: float | None = None, settings=()) -> Sweep:
    """Read and fully validate a sweep file; CLI overrides replace ``[run]`` keys, and ``settings`` (``--set
    SECTION.KEY=VALUE``, :func:`apply_settings`) any key."""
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
    return sweep_from_dict(apply_settings(data, settings, file), file, seeds=seeds, duration=duration, dt=dt,
                           warmup=warmup)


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
    vehicle_class = VEHICLE_CLASSES.get(vehicle) if isinstance(vehicle, str) else None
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
                resolved[key] = _check_model_value(file, f"model.{key}", key, value, types[key], vehicle)
            else:
                resolved[key] = _check_type(file, f"{section}.{key}", value, types[key])
        sections[section] = resolved
    if "vehicle" in sections["model"] and vehicle not in ("quarter_car", *VEHICLE_CLASSES):
        raise SweepError(f"{file}: model.vehicle = {vehicle!r}: must be 'quarter_car', 'pitch_plane' or 'full'")
    if vehicle == "quarter_car":
        sections["model"].pop("vehicle", None)  # the default: the quarter car's sweep hash stays what it was
    if vehicle_class is not None and sections["run"].get("precision", "float64") != "float64":
        raise SweepError(f"{file}: run.precision = {sections['run']['precision']!r}: the "
                         f"{'pitch-plane' if vehicle == 'pitch_plane' else 'whole'} vehicle (model.vehicle = "
                         f"{vehicle!r}) integrates in float64 only; leave run.precision out")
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
            (_check_model_value(file, f"grid.{key}[0]", name_, values[0], kind, vehicle) if section == "model"
             else _check_type(file, f"grid.{key}[0]", values[0], kind))
            grid[key] = [float(v) for v in values]
        elif section == "model":
            grid[key] = [_check_model_value(file, f"grid.{key}[{i}]", name_, v, FIELD_TYPES[section][name_],
                                            vehicle)
                         for i, v in enumerate(values)]
        else:
            grid[key] = [_check_type(file, f"grid.{key}[{i}]", v, FIELD_TYPES[section][name_]) for i, v in enumerate(values)]
        if key == "road.profile":
            grid[key] = [_resolve_profile(base_dir, v) for v in grid[key]]
        if len(set(grid[key])) != len(grid[key]):  # as numbers: 0.0 == -0.0, 1 == 1.0
            raise SweepError(f"{file}: grid.{key} = {values!r}: values must be distinct")

    seat = "seat_mass" in sections["model"] or "model.seat_mass" in grid
    if seat and (sections["run"].get("precision", "float64") != "float64" or "run.precision" in grid):
        raise SweepError(f"{file}: run.precision = {sections['run'].get('precision')!r}: a suspended seat "
                         "(model.seat_mass) integrates in float64 only; leave run.precision out")
    points = GridPoints(grid, sections, geometry, vehicle_class)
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
    if points._vehicle is not None:
        axles = points.section("model", 0).n_axles
        for m in models:
            n_axles = points.section("model", m).n_axles
            if n_axles != axles:
                raise SweepError(f"{file}: model.axle_positions: every grid point must have the same number of axles "
                                 f"(point 0 has {axles}, point {points.first_index({'model': m})} has {n_axles}): the "
                                 "metric columns depend on it")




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
    from ..road_input import check_tracks, profile_needed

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
        try:
            check_tracks(profile, isinstance(model, FullVehicle))
        except ParameterError as e:
            where = f" [at grid point {p.index}]" if p.values else ""
            raise SweepError(f"{file}: {e}{where}") from None
        span = kind_of(model).wheelbase(model)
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
