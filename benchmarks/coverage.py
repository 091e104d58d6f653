"""How often the 95 % intervals of the pooled estimates cover the value they estimate (docs/validation.md).

The quarter car on class F at 45 km/h, where with the physical strut (a tyre that leaves the ground) the
per-trajectory mean squares of DTD are skewed: ``R`` replicate
estimates of ``n`` trajectories each (independent seeds), plain and with the linear twin as control variate, for
runs of 15 s and 60 s. The value estimated is the control-variate estimate over all ``R n`` trajectories (its own
interval is about ``sqrt(R)`` times narrower than a replicate's). A replicate covers when its interval holds it.
The runs sample 15 s and 60 s after a 10 s warm-up.

    python -m benchmarks.coverage [--replicates 200] [--seeds 32] [--strut physical|paper]

Prints one row per (duration, metric, estimator): the coverage with its binomial standard error, the mean
skewness of the per-trajectory values and how many replicates carried a ``ci_warning``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from hpsweep import Model, Road, Run, simulate
from hpsweep.stats import GroupSummary
from hpsweep.twin import twin_of

METRICS = ("ba_rms", "sws_rms", "dtd_rms")
WARMUP = 10.0  # [s] before the sampled period (15 s or 60 s)


def coverage(duration: float, replicates: int, seeds: int, road: Road, model: Model) -> list[dict]:
    run = Run(duration=WARMUP + duration, warmup=WARMUP, seeds=replicates * seeds, seed=2026)
    frame = simulate(model, road, run)
    frame = frame[frame.status == "ok"]
    twin = twin_of(model, road, run).mean_squares
    columns = {c: frame[c].to_numpy() for c in frame.columns if c != "status"}
    truth = GroupSummary(True, twin).add(columns).row()
    rows = []
    for cv in (False, True):
        hits = {m: 0 for m in METRICS}
        warned = 0
        for r in range(replicates):
            part = frame[(frame.seed >= r * seeds) & (frame.seed < (r + 1) * seeds)]
            row = GroupSummary(cv, twin if cv else None).add({c: part[c].to_numpy() for c in columns}).row()
            warned += bool(row["ci_warning"])
            for m in METRICS:
                hits[m] += abs(row[m] - truth[m]) <= row[m + "_ci"]
        for m in METRICS:
            p = hits[m] / replicates
            rows.append({"duration": duration, "metric": m, "estimate": "control variate" if cv else "plain",
                         "coverage": p, "se": math.sqrt(p * (1 - p) / replicates), "warned": warned})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicates", type=int, default=200)
    parser.add_argument("--seeds", type=int, default=32)
    parser.add_argument("--strut", choices=("paper", "physical"), default="physical")
    args = parser.parse_args(argv)
    road, model = Road(iso_class="F", speed=12.5), Model(strut=args.strut)
    print(f"class F, 45 km/h, the quarter car with the {args.strut} strut; {args.replicates} replicates x {args.seeds} "
          "seeds")
    print(f"{'duration':>8} {'metric':>8} {'estimate':>16} {'coverage':>9} {'SE':>6} {'warned':>7}")
    for duration in (15.0, 60.0):
        for r in coverage(duration, args.replicates, args.seeds, road, model):
            print(f"{r['duration']:8.0f} {r['metric']:>8} {r['estimate']:>16} {100 * r['coverage']:8.1f}% "
                  f"{100 * r['se']:5.1f}% {r['warned']:7d}")


if __name__ == "__main__":
    main()
