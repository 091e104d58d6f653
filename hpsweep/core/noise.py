"""Road noise streams with common random numbers (SPEC §3.4).

Trajectory (seed index) ``s`` of a sweep with master seed ``seed`` draws from
``Generator(PCG64(SeedSequence(seed, spawn_key=(s,))))``: first one standard
normal for the stationary initial road height, then one per step. The stream
depends on nothing else, so every grid point sees the same road noise for the
same ``s`` and a trajectory's input does not depend on batching.
"""

from __future__ import annotations

import numpy as np


def seed_generator(seed: int, index: int) -> np.random.Generator:
    """The generator of trajectory ``index`` under master seed ``seed``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(index,))))


class NoiseStreams:
    """Standard-normal draws of a contiguous range of seeds, in step-major blocks."""

    def __init__(self, seed: int, first: int, stop: int):
        self.generators = [seed_generator(seed, s) for s in range(first, stop)]
        self._rows = np.empty((len(self.generators), 0))

    def initial(self) -> np.ndarray:
        """One draw per seed: the initial road height in units of sigma."""
        return np.array([g.standard_normal() for g in self.generators])

    def block(self, steps: int) -> np.ndarray:
        """The next ``steps`` innovations as a C-contiguous ``[steps, n_seeds]`` array."""
        if self._rows.shape[1] != steps:
            self._rows = np.empty((len(self.generators), steps))
        for row, g in zip(self._rows, self.generators):
            g.standard_normal(out=row)
        return np.ascontiguousarray(self._rows.T)
