"""The three-axle vehicle in bounce and pitch, judged at the driver's seat, against its quarter car.

    python examples/vehicle.py
"""

import os

from hpsweep import Model, PitchPlane, Road, Run, simulate, summarize

SEEDS = int(os.environ.get("EXAMPLE_SEEDS", "64"))
DURATION = float(os.environ.get("EXAMPLE_DURATION", "60"))

run = Run(seeds=SEEDS, duration=DURATION, warmup=DURATION / 6)
road = Road(iso_class="E", speed=50 / 3.6)
truck = PitchPlane(axle={"strut": "physical"})  # 9360 kg on axles at +1.6 / 0 / -1.6 m, driver 1.2 m ahead
seat = summarize(simulate(truck, road, run).assign(model="vehicle, driver's seat"), ["model"])
quarter = summarize(simulate(Model(strut="physical"), road, run).assign(model="quarter car"), ["model"])
for row in (seat.iloc[0], quarter.iloc[0]):
    print(f"{row['model']:24s} BA {row['ba_rms']:.2f} ± {row['ba_rms_ci']:.2f} m/s², absorbed power "
          f"{row['absorbed_power']:.2f} ± {row['absorbed_power_ci']:.2f} W, SWS {row['sws_rms'] * 1e3:.1f} mm")
