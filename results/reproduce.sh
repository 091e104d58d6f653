#!/usr/bin/env bash
# Regenerates every committed result: the paper's Tables 1 and 2 (results/pressure, results/damping),
# the spring characterisation (results/spring), the speed x class sweep (results/speed), paper vs physical
# strut on rough roads (results/rough) and the ride-limiting speeds (results/speed-limit, results/speed-limit-wk,
# results/rough-limit), the shock curve (results/shock, results/shock-limit) and a synthetic road's ISO 8608 fit
# (results/road), and the three-axle vehicle at the driver's seat (results/vehicle, results/vehicle-limit,
# results/vehicle-limit-wk, results/vehicle-shock-limit) with the sensitivity of its 6 W limit to the layout
# (results/vehicle-sensitivity-limit, results/vehicle-two-axles-limit), and the design studies (results/design-paper,
# results/design-terrain, results/sensitivity), and the controlled strut: the semi-active valve against passive damping
# (results/semi-active) and its 6 W limit speeds for the quarter car and the vehicle (results/semi-active-class-e-limit,
# results/semi-active-vehicle-limit), and the whole vehicle on two tracks (results/full, results/full-8x8,
# results/full-roll, results/full-class-e-limit, results/quarter-car-class-e-limit), and the strut as built
# (results/strut-as-built, results/strut-as-built-class-e-limit). 47 minutes on 2 cores (AMD EPYC, family 25, RESULTS_VERSION 12).
set -euo pipefail
cd "$(dirname "$0")/.."
for sweep in pressure damping speed rough shock vehicle semi-active full full-8x8 full-roll strut-as-built; do
  hpsweep grid "sweeps/$sweep.toml" --force
  hpsweep report "results/$sweep" > /dev/null
done
hpsweep spring
hpsweep limit-speed sweeps/speed.toml --criterion absorbed-power=6 --speeds 2 40
hpsweep limit-speed sweeps/speed.toml --criterion wk-rms=1 --speeds 2 40 --out results/speed-limit-wk
hpsweep limit-speed sweeps/rough.toml --criterion absorbed-power=6 --speeds 2 40 --out results/rough-limit
hpsweep limit-speed sweeps/shock.toml --criterion peak-accel=24.5 --speeds 0.5 6 --out results/shock-limit
hpsweep limit-speed sweeps/vehicle.toml --criterion absorbed-power=6          # over the grid's 10-120 km/h
hpsweep limit-speed sweeps/vehicle.toml --criterion wk-rms=1 --out results/vehicle-limit-wk
hpsweep limit-speed sweeps/vehicle-sensitivity.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/vehicle-two-axles.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/vehicle-shock.toml --criterion peak-accel=24.5 --speeds 0.5 6 --out results/vehicle-shock-limit
hpsweep limit-speed sweeps/semi-active-class-e.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/semi-active-vehicle.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/quarter-car-class-e.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/full-class-e.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/full-seat-class-e.toml --criterion absorbed-power=6
hpsweep limit-speed sweeps/strut-as-built-class-e.toml --criterion absorbed-power=6
hpsweep simulate sweeps/full-roll.toml --point 2
hpsweep road --iso-class D --length 2000 --out results/road
hpsweep calibrate sweeps/calibrate-paper.toml --force
for design in design-paper design-terrain sensitivity; do
  hpsweep design "sweeps/$design.toml" --force
done
