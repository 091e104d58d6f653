"""The vehicle as data (hpsweep.structure): a structure's linear system against independent constructions.

Each check builds the reference another way: the equations of motion written out by hand from SPEC §9 and eqs. 15-16,
the generalised eigenproblem ``K v = ω² M v`` (scipy), the Lagrangian energies, and a white-noise-driven random
structure's Lyapunov covariance against a direct Monte Carlo of its Itô system."""

import math

import numpy as np
import pytest
import scipy.linalg

from hpsweep.bodies import body_structure
from hpsweep.params import FullVehicle, Model, PitchPlane
from hpsweep.physics.linear import quarter_car, stationary_covariance
from hpsweep.structure import Element, Structure
from structures import random_structure


def test_the_quarter_car_is_eqs_15_16_bit_for_bit():
    # m_s z̈_s = K (z_u - z_s) + C (ż_u - ż_s), m_u z̈_u = -K (z_u - z_s) - C (ż_u - ż_s) + K_t (z_r - z_u), written out
    ms, mu, kt, k, c = 3200.0, 300.0, 1.2e6, 1.3e5, 7.0e3
    a, b, rows, feed = quarter_car(ms, mu, kt, k, c).linear_system("interleaved")
    ref = np.array([[0.0, 1.0, 0.0, 0.0], [-k / ms, -c / ms, k / ms, c / ms], [0.0, 0.0, 0.0, 1.0],
                    [k / mu, c / mu, -(k + kt) / mu, -c / mu]])
    assert np.array_equal(a, ref)
    assert np.array_equal(b[:, 0], [0.0, 0.0, 0.0, kt / mu])
    assert np.array_equal(rows["ba_rms"], ref[1]) and np.array_equal(rows["sws_rms"], [-1.0, 0.0, 1.0, 0.0])
    assert np.array_equal(rows["dtd_rms"], [0.0, 0.0, 1.0, 0.0]) and np.array_equal(feed["dtd_rms"], [-1.0])
    # the model's declaration (bodies.body_structure) is the same system, to the bit
    model = Model()
    mine = body_structure(model, (k,), (c,)).linear_system("interleaved")
    ref2 = quarter_car(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, k, c).linear_system("interleaved")
    assert np.array_equal(mine.a, ref2.a) and np.array_equal(mine.b, ref2.b)


def _full_by_hand(v: FullVehicle, k, c):
    """SPEC §9's equations written out, term by term, for a vehicle with a seat: x = (q, q̇), q = (z, θ, φ, z_s,
    z_u,1l, z_u,1r, …)."""
    n_w = 2 * v.n_axles
    n = 4 + n_w
    ms, ks, cs = v.seat_mass, v.seat_stiffness, v.seat_damping
    xd, yd = v.driver_position, v.driver_offset
    m, iy, ix = v.body_mass - ms, v.pitch_inertia - ms * xd**2, v.roll_inertia - ms * yd**2
    kk, cc, bq = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n_w))
    for i, (x, b, karb) in enumerate(zip(v.axle_positions, v.track_widths, v.anti_roll_stiffnesses)):
        for s, y in ((0, b / 2), (1, -b / 2)):
            w = 4 + 2 * i + s
            mu, kt = v.axles[i].unsprung_mass, v.axles[i].tyre_stiffness
            # the strut's force on the body F = k (z_u - p) + c (ż_u - ṗ), p = z + x θ + y φ; -F on the wheel
            for j, lever in ((0, 1.0), (1, x), (2, y)):  # the body's equations: F, x F, y F
                kk[j, w] -= lever * k[i]
                cc[j, w] -= lever * c[i]
                for jj, lever2 in ((0, 1.0), (1, x), (2, y)):
                    kk[j, jj] += lever * lever2 * k[i]
                    cc[j, jj] += lever * lever2 * c[i]
                kk[w, j] -= lever * k[i]
                cc[w, j] -= lever * c[i]
            kk[w, w] += k[i] + kt
            cc[w, w] += c[i]
            bq[w, 2 * i + s] = kt
        # T = -k_arb (φ - (z_uL - z_uR)/B): +T on the roll, ∓T/B on the wheels
        l, r = 4 + 2 * i, 5 + 2 * i
        g = np.zeros(n)
        g[2], g[l], g[r] = 1.0, -1.0 / b, 1.0 / b
        kk += karb * np.outer(g, g)
    g = np.zeros(n)  # the seat: m_s z̈_s = -k_s (z_s - p_d) - c_s (ż_s - ṗ_d), the reaction on the body at p_d
    g[3], g[0], g[1], g[2] = 1.0, -1.0, -xd, -yd
    kk += ks * np.outer(g, g)
    cc += cs * np.outer(g, g)
    mass = np.diag([m, iy, ix, ms, *np.repeat([a.unsprung_mass for a in v.axles], 2)])
    return mass, kk, cc, bq


def test_the_whole_vehicle_is_spec_9_written_out():
    v = FullVehicle(axle_positions=[1.7, -0.3, -1.8], track_width=[2.0, 2.1, 2.2], anti_roll_stiffness=[2e5, 0.0, 1e5],
                    seat_mass=100.0, seat_stiffness=1.2e4, seat_damping=900.0, driver_offset=0.4)
    k, c = np.array([1.1e5, 1.3e5, 1.2e5]), np.array([6e3, 7e3, 8e3])
    s = body_structure(v, k, c)
    mass, kk, cc, bq = _full_by_hand(v, k, c)
    assert np.array_equal(s.mass, mass)
    # sums in another order: equal to rounding
    scale = np.abs(kk).max()
    assert np.abs(s.stiffness_matrix() - kk).max() < 1e-14 * scale
    assert np.abs(s.damping_matrix() - cc).max() < 1e-14 * np.abs(cc).max()
    assert np.array_equal(s.input_matrix(), bq)
    a, b, rows, feed = s.linear_system()
    n = s.n
    inv = np.linalg.inv(mass)
    assert np.allclose(a[n:, :n], -inv @ kk, rtol=0, atol=1e-13 * np.abs(inv @ kk).max())
    assert np.allclose(b[n:], inv @ bq, rtol=0, atol=1e-15 * np.abs(inv @ bq).max())
    # the seat's acceleration is its own coordinate's; the first left wheel's deflection z_u - (z + x θ + y φ)
    assert np.array_equal(rows["ba_rms"], a[n + 3])
    x1, y1 = v.axle_positions[0], v.track_widths[0] / 2
    expect = np.zeros(2 * n)
    expect[[4, 0, 1, 2]] = (1.0, -1.0, -x1, -y1)
    assert np.array_equal(rows["sws_rms_a1l"], expect)
    assert feed["dtd_rms_a1r"][1] == -1.0 and not feed["ba_rms"].any()


def test_one_track_bodies_declare_only_their_coordinates():
    assert body_structure(PitchPlane(), (1e5,) * 3, (5e3,) * 3).coordinates == ("z", "th", "zu_a1", "zu_a2", "zu_a3")
    seated = Model(seat_mass=80.0, seat_stiffness=1e4, seat_damping=500.0)
    assert body_structure(seated, (1e5,), (5e3,)).coordinates == ("z", "zs", "zu_a1")
    assert "roll_rms" not in body_structure(PitchPlane(), (1e5,) * 3, (5e3,) * 3).outputs


def test_undamped_frequencies_are_the_generalised_eigenproblem():
    # A's eigenvalues are ±jω with ω² the eigenvalues of K v = ω² M v (scipy's generalised symmetric solver), for a
    # coupled (non-diagonal) mass matrix as for a diagonal one
    rng = np.random.default_rng(3)
    s = random_structure(rng)
    undamped = Structure(s.coordinates, s.mass, tuple(Element(e.kind, e.row, e.stiffness, 0.0, e.input, e.wheel, e.label)
                                                      for e in s.elements), s.n_inputs, s.outputs)
    a = undamped.linear_system().a
    omega2 = scipy.linalg.eigh(undamped.stiffness_matrix(), undamped.mass, eigvals_only=True)
    lam = np.linalg.eigvals(a)
    assert np.abs(lam.real).max() < 1e-9 * math.sqrt(omega2.max())
    assert np.allclose(np.sort(np.abs(lam.imag))[::2], np.sqrt(np.sort(omega2)), rtol=1e-10)


def test_the_linear_system_conserves_the_lagrangian_energy():
    # Undamped and unforced, E = ½ q̇ᵀ M q̇ + ½ qᵀ K q has dE/dt = q̇ᵀ (M q̈ + K q) = 0 at every state: A must be the
    # Euler-Lagrange equations of those energies, whatever the topology.
    rng = np.random.default_rng(7)
    s = random_structure(rng, n=7, n_elements=11, width=4)
    zero = Structure(s.coordinates, s.mass, tuple(Element(e.kind, e.row, e.stiffness, 0.0, e.input, e.wheel, e.label)
                                                  for e in s.elements), s.n_inputs, s.outputs)
    a = zero.linear_system().a
    n, kk = s.n, s.stiffness_matrix()
    for _ in range(5):
        x = rng.normal(size=2 * n)
        dx = a @ x
        q, v = x[:n], x[n:]
        de = v @ s.mass @ dx[n:] + q @ kk @ dx[:n]
        assert abs(de) < 1e-12 * (abs(v @ s.mass @ v) + abs(q @ kk @ q))


def test_orders_are_one_system_permuted():
    s = body_structure(FullVehicle(seat_mass=90.0, seat_stiffness=1e4, seat_damping=600.0), (1e5,) * 3, (6e3,) * 3)
    blocks, inter = s.linear_system(), s.linear_system("interleaved")
    n = s.n
    perm = np.ravel(np.column_stack([np.arange(n), n + np.arange(n)]))
    assert np.array_equal(inter.a, blocks.a[np.ix_(perm, perm)]) and np.array_equal(inter.b, blocks.b[perm])
    assert all(np.array_equal(inter.rows[k], blocks.rows[k][perm]) for k in blocks.rows)


def _root(cov):
    """A square root of a covariance that may be singular (the noise enters through the road inputs only)."""
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def test_a_random_structure_under_white_noise_matches_its_lyapunov_covariance():
    # dx = (A x) dt + B dW with the road inputs white: the stationary covariance of outputs from the Lyapunov equation
    # against a simulation by the exact discretisation (x_k+1 = e^{A h} x_k + w_k, w_k ~ N(0, Q_h), Q_h from Van Loan's
    # block exponential), 400 independent paths started stationary. The standard error is taken from the spread of the
    # 400 paths' own means (the samples along one path are correlated), and 4 of them is the tolerance: a wrong A, B or
    # output row moves the variance by far more.
    rng = np.random.default_rng(11)
    s = random_structure(rng, n=5, n_elements=8, n_inputs=2, width=3)
    a, b, rows, feed = s.linear_system()
    p = stationary_covariance(a, b)
    h = 0.05
    nx = a.shape[0]
    van = scipy.linalg.expm(np.block([[-a, b @ b.T], [np.zeros((nx, nx)), a.T]]) * h)
    f = van[nx:, nx:].T
    q = f @ van[:nx, nx:]
    chol = _root(q)
    paths = 400
    x = _root(p) @ rng.normal(size=(nx, paths))  # start stationary
    samples = []
    for k in range(2000):
        x = f @ x + chol @ rng.normal(size=(nx, paths))
        if k % 10 == 9:
            samples.append(x.copy())
    xs = np.stack(samples)  # [samples, states, paths]
    for name in ("q1", "v2"):  # outputs with no feedthrough of the (white) input
        c = rows[name]
        exact = c @ p @ c
        per_path = (np.einsum("i,tip->tp", c, xs) ** 2).mean(axis=0)
        se = per_path.std(ddof=1) / math.sqrt(paths)
        assert abs(per_path.mean() - exact) < 4.0 * se, name
        assert se < 0.02 * exact  # the check has power: a 10 % error in a variance is 5 standard errors


def test_bad_structures_are_refused_with_the_reason():
    rows = (Element("spring", ((0, 1.0),), 1.0),)
    with pytest.raises(ValueError, match="positive definite"):
        Structure(("a", "b"), np.diag([1.0, -1.0]), rows)
    with pytest.raises(ValueError, match="symmetric"):
        Structure(("a", "b"), [[1.0, 0.1], [0.0, 1.0]], rows)
    with pytest.raises(ValueError, match="beyond the 1 declared"):
        Structure(("a",), [[1.0]], (Element("spring", ((1, 1.0),), 1.0),))
    with pytest.raises(ValueError, match="distinct"):
        Element("spring", ((0, 1.0), (0, 2.0)), 1.0)
    with pytest.raises(ValueError, match="kind 'cab'"):
        Element("cab", ((0, 1.0),), 1.0)
    with pytest.raises(ValueError, match="must be >= 0"):
        Element("spring", ((0, 1.0),), -1.0)
    with pytest.raises(ValueError, match="each named once"):
        Structure(("a", "a"), np.eye(2), ())
