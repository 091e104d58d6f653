"""The design loop (docs/model.md §8): Pareto fronts, sensitivity and the best setting, on common random numbers.

A design file is a sweep file without ``[grid]`` plus ``[design]``. Every candidate is run on the same seeds
(common random numbers), so the optimiser compares paired differences, not noise; each generation (or sample
block) is one batch of the sweep engine's chunks, on local workers. The libraries do the searching: NSGA-II from
pymoo (ask and tell), Sobol (Saltelli sampling, Jansen estimators with bootstrap CIs) and Morris from SALib, Latin
hypercubes from ``scipy.stats.qmc``. What was evaluated is kept batch by batch, so an interrupted design resumes and
gives the same result as an uninterrupted one; the non-dominated set is confirmed on fresh seeds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import json
import math
import os
import re
import shutil
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .limit import Criterion, CriterionError, limit_speeds
from .metrics import METRICS, metric_of
from .stats import Z95, GroupSummary
from .sweep.executors import Task, resolve_workers, run_local
from .sweep.store import atomic_write
from .sweep.spec import NOT_SWEEPABLE, PARAMETER_INFO, SweepError, parse_value, sweep_from_dict
from .twin import twin_of

METHODS = ("nsga2", "sobol", "morris", "lhs")
DESIGN_KEYS = ("method", "objectives", "constraints", "budget", "population", "seed", "confirm_seeds", "speeds",
               "space")
POOLED = tuple(m.name for m in METRICS)  # the pooled metrics every evaluation reports
OWN = ("_design.json", "_lock", "_batches", "_report", "evaluations.parquet", "front.parquet", "indices.parquet",
       "paper_settings.parquet")
BATCH = 64  # candidates per stored batch of a sampling method (nsga2 stores one generation per batch)
CHUNK_POINTS, CHUNK_SEEDS = 8, 32  # a task: up to 8 candidates x 32 seeds (the sweep engine's chunk)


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
def load_design(path: str | Path) -> Design:
    """Read and validate a design file (docs/model.md §8): every bad input is a :class:`DesignError` naming the
    file and the key, before any run."""
    file = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as e:
        raise DesignError(f"{file}: not valid TOML ({e})") from None
    except OSError as e:
        raise DesignError(f"{file}: cannot be read ({e.strerror or e})") from None
    return design_from_dict(data, file)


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
        from .units import UnitError, to_si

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
            from .units import UnitError, to_si

            try:
                bound = to_si(m.group(3), metric_of(m.group(1)).unit)
            except UnitError as e:
                raise DesignError(f"{file}: design.constraints: {text!r}: {e}") from None
        out.append(Constraint(text, m.group(1), m.group(2), bound))
    return tuple(out)


# --- evaluating candidates --------------------------------------------------------------------------------------
class Evaluator:
    """Pooled metrics of candidates (rows of unit coordinates), each on the same seeds of one master seed."""

    def __init__(self, design: Design, workers: int | None = None, lock_fd: int | None = None,
                 on_compile: Callable[[], None] | None = None, executor: str = "local", scheduler: str | None = None):
        if executor not in ("local", "dask"):
            raise DesignError(f"--executor = {executor!r}: must be 'local' or 'dask'")
        self.design, self.workers, self.lock_fd, self.on_compile = design, resolve_workers(workers), lock_fd, on_compile
        self.executor, self.scheduler, self._session = executor, scheduler, None
        self._points: dict[tuple, object] = {}

    def _run(self, tasks):
        """The chunks' rows, on local workers or on a Dask cluster (one session for the whole design)."""
        if self.executor == "local":
            return run_local(tasks, self.workers, lock_fd=self.lock_fd, on_compile=self.on_compile)
        if self._session is None:
            from .sweep.dask_executor import DaskSession, check_dask

            check_dask()
            self._session = DaskSession(self.workers, self.scheduler)
        return self._session.run(tasks)

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None

    def point(self, values: dict):
        """The validated grid point of ``values`` (``{key: SI value}``) over the design's base tables."""
        frozen = tuple(sorted(values.items()))
        if frozen not in self._points:
            self._points[frozen] = sweep_from_dict(_with_values(self.design.base, values), self.design.file).points[0]
        return self._points[frozen]

    def values(self, unit_rows: np.ndarray) -> list[dict]:
        return [{p.key: p.value(float(u)) for p, u in zip(self.design.space, row)} for row in unit_rows]

    def __call__(self, unit_rows: np.ndarray, seed: int, seeds: int) -> list[dict]:
        """Summary rows (:class:`hpsweep.stats.GroupSummary`) of each candidate over seeds ``0 .. seeds-1`` of master
        seed ``seed``; with a ``limit_speed`` objective, its search's ``limit_speed`` and ``limit_speed_ci`` too."""
        values = self.values(unit_rows)
        points = [self.point(v) for v in values]
        runs = [dataclasses.replace(p.run, seed=seed, seeds=seeds) for p in points]
        # The linear twin (docs/model.md §1.6): BA, SWS, DTD, W_k, absorbed power (and pitch) as control variates.
        twins = [twin_of(p.model, p.road, r) for p, r in zip(points, runs)]
        columns = tuple(self.design.columns)
        tasks = []
        for start in range(0, len(points), CHUNK_POINTS):
            idx = tuple(range(start, min(start + CHUNK_POINTS, len(points))))
            groups: dict = {}
            for i in idx:  # a task holds candidates of one run
                groups.setdefault(runs[i], []).append(i)
            for run, members in groups.items():
                for first in range(0, seeds, CHUNK_SEEDS):
                    tasks.append(Task(f"c{members[0]:05d}-{first:07d}", tuple(members),
                                      tuple({p.column: values[i][p.key] for p in self.design.space} for i in members),
                                      tuple(points[i].model for i in members), tuple(points[i].road for i in members),
                                      run, first, min(first + CHUNK_SEEDS, seeds), columns,
                                      tuple(sorted((self.design.sweep.profiles or {}).items()))))
        collected: dict[int, list[dict]] = {i: [] for i in range(len(points))}
        for _, rows in self._run(tasks):  # in the order the workers finish
            point = rows["point"]
            for i in np.unique(point):
                mask = point == i
                collected[int(i)].append({k: v[mask] for k, v in rows.items()})
        out = []
        for i in range(len(points)):
            twin = twins[i]
            summary = GroupSummary(True, None if twin is None else twin.mean_squares)
            for part in sorted(collected[i], key=lambda part: int(part["seed"][0])):  # in seed order, whoever finished
                summary.add(part)  # first: the same bits on any number of workers
            out.append(summary.row())
        limits = [o for o in self.design.objectives if o.criterion is not None]
        for objective in limits[:1]:
            configurations = [(points[i].model, points[i].road, runs[i]) for i in range(len(points))]
            results = limit_speeds(configurations, objective.criterion, *self.design.speeds, workers=self.workers)
            for row, result in zip(out, results):
                low, high = self.design.speeds
                # A candidate that fails the criterion at the lowest speed gets that bound, and is marked.
                row["limit_speed"] = {"found": result.speed, "below": low, "above": high}[result.status]
                row["limit_speed_ci"] = result.half_width if result.status == "found" else float("nan")
                row["limit_status"] = result.status
        return out


def objective_values(design: Design, rows: list[dict]) -> np.ndarray:
    """``F`` of pymoo (minimised): each objective's pooled value times its sense; NaN (all trajectories failed)
    counts as the worst."""
    F = np.array([[o.sense * row[o.column] for o in design.objectives] for row in rows], dtype=float)
    return np.where(np.isfinite(F), F, 1e300)


def constraint_values(design: Design, rows: list[dict]) -> np.ndarray:
    return np.array([[c.violation(row[c.metric]) for c in design.constraints] for row in rows], dtype=float)


# --- the store: one file per evaluated batch ----------------------------------------------------------------------
class DesignStore:
    """``DIR/_batches/batch-NNNN.json`` per evaluated batch (its unit rows and summary rows), written atomically; a
    resumed design reuses a batch whose rows are the ones the method asks for again."""

    def __init__(self, directory: Path, design: Design):
        self.dir, self.design = Path(directory), design

    @contextlib.contextmanager
    def opened(self, force: bool = False):
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "_design.json"
        others = [p for p in self.dir.iterdir() if p.name not in OWN and not p.name.startswith(".")]
        if others and not manifest.exists() and not force:
            raise DesignError(f"{self.dir}: --out holds files hpsweep did not write ({others[0].name}, ...); choose an "
                              "empty or new folder, or --force to write beside them")
        fd = os.open(self.dir / "_lock", os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise DesignError(f"{self.dir}: another hpsweep design is writing this folder") from None
            held = json.loads(manifest.read_text()).get("design_hash") if manifest.exists() else None
            if held is not None and held != self.design.hash:
                if not force:
                    raise DesignError(f"{self.dir}: holds another design (hash {held}; this one is "
                                      f"{self.design.hash}); use --force to replace it or --out for another folder")
            if force or held != self.design.hash:
                for name in OWN[2:]:
                    target = self.dir / name
                    if target.is_dir():
                        shutil.rmtree(target)
                    elif target.exists():
                        target.unlink()
                atomic_write(manifest, json.dumps({"format": "hpsweep-design/1", "design_hash": self.design.hash,
                                                    "name": self.design.name, "file": self.design.file}).encode())
            (self.dir / "_batches").mkdir(exist_ok=True)
            self.lock_fd = fd
            yield self
        finally:
            self.lock_fd = None
            os.close(fd)

    def batch(self, index: int, unit_rows: np.ndarray, evaluate: Callable[[], list[dict]]) -> tuple[list[dict], bool]:
        """The summary rows of batch ``index``: stored ones if their rows are ``unit_rows`` exactly, else
        ``evaluate()``'s, stored. Returns the rows and whether they were computed now."""
        path = self.dir / "_batches" / f"batch-{index:04d}.json"
        if path.exists():
            with contextlib.suppress(ValueError, KeyError, OSError):
                stored = json.loads(path.read_text())
                if stored["design_hash"] == self.design.hash and np.array_equal(np.array(stored["unit_rows"]), unit_rows):
                    return [{k: (float("nan") if v is None else v) for k, v in row.items()} for row in stored["rows"]], False
        rows = evaluate()
        blob = {"design_hash": self.design.hash, "unit_rows": unit_rows.tolist(),
                "rows": [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
                         for row in rows]}
        atomic_write(path, json.dumps(blob).encode())  # floats round-trip exactly through JSON's repr
        return rows, True


# --- the methods --------------------------------------------------------------------------------------------------
@dataclass
class DesignResult:
    evaluations: object  # DataFrame: one row per evaluated candidate
    front: object | None  # DataFrame: the confirmed non-dominated set (nsga2, lhs)
    indices: object | None  # DataFrame: Sobol or Morris indices (sobol, morris)


def run_design(design: Design, out: str | Path | None = None, *, workers: int | None = None, force: bool = False,
               executor: str = "local", scheduler: str | None = None,
               on_batch: Callable[[int, int, bool], None] | None = None,
               on_compile: Callable[[], None] | None = None) -> DesignResult:
    """Run ``design`` into ``out`` (default ``results/<name>``): evaluations, the confirmed front or the indices,
    written as Parquet; resumable. Candidates run on local workers or a Dask cluster (``executor``, ``scheduler``:
    as ``hpsweep grid``), with the same results. ``on_batch(done, total, computed)`` reports progress."""
    need_libraries()
    out = Path(out) if out is not None else Path("results") / design.name
    workers = resolve_workers(workers)
    store = DesignStore(out, design)
    with store.opened(force=force), contextlib.closing(
            Evaluator(design, workers, lock_fd=store.lock_fd, on_compile=on_compile, executor=executor,
                      scheduler=scheduler)) as evaluator:
        seed, seeds = design.sweep.seed, design.sweep.seeds
        method = {"nsga2": _nsga2, "lhs": _lhs, "sobol": _sampled, "morris": _sampled}[design.method]
        batches, extra = method(design, store, lambda rows: evaluator(rows, seed, seeds), on_batch)
        evaluations = _evaluations_frame(design, batches)
        front = indices = None
        if design.method in ("nsga2", "lhs"):
            front = _confirm(design, evaluations, evaluator, seed, on_batch, store)
            references = _paper_settings(design, evaluator, seed, store)
            if references is not None:
                _write_parquet(out / "paper_settings.parquet", references)
        else:
            indices = extra(evaluations)
        _write_parquet(out / "evaluations.parquet", evaluations)
        if front is not None:
            _write_parquet(out / "front.parquet", front)
        if indices is not None:
            _write_parquet(out / "indices.parquet", indices)
    return DesignResult(evaluations, front, indices)


def _write_parquet(path: Path, frame) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def _nsga2(design: Design, store: DesignStore, evaluate, on_batch):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator as PymooEvaluator
    from pymoo.core.problem import Problem
    from pymoo.core.termination import NoTermination
    from pymoo.problems.static import StaticProblem

    d = len(design.space)
    problem = Problem(n_var=d, n_obj=len(design.objectives), n_ieq_constr=len(design.constraints), xl=0.0, xu=1.0)
    algorithm = NSGA2(pop_size=design.population)
    algorithm.setup(problem, termination=NoTermination(), seed=design.seed, verbose=False)
    batches = []
    generations = design.budget // design.population
    for g in range(generations):
        population = algorithm.ask()
        unit_rows = np.asarray(population.get("X"), dtype=float)
        rows, computed = store.batch(g, unit_rows, lambda: evaluate(unit_rows))
        batches.append((g, unit_rows, rows))
        F = objective_values(design, rows)
        kwargs = {"F": F}
        if design.constraints:
            kwargs["G"] = np.where(np.isfinite(constraint_values(design, rows)), constraint_values(design, rows), 1e300)
        PymooEvaluator().eval(StaticProblem(problem, **kwargs), population)
        algorithm.tell(infills=population)
        if on_batch:
            on_batch((g + 1) * design.population, generations * design.population, computed)
    return batches, None


def _lhs(design: Design, store: DesignStore, evaluate, on_batch):
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=len(design.space), seed=design.seed).random(design.budget)
    return _in_batches(design, store, unit, evaluate, on_batch, design.population), None


def _in_batches(design, store, unit, evaluate, on_batch, size):
    batches = []
    for b, start in enumerate(range(0, len(unit), size)):
        rows_u = unit[start:start + size]
        rows, computed = store.batch(b, rows_u, lambda: evaluate(rows_u))
        batches.append((b, rows_u, rows))
        if on_batch:
            on_batch(min(start + size, len(unit)), len(unit), computed)
    return batches


def _salib_problem(design: Design) -> dict:
    # The unit cube (log parameters: their logarithm's range): the indices are of the parameters as sampled.
    return {"num_vars": len(design.space), "names": [p.key for p in design.space], "bounds": [[0.0, 1.0]] * len(design.space)}


def _sampled(design: Design, store: DesignStore, evaluate, on_batch):
    """Sobol (Saltelli's sampling, N (D + 2) evaluations, N a power of two) or Morris (r trajectories of D + 1)."""
    problem = _salib_problem(design)
    d = len(design.space)
    if design.method == "sobol":
        from SALib.sample import sobol as sample

        n = 2 ** int(math.floor(math.log2(design.budget // (d + 2))))
        unit = sample.sample(problem, n, calc_second_order=False, scramble=True, seed=design.seed)
    else:
        from SALib.sample import morris as sample

        unit = sample.sample(problem, design.budget // (d + 1), num_levels=4, seed=design.seed)
    batches = _in_batches(design, store, np.asarray(unit, dtype=float), evaluate, on_batch, BATCH)

    def indices(evaluations):
        import pandas as pd

        X = np.vstack([u for _, u, _ in batches])
        rows = []
        for metric in POOLED:
            if metric.startswith("twin_"):
                continue  # the linear twin's columns are controls of the estimates (docs/model.md §1.6), not ride metrics
            y = evaluations[metric].to_numpy(float)
            if not np.isfinite(y).all() or np.ptp(y) == 0:
                continue  # a metric that does not vary (or failed somewhere) has no indices
            if design.method == "sobol":
                from SALib.analyze import sobol as analyze

                s = analyze.analyze(problem, y, calc_second_order=False, num_resamples=200, seed=design.seed)
                for i, p in enumerate(design.space):
                    rows.append({"metric": metric, "parameter": p.key, "S1": float(s["S1"][i]),
                                 "S1_conf": float(s["S1_conf"][i]), "ST": float(s["ST"][i]),
                                 "ST_conf": float(s["ST_conf"][i])})
            else:
                from SALib.analyze import morris as analyze

                s = analyze.analyze(problem, X, y, num_resamples=200, num_levels=4, seed=design.seed)
                for i, p in enumerate(design.space):
                    rows.append({"metric": metric, "parameter": p.key, "mu_star": float(s["mu_star"][i]),
                                 "mu_star_conf": float(s["mu_star_conf"][i]), "sigma": float(s["sigma"][i])})
        return pd.DataFrame(rows)

    return batches, indices


# The paper's settings (Tables 1-2): charge pressure [Pa] and damping scale (both coefficients).
PAPER_SETTINGS = (("7 MPa, x1", 7e6, 1.0), ("5 MPa, x1", 5e6, 1.0), ("3 MPa, x1", 3e6, 1.0), ("7 MPa, x2", 7e6, 2.0),
                  ("7 MPa, x4", 7e6, 4.0), ("7 MPa, x6", 7e6, 6.0))


def _paper_settings(design: Design, evaluator: Evaluator, seed: int, store: DesignStore):
    """The paper's settings that lie in the design space, on the confirmation seeds (None if none does): where
    Tables 1-2 sit against the front. A damping scale is both coefficient scales where the space has those."""
    import pandas as pd

    space = {p.column: p for p in design.space}
    if "charge_pressure" not in space:
        return None
    rows, labels = [], []
    for label, pressure, scale in PAPER_SETTINGS:
        values = {"charge_pressure": pressure}
        if "damping_scale" in space:
            values["damping_scale"] = scale
        elif "compression_scale" in space and "rebound_scale" in space:
            values.update(compression_scale=scale, rebound_scale=scale)
        elif scale != 1.0:
            continue
        if set(space) != set(values) or not all(space[k].low <= v <= space[k].high for k, v in values.items()):
            continue
        rows.append([space[p.column].unit_of(values[p.column]) for p in design.space])
        labels.append(label)
    if not rows:
        return None
    unit_rows = np.array(rows)
    results, _ = store.batch(9998, unit_rows, lambda: evaluator(unit_rows, seed + 1, design.confirm_seeds))
    records = []
    for label, u, row in zip(labels, unit_rows, results):
        rec = {"setting": label, **{p.column: p.value(float(x)) for p, x in zip(design.space, u)}}
        rec.update({k: v for k, v in _metric_fields(row, "_ci").items() if k not in ("ok", "n")})
        records.append(rec)
    return pd.DataFrame(records)


def _metric_fields(row: dict, spread: str) -> dict:
    """The pooled metrics of a summary row (and the limit speed, if searched) with their spread beside each:
    ``"_se"`` (standard error) for evaluations, ``"_ci"`` (95 % half-width) for confirmed settings."""
    divisor = Z95 if spread == "_se" else 1.0
    names = [*POOLED, *(("limit_speed",) if "limit_speed" in row else ())]
    fields = {}
    for name in names:
        fields[name] = row.get(name, float("nan"))
        fields[name + spread] = row.get(name + "_ci", float("nan")) / divisor
    if "limit_speed" in row:
        fields["limit_status"] = row["limit_status"]
    fields["ok"], fields["n"] = row["ok"], row["n"]
    return fields


def _evaluations_frame(design: Design, batches):
    import pandas as pd

    records = []
    for b, unit_rows, rows in batches:
        for u, row in zip(unit_rows, rows):
            rec = {p.column: p.value(float(x)) for p, x in zip(design.space, u)}
            rec.update(_metric_fields(row, "_se"))
            rec["generation"] = b
            rec["feasible"] = all(c.violation(row[c.metric]) <= 0 for c in design.constraints)
            records.append(rec)
    return pd.DataFrame(records)


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``F`` (minimised), by pymoo's sorting."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    return np.asarray(NonDominatedSorting().do(F, only_non_dominated_front=True), dtype=int)


def _confirm(design: Design, evaluations, evaluator: Evaluator, seed: int, on_batch, store: DesignStore):
    """The non-dominated set of the feasible evaluations, re-run on ``confirm_seeds`` fresh seeds (master seed + 1):
    the front reported is not biased by the search's choice of lucky candidates."""
    import pandas as pd

    feasible = evaluations[evaluations["feasible"]].drop_duplicates(subset=design.columns)
    if feasible.empty:
        return pd.DataFrame()
    F = np.column_stack([o.sense * feasible[o.column].to_numpy(float) for o in design.objectives])
    F = np.where(np.isfinite(F), F, 1e300)
    chosen = feasible.iloc[non_dominated(F)].sort_values([design.objectives[0].column]).reset_index(drop=True)
    unit_rows = np.array([[p.unit_of(float(r[p.column])) for p in design.space] for _, r in chosen.iterrows()])
    rows, _ = store.batch(9999, unit_rows, lambda: evaluator(unit_rows, seed + 1, design.confirm_seeds))
    records = []
    for (_, searched), row in zip(chosen.iterrows(), rows):
        rec = {p.column: float(searched[p.column]) for p in design.space}
        rec.update(_metric_fields(row, "_ci"))
        for o in design.objectives:  # how far confirmation moved each objective from its search value
            rec[o.column + "_search"] = float(searched[o.column])
        rec["feasible"] = all(c.violation(row[c.metric]) <= 0 for c in design.constraints)
        records.append(rec)
    if on_batch:
        on_batch(len(records), len(records), True)
    return pd.DataFrame(records)
