"""A sweep's grid points, made on demand from the grid's values (each distinct section validated once)."""

from __future__ import annotations

import math
import operator
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterWarning
from ..params import Model, Road, Run
from ..physics.orifice import DampingGeometry

from .schema import SECTIONS, _section_kwargs, axle_columns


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

    def __init__(self, grid: dict, sections: dict, geometry: DampingGeometry | None, vehicle: type | None,
                 run_changes: dict | None = None):
        self.grid = grid
        self._given = sections
        self._geometry = geometry
        self._vehicle = vehicle  # the vehicle's parameter class (PitchPlane, FullVehicle), None for the quarter car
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
        n_axles = model.n_axles if self._vehicle is not None else None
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
        with warnings.catch_warnings():  # the sweep's own checks say these once, naming the file (sweep.warnings)
            warnings.simplefilter("ignore", ParameterWarning)
            obj = (self._vehicle.from_keys(kwargs) if section == "model" and self._vehicle is not None
                   else SECTIONS[section](**kwargs))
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
        out = GridPoints(self.grid, self._given, self._geometry, self._vehicle, {**self._run_changes, **changes})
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
