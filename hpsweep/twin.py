"""The linear twin of a quarter car and its exact sampled mean squares (docs/model.md §1.6).

Every quarter-car trajectory also integrates a *twin* on the same road in the same kernel pass: the linear
quarter car with the strut's tangent stiffness at equilibrium and an equivalent linear damping, a tyre that
never leaves the ground, no stops. The twin's per-trajectory mean squares are correlated with the model's,
and their expectation is known exactly: the kernel's RK4 step of a linear system, with the road advanced by
its exact update and interpolated linearly inside the step, is a linear map of the state and the road, so the
covariance of the state at every step follows from the equilibrium start by a discrete Lyapunov recursion,
summed in closed form over the sampled steps. That makes the twin a control variate
(:func:`hpsweep.stats.control_variate`), which is unbiased whatever the model is.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .core.filters import comfort_filters, digital_state_space
from .core.kernel import N_AP_SECTIONS, N_WK_SECTIONS
from .core.rk4 import NODES, WEIGHTS
from .metrics import TWIN_CONTROLS
from .params import Model, Road, Run
from .physics.linear import state_space, stationary_covariance
from .physics.road import road_update_coefficients

TWIN_METRICS = tuple(TWIN_CONTROLS)  # the metrics the twin controls (the registry's mapping to its columns)
# E|v|^2.75 / sigma^2.75 for a centred normal v: 2^1.375 Gamma(1.875) / sqrt(pi) (statistical linearisation).
_BLASIUS_MOMENT = 2.0**1.375 * math.gamma(1.875) / math.sqrt(math.pi)


@dataclass(frozen=True)
class Twin:
    """The twin's stiffness [N/m] and damping [N s/m], and its exact expected mean squares over the sampled steps
    keyed by the metric they control (:data:`TWIN_METRICS`; :func:`sampled_mean_squares`)."""

    stiffness: float
    damping: float
    mean_squares: dict


def equivalent_damping(model: Model, road: Road, iterations: int = 50) -> float:
    """The twin's damping [N s/m]: the linear damper closest (in mean square) to the strut's damper when the strut
    velocity is the normal process of the twin itself (statistical linearisation, iterated to its fixed point).

    For ``F_d = C_reb v^1.75`` (rebound), ``-C_com |v|^1.75`` (compression) and a centred normal ``v`` of standard
    deviation ``s``: ``c = E[F_d v] / E[v²] = (C_reb + C_com)/2 · 2^1.375 Γ(1.875)/√π · s^0.75``. The linear spring's
    damper is linear already: its own ``C_s``.
    """
    if model.spring == "linear":
        return float(model.linear_damping)
    k = model.gas_stiffness
    c_mean = 0.5 * (model.rebound_coefficient + model.compression_coefficient)
    c = max(c_mean, 1.0)  # a start: the velocity scale 1 m/s
    for _ in range(iterations):
        a, b = state_space(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, k, c, road.G0, road.speed,
                           road.f0)
        p = stationary_covariance(a, b)
        v = np.array([0.0, 1.0, 0.0, -1.0, 0.0])
        sigma = math.sqrt(max(v @ p @ v, 0.0))
        new = max(c_mean * _BLASIUS_MOMENT * sigma**0.75, 1.0)
        if abs(new - c) < 1e-10 * c:
            return new
        c = 0.5 * (c + new)  # damped: the map is a contraction, the average converges without oscillating
    return c


def twin_stiffness(model: Model) -> float:
    """The strut's tangent stiffness at static equilibrium [N/m] (the gas spring's ``k_s``, or ``K_s``)."""
    return model.effective_linear_stiffness if model.spring == "linear" else model.gas_stiffness


def rk4_linear_map(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M, N0, N1)`` with ``x' = M x + N0 r0 + N1 r1``: one classical RK4 step of ``dx/dt = A x + b r(t)`` with the
    road ``r`` linear over the step from ``r0`` to ``r1`` (stages at 0, dt/2, dt/2, dt: :mod:`hpsweep.core.rk4`)."""
    n = a.shape[0]

    def step(x, r0, r1):
        k, total = None, x.copy()
        for node, weight in zip(NODES, WEIGHTS):
            y = x if k is None else x + node * dt * k
            k = a @ y + b * (r0 + node * (r1 - r0))
            total = total + dt * weight * k
        return total

    m = np.column_stack([step(e, 0.0, 0.0) for e in np.eye(n)])
    return m, step(np.zeros(n), 1.0, 0.0), step(np.zeros(n), 0.0, 1.0)


def _sum_of_congruences(f: np.ndarray, d: np.ndarray, first: int, last: int) -> np.ndarray:
    """``Σ_{j=first}^{last} F^j D F^jᵀ`` in closed form, with ``T = F T Fᵀ + D``: ``F^a T F^aᵀ - F^(b+1) T F^(b+1)ᵀ``."""
    t = _discrete_lyapunov(f, d)
    fa = np.linalg.matrix_power(f, first)
    fb = np.linalg.matrix_power(f, last + 1)
    return fa @ t @ fa.T - fb @ t @ fb.T


def _discrete_lyapunov(f: np.ndarray, q: np.ndarray, max_doublings: int = 64) -> np.ndarray:
    """``P = F P Fᵀ + Q``, i.e. ``Σ_j F^j Q F^jᵀ`` (``F`` stable), by doubling: ``P ← P + A P Aᵀ``, ``A ← A²``.

    Small matrix products only: deterministic (a large LAPACK solve on a threaded BLAS moved the last bits between
    processes) and accurate for poles near the unit circle (about 17 doublings for the W_k high-pass at 0.25 ms)."""
    p, a = q.copy(), f.copy()
    for _ in range(max_doublings):
        p = p + a @ p @ a.T
        a = a @ a
        if not np.abs(a).max() > 1e-30:  # F^(2^k) has vanished: the sum is complete
            break
    return 0.5 * (p + p.T)


@functools.lru_cache(maxsize=64)
def _comfort_state_spaces(dt: float, shock_cutoff: float) -> tuple:
    """The state spaces of the kernel's W_k and absorbed-power sections at step ``dt`` [s] (the same for every point of
    a run: made once)."""
    sections = comfort_filters(dt, shock_cutoff)
    spaces = (digital_state_space(sections[:N_WK_SECTIONS]),
              digital_state_space(sections[N_WK_SECTIONS:N_WK_SECTIONS + N_AP_SECTIONS]))
    for space in spaces:
        for array in space:
            if isinstance(array, np.ndarray):
                array.setflags(write=False)  # shared by every caller
    return spaces


def sampled_mean_squares(model: Model, road: Road, run: Run, stiffness: float, damping: float) -> dict:
    """The twin's exact expected mean squares over the sampled steps, as the kernel integrates and filters it.

    State ``y = (z_s, ż_s, z_u, ż_u, z_r)``; per step ``y' = F y + G ξ`` with ``ξ`` the road's standard normal
    innovation (:func:`rk4_linear_map` and the road's exact update); ``y_0`` is the equilibrium over ``z_r(0) ~
    N(0, σ²)``. Step ``k`` is sampled at its end ``y_{k+1}`` when ``k >= warmup_steps``. The twin's acceleration at
    each step end runs through the kernel's W_k and absorbed-power sections from a zero state at t = 0
    (:func:`hpsweep.core.filters.digital_state_space`), so the augmented state ``w_k = (y_{k+1}, s_k)`` with the filter states ``s_k``
    before sample ``k`` is linear too: ``w_{k+1} = [[F, 0], [B c_a, A]] w_k + [G, 0] ξ``, and every output is a row
    times ``w_k``. Its covariance at every step follows from ``w_0`` by the discrete Lyapunov recursion, summed in
    closed form. Returns ``{"ba_rms": E[mean a_s²], "sws_rms": E[mean x²], "dtd_rms": E[mean (z_u - z_r)²],
    "wk_rms": E[mean a_w²], "absorbed_power": E[mean AP output²]}`` (the last in W).
    """
    ms, mu, kt = model.sprung_mass, model.unsprung_mass, model.tyre_stiffness
    ks, cs = stiffness, damping
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-ks / ms, -cs / ms, ks / ms, cs / ms],
                  [0.0, 0.0, 0.0, 1.0],
                  [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu]])
    b = np.array([0.0, 0.0, 0.0, kt / mu])
    m, n0, n1 = rk4_linear_map(a, b, run.dt)
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    f = np.zeros((5, 5))
    f[:4, :4], f[:4, 4], f[4, 4] = m, n0 + phi * n1, phi
    g = np.append(q * n1, q)
    e = np.array([1.0, 0.0, 1.0, 0.0, 1.0])
    p0 = road.sigma**2 * np.outer(e, e)
    accel = np.array([-ks, -cs, ks, cs, 0.0]) / ms
    # The comfort filters (W_k sections, then absorbed power), both fed the twin's acceleration.
    wk, ap = _comfort_state_spaces(run.dt, run.shock_cutoff)
    nw, na = wk[0].shape[0], ap[0].shape[0]
    size = 5 + nw + na
    fa = np.zeros((size, size))
    fa[:5, :5] = f
    fa[5:5 + nw, :5], fa[5:5 + nw, 5:5 + nw] = np.outer(wk[1], accel), wk[0]
    fa[5 + nw:, :5], fa[5 + nw:, 5 + nw:] = np.outer(ap[1], accel), ap[0]
    ga = np.concatenate([g, np.zeros(nw + na)])
    p_inf = _discrete_lyapunov(fa, np.outer(ga, ga))
    w0 = np.zeros((size, size))
    w0[:5, :5] = f @ p0 @ f.T + np.outer(g, g)  # w_0 = (y_1, 0)
    first, last = run.warmup_steps, run.n_steps - 1  # the sampled steps
    count = last - first + 1
    mean_p = p_inf + _sum_of_congruences(fa, w0 - p_inf, first, last) / count
    pad = np.zeros(nw + na)
    rows = {"ba_rms": np.concatenate([accel, pad]),
            "sws_rms": np.concatenate([[-1.0, 0.0, 1.0, 0.0, 0.0], pad]),
            "dtd_rms": np.concatenate([[0.0, 0.0, 1.0, 0.0, -1.0], pad]),
            "wk_rms": np.concatenate([wk[3] * accel, wk[2], np.zeros(na)]),
            "absorbed_power": np.concatenate([ap[3] * accel, np.zeros(nw), ap[2]])}
    return {name: float(c @ mean_p @ c) for name, c in rows.items()}


@functools.lru_cache(maxsize=4096)
def twin_of(model: Model, road: Road, run: Run) -> Twin | None:
    """The twin of a quarter-car point and its exact mean squares, or None where no exact value exists: a measured
    profile or an obstacle (a deterministic input), or no random road."""
    if road.deterministic_input or road.G0 <= 0.0:
        return None
    k, c = twin_parameters(model, road)
    return Twin(k, c, sampled_mean_squares(model, road, run, k, c))


@functools.lru_cache(maxsize=4096)  # packed once per point and chunk: the fixed point costs about a millisecond
def twin_parameters(model: Model, road: Road) -> tuple[float, float]:
    """The twin's stiffness [N/m] and damping [N s/m] at a point (damping 1 N s/m without a random road: the twin
    then runs, but no estimate uses it)."""
    k = twin_stiffness(model)
    return k, (equivalent_damping(model, road) if road.G0 > 0.0 else 1.0)


class PointTwins(Mapping):
    """``{point index: the twin's exact mean squares (by metric, :data:`TWIN_METRICS`)}`` of some grid points, held
    as columns (64 bytes a point: a grid of 10^6 points needs no dict per point), with each twin's stiffness [N/m]
    and damping [N s/m] (:meth:`parameters`: what the kernel integrates at that point)."""

    def __init__(self, index=(), stiffness=(), damping=(), mean_squares=None):
        self.index = np.asarray(index, dtype=np.int64)
        order = np.argsort(self.index, kind="stable")
        self.index = self.index[order]
        self.stiffness = np.asarray(stiffness, dtype=float)[order]
        self.damping = np.asarray(damping, dtype=float)[order]
        squares = np.empty((0, len(TWIN_METRICS))) if mean_squares is None else np.asarray(mean_squares, dtype=float)
        self.mean_squares = squares.reshape(-1, len(TWIN_METRICS))[order]

    @classmethod
    def join(cls, parts) -> "PointTwins":
        parts = list(parts)
        return cls(*(np.concatenate([getattr(t, name) for t in parts]) if parts else ()
                     for name in ("index", "stiffness", "damping")),
                   np.concatenate([t.mean_squares for t in parts]) if parts else None)

    def _position(self, point) -> int | None:
        i = int(np.searchsorted(self.index, point))
        return i if i < len(self.index) and self.index[i] == point else None

    def __getitem__(self, point) -> dict:
        i = self._position(point)
        if i is None:
            raise KeyError(point)
        return dict(zip(TWIN_METRICS, self.mean_squares[i].tolist()))

    def __contains__(self, point) -> bool:
        return self._position(point) is not None

    def __iter__(self):
        return iter(self.index.tolist())

    def __len__(self) -> int:
        return len(self.index)

    def parameters(self, point) -> tuple[float, float] | None:
        """``(stiffness, damping)`` of the twin at ``point``, None where it has no exact twin."""
        i = self._position(point)
        return None if i is None else (float(self.stiffness[i]), float(self.damping[i]))


def point_twins(points) -> PointTwins:
    """The twins of the grid points (``.index``, ``.model``, ``.road``, ``.run``: :class:`hpsweep.sweep.spec.Point`)
    that have an exact one: quarter cars on a random road without a measured profile or an obstacle. The others are
    left out and keep the plain estimate."""
    index, stiffness, damping, squares = [], [], [], []
    for p in points:
        if not isinstance(p.model, Model):
            continue
        twin = twin_of(p.model, p.road, p.run)
        if twin is not None:
            index.append(p.index)
            stiffness.append(twin.stiffness)
            damping.append(twin.damping)
            squares.append([twin.mean_squares[m] for m in TWIN_METRICS])
    return PointTwins(index, stiffness, damping, squares or None)
