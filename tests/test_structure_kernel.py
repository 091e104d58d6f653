"""The kernel of any structure (hpsweep.core.structure_kernel) against the quarter car's kernel, the RK4 map of the
structure's linear system, and the exact covariance of random structures (issue 54's tests)."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from hpsweep.bodies import body_structure
from hpsweep.coefficients import StrutCoefficients, TyreCoefficients
from hpsweep.core import kernel, structure_kernel as sk
from hpsweep.core.layout import OK
from hpsweep.engine import pack_point
from hpsweep.params import Model, Road
from hpsweep.physics.linear import stationary_covariance
from structures import random_structure
from hpsweep.twin import rk4_stage_map

L = sk.L
ROOT = Path(__file__).resolve().parents[1]


def _random_structure(rng):
    """A random structure stiff and damped enough for a short warm-up (slowest pole about -0.8 /s)."""
    return random_structure(rng, n=5, n_elements=7, stiffness=(20.0, 60.0), damping=(1.0, 4.0), hold=(5.0, 25.0))


def _run(packed, n, n_outputs, ends, mids, dt, warmup=0, state=None):
    """One group through the kernel: ``ends`` [(steps + 1), inputs, L], ``mids`` [steps, inputs, L]."""
    state = np.zeros(2 * n * L) if state is None else state
    status, sums = np.zeros(L), np.zeros(max(1, n_outputs) * L)
    steps = mids.shape[0]
    sk.advance_structure(state, status, sums, ends.reshape(-1).copy(), mids.reshape(-1).copy(), 0, steps, warmup, dt,
                         *packed)
    return state, status, sums


def test_the_quarter_car_as_data_is_the_quarter_car_kernel():
    # The quarter car's structure (bodies.body_structure) with its own strut and tyre records, stepped by the generic
    # kernel, against the quarter car's trace kernel on one nonlinear road: the same laws, the same RK4 (the
    # generalised forces of a ±1 row and a diagonal M⁻¹ are exact), so the histories agree to rounding (1e-12 of their
    # range, the bound; they are usually equal to the bit).
    model = Model(charge_pressure=3e6)
    dt = 1e-3
    prm = pack_point(model, Road(), dt)
    P = kernel.PARAMS
    strut = StrutCoefficients(*prm[P.span("strut")])
    tyre = TyreCoefficients(*prm[P.span("tyre")])
    s = body_structure(model, (1.0,), (1.0,))
    assert s.elements[0].kind == "strut" and s.elements[1].kind == "tyre"
    assert s.elements[1].stiffness == prm[P.kt] and np.isclose(1.0 / s.mass[0, 0], prm[P.inv_ms], rtol=1e-15)
    packed = sk.pack(s, {0: strut, 1: tyre})
    n_steps = 3000
    t = np.arange(n_steps + 1) * dt
    rng = np.random.default_rng(5)
    amp = rng.uniform(0.005, 0.05, size=L)
    road = lambda tt: (amp[None, :] * np.sin(2 * np.pi * 1.7 * tt[:, None] + np.arange(L)[None, :])
                       + 0.01 * np.sin(2 * np.pi * 9.0 * tt[:, None]))
    ends, mids = road(t)[:, None, :], road(t[:-1] + dt / 2)[:, None, :]
    state = np.zeros(2 * s.n * L)
    history = np.empty((n_steps + 1, L))
    history[0] = state[:L]
    status, sums = np.zeros(L), np.zeros(len(s.outputs) * L)
    for k in range(n_steps):  # one step a call, to read every step's body height
        sk.advance_structure(state, status, sums, ends[k:k + 2].reshape(-1).copy(), mids[k:k + 1].reshape(-1).copy(), k,
                             1, 0, dt, *packed)
        history[k + 1] = state[:L]
    assert np.all(status == OK)
    for l in range(L):
        out = np.empty((n_steps + 1, kernel.N_TRACE))
        assert kernel.trace(np.zeros(4), ends[:, 0, l].copy(), mids[:, 0, l].copy(), prm, dt, out) == kernel.OK
        z = out[:, 0]
        assert np.max(np.abs(history[:, l] - z)) <= 1e-12 * np.ptp(z)


def test_a_random_structure_steps_as_its_linear_systems_rk4_map():
    # The kernel's sparse rows and M⁻¹ nonzeros against numpy's dense RK4 map of the same linear system
    # (hpsweep.twin.rk4_stage_map: x' = M x + N0 r(t) + N½ r(t + dt/2) + N1 r(t + dt)), built independently of the
    # kernel: to rounding over 400 steps on random inputs.
    rng = np.random.default_rng(2)
    s = _random_structure(rng)
    packed = sk.pack(s)
    dt, steps = 0.01, 400
    ends = rng.normal(size=(steps + 1, s.n_inputs, L))
    mids = rng.normal(size=(steps, s.n_inputs, L))
    x0 = rng.normal(size=(2 * s.n, L))
    state, status, sums = _run(packed, s.n, len(s.outputs), ends, mids, dt, state=x0.reshape(-1).copy())
    a, b, rows, feed = s.linear_system()
    m, n0, nm, n1 = rk4_stage_map(a, b, dt)
    x = x0.copy()
    ref = np.zeros((len(s.outputs), L))
    names = list(s.outputs)
    for k in range(steps):
        x = m @ x + n0 @ ends[k] + nm @ mids[k] + n1 @ ends[k + 1]
        for j, name in enumerate(names):
            ref[j] += (rows[name] @ x + feed[name] @ ends[k + 1]) ** 2
    assert np.all(status == OK)
    assert np.allclose(state.reshape(2 * s.n, L), x, rtol=0, atol=1e-11 * np.abs(x).max())
    assert np.allclose(sums.reshape(-1, L), ref, rtol=1e-11)


def _ou_inputs(rng, n_inputs, steps, dt, theta, sigma):
    """Independent Ornstein-Uhlenbeck road inputs sampled exactly at the step ends and midpoints (each half step is
    the exact AR(1) update of half the step): ``ends [(steps + 1), inputs, L]``, ``mids [steps, inputs, L]``."""
    phi = math.exp(-theta * dt / 2)
    q = sigma * math.sqrt(1.0 - phi * phi)
    x = sigma * rng.normal(size=(n_inputs, L))
    ends, mids = np.empty((steps + 1, n_inputs, L)), np.empty((steps, n_inputs, L))
    ends[0] = x
    for k in range(steps):
        x = phi * x + q * rng.normal(size=x.shape)
        mids[k] = x
        x = phi * x + q * rng.normal(size=x.shape)
        ends[k + 1] = x
    return ends, mids


@pytest.mark.parametrize("seed", [4, 9])
def test_a_random_structure_on_random_roads_has_its_exact_lyapunov_mean_squares(seed):
    # Any topology: a random structure (full mass matrix, random sparse rows) driven by independent OU road inputs
    # (rate theta, sd sigma), its sampled mean squares against the stationary covariance of the structure and the
    # inputs together (the Lyapunov equation of the augmented Itô system). 4 groups x 16 lanes, each its own seed; the
    # standard error from the spread of the 64 trajectories' means (independent), the tolerance 4 of them; the time
    # step's bias (RK4 of a rough input, dt = 2 ms) is below 0.3 % of these mean squares (measured: halving dt moves
    # them by less), well inside.
    rng = np.random.default_rng(seed)
    s = _random_structure(rng)
    packed = sk.pack(s)
    dt, steps, warmup, theta, sigma = 0.002, 20000, 3000, 2.0, 0.1
    per_lane = []
    for g in range(4):
        ends, mids = _ou_inputs(rng, s.n_inputs, steps, dt, theta, sigma)
        _, status, sums = _run(packed, s.n, len(s.outputs), ends, mids, dt, warmup=warmup)
        assert np.all(status == OK)
        per_lane.append(sums.reshape(-1, L) / (steps - warmup))
    ms = np.concatenate(per_lane, axis=1)  # [outputs, lanes]
    a, b, rows, feed = s.linear_system()
    nx, ni = a.shape[0], s.n_inputs
    big_a = np.zeros((nx + ni, nx + ni))
    big_a[:nx, :nx], big_a[:nx, nx:], big_a[nx:, nx:] = a, b, -theta * np.eye(ni)
    big_b = np.zeros((nx + ni, ni))
    big_b[nx:] = sigma * math.sqrt(2.0 * theta) * np.eye(ni)
    p = stationary_covariance(big_a, big_b)
    for j, name in enumerate(s.outputs):
        c = np.concatenate([rows[name], feed[name]])
        exact = c @ p @ c
        se = ms[j].std(ddof=1) / math.sqrt(ms.shape[1])
        assert abs(ms[j].mean() - exact) < 4.0 * se + 3e-3 * exact, (name, ms[j].mean(), exact, se)
        assert se < 0.05 * exact  # power: a 20 % error in a mean square would be caught


def test_a_collapsed_strut_fails_its_lane_only():
    # The paper's strut driven into its gas collapse by a road step far beyond its stroke: that lane bottoms out (or
    # goes non-finite), the others stay OK (the quarter car's failed-lane rule, lane by lane).
    model = Model()
    dt = 1e-3
    prm = pack_point(model, Road(), dt)
    P = kernel.PARAMS
    s = body_structure(model, (1.0,), (1.0,))
    packed = sk.pack(s, {0: StrutCoefficients(*prm[P.span("strut")]), 1: TyreCoefficients(*prm[P.span("tyre")])})
    steps = 500
    ends, mids = np.zeros((steps + 1, 1, L)), np.zeros((steps, 1, L))
    ends[50:, 0, 3], mids[50:, 0, 3] = 5.0, 5.0  # lane 3 meets a 5 m step
    _, status, _ = _run(packed, s.n, len(s.outputs), ends, mids, dt)
    assert status[3] != OK and np.all(np.delete(status, 3) == OK)


def test_pack_refuses_a_law_without_its_coefficients():
    s = body_structure(Model(), (1.0,), (1.0,))
    with pytest.raises(TypeError, match="needs a StrutCoefficients"):
        sk.pack(s, {1: TyreCoefficients(-1e9, -math.inf, 0.0)})


# Words that name a vehicle part: the structure kernel reads coordinates, elements and outputs as numbers (the strut's
# and the tyre's laws are laws, as a spring's is: an element carries them, wherever it sits).
VEHICLE_WORDS = ("seat", "axle", "wheel", "body", "pitch", "roll", "heave", "bar", "cab", "frame", "driver", "sprung")


def test_the_structure_kernel_names_no_vehicle_part():
    # Its identifiers (names, attributes, arguments), not its prose: a kernel that says "seat" has a seat written in.
    tree = ast.parse((ROOT / "hpsweep" / "core" / "structure_kernel.py").read_text())
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in n.args}
    offending = sorted(n for n in names if any(w in n.lower() for w in VEHICLE_WORDS))
    assert offending == []
