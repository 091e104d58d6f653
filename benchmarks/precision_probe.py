"""Would a float32 kernel pay (issue 13's optional lever)? A probe, not a product.

    python -m benchmarks.precision_probe            # about a minute on one core

The production kernel is float64 with 16 lanes per group (two zmm vectors per lane-loop
iteration on AVX-512). This probe writes the same RK4 quarter car (the paper's strut: eq. 6
through the vectorisable log/exp, the Blasius damper through two square roots, FSAL force,
road AR(1); sums of BA², SWS², DTD² in the working precision over 64 steps, then in float64) once, parametrised by the float type
and the lane count, and measures

- speed (trajectory-steps/s, one core, best of 3) of float64 and float32 at 16, 32 and 64 lanes,
  with the zmm/ymm instruction counts of each compiled loop;
- accuracy: the pooled RMS of BA, SWS and DTD over 256 trajectories x 120 s (20 s warm-up),
  float32 against float64 driven by the same normals (drawn in float64, rounded to float32).

The road noise is precomputed (the production kernel draws it in the kernel), so absolute
speeds are not the production kernel's; the ratios between variants are what the probe is for.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from hpsweep import Model, Road, Run
from hpsweep._numba import jit
from hpsweep.physics.road import road_update_coefficients


def _float32_intrinsic(build, doc: str):
    """A float32 -> float32 intrinsic; ``build(builder, x, i32)`` emits its body on the LLVM value ``x``.

    The integer work stays in 32-bit lanes: numba's own integer arithmetic would widen to int64,
    which makes LLVM size the vectors for 64-bit elements."""

    def typer(typingctx, x):
        if x != types.float32:
            return None

        def codegen(context, builder, signature, args):
            return build(builder, args[0], ir.IntType(32))

        return types.float32(types.float32), codegen

    typer.__doc__ = doc
    return intrinsic(typer)


# float32(e) and w with x = w 2**e, w in [1, 2) (x positive, normal); 2**k for an integral k in [-126, 127].
_exponent_f32 = _float32_intrinsic(
    lambda b, x, i32: b.sitofp(b.sub(b.lshr(b.bitcast(x, i32), ir.Constant(i32, 23)), ir.Constant(i32, 127)),
                               ir.FloatType()), "exponent")
_mantissa_f32 = _float32_intrinsic(
    lambda b, x, i32: b.bitcast(b.or_(b.and_(b.bitcast(x, i32), ir.Constant(i32, 0x007FFFFF)), ir.Constant(i32, 0x3F800000)),
                                ir.FloatType()), "mantissa")
_pow2_f32 = _float32_intrinsic(
    lambda b, k, i32: b.bitcast(b.shl(b.add(b.fptosi(k, i32), ir.Constant(i32, 127)), ir.Constant(i32, 23)),
                                ir.FloatType()), "power of two")


def make_kernel(dtype, lanes: int):
    """The probe's lane loop for ``dtype`` (np.float32 or np.float64) and ``lanes`` lanes per group."""
    T = dtype
    one, half, two, zero = T(1.0), T(0.5), T(2.0), T(0.0)
    if T is np.float64:
        from hpsweep.core.vecmath import pow_1_75, pow_positive
    else:
        sqrt2, ln2_hi, ln2_lo, inv_ln2 = T(1.4142135), T(6.9313812256e-01), T(9.0580006145e-06), T(1.4426950)
        lg1, lg2, lg3, lg4 = T(0.66666662693), T(0.40000972152), T(0.28498786688), T(0.24279078841)
        tiny, big = T(1.1754944e-38), T(80.0)
        c7, c6, c5, c4, c3 = T(1 / 5040), T(1 / 720), T(1 / 120), T(1 / 24), T(1 / 6)

        @jit(inline="always")
        def log_positive(x):  # fdlibm e_logf.c in float32
            x = max(x, tiny)
            m = _exponent_f32(x)
            w = _mantissa_f32(x)
            high = w > sqrt2
            w = w * half if high else w
            m = m + one if high else m
            f = w - one
            t = f / (two + f)
            z = t * t
            r = z * (lg1 + z * (lg2 + z * (lg3 + z * lg4)))
            hfsq = half * f * f
            return m * ln2_hi - ((hfsq - (t * (hfsq + r) + m * ln2_lo)) - f)

        @jit(inline="always")
        def exp_bounded(y):  # Cody-Waite, degree-7 Taylor (|f| <= ln2/2: < 6e-9), |y| < 80
            y = min(max(y, -big), big)
            k = T(math.floor(y * inv_ln2 + half))  # (a float32 floor)
            f = (y - k * ln2_hi) - k * ln2_lo
            p = ((((((c7 * f + c6) * f + c5) * f + c4) * f + c3) * f + half) * f + one) * f + one
            return p * _pow2_f32(k)

        @jit(inline="always")
        def pow_positive(x, e):
            return exp_bounded(e * log_positive(x))

        @jit(inline="always")
        def pow_1_75(x):
            r = T(math.sqrt(x))
            return x * r * T(math.sqrt(r))

    @jit(inline="always")
    def force(zs, vs, zu, vu, w, alpha, neg_r, c_reb, c_com):
        u = one - alpha * (zu - zs)
        spring = w * (pow_positive(u, neg_r) - one)
        v = vs - vu
        damper = (c_reb if v >= zero else -c_com) * pow_1_75(abs(v))
        return spring - damper

    FLUSH = 64

    @jit
    def run(state, normals, prm, acc, warmup):
        inv_ms, inv_mu, kt, w, alpha, neg_r, c_reb, c_com, phi, q, dt = (
            prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7], prm[8], prm[9], prm[10])
        h = half * dt
        six = T(6.0)
        for k in range(normals.shape[0]):
            use = k >= warmup
            for l in range(lanes):
                zs, vs, zu, vu, f, zr0 = state[0, l], state[1, l], state[2, l], state[3, l], state[4, l], state[5, l]
                zr1 = phi * zr0 + q * normals[k, l]
                zrm = half * (zr0 + zr1)
                a1s, a1u = f * inv_ms, (kt * (zr0 - zu) - f) * inv_mu
                f2 = force(zs + h * vs, vs + h * a1s, zu + h * vu, vu + h * a1u, w, alpha, neg_r, c_reb, c_com)
                v2s, v2u = vs + h * a1s, vu + h * a1u
                a2s, a2u = f2 * inv_ms, (kt * (zrm - (zu + h * vu)) - f2) * inv_mu
                f3 = force(zs + h * v2s, vs + h * a2s, zu + h * v2u, vu + h * a2u, w, alpha, neg_r, c_reb, c_com)
                v3s, v3u = vs + h * a2s, vu + h * a2u
                a3s, a3u = f3 * inv_ms, (kt * (zrm - (zu + h * v2u)) - f3) * inv_mu
                f4 = force(zs + dt * v3s, vs + dt * a3s, zu + dt * v3u, vu + dt * a3u, w, alpha, neg_r, c_reb, c_com)
                v4s, v4u = vs + dt * a3s, vu + dt * a3u
                a4s, a4u = f4 * inv_ms, (kt * (zr1 - (zu + dt * v3u)) - f4) * inv_mu
                zs = zs + dt / six * (vs + two * v2s + two * v3s + v4s)
                vs = vs + dt / six * (a1s + two * a2s + two * a3s + a4s)
                zu = zu + dt / six * (vu + two * v2u + two * v3u + v4u)
                vu = vu + dt / six * (a1u + two * a2u + two * a3u + a4u)
                f = force(zs, vs, zu, vu, w, alpha, neg_r, c_reb, c_com)
                state[0, l], state[1, l], state[2, l], state[3, l], state[4, l], state[5, l] = zs, vs, zu, vu, f, zr1
                # Sums of squares in the working precision over at most FLUSH steps, then into float64 below:
                # a float64 value in this loop would make LLVM size its vectors for float64 (8 lanes per zmm).
                ba, x, d = f * inv_ms, zu - zs, zu - zr1
                state[6, l] += ba * ba if use else zero
                state[7, l] += x * x if use else zero
                state[8, l] += d * d if use else zero
            if k % FLUSH == FLUSH - 1 or k == normals.shape[0] - 1:
                for l in range(lanes):
                    for i in range(3):
                        acc[i, l] += np.float64(state[6 + i, l])
                        state[6 + i, l] = zero

    return run


def parameters(dtype, model: Model, road: Road, dt: float) -> np.ndarray:
    phi, q = road_update_coefficients(road.sigma, road.f0, dt)
    return np.array([1 / model.sprung_mass, 1 / model.unsprung_mass, model.tyre_stiffness, model.weight,
                     model.area_ratio / model.gas_height, -model.polytropic_exponent, model.rebound_coefficient,
                     model.compression_coefficient, phi, q, dt], dtype=dtype)


def simulate(kernel, dtype, lanes, normals64, model, road, run):
    """Pooled RMS (BA, SWS, DTD) over the trajectories of ``normals64[steps, n]``, run ``lanes`` at a time."""
    prm = parameters(dtype, model, road, run.dt)
    n = normals64.shape[1]
    acc = np.zeros((3, n))
    for g in range(0, n, lanes):
        state = np.zeros((9, lanes), dtype=dtype)
        state[5] = road.sigma * normals64[0, g:g + lanes]  # equilibrium start on the initial road height
        state[0] = state[2] = state[5]
        a = np.zeros((3, lanes))
        kernel(state, np.ascontiguousarray(normals64[1:, g:g + lanes], dtype=dtype), prm, a, run.warmup_steps)
        acc[:, g:g + lanes] = a
    ms = acc / (run.n_steps - run.warmup_steps)
    return np.sqrt(ms.mean(axis=1)), ms


def vector_instructions(kernel) -> tuple[int, int]:
    asm = next(iter(kernel.inspect_asm().values()))
    return asm.count("zmm"), asm.count("ymm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args()
    model, road = Model(), Road()
    rng = np.random.default_rng(2026)
    out = {"speed": {}, "accuracy": {}}
    steps = 20_000
    speed_noise = rng.standard_normal((steps + 1, 256))
    speed_run = Run(duration=steps * 1e-3, warmup=1e-3, seeds=256)
    for dtype in (np.float64, np.float32):
        for lanes in (16, 32, 64):
            kernel = make_kernel(dtype, lanes)
            simulate(kernel, dtype, lanes, speed_noise[:, :lanes], model, road, speed_run)  # compile
            best = float("inf")
            for _ in range(3):
                t = time.perf_counter()
                simulate(kernel, dtype, lanes, speed_noise, model, road, speed_run)
                best = min(best, time.perf_counter() - t)
            zmm, ymm = vector_instructions(kernel)
            name = f"{np.dtype(dtype).name}, {lanes} lanes"
            out["speed"][name] = {"traj_steps_per_s": 256 * steps / best, "zmm": zmm, "ymm": ymm}
            print(f"{name:>20}: {256 * steps / best / 1e6:6.1f} M traj-steps/s  (zmm {zmm}, ymm {ymm})", flush=True)
    run = Run(seeds=256)  # 120 s, 20 s warm-up, dt = 1 ms
    noise = rng.standard_normal((run.n_steps + 1, 256))
    (r64, ms64), (r32, ms32) = (simulate(make_kernel(t, 32), t, 32, noise, model, road, run) for t in (np.float64, np.float32))
    for i, name in enumerate(("ba_rms", "sws_rms", "dtd_rms")):
        # The Monte Carlo standard error of the pooled RMS, for scale: SE(ms) / (2 rms).
        se = ms64[i].std(ddof=1) / np.sqrt(ms64.shape[1]) / (2 * r64[i])
        rel = r32[i] / r64[i] - 1
        worst = float(np.max(np.abs(np.sqrt(ms32[i]) / np.sqrt(ms64[i]) - 1)))
        out["accuracy"][name] = {"float64": r64[i], "float32": r32[i], "relative": rel, "worst_trajectory": worst,
                                 "mc_standard_error_relative": se / r64[i]}
        print(f"{name}: float64 {r64[i]:.6g}, float32 {r32[i]:.6g}, pooled {rel:+.2e} relative (MC SE {se / r64[i]:.1e}); "
              f"worst trajectory {worst:.1e}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
