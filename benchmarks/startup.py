"""Start-up of two versions of hpsweep, side by side in one run on one CPU.

    python -m benchmarks.startup --before 41f55c0      # that commit against the working tree
    python -m benchmarks.startup --before 41f55c0 --rounds 9 --json results/benchmarks/startup.json

For each version (the ``--before`` commit, checked out into a temporary worktree, and this tree) and each tiny
sweep (a quarter car and the pitch-plane vehicle, 16 seeds x 1 s, warm caches, 1 worker), rounds alternate
between the versions, and each measurement keeps its median and its best: the time from interpreter start to the
first kernel step (``benchmarks.run.FIRST_STEP``'s probe) and the whole process. Both versions run in this
interpreter's environment (same numpy, numba, pyarrow), with ``PYTHONPATH`` pointing at their sources, and each
has its own numba cache folder, filled by one plain run first.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .run import FIRST_STEP, ROOT, TINY_SWEEPS


def _measure(tree: Path, cache: Path, sweep: Path, out: Path) -> tuple[float, float]:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache)}
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", FIRST_STEP, str(sweep), str(out)], capture_output=True, text=True,
                          cwd=tree, env=env, check=True)
    whole = time.perf_counter() - t
    return float(proc.stdout.strip().splitlines()[-1].split()[0]), whole


def compare(before: str, rounds: int) -> dict:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "before"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), before], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            trees = {f"before ({before})": old, "after (this tree)": ROOT}
            for tree in trees.values():  # bytecode written, as after a regular install
                subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "hpsweep")], check=True)
            for kind, model in TINY_SWEEPS.items():
                sweep = tmp / f"{kind.replace(' ', '-')}.toml"
                sweep.write_text(f'name = "tiny"\n{model}[run]\nduration = 1.0\nwarmup = 0.5\nseeds = 16\n')
                times = {label: [] for label in trees}
                for label, tree in trees.items():  # fill each version's caches (numba's, and the old native one)
                    cache = tmp / f"cache-{tree.name}"
                    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache)}
                    for _ in range(2):
                        subprocess.run([sys.executable, "-m", "hpsweep", "grid", str(sweep), "--out", str(tmp / "o"),
                                        "--force", "--workers", "1"], cwd=tree, env=env, check=True, capture_output=True)
                for _ in range(rounds):
                    for label, tree in trees.items():
                        times[label].append(_measure(tree, tmp / f"cache-{tree.name}", sweep, tmp / "o"))
                results[kind] = {label: {"first_step_median_s": statistics.median(t[0] for t in v),
                                         "first_step_best_s": min(t[0] for t in v),
                                         "process_median_s": statistics.median(t[1] for t in v),
                                         "process_best_s": min(t[1] for t in v), "rounds": rounds}
                                 for label, v in times.items()}
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, capture_output=True)
    return results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", required=True, help="the commit to compare with (e.g. 41f55c0)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    with open("/proc/cpuinfo") as f:
        cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "?")
    results = {"cpu": cpu, "cases": compare(args.before, args.rounds)}
    print(f"CPU: {cpu}, {args.rounds} alternating rounds, medians (best)")
    print("| sweep | version | first kernel step [s] | whole process [s] |\n|---|---|---|---|")
    for kind, versions in results["cases"].items():
        for label, r in versions.items():
            print(f"| {kind} | {label} | {r['first_step_median_s']:.3f} ({r['first_step_best_s']:.3f}) | "
                  f"{r['process_median_s']:.3f} ({r['process_best_s']:.3f}) |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
