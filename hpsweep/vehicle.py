"""The bounce-and-pitch vehicle of SPEC §5: parameters, statics, and the Monte Carlo driver of its kernel.

Each axle's strut and wheel is a :class:`hpsweep.params.Model` whose ``sprung_mass`` is the axle's
static load over g, so ``p0,i = W_i / A1`` and ``H0,i = H_c p_c / p0,i`` follow from the quarter car's
own laws. Work in progress (issue 15): the Python API and the kernel; sweep files, reports and
``limit-speed`` do not know the vehicle yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .core import pitch_kernel as pk
from .core.kernel import group_keys
from .engine import comfort_filters
from .metrics import COMFORT_METRICS
from .core.noise import LANES, fill_normals, stream_keys
from .errors import ParameterError, is_number
from .params import Model, Road, Run, check_time_step
from .physics.gas_spring import GRAVITY
from .physics.road import road_update_coefficients
from .physics.strut import strut_coefficients, strut_force_curve


def default_axle_loads(body_mass: float, positions) -> np.ndarray:
    """Loads [N] closest (least squares) to equal ones with ``sum = M g`` and zero moment about the CG."""
    x = np.asarray(positions, dtype=float)
    n = x.size
    total = body_mass * GRAVITY
    equal = np.full(n, total / n)
    a = np.vstack([np.ones(n), x])
    b = np.array([total, 0.0])
    return equal + a.T @ np.linalg.lstsq(a @ a.T, b - a @ equal, rcond=None)[0]


@dataclass(frozen=True)
class PitchPlane:
    """A rigid body on ``len(axle_positions)`` struts (SPEC §5), one side of the vehicle.

    body_mass [kg], pitch_inertia [kg m²] about the CG, axle_positions [m] from the CG (forward
    positive, front first), axle_loads [N] (default: :func:`default_axle_loads`), driver_position [m],
    strut: the strut and wheel of every axle (its ``sprung_mass`` is replaced by the axle load / g),
    unsprung_mass [kg]: one value or one per axle (default: the strut's).
    """

    body_mass: float = 9360.0
    pitch_inertia: float = 2.4e4
    axle_positions: tuple[float, ...] = (1.6, 0.0, -1.6)
    axle_loads: tuple[float, ...] | None = None
    driver_position: float = 1.2
    strut: Model = Model()
    unsprung_mass: float | tuple[float, ...] | None = None

    def __post_init__(self):
        for key in ("body_mass", "pitch_inertia"):
            v = getattr(self, key)
            if not (is_number(v) and v > 0):
                raise ParameterError(f"model.{key}", v, "must be a finite number > 0")
        x = self.axle_positions
        if not (isinstance(x, tuple) and 1 <= len(x) <= pk.MAX_AXLES and all(is_number(v) for v in x)):
            raise ParameterError("model.axle_positions", x, f"must list 1 to {pk.MAX_AXLES} positions [m]")
        if any(b > a for a, b in zip(x, x[1:])):
            raise ParameterError("model.axle_positions", list(x), "must be front first (non-increasing)")
        if not is_number(self.driver_position):
            raise ParameterError("model.driver_position", self.driver_position, "must be a finite number [m]")
        loads = self.loads
        total = self.body_mass * GRAVITY
        if self.axle_loads is not None:
            if len(self.axle_loads) != len(x) or not all(is_number(v) and v > 0 for v in self.axle_loads):
                raise ParameterError("model.axle_loads", self.axle_loads, f"must list {len(x)} loads > 0 [N]")
            if abs(sum(loads) - total) > 1e-9 * total:
                raise ParameterError("model.axle_loads", list(self.axle_loads),
                                     f"must sum to M g = {total:.6g} N (they sum to {sum(loads):.6g} N)")
            moment = float(np.dot(loads, x))
            if abs(moment) > 1e-9 * total * max(1.0, max(abs(v) for v in x)):
                raise ParameterError("model.axle_loads", list(self.axle_loads),
                                     f"must have zero moment about the CG (sum x_i W_i = {moment:.6g} N m)")
        if min(loads) <= 0:
            raise ParameterError("model.axle_positions", list(x), f"give loads > 0 at every axle (default: {list(loads)})")
        self.axles  # validates every axle's strut at its load

    @property
    def loads(self) -> np.ndarray:
        return (np.asarray(self.axle_loads, dtype=float) if self.axle_loads is not None
                else default_axle_loads(self.body_mass, self.axle_positions))

    @property
    def axles(self) -> tuple[Model, ...]:
        """The strut and wheel of each axle as a quarter-car Model carrying that axle's load."""
        n = len(self.axle_positions)
        mu = self.unsprung_mass
        masses = (mu,) * n if (mu is None or is_number(mu)) else tuple(mu)
        if len(masses) != n:
            raise ParameterError("model.unsprung_mass", mu, f"must be one value or {n} values")
        return tuple(self.strut.replace(sprung_mass=float(w) / GRAVITY,
                                        **({} if m is None else {"unsprung_mass": float(m)}))
                     for w, m in zip(self.loads, masses))

    def delays(self, speed: float) -> np.ndarray:
        """``tau_i = (x_1 - x_i) / v`` [s]."""
        x = np.asarray(self.axle_positions)
        return (x[0] - x) / speed


def equilibrium_pose(vehicle: PitchPlane, road_heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heave and pitch [m, rad] of the body closest (least squares) to rest on ``road_heights`` [axles, lanes]."""
    x = np.asarray(vehicle.axle_positions)
    a = np.vstack([np.ones_like(x), x]).T  # z + x_i th = z_r,i
    sol, *_ = np.linalg.lstsq(a, road_heights, rcond=None)
    return sol[0], sol[1]


def pack_vehicle(vehicle: PitchPlane, road: Road, run: Run) -> np.ndarray:
    prm = np.zeros(pk.N_PITCH_PARAM)
    prm[pk.Q_INV_M] = 1.0 / vehicle.body_mass
    prm[pk.Q_INV_I] = 1.0 / vehicle.pitch_inertia
    prm[pk.Q_DRIVER] = vehicle.driver_position
    sigma = road.sigma
    prm[pk.Q_PHI], prm[pk.Q_Q] = road_update_coefficients(sigma, road.f0, run.dt)
    prm[pk.Q_SIGMA] = sigma
    prm[pk.Q_STROKE] = vehicle.strut.stroke_limit
    prm[pk.Q_FILTERS:] = comfort_filters(run.dt, run.shock_cutoff).reshape(-1)
    delays = vehicle.delays(road.speed) / run.dt
    for a in range(pk.MAX_AXLES):
        s = pk.Q_AXLE + a * pk.AXLE_SIZE
        if a >= len(vehicle.axle_positions):
            prm[s + 1] = 1.0  # an unused axle: no forces, so it stays at rest
            prm[s + 4] = math.inf
            continue
        m = vehicle.axles[a]
        prm[s] = vehicle.axle_positions[a]
        prm[s + 1] = 1.0 / m.unsprung_mass
        prm[s + 2] = m.tyre_stiffness
        prm[s + 3] = -m.tyre_static_load if m.strut == "physical" else -math.inf
        prm[s + 4] = m.tyre_static_load / m.tyre_stiffness
        prm[s + 5] = delays[a]
        prm[s + 6:s + 6 + pk.NS] = strut_coefficients(m)
    return prm


def run_vehicle(vehicle: PitchPlane, road: Road, run: Run, first_seed: int, stop_seed: int,
                zero_delays: bool = False) -> dict[str, np.ndarray]:
    """Simulate seeds ``first_seed .. stop_seed-1``: per-trajectory metric arrays and status.

    ``zero_delays`` (a test hook) gives every axle the front axle's road.
    """
    if road.deterministic_input:
        raise ParameterError("road.profile", road.profile, "the pitch-plane vehicle takes the random road only (so far)")
    for m in vehicle.axles:
        check_time_step(m, run.dt)
    prm = pack_vehicle(vehicle, road, run)
    n_axles = len(vehicle.axle_positions)
    if zero_delays:
        for a in range(pk.MAX_AXLES):
            prm[pk.Q_AXLE + a * pk.AXLE_SIZE + 5] = 0.0
    delays = np.array([prm[pk.Q_AXLE + a * pk.AXLE_SIZE + 5] for a in range(n_axles)])
    n_pre = int(math.ceil(delays.max())) + 2
    n_hist = n_pre + 2
    n_seeds = stop_seed - first_seed
    n_groups = -(-n_seeds // LANES)
    keys = np.zeros((n_groups * LANES, 2), dtype=np.uint64)
    keys[:n_seeds] = stream_keys(run.seed, first_seed, stop_seed)
    keys = group_keys(keys)
    work = np.zeros((1, n_groups, pk.N_PITCH_WORK, LANES))
    hist = np.zeros((1, n_groups, n_hist, LANES))
    phi, q, sigma = prm[pk.Q_PHI], prm[pk.Q_Q], prm[pk.Q_SIGMA]
    pre_blocks = -(-n_pre // 4)
    for g in range(n_groups):
        gk = keys[g * 2 * LANES:(g + 1) * 2 * LANES]
        z0 = np.empty(4 * LANES)
        fill_normals(gk, 0, z0)
        front = sigma * z0[:LANES]
        # The front road before t = 0, backwards from z_r(0): the stationary OU process is time-reversible.
        pre = np.empty(4 * pre_blocks * LANES)
        fill_normals(gk, pk.PRE_ROAD_BLOCK, pre)
        pre = pre.reshape(-1, LANES)
        z = front.copy()
        hist[0, g, 0] = z
        for j in range(1, n_pre + 1):
            z = phi * z + q * pre[j - 1]
            hist[0, g, (-j) % n_hist] = z
        work[0, g, pk.R_ZR] = front
        # Equilibrium over the initial road heights (SPEC §5): wheels on their roads, body fitted to them.
        under = np.empty((n_axles, LANES))
        for a in range(n_axles):
            pos = -delays[a]
            i0 = math.floor(pos)
            w = pos - i0
            under[a] = hist[0, g, i0 % n_hist] * (1 - w) + hist[0, g, (i0 + 1) % n_hist] * w
            work[0, g, pk.R_ZU + 2 * a] = under[a]
        zb, th = equilibrium_pose(vehicle, under)
        work[0, g, pk.R_Z], work[0, g, pk.R_TH] = zb, th
        # FSAL forces at the start.
        for a in range(n_axles):
            m = vehicle.axles[a]
            spring, damper, _ = strut_force_curve(m, under[a] - (zb + vehicle.axle_positions[a] * th), 0.0)
            work[0, g, pk.R_F + a] = spring - damper
    flat, hflat = work.reshape(-1), hist.reshape(-1)
    block = 8192
    normals = np.empty(4 * (block // 4 + 2) * LANES)
    accel = np.empty(block * LANES)
    for step in range(0, run.n_steps, block):
        steps = min(block, run.n_steps - step)
        pk.advance_pitch_block(flat, hflat, prm[None, :], keys, step, steps, run.warmup_steps, run.dt, n_hist, normals,
                               accel, run.comfort)
    rows = work.transpose(2, 0, 1, 3).reshape(pk.N_PITCH_WORK, n_groups * LANES)[:, :n_seeds]
    n = run.n_steps - run.warmup_steps
    out = {"ba_rms": np.sqrt(rows[pk.R_BA2] / n), "pitch_rms": np.sqrt(rows[pk.R_PITCH2] / n),
           "peak_accel": rows[pk.R_SHOCKPEAK].copy()}
    # At the driver's seat, with the quarter car's reductions (hpsweep.metrics).
    out["wk_rms"] = np.sqrt(rows[pk.R_WK2] / n)
    out["vdv"] = (rows[pk.R_WK4] * run.dt) ** 0.25
    out["absorbed_power"] = rows[pk.R_AP2] / n
    with np.errstate(invalid="ignore", divide="ignore"):
        out["crest_factor"] = rows[pk.R_WKPEAK] / out["wk_rms"]
    if not run.comfort:
        for name in COMFORT_METRICS:
            out[name] = np.full(n_seeds, np.nan)
    for a in range(n_axles):
        out[f"sws_rms_a{a + 1}"] = np.sqrt(rows[pk.R_X2 + a] / n)
        out[f"dtd_rms_a{a + 1}"] = np.sqrt(rows[pk.R_DTD2 + a] / n)
        out[f"sws_peak_a{a + 1}"] = rows[pk.R_PEAK + a].copy()
    for name, base, reduce in (("sws_rms", pk.R_X2, "rms"), ("dtd_rms", pk.R_DTD2, "rms"), ("sws_peak", pk.R_PEAK, "max"),
                               ("stroke_exceedance", pk.R_EXCEED, "frac"), ("lift_off", pk.R_LIFT, "frac")):
        values = rows[base:base + n_axles]
        values = np.sqrt(values / n) if reduce == "rms" else (values / n if reduce == "frac" else values)
        out[name] = values.max(axis=0)  # the worst axle
    status = rows[pk.R_STATUS].astype(np.int8)
    for v in out.values():
        v[status != pk.OK] = np.nan
    out["status"] = status
    return out
