"""What a user gains from the control variates: variance ratios and efficiency, plain against control variate.

    python -m benchmarks.variance                                     # Tables 1-2 and the speed x class sweep
    python -m benchmarks.variance --json results/benchmarks/variance.json
    python -m benchmarks.variance --bias --json results/benchmarks/variance.json   # + unbiasedness against 4096 plain seeds
    python -m benchmarks.variance --only vehicle --json results/benchmarks/variance_vehicle.json   # the vehicle's cells only

For every cell of the paper's Tables 1 and 2 (256 seeds x 120 s), of the physical strut on class E at 45 km/h (passive
and with a skyhook valve, 256 seeds x 120 s) and of sweeps/speed.toml (128 seeds x 120 s), the
plain and the control-variate estimate of BA, SWS, DTD, W_k and absorbed power from the same trajectories (docs/model.md §1.6), and the
variance ratio plain / control variate: how many times more seeds the plain estimate needs for the same CI. The same
for the three-axle vehicle of sweeps/vehicle.toml (physical strut, driver's seat; every speed x class cell, 64 seeds x
60 s as its limit-speed sweeps run), with its pitch and worst-axle SWS and DTD.
Efficiency is 1 / (variance x CPU time): the control variate costs the twin's integration, so its efficiency gain
is the variance ratio times (kernel time without the twin / with it), the latter from benchmarks.versions run on
the same CPU (``--time-ratio``, or read from results/benchmarks/kernel_versions_twin.json, for the vehicle from
results/benchmarks/kernel_versions_vehicle_twin.json: the workloads with the comfort filters, as these cells run). ``--bias`` also checks, for every
Table 1-2 cell, that the control-variate estimate from the 256 seeds lies within the combined 95 % CI of a plain
estimate from 4096 other seeds (256 .. 4351; about 90 s more on one core), and the same for the vehicle's cells at
30, 60 and 90 km/h (64 seeds against 4096 others; about 4 minutes more).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from hpsweep import Model, Road, Run, simulate
from hpsweep.metrics import twin_column
from hpsweep.params import PitchPlane
from hpsweep.reference import TABLE_1, TABLE_2
from hpsweep.stats import GroupSummary, metric_estimate
from hpsweep.twin import TWIN_METRICS, twin_of
from hpsweep.vehicle import run_vehicle

ROOT = Path(__file__).resolve().parents[1]
METRICS = TWIN_METRICS
VEHICLE_METRICS = ("ba_rms", "wk_rms", "absorbed_power", "pitch_rms", "sws_rms", "dtd_rms")


def cells():
    run = Run(seeds=256)
    for p in TABLE_1:
        yield f"Table 1, {p / 1e6:g} MPa", Model(charge_pressure=p), Road(), run
    for s in TABLE_2:
        if s != 1.0:  # 7 MPa x1 is Table 1's
            yield f"Table 2, damping x{s:g}", Model(damping_scale=s), Road(), run
    physical = Road(iso_class="E")
    yield "class E, physical strut, 45 km/h", Model(strut="physical"), physical, run
    yield "class E, physical strut with a skyhook valve", Model(strut="physical", control="skyhook"), physical, run
    speed_run = Run(seeds=128)
    for cls in ("C", "D", "E"):
        for v in (2.778, 5.556, 8.333, 11.111, 13.889, 16.667, 19.444):
            yield (f"speed sweep, class {cls}, {v * 3.6:.0f} km/h", Model(),
                   Road(iso_class=cls, speed=v, cutoff_frequency=None, cutoff_wavenumber=0.01), speed_run)
    vehicle, vehicle_run = PitchPlane(axle={"strut": "physical"}), Run(seeds=64, duration=60.0, warmup=10.0)
    for cls in ("C", "D", "E"):
        for kmh in range(10, 130, 10):
            yield (f"vehicle, class {cls}, {kmh} km/h", vehicle,
                   Road(iso_class=cls, speed=kmh / 3.6, cutoff_frequency=None, cutoff_wavenumber=0.01), vehicle_run)


def vehicle_line(vehicle, road, run) -> dict:
    """The vehicle's summary row (plain and control variate side by side, :class:`hpsweep.stats.GroupSummary`), with
    the CPU time of its kernel (one core, the twin integrated) and of the twin's exact values."""
    started = time.process_time()
    twin = twin_of(vehicle, road, run)
    exact = time.process_time() - started
    started = time.process_time()
    out = run_vehicle(vehicle, road, run, 0, run.seeds)
    kernel = time.process_time() - started
    row = GroupSummary(True, twin.mean_squares).add(out).row()
    assert all(twin_column(m) in out for m in twin.mean_squares)
    line = {m: {"plain": row[m + "_plain"], "plain_ci": row[m + "_plain_ci"], "cv": row[m], "cv_ci": row[m + "_ci"],
                "variance_ratio": (row[m + "_plain_ci"] / row[m + "_ci"]) ** 2} for m in VEHICLE_METRICS}
    return {**line, "kernel_cpu_s": kernel, "exact_twin_cpu_s": exact}


def measure(bias: bool = False, only: str | None = None) -> dict:
    out = {}
    for label, model, road, run in cells():
        if only is not None and not label.startswith(only):
            continue
        if isinstance(model, PitchPlane):
            out[label] = line = vehicle_line(model, road, run)
            if bias and round(road.speed * 3.6) in (30, 60, 90):  # nine cells: 4096 vehicle seeds take ~27 s each
                big = run_vehicle(model, road, run, run.seeds, run.seeds + 4096)
                for m in VEHICLE_METRICS:
                    plain, plain_ci = metric_estimate(m, big[m])
                    line[m].update(plain_4096=plain, plain_4096_ci=plain_ci, within=bool(
                        abs(line[m]["cv"] - plain) < (line[m]["cv_ci"] ** 2 + plain_ci**2) ** 0.5))
            print(label, " ".join(f"{m} {line[m]['variance_ratio']:.1f}x" + (
                f" ({'within' if line[m]['within'] else 'OUTSIDE'} the 4096-seed CI)" if "within" in line[m] else "")
                for m in VEHICLE_METRICS), flush=True)
            continue
        twin = twin_of(model, road, run)
        df = simulate(model, road, run)
        controls = df[[twin_column(m) for m in METRICS]].to_numpy()
        mu = [twin.mean_squares[m] for m in METRICS]
        line = {"twin_damping": twin.damping}
        for m in METRICS:
            plain, plain_ci = metric_estimate(m, df[m])
            cv, cv_ci = metric_estimate(m, df[m], controls, mu)
            line[m] = {"plain": plain, "plain_ci": plain_ci, "cv": cv, "cv_ci": cv_ci,
                       "variance_ratio": (plain_ci / cv_ci) ** 2}
        if bias and label.startswith("Table"):
            big = simulate(model, road, run.replace(seeds=4096), seeds=range(run.seeds, run.seeds + 4096))
            for m in METRICS:
                plain, plain_ci = metric_estimate(m, big[m])
                line[m].update(plain_4096=plain, plain_4096_ci=plain_ci,
                               within=bool(abs(line[m]["cv"] - plain) < (line[m]["cv_ci"] ** 2 + plain_ci**2) ** 0.5))
        out[label] = line
        print(label, " ".join(f"{m} {line[m]['variance_ratio']:.1f}x" + (
            f" ({'within' if line[m]['within'] else 'OUTSIDE'} the 4096-seed CI)" if "within" in line[m] else "")
            for m in METRICS), flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", help="write the result here")
    ap.add_argument("--bias", action="store_true", help="check every Table 1-2 cell against 4096 plain seeds")
    ap.add_argument("--only", help="the cells whose label starts with this (e.g. vehicle, Table, speed)")
    ap.add_argument("--time-ratio", type=float, help="kernel time without the twin / with it (default: from "
                                                     "results/benchmarks/kernel_versions_twin.json)")
    args = ap.parse_args(argv)
    ratio, vehicle_ratio = args.time_ratio, args.time_ratio
    # the cells run with the comfort filters (run.comfort's default), so the twin's cost is theirs
    path = ROOT / "results" / "benchmarks" / "kernel_versions_twin.json"
    if ratio is None and path.exists():
        ratios = json.loads(path.read_text())["after_over_before"]
        ratio = ratios.get("quarter car, passive, comfort filters", ratios["quarter car, passive"])["best"]
    path = ROOT / "results" / "benchmarks" / "kernel_versions_vehicle_twin.json"
    if vehicle_ratio is None and path.exists():
        vehicle_ratio = json.loads(path.read_text())["after_over_before"][
            "pitch plane (3 axles), passive, comfort filters"]["best"]
    cells_out = measure(args.bias, args.only)
    groups = {"Tables 1-2": [k for k in cells_out if k.startswith("Table")],
              "class E, physical strut": [k for k in cells_out if k.startswith("class E")],
              "speed sweep": [k for k in cells_out if k.startswith("speed")],
              "vehicle": [k for k in cells_out if k.startswith("vehicle")]}
    summary = {}
    for group, keys in groups.items():
        if not keys:
            continue
        for m in (VEHICLE_METRICS if group == "vehicle" else METRICS):
            ratios = [cells_out[k][m]["variance_ratio"] for k in keys]
            if group != "vehicle":
                gains = [r * ratio for r in ratios] if ratio else None
            elif vehicle_ratio:  # plain: the kernel without the twin; control variate: with it, and its exact values
                gains = [cells_out[k][m]["variance_ratio"] * cells_out[k]["kernel_cpu_s"] * vehicle_ratio
                         / (cells_out[k]["kernel_cpu_s"] + cells_out[k]["exact_twin_cpu_s"]) for k in keys]
            else:
                gains = None
            summary[f"{group}, {m}"] = {"median_variance_ratio": statistics.median(ratios), "min": min(ratios),
                                        "max": max(ratios),
                                        "median_efficiency_gain": statistics.median(gains) if gains else None}
    result = {"time_ratio_with_twin": ratio, "vehicle_time_ratio_with_twin": vehicle_ratio, "cells": cells_out,
              "summary": summary}
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nkernel time with the twin / without: {1 / ratio:.3f}" if ratio else "\n(no time ratio)")
    if vehicle_ratio:
        print(f"vehicle kernel time with the twin / without: {1 / vehicle_ratio:.3f}")
    for key, line in summary.items():
        gain = f", efficiency x{line['median_efficiency_gain']:.1f}" if line["median_efficiency_gain"] else ""
        print(f"{key:28s} variance ratio median {line['median_variance_ratio']:.1f} "
              f"(min {line['min']:.1f}, max {line['max']:.1f}){gain}")


if __name__ == "__main__":
    main()
