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

from .bodies import body_labels, body_of, body_structure, streams_of
from .core.filters import comfort_filters, digital_response, digital_state_space
from .core.kernel import N_AP_SECTIONS, N_WK_SECTIONS
from .core.rk4 import NODES, WEIGHTS
from .metrics import TWIN_METRICS  # noqa: F401 (re-exported: hpsweep.twin.TWIN_METRICS)
from .params import FullVehicle, Model, PitchPlane, Road, Run
from .physics.gas_spring import thermal_dynamic_stiffness
from .physics.linear import state_space, stationary_covariance
from .physics.road import road_update_coefficients

# TWIN_METRICS (the registry's): the metrics the quarter car's twin controls, TWIN_CONTROLS maps them to its columns;
# the vehicle's are these at the driver's seat and per axle, and its pitch (vehicle_sampled_mean_squares)
# E|v|^2.75 / sigma^2.75 for a centred normal v: 2^1.375 Gamma(1.875) / sqrt(pi) (statistical linearisation).
_BLASIUS_MOMENT = 2.0**1.375 * math.gamma(1.875) / math.sqrt(math.pi)


@dataclass(frozen=True)
class Twin:
    """The twin's stiffness [N/m] and damping [N s/m] (the vehicle's: a tuple, one per axle), and its exact expected
    mean squares over the sampled steps keyed by the metric they control (:data:`TWIN_METRICS`,
    :func:`sampled_mean_squares`; the vehicle's: :func:`vehicle_sampled_mean_squares`)."""

    stiffness: float | tuple
    damping: float | tuple
    mean_squares: dict


def equivalent_damping(model: Model, road: Road, iterations: int = 50) -> float:
    """The twin's damping [N s/m]: the linear damper closest (in mean square) to the strut's damper when the strut
    velocity is the normal process of the twin itself (statistical linearisation, iterated to its fixed point).

    For ``F_d = C_reb v^1.75`` (rebound), ``-C_com |v|^1.75`` (compression) and a centred normal ``v`` of standard
    deviation ``s``: ``c = E[F_d v] / E[v²] = (C_reb + C_com)/2 · 2^1.375 Γ(1.875)/√π · s^0.75``. The linear spring's
    damper is linear already: its own ``C_s``. With seal friction or blow-off valves (docs/model.md §11) the same
    ``E[F v] / E[v²]`` is taken by quadrature of the whole law (:func:`_gaussian_damping`): friction adds about
    ``F_c sqrt(2/π) / s``, an open valve lowers the damper's share.
    """
    from .physics.strut import strut_coefficients

    sp = strut_coefficients(model)  # the law's own record says whether friction or an open valve is there
    as_built = sp.f_c > 0.0 or sp.kb_reb > 0.0 or sp.kb_com > 0.0
    if model.spring == "linear" and not as_built:
        return float(model.linear_damping)
    k = twin_stiffness(model)
    c_mean = 0.5 * (model.rebound_coefficient + model.compression_coefficient) if model.spring != "linear" else 0.0
    c = max(c_mean, 1.0) if model.spring != "linear" else float(model.linear_damping)  # a start
    for _ in range(iterations):
        a, b = state_space(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, k, c, road.G0, road.speed,
                           road.f0)
        p = stationary_covariance(a, b)
        v = np.array([0.0, 1.0, 0.0, -1.0, 0.0])
        sigma = math.sqrt(max(v @ p @ v, 0.0))
        new = max(_gaussian_damping(model, sigma) if as_built else c_mean * _BLASIUS_MOMENT * sigma**0.75, 1.0)
        if abs(new - c) < 1e-10 * c:
            return new
        c = 0.5 * (c + new)  # damped: the map is a contraction, the average converges without oscillating
    return c


_GRID = np.linspace(-9.0, 9.0, 18001)  # the standard normal's support on a fine grid (the friction's knee is sharp)
_GRID_WEIGHTS = np.exp(-0.5 * _GRID**2) * (_GRID[1] - _GRID[0]) / math.sqrt(2.0 * math.pi)


def _gaussian_damping(model: Model, sigma: float) -> float:
    """``E[F(v) v] / E[v²]`` [N s/m] for ``v ~ N(0, sigma²)``, ``F`` the strut's whole damping law (Blasius with its
    blow-off knees, the linear damper, the seal friction; docs/model.md §11), by a 0.001-sigma rectangle rule over
    ±9 sigma (the friction's tanh has its knee at ``v_eps``, which may be far below sigma: the rule resolves knees
    down to about 0.003 sigma, and a sharper one is a sign function to 1e-4 of its moment)."""
    from .physics.strut import strut_force_curve

    v = sigma * _GRID
    spring, damper, _ = strut_force_curve(model, np.zeros_like(v), v)
    force = damper - spring  # the friction is in the spring part (a valve does not scale it); at x = 0 the rest is 0
    return float(np.sum(_GRID_WEIGHTS * force * v) / sigma**2)


def twin_stiffness(model: Model) -> float:
    """The strut's tangent stiffness at static equilibrium [N/m] (the gas spring's ``k_s``, or ``K_s``); the thermal
    gas law's: the real part of its dynamic stiffness at the body's frequency (:func:`thermal_equivalent`)."""
    if model.spring == "linear":
        return model.effective_linear_stiffness
    return thermal_equivalent(model)[0] if model.gas_law == "thermal" else model.gas_stiffness


def thermal_equivalent(model: Model, iterations: int = 8) -> tuple[float, float]:
    """The thermal gas law's linear spring and damper [N/m, N s/m] at the body's frequency ω (docs/model.md §11):
    ``Re k(ω)`` and ``Im k(ω) / ω`` of :func:`hpsweep.physics.gas_spring.thermal_dynamic_stiffness`, ω = √(Re k /
    m_s) iterated from the isothermal stiffness (the heat exchange's loss is a damper that acts near that frequency;
    the twin's damping adds it)."""
    k_iso = model.weight * model.area_ratio / model.gas_height
    k = complex(k_iso)
    omega = math.sqrt(k_iso / model.sprung_mass)
    for _ in range(iterations):
        k = complex(thermal_dynamic_stiffness(omega, k_iso, model.heat_capacity_ratio, model.thermal_time_constant))
        omega = math.sqrt(k.real / model.sprung_mass)
    return k.real, k.imag / omega


def rk4_linear_map(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M, N0, N1)`` with ``x' = M x + N0 r0 + N1 r1``: one classical RK4 step of ``dx/dt = A x + b r(t)`` with the
    road ``r`` linear over the step from ``r0`` to ``r1`` (stages at 0, dt/2, dt/2, dt: :mod:`hpsweep.core.rk4`)."""
    m, start, mid, end = rk4_stage_map(a, b[:, None], dt)
    return m, (start + 0.5 * mid)[:, 0], (end + 0.5 * mid)[:, 0]


def rk4_stage_map(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """``(M, N_start, N_mid, N_end)`` with ``x' = M x + N_start r(t) + N_mid r(t + dt/2) + N_end r(t + dt)``: one
    classical RK4 step of ``dx/dt = A x + B r`` (``B[n, m]``, inputs ``r[m]``) that reads its inputs at the stage
    times (0, dt/2, dt/2, dt: :mod:`hpsweep.core.rk4`), whatever they are between them (the vehicle's rear roads are
    interpolated from the front one's samples, not linear in time)."""
    n, n_in = b.shape

    def step(x, inputs):  # inputs[i]: the input vector at stage i
        k, total = None, x.copy()
        for node, weight, r in zip(NODES, WEIGHTS, inputs):
            y = x if k is None else x + node * dt * k
            k = a @ y + b @ r
            total = total + dt * weight * k
        return total

    zero, unit = np.zeros(n_in), np.eye(n_in)
    m = np.column_stack([step(e, (zero,) * 4) for e in np.eye(n)])
    start = np.column_stack([step(np.zeros(n), (u, zero, zero, zero)) for u in unit])
    mid = np.column_stack([step(np.zeros(n), (zero, u, u, zero)) for u in unit])
    end = np.column_stack([step(np.zeros(n), (zero, zero, zero, u)) for u in unit])
    return m, start, mid, end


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


def _with_comfort_filters(f: np.ndarray, accel: np.ndarray, run: Run) -> tuple[np.ndarray, dict]:
    """The step matrix ``f`` of a linear system with the kernel's W_k and absorbed-power sections appended, both fed
    its acceleration ``accel · state``: ``[[F, 0, 0], [B_w a, A_w, 0], [B_p a, 0, A_p]]``, and the rows of their
    outputs a_w and AP on that state (``"wk_rms"``, ``"absorbed_power"``; the filter states before the sample)."""
    wk, ap = _comfort_state_spaces(run.dt, run.shock_cutoff)
    n, nw, na = f.shape[0], wk[0].shape[0], ap[0].shape[0]
    fa = np.zeros((n + nw + na, n + nw + na))
    fa[:n, :n] = f
    fa[n:n + nw, :n], fa[n:n + nw, n:n + nw] = np.outer(wk[1], accel), wk[0]
    fa[n + nw:, :n], fa[n + nw:, n + nw:] = np.outer(ap[1], accel), ap[0]
    return fa, {"wk_rms": np.concatenate([wk[3] * accel, wk[2], np.zeros(na)]),
                "absorbed_power": np.concatenate([ap[3] * accel, np.zeros(nw), ap[2]])}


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
    a, b, car, _ = body_structure(model, (stiffness,), (damping,)).linear_system("interleaved")
    m, n0, n1 = rk4_linear_map(a, b[:, 0], run.dt)
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    f = np.zeros((5, 5))
    f[:4, :4], f[:4, 4], f[4, 4] = m, n0 + phi * n1, phi
    g = np.append(q * n1, q)
    e = np.array([1.0, 0.0, 1.0, 0.0, 1.0])
    p0 = road.sigma**2 * np.outer(e, e)
    accel = np.append(car["ba_rms"], 0.0)
    # The comfort filters (W_k sections, then absorbed power), both fed the twin's acceleration.
    fa, comfort = _with_comfort_filters(f, accel, run)
    size = fa.shape[0]
    ga = np.concatenate([g, np.zeros(size - 5)])
    p_inf = _discrete_lyapunov(fa, np.outer(ga, ga))
    w0 = np.zeros((size, size))
    w0[:5, :5] = f @ p0 @ f.T + np.outer(g, g)  # w_0 = (y_1, 0)
    first, last = run.warmup_steps, run.n_steps - 1  # the sampled steps
    count = last - first + 1
    mean_p = p_inf + _sum_of_congruences(fa, w0 - p_inf, first, last) / count
    pad = np.zeros(size - 5)
    rows = {"ba_rms": np.concatenate([accel, pad]),
            "sws_rms": np.concatenate([[-1.0, 0.0, 1.0, 0.0, 0.0], pad]),
            "dtd_rms": np.concatenate([[0.0, 0.0, 1.0, 0.0, -1.0], pad]), **comfort}
    return {name: float(c @ mean_p @ c) for name, c in rows.items()}


@functools.lru_cache(maxsize=4096)
def twin_of(model: Model | PitchPlane, road: Road, run: Run) -> Twin | None:
    """The twin of a point (quarter car or pitch-plane vehicle) and its exact mean squares, or None where no exact
    value exists: a measured profile or an obstacle (a deterministic input), or no random road."""
    if road.deterministic_input or road.G0 <= 0.0:
        return None
    if isinstance(model, FullVehicle) or getattr(model, "seat_mass", None) is not None:  # the body kernel's
        k, c = twin_struts(model, road)
        squares = full_sampled_mean_squares(model, road, run, k, c)
        if squares is None:
            return None
        # A body nothing excites in roll (identical tracks, no seat off the centre line) has a roll of rounding only:
        # such a control would make the regression singular, so an output numerically zero beside the seat's
        # acceleration is no control.
        scale = max(squares.get("ba_rms", 0.0), squares.get("pitch_rms", 0.0))
        squares = {name: v for name, v in squares.items() if not v < 1e-14 * scale}
        if isinstance(model, Model):  # the quarter car's one wheel is its unsuffixed columns
            squares = {name.removesuffix("_a1"): v for name, v in squares.items() if name in (
                "ba_rms", "wk_rms", "absorbed_power", "sws_rms_a1", "dtd_rms_a1")}
        return Twin(k, c, squares)
    if isinstance(model, PitchPlane):
        k, c = vehicle_twin_parameters(model, road)
        return Twin(k, c, vehicle_sampled_mean_squares(model, road, run, k, c))
    k, c = twin_parameters(model, road)
    return Twin(k, c, sampled_mean_squares(model, road, run, k, c))


@functools.lru_cache(maxsize=4096)  # packed once per point and chunk: the fixed point costs about a millisecond
def twin_parameters(model: Model, road: Road) -> tuple[float, float]:
    """The twin's stiffness [N/m] and damping [N s/m] at a point (damping 1 N s/m without a random road: the twin
    then runs, but no estimate uses it)."""
    k = twin_stiffness(model)
    thermal = thermal_equivalent(model)[1] if model.spring != "linear" and model.gas_law == "thermal" else 0.0
    return k, (equivalent_damping(model, road) + thermal if road.G0 > 0.0 else 1.0)


def vehicle_twin_parameters(vehicle: PitchPlane, road: Road) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The vehicle twin's strut stiffness [N/m] and damping [N s/m] at each axle: each axle's as the quarter car
    carrying its load (:func:`twin_parameters`; the axle's own strut, the same road)."""
    pairs = [twin_parameters(m, road) for m in vehicle.axles]
    return tuple(k for k, _ in pairs), tuple(c for _, c in pairs)


class PointTwins(Mapping):
    """``{point index: the twin's exact mean squares (by metric, :data:`TWIN_METRICS`)}`` of some grid points, held
    as columns (64 bytes a point: a grid of 10^6 points needs no dict per point), with each twin's stiffness [N/m]
    and damping [N s/m] (:meth:`parameters`: what the kernel integrates at that point). Vehicle points
    (``vehicles``: ``{point: mean squares by metric column}``, :func:`vehicle_sampled_mean_squares`) are held as
    dicts: a vehicle grid is small, and its kernel makes its twin's parameters itself."""

    def __init__(self, index=(), stiffness=(), damping=(), mean_squares=None, vehicles=None):
        self.vehicles = dict(vehicles or {})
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
                   np.concatenate([t.mean_squares for t in parts]) if parts else None,
                   {p: v for t in parts for p, v in t.vehicles.items()})

    def _position(self, point) -> int | None:
        i = int(np.searchsorted(self.index, point))
        return i if i < len(self.index) and self.index[i] == point else None

    def __getitem__(self, point) -> dict:
        i = self._position(point)
        if i is None:
            if point in self.vehicles:
                return dict(self.vehicles[point])
            raise KeyError(point)
        return dict(zip(TWIN_METRICS, self.mean_squares[i].tolist()))

    def __contains__(self, point) -> bool:
        return self._position(point) is not None or point in self.vehicles

    def __iter__(self):
        return iter(sorted([*self.index.tolist(), *self.vehicles]))

    def __len__(self) -> int:
        return len(self.index) + len(self.vehicles)

    def parameters(self, point) -> tuple[float, float] | None:
        """``(stiffness, damping)`` of the twin at ``point``, None where it has no exact twin."""
        i = self._position(point)
        return None if i is None else (float(self.stiffness[i]), float(self.damping[i]))


def point_twins(points) -> PointTwins:
    """The twins of the grid points (``.index``, ``.model``, ``.road``, ``.run``: :class:`hpsweep.sweep.spec.Point`)
    that have an exact one: quarter cars and vehicles on a random road without a measured profile or an obstacle.
    The others are left out and keep the plain estimate."""
    index, stiffness, damping, squares = [], [], [], []
    vehicles = {}
    for p in points:
        if isinstance(p.model, PitchPlane) or getattr(p.model, "seat_mass", None) is not None:  # (held as dicts)
            twin = twin_of(p.model, p.road, p.run)
            if twin is not None:
                vehicles[p.index] = twin.mean_squares
            continue
        twin = twin_of(p.model, p.road, p.run)
        if twin is not None:
            index.append(p.index)
            stiffness.append(twin.stiffness)
            damping.append(twin.damping)
            squares.append([twin.mean_squares[m] for m in TWIN_METRICS])
    return PointTwins(index, stiffness, damping, squares or None, vehicles)


# --- the pitch-plane vehicle's twin (docs/model.md §1.6, §5) ---------------------------------------------------------
def _road_weights(position: float) -> tuple[tuple[int, float], ...]:
    """The kernel's linear interpolation of the front road at fractional step ``position`` relative to a step:
    ``((i, weight), ...)`` on the samples ``k + i`` (:func:`hpsweep.core.pitch_kernel._slots`; zero weights dropped)."""
    i0 = math.floor(position)
    w = position - i0
    return tuple((i, v) for i, v in ((i0, 1.0 - w), (i0 + 1, w)) if v != 0.0)


def vehicle_sampled_mean_squares(vehicle: PitchPlane, road: Road, run: Run, stiffness, damping) -> dict:
    """The pitch-plane twin's exact expected mean squares over the sampled steps, as the kernel integrates it.

    The twin reads the same roads as the model: the front road's samples ``u_k`` (stationary AR(1) at every step,
    its history before t = 0 included) interpolated at each axle's delayed stage times, so a step's input is a fixed
    combination of the window ``e_k = (u_{k+2}, u_{k+1}, …, u_{k+2-J})`` (``J`` a little beyond the largest delay
    in steps). With ``w_k`` the twin after step ``k`` and its W_k and absorbed-power filter states before sample ``k``
    (as :func:`sampled_mean_squares`), ``w_{k+1} = F w_k + B e_k``, every output is ``y_k = C w_k + E e_k``,
    ``w_0 = K e_0`` (the body's rest pose over the initial road heights), and ``e_{k+1} = S e_k + (q ξ, 0, …)`` has the
    Toeplitz covariance ``R = σ² φ^|i-j|`` at every step. The covariances ``P_k = cov(w_k)``, ``X_k = cov(w_k, e_k)``
    then follow ``X_{k+1} = (F X_k + B R) Sᵀ`` and ``P_{k+1} = F P_k Fᵀ + F X_k Bᵀ + B X_kᵀ Fᵀ + B R Bᵀ``: iterated
    exactly over the first ``J`` steps, after which the deviation from the stationary solution has
    ``X_k - X∞ = z_k ρᵀ`` (``ρ_j = φ^-j``, ``z_{k+1} = φ F z_k``) and the rest of the sum is closed-form (the
    congruence sum of ``[[F, B ρ], [0, φ]]``). Returns ``{"ba_rms", "pitch_rms", "wk_rms", "absorbed_power",
    "sws_rms_a1", "dtd_rms_a1", …}``: the expected mean squares (absorbed power: of the filter output, W).
    """
    a, b, rows, _ = body_structure(vehicle, stiffness, damping).linear_system("interleaved")
    nx, n_axles = b.shape
    m, *stage_maps = rk4_stage_map(a, b, run.dt)
    delays = vehicle.delays(road.speed) / run.dt
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    # Which samples each input reads, as u_{k+1+i} at step k+1 (the stages at 0, dt/2, dt), u_{k+i} at the end of step
    # k (the tyre deflection at sample k) and u_i at t = 0 (the start): window index j = k + 2 - (sample index).
    steps = [[_road_weights(node - d) for d in delays] for node in (0.0, 0.5, 1.0)]
    ends = [_road_weights(1.0 - d) for d in delays]
    starts = [_road_weights(-d) for d in delays]
    size = 2 + max(-i for w in (*steps, ends, starts) for axle in w for i, _ in axle) + 1

    def window(weights, at):  # a reading's weights on the window, sample k + i at index ``at - i``
        row = np.zeros(size)
        for rel, w in weights:
            row[at - rel] += w
        return row

    def inputs(at):  # the stage maps times a step's readings: at = 1 for step k + 1 in e_k, 2 for step 0 in e_0
        return sum(stage_map @ np.array([window(axle, at) for axle in weights])
                   for stage_map, weights in zip(stage_maps, steps))

    f, comfort = _with_comfort_filters(m, rows["ba_rms"], run)
    n = f.shape[0]
    bw = np.zeros((n, size))
    bw[:nx] = inputs(1)
    # w_0 = (x_1, 0): x_0 the rest pose over the roads at t = 0 (window e_0), then step 0.
    start = np.array([window(axle, 2) for axle in starts])
    x = np.asarray(vehicle.axle_positions, dtype=float)
    fit = np.linalg.pinv(np.vstack([np.ones_like(x), x]).T)  # heave, pitch from the wheels' roads (least squares)
    x0 = np.zeros((nx, size))
    x0[0], x0[2] = fit[0] @ start, fit[1] @ start
    x0[4:4 + 2 * n_axles:2] = start
    k0 = np.zeros((n, size))
    k0[:nx] = m @ x0 + inputs(2)
    # Outputs y_k = C w_k + E e_k (the tyre deflection reads the road at the end of step k).
    pad = np.zeros(n - nx)
    outputs = {"ba_rms": np.concatenate([rows["ba_rms"], pad]), "pitch_rms": np.concatenate([rows["pitch_rms"], pad]),
               **comfort}
    road_rows = dict.fromkeys(outputs, np.zeros(size))
    for i in range(n_axles):
        outputs[f"sws_rms_a{i + 1}"] = np.concatenate([rows[f"sws_rms_a{i + 1}"], pad])
        outputs[f"dtd_rms_a{i + 1}"] = np.concatenate([rows[f"zu_a{i + 1}"], pad])
        road_rows[f"sws_rms_a{i + 1}"], road_rows[f"dtd_rms_a{i + 1}"] = np.zeros(size), -window(ends[i], 2)
    names = list(outputs)
    c, e = np.array([outputs[k] for k in names]), np.array([road_rows[k] for k in names])
    lag = np.arange(size)
    r = road.sigma**2 * phi ** np.abs(lag[:, None] - lag[None, :])
    br = bw @ r
    driven = br @ bw.T  # B R Bᵀ, the same at every step

    def shift(y):  # y Sᵀ: the window moves on by one sample
        out = np.empty_like(y)
        out[:, 0], out[:, 1:] = phi * y[:, 0], y[:, :-1]
        return out

    # The stationary solution: X∞ column by column, then P∞ from a small Lyapunov equation.
    x_inf = np.empty((n, size))
    x_inf[:, 0] = phi * np.linalg.solve(np.eye(n) - phi * f, br[:, 0])
    for j in range(1, size):
        x_inf[:, j] = f @ x_inf[:, j - 1] + br[:, j - 1]
    cross = f @ x_inf @ bw.T
    p_inf = _discrete_lyapunov(f, cross + cross.T + driven)
    road_part = np.einsum("ij,jk,ik->i", e, r, e)

    def output_squares(p, xc):
        return np.einsum("ij,jk,ik->i", c, p, c) + 2.0 * np.einsum("ij,jk,ik->i", c, xc, e) + road_part

    first, last = run.warmup_steps, run.n_steps - 1
    total = np.zeros(len(names))
    p, xc = k0 @ r @ k0.T, k0 @ r
    k = 0
    while k < size and k <= last:  # the first steps exactly, until the window has forgotten t = 0
        if k >= first:
            total += output_squares(p, xc)
        fx = f @ xc  # the loop's largest product, once a step
        cross = fx @ bw.T
        p, xc = f @ p @ f.T + cross + cross.T + driven, shift(fx + br)
        k += 1
    if k <= last:  # the rest in closed form: (P_k - P∞, z_k) follow [[F, B ρ], [0, φ]] as a congruence
        rho = phi ** -lag.astype(float)
        z = xc[:, 0] - x_inf[:, 0]
        g = np.zeros((n + 1, n + 1))
        g[:n, :n], g[:n, n], g[n, n] = f, bw @ rho, phi
        pi = np.zeros((n + 1, n + 1))
        pi[:n, :n], pi[:n, n], pi[n, :n] = p - p_inf, z, z
        lo = max(first, k)
        summed = _sum_of_congruences(g, pi, lo - k, last - k)
        h = np.hstack([c, (e @ rho)[:, None]])
        count = last - lo + 1
        total += count * output_squares(p_inf, x_inf) + np.einsum("ij,jk,ik->i", h, summed, h)
    return dict(zip(names, (total / (last - first + 1)).tolist()))


# --- the whole vehicle's twin (docs/model.md §1.6, §9) ---------------------------------------------------------------
TRANSIENT_BIAS = 1e-6  # the largest relative bias the start's transient may leave in a stationary expectation


def _track_spectra(road: Road, run: Run, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sampled tracks' spectral densities ``(S_LL = S_RR, S_LR)`` at normalised frequencies ``omega`` [rad/sample]
    (``var = (1/2π) ∫ S dω`` over ``[-π, π]``), exactly as the kernel makes them (docs/model.md §9): each track
    process's sampled Gauss-Markov recursion, the half-sum and half-difference of two independent ones."""
    from .physics.road import coherence_filter, track_mixing

    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    e = np.exp(1j * omega)
    s_z, s_y, d_z, d_y = track_mixing(road.track_correlation, road.coherence_wavenumber)
    if streams_of(road) < 4:
        single = q * q / np.abs(e - phi) ** 2
        ss, sd = s_z**2 * single, d_z**2 * single
    else:
        c_z0, c_y, c_z1, c_h, _, _ = coherence_filter(road.sigma, road.f0, road.coherence_wavenumber, road.speed,
                                                      run.dt)
        f = np.array([[phi, 0.0], [c_z0 + c_z1 * phi, c_y]])
        g = np.array([[q, 0.0], [c_z1 * q, c_h]])
        det = (e - f[0, 0]) * (e - f[1, 1]) - f[0, 1] * f[1, 0]
        inv = np.empty((omega.size, 2, 2), dtype=complex)  # (e I - F)^-1
        inv[:, 0, 0], inv[:, 1, 1] = (e - f[1, 1]) / det, (e - f[0, 0]) / det
        inv[:, 0, 1], inv[:, 1, 0] = f[0, 1] / det, f[1, 0] / det
        h = inv @ g  # the pair's response to its two unit normals

        def mixed(a, b):
            r = a * h[:, 0, :] + b * h[:, 1, :]
            return np.sum(np.abs(r) ** 2, axis=1)

        ss, sd = mixed(s_z, s_y), mixed(d_z, d_y)
    return ss + sd, ss - sd


def full_sampled_mean_squares(vehicle, road: Road, run: Run, stiffness, damping) -> dict | None:
    """The whole vehicle's twin's expected mean squares over the sampled steps, as the kernel integrates and filters
    it, from the frequency domain of the sampled system: its RK4 step ``x_k+1 = M x_k + Σ_θ N_θ r(k + θ)`` reads each
    wheel's track linearly interpolated at ``k + θ - D_i`` (``θ = 0, 1/2, 1``), so each output's response to a track's
    samples ``e^{jωk}`` is ``C (e^{jω} - M)^-1 Σ_θ N_θ φ_θ(ω) + E(ω)`` exactly; with the tracks' sampled spectra
    (:func:`_track_spectra`) the stationary mean square is ``(1/π) ∫_0^π Re Σ_ab Y_a S_ab Y_b* dω`` (a log-spaced
    trapezoid of 40,000 nodes: below 1e-7 relative on the lightly damped body modes). The kernel starts at rest on
    the initial roads, not from the stationary distribution: the transient's share of the sampled mean decays as
    ``ρ^(2 W)`` (ρ the twin's and the comfort filters' slowest pole, ``W`` the warm-up steps); where it could exceed
    :data:`TRANSIENT_BIAS`, None (the plain estimates stand). Returns ``{"ba_rms", "pitch_rms", "roll_rms", "wk_rms",
    "absorbed_power", "sws_rms_a1l", "dtd_rms_a1l", …}``."""
    a, b, rows, _ = body_structure(vehicle, stiffness, damping).linear_system()
    body = body_of(vehicle)
    labels = body_labels(vehicle)
    m, start, mid, end = rk4_stage_map(a, b, run.dt)
    lam, vec = np.linalg.eig(m)
    wk, ap = _comfort_state_spaces(run.dt, run.shock_cutoff)
    radius = max(np.abs(lam).max(), *(np.abs(np.linalg.eigvals(space[0])).max() for space in (wk, ap)))
    sampled = run.n_steps - run.warmup_steps
    if not radius < 1.0 or radius ** (2 * run.warmup_steps) / ((1.0 - radius**2) * sampled) > TRANSIENT_BIAS:
        return None
    omega = np.concatenate([np.linspace(0.0, 1e-5, 64, endpoint=False), np.geomspace(1e-5, math.pi, 40000)])
    e = np.exp(1j * omega)
    delays = (body.delays(road.speed) / run.dt)[body.axle_of]
    side = body.side

    def phase(node):  # φ_w(ω): wheel w's interpolation of its track at k + node - D
        pos = node - delays
        i0 = np.floor(pos)
        w = pos - i0
        return np.exp(1j * omega[:, None] * i0[None, :]) * ((1.0 - w)[None, :] + w[None, :] * e[:, None])

    vinv = np.linalg.inv(vec)
    maps = [(vinv @ start, phase(0.0)), (vinv @ mid, phase(0.5)), (vinv @ end, phase(1.0))]
    end_phase = phase(0.0)  # the tyre deflection's road at the sample
    resolvent = 1.0 / (e[:, None] - lam[None, :])  # (e^{jω} - Λ)^-1
    names = [name for name in ("ba_rms", "pitch_rms", "roll_rms") if name in rows]
    names += [*(f"sws_rms_{w}" for w in labels), *(f"dtd_rms_{w}" for w in labels)]
    c = np.array([rows[n] if not n.startswith("dtd") else rows["zu_" + n.removeprefix("dtd_rms_")] for n in names])
    cv = c @ vec
    s_same, s_cross = _track_spectra(road if isinstance(vehicle, FullVehicle) else
                                     road.replace(track_correlation=1.0, coherence_wavenumber=math.inf), run, omega)
    f_hz = omega / (2.0 * math.pi * run.dt)
    sections = comfort_filters(run.dt, run.shock_cutoff)
    h_wk = digital_response(sections[:N_WK_SECTIONS], f_hz, run.dt)
    h_ap = digital_response(sections[N_WK_SECTIONS:N_WK_SECTIONS + N_AP_SECTIONS], f_hz, run.dt)
    responses = []
    for a_side in (0, 1):
        on = (side == a_side).astype(float)
        drive = sum((maps_i @ (ph * on[None, :]).T).T for maps_i, ph in maps)  # V^-1 g_a(ω), [nf, n]
        y = (resolvent * drive) @ cv.T  # [nf, outputs]
        for j, name in enumerate(names):
            if name.startswith("dtd"):
                w = labels.index(name.removeprefix("dtd_rms_"))
                y[:, j] -= end_phase[:, w] * on[w]
        y = np.column_stack([y, h_wk * y[:, 0], h_ap * y[:, 0]])
        responses.append(y)
    yl, yr = responses
    density = (np.abs(yl) ** 2 + np.abs(yr) ** 2) * s_same[:, None] + 2.0 * np.real(yl * np.conj(yr)) * s_cross[:, None]
    values = np.trapezoid(density, omega, axis=0) / math.pi
    return dict(zip([*names, "wk_rms", "absorbed_power"], values.tolist()))


def twin_struts(model, road: Road) -> tuple[tuple, tuple]:
    """The linear twin's strut stiffness [N/m] and damping [N s/m] of each axle of
    :func:`hpsweep.bodies.body_of`'s body."""
    if isinstance(model, PitchPlane):
        return vehicle_twin_parameters(model, road)
    k, c = twin_parameters(model.replace(**dict.fromkeys(("seat_mass", "seat_stiffness", "seat_damping",
                                                         "seat_travel"))), road)
    return (k,), (c,)
