"""Named slots of the kernels' flat float64 arrays (parameter vectors, work rows).

A :class:`Layout` is the list of slots, each a name and a size, in order; the offsets follow
from it, so adding a state, a parameter or an accumulator is one entry here and its use
in the kernel. Kernels read the offsets as module-level integer constants (numba freezes
globals at compile time, so every index stays a compile-time constant for LLVM); the
user layer packs by name (:meth:`Layout.pack`) instead of restating the offsets.
"""

from __future__ import annotations

import numpy as np


class Layout:
    """Slots ``name=size`` of a flat vector, in the order given."""

    def __init__(self, **sizes: int):
        offsets, at = {}, 0
        for name, size in sizes.items():
            if not (isinstance(size, int) and size >= 1):
                raise ValueError(f"layout slot {name!r}: size {size!r} must be an integer >= 1")
            offsets[name] = at
            at += size
        self._offsets, self._sizes, self.size = offsets, dict(sizes), at

    def __getattr__(self, name: str) -> int:
        """The offset of slot ``name`` (``PARAMS.inv_ms``)."""
        try:
            return self.__dict__["_offsets"][name]
        except KeyError:
            raise AttributeError(f"no slot {name!r} in this layout") from None

    def __len__(self) -> int:
        return self.size

    def names(self) -> tuple[str, ...]:
        return tuple(self._offsets)

    def span(self, name: str) -> slice:
        """The slice of slot ``name``."""
        start = self._offsets[name]
        return slice(start, start + self._sizes[name])

    def pack(self, out: np.ndarray, **values) -> np.ndarray:
        """Write ``values`` (by slot name; a scalar or as many values as the slot holds) into ``out``, in place."""
        for name, value in values.items():
            span = self.span(name)
            if np.size(value) not in (1, span.stop - span.start):
                raise ValueError(f"layout slot {name!r} holds {span.stop - span.start} values, got {np.size(value)}")
            out[span] = value
        return out

    def new(self, **values) -> np.ndarray:
        """A zeroed vector of this layout with ``values`` packed in."""
        return self.pack(np.zeros(self.size), **values)
