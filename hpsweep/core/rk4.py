"""Classical fixed-step RK4 (docs/model.md §1.5), shared by every integrator in hpsweep.

The method as data: stage ``i`` evaluates the rates at ``y + NODES[i] dt k_{i-1}``
(``NODES = (0, 1/2, 1/2, 1)``) and the step is ``y + dt (k1 + 2 k2 + 2 k3 + k4) / 6``
(weights ``(1, 2, 2, 1) / 6``). Kernels keep their states as scalars (so LLVM can
vectorise across lanes) and call :func:`rk4_combine` once per state: the single
place where the RK4 weights are applied. A kernel's own "stage" function computes
``y + a k`` and the rates there once, and is called for stages 2, 3 and 4 with
``a = dt/2, dt/2, dt``.
"""

from __future__ import annotations

import numpy as np

from .._numba import jit

NODES = (0.0, 0.5, 0.5, 1.0)  # c_i: stage times as fractions of dt
WEIGHTS = (1.0 / 6.0, 2.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0)  # b_i, applied as dt/6 (k1 + 2 k2 + 2 k3 + k4)


def rk4_combine_for(ftype):
    """:func:`rk4_combine` in the float type ``ftype`` (its constants typed ``ftype``)."""
    two, six = ftype(2.0), ftype(6.0)

    @jit(inline="always")
    def rk4_combine(y, k1, k2, k3, k4, dt):
        """``y + dt/6 (k1 + 2 k2 + 2 k3 + k4)``: the RK4 update of one state."""
        return y + dt / six * (k1 + two * k2 + two * k3 + k4)

    return rk4_combine


rk4_combine = rk4_combine_for(np.float64)
rk4_combine_f32 = rk4_combine_for(np.float32)
