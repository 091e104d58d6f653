"""Classical fixed-step RK4 (SPEC §1.5), shared by every integrator in hpsweep.

The method as data: stage ``i`` evaluates the rates at ``y + NODES[i] dt k_{i-1}``
(``NODES = (0, 1/2, 1/2, 1)``) and the step is ``y + dt (k1 + 2 k2 + 2 k3 + k4) / 6``
(weights ``(1, 2, 2, 1) / 6``). Kernels keep their states as scalars (so LLVM can
vectorise across lanes) and call :func:`rk4_combine` once per state: the single
place where the RK4 weights are applied. A kernel's own "stage" function computes
``y + a k`` and the rates there once, and is called for stages 2, 3 and 4 with
``a = dt/2, dt/2, dt``.
"""

from __future__ import annotations

from .._numba import jit

NODES = (0.0, 0.5, 0.5, 1.0)  # c_i: stage times as fractions of dt
WEIGHTS = (1.0 / 6.0, 2.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0)  # b_i, applied as dt/6 (k1 + 2 k2 + 2 k3 + k4)


@jit(inline="always")
def rk4_combine(y, k1, k2, k3, k4, dt):
    """``y + dt/6 (k1 + 2 k2 + 2 k3 + k4)``: the RK4 update of one state."""
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
