"""The structure kernel (hpsweep.core.structure_kernel) on the three vehicle structures, beside the quarter car's trace
kernel doing the same work (RK4 and the strut and tyre laws on given roads, no noise, no twin, no comfort filters).

    python -m benchmarks.structure      # ~2 minutes; prints one line per structure, then the reference probe

Each line: coordinates, elements and outputs, then ns per trajectory-step and per wheel-step (best of 3 calls of
16 lanes x 20,000 steps at dt = 1 ms on small random roads). Last, the reference probe (../shared/bench/probe.py,
benchmarks.run.probe_ratios: fastmath=True and the project's contract, best of 3 each) in the same run, and the
structure kernel's quarter car as a ratio to it.
"""

from __future__ import annotations

import time

import numpy as np

from hpsweep.bodies import body_structure
from hpsweep.coefficients import StrutCoefficients, TyreCoefficients
from hpsweep.core import kernel, structure_kernel as sk
from hpsweep.engine import pack_point
from hpsweep.params import FullVehicle, Model, Road

from .run import probe_ratios

L = sk.L
DT = 1e-3
STEPS = 20000


def _best(fn, repeats=3):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    prm = pack_point(Model(), Road(), DT)
    P = kernel.PARAMS
    strut, tyre = StrutCoefficients(*prm[P.span("strut")]), TyreCoefficients(*prm[P.span("tyre")])
    rng = np.random.default_rng(0)
    cases = (("quarter car", Model()), ("whole vehicle, 3 axles", FullVehicle()),
             ("whole vehicle, 3 axles, seat and bars",
              FullVehicle(seat_mass=100.0, seat_stiffness=1e4, seat_damping=800.0, anti_roll_stiffness=1e5)))
    rates = {}
    for label, model in cases:
        n_ax = getattr(model, "n_axles", 1)
        s = body_structure(model, (1e5,) * n_ax, (5e3,) * n_ax)
        packed = sk.pack(s, {i: (strut if e.kind == "strut" else tyre) for i, e in enumerate(s.elements)
                             if e.kind != "spring"})
        ends = 0.01 * rng.normal(size=(STEPS + 1) * s.n_inputs * L)
        mids = 0.01 * rng.normal(size=STEPS * s.n_inputs * L)

        def run():
            state, status, sums = np.zeros(2 * s.n * L), np.zeros(L), np.zeros(len(s.outputs) * L)
            sk.advance_structure(state, status, sums, ends, mids, 0, STEPS, 0, DT, *packed)

        run()
        t = _best(run)
        wheels = sum(e.kind == "strut" for e in s.elements)
        rates[label] = STEPS * L / t
        print(f"{label}: {s.n} coordinates, {len(s.elements)} elements, {len(s.outputs)} outputs: "
              f"{t / (STEPS * L) * 1e9:.1f} ns per trajectory-step, {t / (STEPS * L * wheels) * 1e9:.1f} ns per wheel-step")
    out = np.empty((STEPS + 1, kernel.N_TRACE))
    road_ends, road_mids = 0.01 * rng.normal(size=STEPS + 1), 0.01 * rng.normal(size=STEPS)

    def trace():
        kernel.trace(np.zeros(4), road_ends, road_mids, prm, DT, out)

    trace()
    t = _best(trace)
    print(f"quarter car, its own trace kernel (one trajectory, scalar): {t / STEPS * 1e9:.1f} ns per trajectory-step")
    for kind, line in probe_ratios(rates["quarter car"]).items():
        if kind == "skipped":
            print(line)
            continue
        print(f"reference probe, fastmath={line['fastmath']}: {line['traj_steps_per_s'] / 1e6:.2f} M traj-steps/s "
              f"({1e9 / line['traj_steps_per_s']:.1f} ns per trajectory-step); the structure kernel's quarter car / "
              f"probe = {line['kernel_over_probe']:.3f}")


if __name__ == "__main__":
    main()
