"""A sweep's chunk plan: which chunks (points x seed blocks) it has, as a rule that is part of its hash."""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass




POINTS_PER_CHUNK = 8  # grid points per chunk; they share their seeds' road noise (common random numbers)
SEEDS_PER_CHUNK = 32  # seeds per chunk: 2 kernel lane groups, ~0.1-1 s of work at 120 s
# Plans of more than MANY_PARTS parts (many seeds of short runs) get seed blocks sized by work instead: a multiple of
# SEEDS_PER_CHUNK holding about PART_STEPS trajectory-steps (about half a second of one core), so that the cost of a
# run does not grow with its number of parts. Every plan of at most MANY_PARTS parts is what it always was.
MANY_PARTS = 512
PART_STEPS = 2e7
MAX_PART_ROWS = 65536  # rows of one part at most (points x seeds), when a huge grid packs points into parts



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
