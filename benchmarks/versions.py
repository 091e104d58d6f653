"""Kernel throughput of two versions of hpsweep, side by side in one run on one CPU.

    python -m benchmarks.versions --before 48d297e                 # that commit against the working tree
    python -m benchmarks.versions --before 48d297e --after 5446886 --json results/benchmarks/kernel_versions.json

Each version (the ``--before`` commit, and the ``--after`` commit or this tree, checked out into temporary
worktrees) runs in its own
process with its own numba cache (filled by a first, untimed round), in this interpreter's environment, with
``PYTHONPATH`` pointing at its sources. Rounds alternate between the versions; each workload keeps its best
time over the rounds (on a shared machine the minimum is the least disturbed measurement) and its median.
Workloads: the passive quarter car (1 point x 256 seeds, float64 and float32, each also with the comfort
filters) and the passive three-axle
pitch-plane vehicle (256 seeds, also with the comfort filters), on one core, in M trajectory-steps/s; this tree also runs the controlled
strut (skyhook and active) on the quarter car and the vehicle, which the older version cannot
(``--controlled-before``: it can).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MEASURE = r"""
import json, sys, time
from hpsweep import Model, Road, Run
from hpsweep.engine import run_batch
from hpsweep.params import PitchPlane
from hpsweep.vehicle import run_vehicle

steps, controlled = int(sys.argv[1]), sys.argv[2] == "1"
road = Road()
run = Run(dt=1e-3, duration=steps * 1e-3, warmup=1e-3, seeds=256, comfort=False)
work = {
    "quarter car, passive": lambda: run_batch([(Model(), road)], run, 0, 256),
    "quarter car, passive, comfort filters": lambda: run_batch([(Model(), road)], run.replace(comfort=True), 0, 256),
    "quarter car float32, passive": lambda: run_batch([(Model(), road)], run.replace(precision="float32"), 0, 256),
    "quarter car float32, passive, comfort filters": lambda: run_batch(
        [(Model(), road)], run.replace(precision="float32", comfort=True), 0, 256),
    "pitch plane (3 axles), passive": lambda: run_vehicle(PitchPlane(), road, run, 0, 256),
    "pitch plane (3 axles), passive, comfort filters": lambda: run_vehicle(PitchPlane(), road, run.replace(comfort=True),
                                                                           0, 256),
}
if controlled:
    work["quarter car, skyhook"] = lambda: run_batch([(Model(control="skyhook"), road)], run, 0, 256)
    work["quarter car, active"] = lambda: run_batch([(Model(control="active", actuator_force_limit=3e4), road)], run,
                                                    0, 256)
    work["pitch plane (3 axles), skyhook"] = lambda: run_vehicle(PitchPlane(axle={"control": "skyhook"}), road, run,
                                                                 0, 256)
out = {}
for name, fn in work.items():
    fn()
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    out[name] = 256 * steps / best / 1e6
print(json.dumps(out))
"""


def _measure(tree: Path, cache: Path, steps: int, controlled: bool) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", MEASURE, str(steps), "1" if controlled else "0"], capture_output=True,
                          text=True, cwd=tree, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(before: str, rounds: int, steps: int, after: str | None = None, controlled_before: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old, new = tmp / "before", tmp / "after"
        for tree, commit in ((old, before), (new, after)):
            if commit is not None:
                subprocess.run(["git", "worktree", "add", "--detach", str(tree), commit], cwd=ROOT, check=True,
                               capture_output=True)
        try:
            trees = {f"before ({before})": (old, controlled_before),
                     f"after ({after or 'this tree'})": (new if after is not None else ROOT, True)}
            samples = {label: {} for label in trees}
            for label, (tree, controlled) in trees.items():  # compile into each version's own cache, untimed
                _measure(tree, tmp / f"cache-{tree.name}", 100, controlled)
            for _ in range(rounds):
                for label, (tree, controlled) in trees.items():
                    for name, value in _measure(tree, tmp / f"cache-{tree.name}", steps, controlled).items():
                        samples[label].setdefault(name, []).append(value)
        finally:
            for tree in (old, new):
                if tree.exists():
                    subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, capture_output=True)
    with open("/proc/cpuinfo") as f:
        cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), platform.machine())
    result = {"cpu": cpu, "cores": os.cpu_count(), "rounds": rounds, "steps": steps, "unit": "M trajectory-steps/s",
              "versions": {label: {name: {"best": max(v), "median": statistics.median(v)} for name, v in s.items()}
                           for label, s in samples.items()}}
    (b_label, b), (a_label, a) = result["versions"].items()
    result["after_over_before"] = {name: {"best": a[name]["best"] / b[name]["best"],
                                          "median": a[name]["median"] / b[name]["median"]} for name in b}
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", required=True, help="git commit to compare with")
    ap.add_argument("--after", help="git commit to compare it with (default: the working tree)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20_000, help="steps per trajectory of each workload")
    ap.add_argument("--controlled-before", action="store_true",
                    help="the --before version has the controlled strut too: run its controlled workloads")
    ap.add_argument("--json", help="write the result here")
    args = ap.parse_args(argv)
    result = compare(args.before, args.rounds, args.steps, args.after, args.controlled_before)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"{result['cpu']}, {result['rounds']} rounds, best (median) {result['unit']}, 1 core")
    labels = list(result["versions"])
    names = list(result["versions"][labels[-1]])
    print(f"{'workload':34s}" + "".join(f"{label:>26s}" for label in labels) + f"{'after / before':>18s}")
    for name in names:
        cells = ""
        for label in labels:
            line = result["versions"][label].get(name)
            cells += f"{line['best']:>14.2f} ({line['median']:6.2f})   " if line else f"{'-':>26s}"
        ratio = result["after_over_before"].get(name)
        cells += f"{ratio['best']:>10.3f} ({ratio['median']:.3f})" if ratio else ""
        print(f"{name:34s}{cells}")


if __name__ == "__main__":
    main()
