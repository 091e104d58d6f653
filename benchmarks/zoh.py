"""What the controller's zero-order hold costs (docs/validation.md, docs/model.md §7): the linear quarter car with an
ideal active skyhook against its exact stationary values (the Lyapunov solve of tests/test_control.py), at dt = 1 ms
and 0.25 ms, on many seeds.

    python -m benchmarks.zoh [--seeds 2048]

Prints, per dt and metric, (simulated - exact) / exact and that difference in standard errors.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from hpsweep import Model, Road, Run, simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_control import _linear_active_exact  # noqa: E402  (the reference written independently of the package)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2048)
    args = parser.parse_args(argv)
    model = Model(spring="linear", linear_damping=4000.0, control="active", hybrid_weight=1.0, control_gain=2e4,
                  valve_time_constant=0.0)
    road = Road()
    exact = _linear_active_exact(model, road, 1.0)
    print(f"linear quarter car, ideal active skyhook c = 20 kN s/m, class D 45 km/h, {args.seeds} seeds x 100 s")
    for dt in (1e-3, 2.5e-4):
        df = simulate(model, road, Run(seeds=args.seeds, duration=100.0, warmup=20.0, dt=dt))
        for c in ("ba_rms", "sws_rms", "dtd_rms", "actuator_force_rms"):
            ms = df[c].to_numpy() ** 2
            rms = math.sqrt(ms.mean())
            se = ms.std(ddof=1) / math.sqrt(ms.size) / (2 * rms)
            print(f"dt = {dt * 1e3:5.2f} ms  {c:>19}: {100 * (rms / exact[c] - 1):+6.2f} % ({(rms - exact[c]) / se:+5.1f} SE)")
        for c in ("actuator_power", "damper_power"):
            v = df[c].to_numpy()
            se = v.std(ddof=1) / math.sqrt(v.size)
            print(f"dt = {dt * 1e3:5.2f} ms  {c:>19}: {100 * (v.mean() / exact[c] - 1):+6.2f} % "
                  f"({(v.mean() - exact[c]) / se:+5.1f} SE)")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
