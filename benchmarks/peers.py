"""The same quarter car written the ways users would otherwise write it (for the benchmark only).

All implement docs/model.md §1: gas spring W/(1 - a x/H0)^r - W, asymmetric 1.75-power damper, tyre
spring, ISO 8608 road by its exact update, RK4 at fixed dt (solve_ivp: its default RK45).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hpsweep import Model, Road


def constants(model: Model, road: Road, dt: float):
    phi = math.exp(-2 * math.pi * road.f0 * dt)
    q = road.sigma * math.sqrt(1 - math.exp(-4 * math.pi * road.f0 * dt))
    return dict(ms=model.sprung_mass, mu=model.unsprung_mass, kt=model.tyre_stiffness, w=model.weight,
                alpha=model.area_ratio / model.gas_height, r=model.polytropic_exponent,
                creb=model.rebound_coefficient, ccom=model.compression_coefficient, phi=phi, q=q, sigma=road.sigma)


def _force(x, v, c, xp=np):
    gas = c["w"] * (1.0 - c["alpha"] * x) ** (-c["r"]) - c["w"]
    damper = xp.where(v >= 0, c["creb"], -c["ccom"]) * xp.abs(v) ** 1.75
    return gas - damper


def scipy_trajectory(model, road, dt, n_steps, seed):
    """scipy.integrate.solve_ivp (RK45, max_step = dt) on a pre-generated, linearly interpolated road."""
    from scipy.integrate import solve_ivp

    c = constants(model, road, dt)
    rng = np.random.default_rng(seed)
    z = np.empty(n_steps + 1)
    z[0] = c["sigma"] * rng.standard_normal()
    xi = rng.standard_normal(n_steps)
    for k in range(n_steps):
        z[k + 1] = c["phi"] * z[k] + c["q"] * xi[k]
    t = np.arange(n_steps + 1) * dt

    def rhs(tt, y):
        zr = np.interp(tt, t, z)
        f = float(_force(y[2] - y[0], y[1] - y[3], c))
        return [y[1], f / c["ms"], y[3], (-f - c["kt"] * (y[2] - zr)) / c["mu"]]

    sol = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0, 0.0, 0.0], max_step=dt, t_eval=t, rtol=1e-6, atol=1e-9)
    return sol.y


def numpy_rk4(model, road, dt, n_steps, n_traj, seed):
    """RK4 vectorised across trajectories with numpy arrays; returns the BA mean square."""
    c = constants(model, road, dt)
    rng = np.random.default_rng(seed)
    y = np.zeros((4, n_traj))
    zr = c["sigma"] * rng.standard_normal(n_traj)
    acc = np.zeros(n_traj)

    def deriv(y, zr):
        f = _force(y[2] - y[0], y[1] - y[3], c)
        return np.stack([y[1], f / c["ms"], y[3], (-f - c["kt"] * (y[2] - zr)) / c["mu"]]), f

    for _ in range(n_steps):
        zr1 = c["phi"] * zr + c["q"] * rng.standard_normal(n_traj)
        zm = 0.5 * (zr + zr1)
        k1, _ = deriv(y, zr)
        k2, _ = deriv(y + 0.5 * dt * k1, zm)
        k3, _ = deriv(y + 0.5 * dt * k2, zm)
        k4, _ = deriv(y + dt * k3, zr1)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        zr = zr1
        _, f = deriv(y, zr)
        acc += (f / c["ms"]) ** 2
    return acc / n_steps


@numba.njit(cache=True)
def _numba_naive(ms, mu, kt, w, alpha, r, creb, ccom, phi, q, sigma, dt, n_steps, n_traj, seed):
    np.random.seed(seed)
    out = np.zeros(n_traj)
    for j in range(n_traj):
        zs = vs = zu = vu = 0.0
        zr = sigma * np.random.standard_normal()
        acc = 0.0
        for _ in range(n_steps):
            zr1 = phi * zr + q * np.random.standard_normal()
            zm = 0.5 * (zr + zr1)
            y = np.array([zs, vs, zu, vu])
            ks = np.zeros((4, 4))
            for s in range(4):
                if s == 0:
                    yy, zz = y, zr
                elif s == 3:
                    yy, zz = y + dt * ks[2], zr1
                else:
                    yy, zz = y + 0.5 * dt * ks[s - 1], zm
                x = yy[2] - yy[0]
                v = yy[1] - yy[3]
                f = w * (1.0 - alpha * x) ** (-r) - w - (creb if v >= 0 else -ccom) * abs(v) ** 1.75
                ks[s, 0] = yy[1]
                ks[s, 1] = f / ms
                ks[s, 2] = yy[3]
                ks[s, 3] = (-f - kt * (yy[2] - zz)) / mu
            y = y + dt / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
            zs, vs, zu, vu = y[0], y[1], y[2], y[3]
            zr = zr1
            x = zu - zs
            v = vs - vu
            f = w * (1.0 - alpha * x) ** (-r) - w - (creb if v >= 0 else -ccom) * abs(v) ** 1.75
            acc += (f / ms) ** 2
        out[j] = acc / n_steps
    return out


def numba_naive(model, road, dt, n_steps, n_traj, seed):
    """A straightforward numba kernel: one trajectory at a time, libm pow, RNG in the loop."""
    c = constants(model, road, dt)
    return _numba_naive(c["ms"], c["mu"], c["kt"], c["w"], c["alpha"], c["r"], c["creb"], c["ccom"], c["phi"],
                        c["q"], c["sigma"], dt, n_steps, n_traj, seed)


def jax_rk4(model, road, dt, n_steps, n_traj, seed):
    """JAX, float64, lax.scan over steps, arrays over the batch (noise drawn inside the scan)."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    c = constants(model, road, dt)

    def force(x, v):
        gas = c["w"] * (1.0 - c["alpha"] * x) ** (-c["r"]) - c["w"]
        return gas - jnp.where(v >= 0, c["creb"], -c["ccom"]) * jnp.abs(v) ** 1.75

    def deriv(y, zr):
        f = force(y[2] - y[0], y[1] - y[3])
        return jnp.stack([y[1], f / c["ms"], y[3], (-f - c["kt"] * (y[2] - zr)) / c["mu"]])

    def step(carry, key):
        y, zr, acc = carry
        zr1 = c["phi"] * zr + c["q"] * jax.random.normal(key, zr.shape, dtype=jnp.float64)
        zm = 0.5 * (zr + zr1)
        k1 = deriv(y, zr)
        k2 = deriv(y + 0.5 * dt * k1, zm)
        k3 = deriv(y + 0.5 * dt * k2, zm)
        k4 = deriv(y + dt * k3, zr1)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        f = force(y[2] - y[0], y[1] - y[3])
        return (y, zr1, acc + (f / c["ms"]) ** 2), None

    @jax.jit
    def run(key):
        k0, ks = jax.random.split(key)
        zr = c["sigma"] * jax.random.normal(k0, (n_traj,), dtype=jnp.float64)
        keys = jax.random.split(ks, n_steps)
        (y, zr, acc), _ = jax.lax.scan(step, (jnp.zeros((4, n_traj)), zr, jnp.zeros(n_traj)), keys)
        return acc / n_steps

    return run
