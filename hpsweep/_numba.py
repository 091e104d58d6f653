"""Every numba option of the project, decided once.

- ``cache=True``: compiled kernels are written next to the sources (or to
  ``NUMBA_CACHE_DIR``), so only the first run of a fresh install pays for the
  compilation.
- ``error_model="numpy"``: a division by zero gives inf/NaN instead of raising.
  The default ``"python"`` model puts a branch on every division, which blocks
  SIMD vectorisation of the batch loop; the kernels report NaN through a status
  code instead of raising.
- ``fastmath=False``: no reassociation and no FMA contraction. The batch loop is
  vectorised across trajectories; without fast-math the SIMD body and the scalar
  remainder loop perform exactly the same IEEE operations, which is what makes a
  trajectory's result bit-identical whatever its position in a batch.
- ``nogil=True``: kernels release the GIL, so threads (e.g. Dask's) can overlap.
"""

from __future__ import annotations

import functools
import os

import numba

# HPSWEEP_NUMBA_CACHE=0 compiles afresh (needed for inspect_asm()/inspect_llvm()).
_FASTMATH = {"contract"} if os.environ.get("HPSWEEP_FMA", "1") == "1" else False
_CACHE = os.environ.get("HPSWEEP_NUMBA_CACHE", "1") != "0"

OPTIONS = dict(cache=_CACHE, nogil=True, error_model="numpy", fastmath=_FASTMATH)

jit = functools.partial(numba.njit, **OPTIONS)
"""Decorator for every jitted function of the package (``@jit`` or ``@jit()``)."""
