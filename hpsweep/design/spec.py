"""Design files (docs/model.md §8): the ``[design]`` table, its space, objectives and constraints, validated."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from ..limit import Criterion, CriterionError
from ..metrics import METRICS, metric_of
from ..sweep.spec import NOT_SWEEPABLE, PARAMETER_INFO, SweepError, parse_value, read_tables, sweep_from_dict

METHODS = ("nsga2", "sobol", "morris", "lhs")
DESIGN_KEYS = ("method", "objectives", "constraints", "budget", "population", "seed", "confirm_seeds", "speeds",
               "space")
POOLED = tuple(m.name for m in METRICS)  # the pooled metrics every evaluation reports
OWN = ("_design.json", "_lock", "_batches", "_report", "_quarantine", "evaluations.parquet", "front.parquet",
       "indices.parquet", "paper_settings.parquet")
MAX_BUDGET = 1_000_000  # evaluations of one design at most: its unit samples are held at once (lhs, sobol, morris)
BATCH = 64  # candidates per stored batch of a sampling method (nsga2 stores one generation per batch)


class DesignError(SweepError):
    """A bad design file; the message names the file and the key."""


def need_libraries() -> None:
    """pymoo, SALib and scipy are the optional extra ``hpsweep[design]``: say so when one is missing."""
    missing = [name for name, module in (("pymoo", "pymoo"), ("SALib", "SALib"), ("scipy", "scipy.stats"))
               if not _importable(module)]
    if missing:
        raise DesignError(f"hpsweep design needs {', '.join(missing)}: pip install 'hpsweep[design]'")


def _importable(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


BOUND_MARGIN = 0.02  # a value within 2 % of its range of a bound is "at" it (docs/model.md §8)


@dataclass(frozen=True)
class Parameter:
    """One dimension of ``[design.space]``: ``key`` (``"model.charge_pressure"``) between ``low`` and ``high``
    [SI], sampled uniformly, or uniformly in its logarithm (``log``)."""

    key: str
    low: float
    high: float
    log: bool = False

    @property
    def column(self) -> str:
        return self.key.split(".", 1)[1]

    def value(self, u: float) -> float:
        """The parameter at ``u`` in [0, 1] of its range."""
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def bound_of(self, value: float, margin: float = BOUND_MARGIN) -> str:
        """``"low"`` or ``"high"`` when ``value`` lies within ``margin`` of the range (in the sampled scale) of that
        bound, else ``""``: a candidate there may want a value beyond the space."""
        u = self.unit_of(value)
        return "low" if u <= margin else ("high" if u >= 1.0 - margin else "")

    def unit_of(self, value: float) -> float:
        """The inverse of :meth:`value`."""
        if self.log:
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class Objective:
    """A pooled metric to minimise (``sense = 1``) or maximise (``-1``), or a ride-limiting speed."""

    text: str
    metric: str  # the pooled metric's column, or "limit_speed"
    sense: int
    criterion: Criterion | None = None

    @property
    def column(self) -> str:
        return "limit_speed" if self.criterion is not None else self.metric


@dataclass(frozen=True)
class Constraint:
    """``metric <= bound`` or ``metric >= bound`` on a pooled value (SI)."""

    text: str
    metric: str
    op: str
    bound: float

    def violation(self, value: float) -> float:
        """pymoo's inequality form ``g <= 0`` (NaN, a point whose trajectories all failed, violates)."""
        if not math.isfinite(value):
            return math.inf
        return value - self.bound if self.op == "<=" else self.bound - value


@dataclass(frozen=True)
class Design:
    file: str
    name: str
    title: str
    base: dict  # the sweep tables ([model], [road], [run]) as parsed
    space: tuple[Parameter, ...]
    method: str
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    budget: int
    population: int
    seed: int
    confirm_seeds: int
    speeds: tuple[float, float]

    @functools.cached_property
    def sweep(self):
        """The base tables as a validated sweep (one point: the design's fixed parameters)."""
        return sweep_from_dict(self.base, self.file)

    @functools.cached_property
    def hash(self) -> str:
        blob = json.dumps({"base": self.sweep.hash, "space": [dataclasses.astuple(p) for p in self.space],
                           "method": self.method, "objectives": [o.text for o in self.objectives],
                           "constraints": [c.text for c in self.constraints], "budget": self.budget,
                           "population": self.population, "seed": self.seed, "confirm_seeds": self.confirm_seeds,
                           "speeds": self.speeds}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def columns(self) -> list[str]:
        return [p.column for p in self.space]


# --- the design file --------------------------------------------------------------------------------------------
def load_design(path: str | Path, settings=()) -> Design:
    """Read and validate a design file (docs/model.md §8): every bad input is a :class:`DesignError` naming the
    file and the key, before any run. ``settings``: the command line's ``--set SECTION.KEY=VALUE``
    (:func:`hpsweep.sweep.spec.apply_settings`; ``design.budget=80``, ``run.seeds=16``)."""
    return design_from_dict(read_tables(path, settings, DesignError), str(path))


def design_from_dict(data: dict, file: str = "<design>") -> Design:
    data = dict(data)
    if "grid" in data:
        raise DesignError(f"{file}: [grid] is not allowed in a design file: the design chooses the points "
                          "([design.space] gives their range)")
    table = data.pop("design", None)
    if not isinstance(table, dict):
        raise DesignError(f"{file}: no [design] table; a design file is a sweep file plus [design] (docs/model.md §8)")
    for key in table:
        if key not in DESIGN_KEYS:
            close = [k for k in DESIGN_KEYS if k.startswith(key[:3])]
            raise DesignError(f"{file}: unknown key design.{key}" + (f" (did you mean {close[0]!r}?)" if close else "")
                              + f"; allowed: {', '.join(DESIGN_KEYS)}")
    method = table.get("method", "nsga2")
    if method not in METHODS:
        raise DesignError(f"{file}: design.method = {method!r}: must be one of {', '.join(METHODS)}")
    space = _parse_space(file, data, table.get("space"))
    data = _with_values(data, {p.key: p.low for p in space})  # the base point: every designed key at its low bound
    base = sweep_from_dict(data, file)  # [model], [road], [run] as any sweep file
    objectives = _parse_objectives(file, table.get("objectives", []), method)
    constraints = _parse_constraints(file, table.get("constraints", []), method)
    ints = {}
    for key, default in (("budget", None), ("population", 40), ("seed", 0),
                         ("confirm_seeds", 2 * base.seeds)):
        value = table.get(key, default)
        if value is None:
            raise DesignError(f"{file}: design.{key} is required: the number of evaluations of the model")
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= (0 if key == "seed" else 1)):
            raise DesignError(f"{file}: design.{key} = {value!r}: must be an integer >= {0 if key == 'seed' else 1}")
        ints[key] = value
    if ints["budget"] > MAX_BUDGET:
        raise DesignError(f"{file}: design.budget = {ints['budget']}: at most {MAX_BUDGET:,} evaluations (each is a "
                          f"batch of {base.seeds} trajectories; the samples are made before the first runs)")
    if ints["population"] > MAX_BUDGET:
        raise DesignError(f"{file}: design.population = {ints['population']}: at most {MAX_BUDGET:,}")
    if method in ("nsga2", "lhs") and ints["budget"] < ints["population"]:
        raise DesignError(f"{file}: design.budget = {ints['budget']}: smaller than one population "
                          f"(design.population = {ints['population']})")
    if method == "nsga2" and ints["population"] < 4:
        raise DesignError(f"{file}: design.population = {ints['population']}: NSGA-II needs at least 4")
    d = len(space)
    if method == "sobol" and ints["budget"] < 2 * (d + 2):
        raise DesignError(f"{file}: design.budget = {ints['budget']}: Sobol indices of {d} parameters need at least "
                          f"{2 * (d + 2)} evaluations (N (D + 2) with N >= 2)")
    if method == "morris" and ints["budget"] < 2 * (d + 1):
        raise DesignError(f"{file}: design.budget = {ints['budget']}: Morris screening of {d} parameters needs at "
                          f"least {2 * (d + 1)} evaluations (two trajectories of D + 1)")
    speeds = table.get("speeds", [1.0, 40.0])
    if not (isinstance(speeds, list) and len(speeds) == 2):
        raise DesignError(f"{file}: design.speeds = {speeds!r}: must be [LOW, HIGH] [m/s]")
    speeds = tuple(_speed(file, v) for v in speeds)
    if not 0 < speeds[0] < speeds[1]:
        raise DesignError(f"{file}: design.speeds = {list(speeds)!r}: must satisfy 0 < LOW < HIGH [m/s]")
    name = data.get("name", Path(file).stem)
    return Design(file, name, data.get("title", name), data, space, method, objectives, constraints, ints["budget"],
                  ints["population"], ints["seed"], ints["confirm_seeds"], speeds)


def _speed(file: str, value) -> float:
    if isinstance(value, str):
        from ..units import UnitError, to_si

        try:
            return to_si(value, "m/s")
        except UnitError as e:
            raise DesignError(f"{file}: design.speeds: {value!r} {e}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(f"{file}: design.speeds: {value!r} must be a speed [m/s]")
    return float(value)


def _parse_space(file: str, data: dict, space) -> tuple[Parameter, ...]:
    if not isinstance(space, dict) or not space:
        raise DesignError(f"{file}: [design.space] is required: \"section.key\" = [low, high] for each parameter")
    params = []
    for key, value in space.items():
        section, _, name = key.partition(".")
        if section not in ("model", "road") or name not in PARAMETER_INFO.get(section, {}):
            raise DesignError(f"{file}: design.space key {key!r} names no parameter; keys are \"model.KEY\" or "
                              "\"road.KEY\" of a number")
        if PARAMETER_INFO[section][name]["type"] not in ("float", "float | None") or key in NOT_SWEEPABLE:
            raise DesignError(f"{file}: design.space key {key!r}: only numeric model and road keys can be designed")
        if name in (data.get(section) or {}):
            raise DesignError(f"{file}: {key} = {data[section][name]!r} is given in [{section}] and in "
                              "[design.space]; give it in one place only")
        log = False
        if isinstance(value, dict):
            unknown = set(value) - {"low", "high", "log"}
            if unknown or "low" not in value or "high" not in value:
                raise DesignError(f"{file}: design.space.{key} = {value!r}: must be [low, high] or "
                                  "{low = ..., high = ..., log = true}")
            log = value.get("log", False)
            if not isinstance(log, bool):
                raise DesignError(f"{file}: design.space.{key}.log = {log!r}: must be true or false")
            bounds = [value["low"], value["high"]]
        elif isinstance(value, list) and len(value) == 2:
            bounds = value
        else:
            raise DesignError(f"{file}: design.space.{key} = {value!r}: must be [low, high] or "
                              "{low = ..., high = ..., log = true}")
        low, high = (parse_value(file, f"design.space.{key}", v, "float") for v in bounds)
        if not low < high:
            raise DesignError(f"{file}: design.space.{key} = [{low!r}, {high!r}]: low must be below high")
        if log and low <= 0:
            raise DesignError(f"{file}: design.space.{key}: log = true needs low > 0 (low = {low!r})")
        params.append(Parameter(key, low, high, log))
    for p in params:  # both bounds must be allowed values of the key (the other keys at their low bound)
        others = _with_values(data, {q.key: q.low for q in params if q is not p})
        try:
            sweep_from_dict({**others, "grid": {p.key: [p.low, p.high]}}, file)
        except SweepError as e:
            message = str(e).removeprefix(f"{file}: ")
            culprit = next((q for q in params if q is not p and message.startswith(f"{q.key} = ")), p)
            raise DesignError(f"{file}: design.space.{culprit.key} = [{culprit.low!r}, {culprit.high!r}]: a bound is "
                              f"not allowed: {message}") from None
    return tuple(params)


def _with_values(data: dict, values: dict) -> dict:
    """The sweep tables ``data`` with ``{"section.key": value}`` set (a copy)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for key, value in values.items():
        section, name = key.split(".", 1)
        out[section] = {**out.get(section, {}), name: value}
    return out


_LIMIT = re.compile(r"^(-?)limit_speed\((.+)\)$")


def _parse_objectives(file: str, objectives, method: str) -> tuple[Objective, ...]:
    if not isinstance(objectives, list) or not all(isinstance(o, str) for o in objectives):
        raise DesignError(f"{file}: design.objectives = {objectives!r}: must be a list of metric names")
    if method in ("nsga2", "lhs") and not objectives:
        raise DesignError(f"{file}: design.objectives: {method} needs at least one objective (a pooled metric such as "
                          "\"ba_rms\", \"-name\" to maximise, or \"limit_speed(absorbed-power=6)\")")
    out = []
    for text in objectives:
        limit = _LIMIT.match(text.strip())
        if limit:
            try:
                criterion = Criterion.parse(limit.group(2))
            except CriterionError as e:
                raise DesignError(f"{file}: design.objectives: {text!r}: {e}") from None
            if any(o.criterion is not None for o in out):
                raise DesignError(f"{file}: design.objectives: {text!r}: one limit_speed objective at most")
            out.append(Objective(text, "limit_speed", -1 if limit.group(1) else 1, criterion))
            continue
        sense, name = (-1, text[1:]) if text.startswith("-") else (1, text)
        if metric_of(name.strip()) is None:
            raise DesignError(f"{file}: design.objectives: {text!r} names no metric; pooled metrics: "
                              f"{', '.join(POOLED)}, or limit_speed(CRITERION)")
        out.append(Objective(text, name.strip(), sense))
    return tuple(out)


_CONSTRAINT = re.compile(r"^\s*(\w+)\s*(<=|>=)\s*(\S.*?)\s*$")


def _parse_constraints(file: str, constraints, method: str) -> tuple[Constraint, ...]:
    if not isinstance(constraints, list) or not all(isinstance(c, str) for c in constraints):
        raise DesignError(f"{file}: design.constraints = {constraints!r}: must be a list like [\"sws_peak <= 0.15\"]")
    if constraints and method not in ("nsga2", "lhs"):
        raise DesignError(f"{file}: design.constraints: the {method} method takes none (constraints are for nsga2 "
                          "and lhs)")
    out = []
    for text in constraints:
        m = _CONSTRAINT.match(text)
        if not m or metric_of(m.group(1)) is None:
            raise DesignError(f"{file}: design.constraints: {text!r}: must be \"METRIC <= VALUE\" or \"METRIC >= "
                              f"VALUE\" with a pooled metric ({', '.join(POOLED)})")
        try:
            bound = float(m.group(3))
        except ValueError:
            from ..units import UnitError, to_si

            try:
                bound = to_si(m.group(3), metric_of(m.group(1)).unit)
            except UnitError as e:
                raise DesignError(f"{file}: design.constraints: {text!r}: {e}") from None
        out.append(Constraint(text, m.group(1), m.group(2), bound))
    return tuple(out)
