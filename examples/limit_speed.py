"""The ride-limiting speed on rough terrain: where the absorbed power at the body reaches 6 W (class E).

    python examples/limit_speed.py
"""

import os

from hpsweep import Criterion, Model, Road, Run, limit_speed

SEEDS = int(os.environ.get("EXAMPLE_SEEDS", "64"))
DURATION = float(os.environ.get("EXAMPLE_DURATION", "60"))

run = Run(seeds=SEEDS, duration=DURATION, warmup=DURATION / 6)
road = Road(iso_class="E", cutoff_frequency=None, cutoff_wavenumber=0.01)  # the same terrain at every speed
for strut in ("paper", "physical"):
    result = limit_speed(Model(strut=strut), road, run, Criterion.parse("absorbed-power=6"), low=2.0, high=30.0,
                         tolerance=0.2)
    if result.status == "found":
        print(f"{strut:8s} strut: {result.speed * 3.6:5.1f} ± {result.half_width * 3.6:.1f} km/h "
              f"({len(result.evaluations)} evaluations)")
    else:
        print(f"{strut:8s} strut: the criterion is {result.status} the search range")
