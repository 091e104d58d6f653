"""Benchmark suite: the hpsweep engine against what users would otherwise write, in one run.

    python -m benchmarks.run            # ~8 minutes on 2 cores; writes results/benchmarks/benchmarks.{json,png}
    python -m benchmarks.run --quick    # smaller workloads, for a smoke test

Every contender simulates the same HP quarter car (docs/model.md §1) at dt = 1 ms with road-noise
generation included; throughput is trajectory-steps per wall second after a warm-up call
(compilation excluded, reported separately).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from hpsweep import Model, Road, Run
from hpsweep.engine import run_batch

from . import peers

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3
MODEL, ROAD = Model(), Road()
F32 = "hpsweep kernel float32 (1 core, 1 point x 256 seeds)"  # run.precision = "float32"


PROBE = ROOT.parent / "shared" / "bench" / "probe.py"  # the reference probe beside the checkout, where there is one


def _family_tag() -> str:
    """``-family25-model1`` from /proc/cpuinfo (two AMD EPYC generations share the name "AMD EPYC"); empty elsewhere."""
    try:
        with open("/proc/cpuinfo") as f:
            info = dict(line.split(":", 1) for line in f if ":" in line and line.split(":")[0].strip() in ("cpu family", "model"))
    except OSError:
        return ""
    fields = {k.strip(): v.strip() for k, v in info.items()}
    return f"-family{fields['cpu family']}-model{fields['model']}" if {"cpu family", "model"} <= fields.keys() else ""


def reference_probe(contract: bool, seeds: int = 512, seconds: float = 20.0) -> dict | None:
    """``../shared/bench/probe.py SEEDS SECONDS [--contract]`` in a process of its own (1 core, compile excluded):
    the plain vectorised quarter car (no twin, no comfort filters, 3 metrics) the kernel's speed is quoted against.
    None where the probe is not there."""
    if not PROBE.exists():
        return None
    out = subprocess.run([sys.executable, str(PROBE), str(seeds), str(seconds), *(["--contract"] if contract else [])],
                         capture_output=True, text=True, check=True, env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    m = re.search(r"([\d.]+) s\s+([\d.]+) M traj-steps/s", out.stdout)
    return {"wall_s": float(m.group(1)), "traj_steps_per_s": float(m.group(2)) * 1e6, "seeds": seeds,
            "seconds": seconds, "fastmath": "contract" if contract else "True", "stdout": out.stdout.strip()}


def probe_ratios(kernel_rate: float, rounds: int = 3) -> dict:
    """The kernel's rate [trajectory-steps/s] over the probe's, with fastmath=True and with the project's contract,
    each probe the best of ``rounds`` runs."""
    out = {}
    for contract in (False, True):
        runs = [reference_probe(contract) for _ in range(rounds)]
        if runs[0] is None:
            return {"skipped": f"no reference probe at {PROBE}"}
        best = max(runs, key=lambda r: r["traj_steps_per_s"])
        out["contract" if contract else "fastmath"] = {**best, "kernel_over_probe": kernel_rate / best["traj_steps_per_s"]}
    return out


def cpu_times() -> list[int]:
    """Aggregate CPU jiffies from /proc/stat (user, nice, system, idle, iowait, irq, softirq, steal)."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:9]]
    except OSError:
        return []


def timed(fn, repeat=3):
    fn()  # warm-up: compilation and caches
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def rate(n_traj, n_steps, seconds):
    return {"traj_steps_per_s": n_traj * n_steps / seconds, "sim_s_per_wall_s": n_traj * n_steps * DT / seconds,
            "wall_s": seconds, "trajectories": n_traj, "steps": n_steps}


def engine(n_points, n_seeds, n_steps, comfort=False, precision="float64"):
    """The engine's batch on one core. ``comfort=False`` is the like-for-like work of the peers
    (quarter car + road noise + the paper's metrics); True adds the ISO 2631 / absorbed-power filters.
    ``precision="float32"`` is ``run.precision`` (float32 integration, float64 accumulators)."""
    run = Run(dt=DT, duration=n_steps * DT, warmup=DT, seeds=n_seeds, comfort=comfort, precision=precision)
    points = [(MODEL.replace(charge_pressure=7e6 - 1e5 * i), ROAD) for i in range(n_points)]
    return lambda: run_batch(points, run, 0, n_seeds)


def compile_times() -> dict:
    code = textwrap.dedent("""
        import time; t = time.perf_counter()
        from hpsweep import Model, Road, Run
        from hpsweep.engine import warm_up; warm_up(Model(), Road(), Run())
        print(time.perf_counter() - t)
    """)
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        for label in ("cold", "cached"):
            proc = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT,
                                  env={**os.environ, "NUMBA_CACHE_DIR": cache})
            out[label + "_s"] = float(proc.stdout.strip().splitlines()[-1])
    return out


KIND_COMPILES = {  # the first call of each vehicle kind (docs/model.md §5, §9), as a user's first run meets it
    "quarter car (float64, passive)": "warm_up(Model(), Road(), Run())",
    "pitch plane (passive)": "warm_up(PitchPlane(), Road(), Run())",
    "whole vehicle (every strut and control law: one kernel)": "warm_up(FullVehicle(), Road(), Run())",
}


def kind_compile_times() -> dict:
    """Cold (an empty numba cache) and cached first-call times [s] of each vehicle kind, each in a fresh process."""
    out = {}
    for name, call in KIND_COMPILES.items():
        code = textwrap.dedent(f"""
            import time; t = time.perf_counter()
            from hpsweep import FullVehicle, Model, PitchPlane, Road, Run
            from hpsweep.engine import warm_up; {call}
            print(time.perf_counter() - t)
        """)
        with tempfile.TemporaryDirectory() as cache:
            times = {}
            for label in ("cold", "cached"):
                proc = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                      cwd=ROOT, env={**os.environ, "NUMBA_CACHE_DIR": cache})
                times[label + "_s"] = float(proc.stdout.strip().splitlines()[-1])
        out[name] = times
    return out


def vehicle_kinds(steps: int = 10_000, seeds: int = 256) -> dict:
    """The vehicles side by side on one core, one run (docs/benchmarks.md): the pitch plane (3 axles) per axle-step
    against the whole vehicle (3, 4 and 6 axles of two wheels) per wheel-step, both with their linear twins, on
    class D at 45 km/h; best of 3 each, interleaved so that a disturbance cannot favour one."""
    from hpsweep import FullVehicle, PitchPlane
    from hpsweep.full_vehicle import run_full
    from hpsweep.vehicle import run_vehicle

    run = Run(dt=DT, duration=steps * DT, warmup=DT, seeds=seeds, comfort=True)

    def full(n):
        x = [0.8 * (n - 1) - 1.6 * i for i in range(n)]
        return FullVehicle(body_mass=6240.0 * n, pitch_inertia=1.6e4 * n, roll_inertia=2.7e3 * n, axle_positions=x,
                           driver_position=x[0] - 0.4)

    cases = {"pitch plane, 3 axles": (3, lambda: run_vehicle(PitchPlane(), ROAD, run, 0, seeds)),
             **{f"whole vehicle, {n} axles ({2 * n} wheels)": (2 * n, (lambda v: lambda: run_full(v, ROAD, run, 0, seeds))(full(n)))
                for n in (3, 4, 6)}}
    for _, fn in cases.values():
        fn()  # compile or load
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(3):
        for name, (_, fn) in cases.items():
            best[name] = min(best[name], timed(fn, 1))
    out = {}
    for name, (wheels, _) in cases.items():
        line = rate(seeds, steps, best[name])
        line["wheel_steps_per_s"] = wheels * line["traj_steps_per_s"]
        line["ns_per_wheel_step"] = 1e9 / line["wheel_steps_per_s"]
        out[name] = line
    pitch = out["pitch plane, 3 axles"]["ns_per_wheel_step"]
    for line in out.values():
        line["per_wheel_step_over_pitch_plane_axle_step"] = line["ns_per_wheel_step"] / pitch
    return out


def grid_end_to_end(workers: int, seeds: int, duration: float, sweeps=("pressure", "damping"), warm=True,
                    comfort=True) -> dict:
    """`hpsweep grid` on Tables 1 and 2 (7 grid points) in fresh processes, warm numba cache.

    Wall time includes each process's start-up (imports, numba cache load, ~1 s).
    ``comfort=False`` runs the sweep with ``run.comfort = false`` (the kernel line's work).
    """
    from hpsweep.sweep import load_sweep

    total, inside, steps = 0.0, 0.0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for sweep in sweeps:
            path = ROOT / "sweeps" / f"{sweep}.toml"
            if not comfort:
                text = load_sweep(path).resolved_toml().replace("[run]\n", "[run]\ncomfort = false\n", 1)
                path = Path(tmp) / f"{sweep}.toml"
                path.write_text(text)
            cmd = [sys.executable, "-m", "hpsweep", "grid", str(path), "--workers", str(workers),
                   "--seeds", str(seeds), "--duration", str(duration)]
            if warm:  # fills the numba cache and the page cache
                subprocess.run(cmd + ["--out", f"{tmp}/warm-{sweep}"], check=True, capture_output=True, cwd=ROOT)
            t = time.perf_counter()
            proc = subprocess.run(cmd + ["--out", f"{tmp}/{sweep}"], check=True, capture_output=True, text=True, cwd=ROOT)
            total += time.perf_counter() - t
            # The CLI reports its own time from the loaded sweep to the written results (no interpreter start-up).
            inside += float(re.search(r"trajectories,\s+([\d.]+)\s+s\)", proc.stdout).group(1))
            steps += (3 if sweep == "pressure" else 4) * seeds * round(duration / DT)
    return {"wall_s": total, "traj_steps_per_s": steps / total, "sim_s_per_wall_s": steps * DT / total,
            "in_process_s": inside, "in_process_traj_steps_per_s": steps / inside,
            "workers": workers, "seeds": seeds, "duration_s": duration}


def million_trajectories(n_points=100, seeds=10_000, duration=0.5) -> dict:
    toml = textwrap.dedent(f"""
        name = "million"
        [run]
        duration = {duration}
        warmup = 0.1
        seeds = {seeds}
        [grid]
        "model.damping_scale" = {[1.0 + 0.05 * i for i in range(n_points)]}
    """)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "million.toml"
        path.write_text(toml)
        code = (f"import sys; from hpsweep.cli import main; "
                f"main(['grid', {str(path)!r}, '--out', {tmp + '/out'!r}, '--workers', '1'])")
        t = time.perf_counter()
        proc = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t
        peak = next(int(line.split(":")[1]) for line in proc.stderr.splitlines() if "Maximum resident" in line) / 1024
        import pandas as pd

        rows = len(pd.read_parquet(Path(tmp) / "out", columns=["seed"]))
    return {"trajectories": rows, "steps_each": round(duration / DT), "wall_s": wall, "peak_rss_mb": peak, "workers": 1}


def cpu_clock_hz() -> float | None:
    """Nominal clock of this CPU [Hz] from /proc/cpuinfo ("cpu MHz"), for cycles per step."""
    try:
        with open("/proc/cpuinfo") as f:
            mhz = [float(line.split(":", 1)[1]) for line in f if line.startswith("cpu MHz")]
        return mhz[0] * 1e6 if mhz else None
    except (OSError, ValueError):
        return None


FIRST_STEP = textwrap.dedent("""
    import sys, time
    t0 = time.perf_counter()
    import hpsweep.core.kernel as kernel
    import hpsweep.core.pitch_kernel as pitch_kernel
    seen = {}
    def probe(advance):
        def first_steps(*a, **k):
            out = advance(*a, **k)
            seen.setdefault("t", time.perf_counter())  # the kernel is loaded and has taken its first steps
            return out
        return first_steps
    kernel.advance_block = probe(kernel.advance_block)
    pitch_kernel.advance_pitch_block = probe(pitch_kernel.advance_pitch_block)
    try:  # hpsweep before 0.4 ran the grid's kernels from a native cache of its own: probe those too
        import hpsweep.core.native as native
    except ImportError:
        native = None
    if native is not None:
        load = native.load
        def load_probed(bundle):
            kernels = load(bundle)
            if kernels is not None and not hasattr(kernels, "probed"):
                name = "advance_pitch_block" if bundle == "pitch_plane" else "advance_block"
                setattr(kernels, name, probe(getattr(kernels, name)))
                kernels.probed = True
            return kernels
        native.load = load_probed
    from hpsweep._entry import main
    try:
        main(["grid", sys.argv[1], "--out", sys.argv[2], "--force", "--workers", "1"])
    except SystemExit:
        pass
    print(seen["t"] - t0, "numba" in sys.modules)
""")


TINY_SWEEPS = {
    "quarter car": "",
    "pitch plane": '[model]\nvehicle = "pitch_plane"\n',
}


def time_to_first_step(repeat: int = 5) -> dict:
    """Seconds from interpreter start-up done to the first kernel step of `hpsweep grid` (warm cache), best of N, and
    the whole process of that tiny run: for the quarter car (top level) and the pitch-plane vehicle (``vehicle``)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind, model in TINY_SWEEPS.items():
            sweep = Path(tmp) / "tiny.toml"
            sweep.write_text(f'name = "tiny"\n{model}[run]\nduration = 1.0\nwarmup = 0.5\nseeds = 16\n')
            # Fill numba's cache with a plain run first.
            subprocess.run([sys.executable, "-m", "hpsweep", "grid", str(sweep), "--out", f"{tmp}/out", "--force"],
                           capture_output=True, cwd=ROOT, check=True)
            times = []
            for _ in range(repeat):
                t = time.perf_counter()
                proc = subprocess.run([sys.executable, "-c", FIRST_STEP, str(sweep), f"{tmp}/out"], capture_output=True,
                                      text=True, cwd=ROOT, check=True)
                whole = time.perf_counter() - t
                first, numba_imported = proc.stdout.strip().splitlines()[-1].split()
                times.append((float(first), whole, numba_imported == "True"))
            best = min(times)
            result = {"first_step_s": best[0], "process_s": best[1], "numba_imported": best[2]}
            if kind == "quarter car":
                out.update(result)
            else:
                out["vehicle"] = result
    return out


def run_size_ladder(sizes, workers: int = 2) -> dict:
    """`hpsweep grid` of one point, whole process, from tiny to large: where start-up stops mattering."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seeds, duration in sizes:
            sweep = Path(tmp) / f"s{seeds}_{duration:g}.toml"
            sweep.write_text(f'name = "ladder"\n[run]\nduration = {duration}\nwarmup = 1.0\nseeds = {seeds}\n'
                             "comfort = false\n")
            cmd = [sys.executable, "-m", "hpsweep", "grid", str(sweep), "--workers", str(workers), "--force"]
            subprocess.run(cmd + ["--out", f"{tmp}/warm"], check=True, capture_output=True, cwd=ROOT)
            t = time.perf_counter()
            subprocess.run(cmd + ["--out", f"{tmp}/o"], check=True, capture_output=True, cwd=ROOT)
            wall = time.perf_counter() - t
            steps = seeds * round(duration / DT)
            out[f"{seeds} seeds x {duration:g} s"] = {"wall_s": wall, "traj_steps_per_s": steps / wall, "workers": workers}
    return out


def two_workers(seeds: int = 2048, duration: float = 60.0, rounds: int = 5, chunk: int = 32) -> tuple[dict, dict]:
    """Issue 13's scaling case, one point x ``seeds`` x ``duration``: ``hpsweep grid`` whole process on 1 and on 2
    workers, and the kernel alone (the same chunks, no start-up, no parts) on 1 process and on 2 forked ones, the
    most 2 workers can give this machine. Each round runs all four, so the two ratios see the same moments of the
    shared VM; each measurement keeps its best over ``rounds``. Returns (grid lines by workers, kernel scaling)."""
    run = Run(dt=DT, duration=duration, warmup=1.0, seeds=seeds)

    def chunks(first, stop):
        for s in range(first, stop, chunk):
            run_batch([(MODEL, ROAD)], run, s, min(s + chunk, stop))

    def kernel_on_two():
        half = seeds // 2 // chunk * chunk
        pid = os.fork()
        if pid == 0:
            try:
                chunks(half, seeds)
            finally:
                os._exit(0)
        chunks(0, half)
        os.waitpid(pid, 0)

    times = {name: [] for name in ("grid 1", "grid 2", "kernel 1", "kernel 2")}
    chunks(0, 1)  # warm-up (the kernel is loaded before forking, as the CLI does)
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "one.toml"
        sweep.write_text(f'name = "one"\n[run]\nduration = {duration}\nwarmup = 1.0\nseeds = {seeds}\n')
        cmd = [sys.executable, "-m", "hpsweep", "grid", str(sweep), "--force"]
        subprocess.run(cmd + ["--out", f"{tmp}/warm", "--seeds", "32"], check=True, capture_output=True, cwd=ROOT)
        steps = {
            "kernel 1": lambda: chunks(0, seeds),
            "kernel 2": kernel_on_two,
            **{f"grid {w}": (lambda w=w: subprocess.run(cmd + ["--workers", str(w), "--out", f"{tmp}/o"], check=True,
                                                         capture_output=True, cwd=ROOT)) for w in (1, 2)},
        }
        for _ in range(rounds):
            for name, step in steps.items():
                t = time.perf_counter()
                step()
                times[name].append(time.perf_counter() - t)
    best = {name: min(v) for name, v in times.items()}
    n = seeds * round(duration / DT)
    grid = {w: {"wall_s": best[f"grid {w}"], "traj_steps_per_s": n / best[f"grid {w}"],
                "sim_s_per_wall_s": n * DT / best[f"grid {w}"], "workers": w} for w in (1, 2)}
    # Each round's own ratios too: a slow phase of the VM that hits one measurement of a round shows there, and
    # their median does not follow it.
    per_round = {kind: [a / b for a, b in zip(times[f"{kind} 1"], times[f"{kind} 2"])] for kind in ("grid", "kernel")}
    scaling = {"one_process_s": best["kernel 1"], "two_processes_s": best["kernel 2"],
               "ratio": best["kernel 1"] / best["kernel 2"], "per_round_ratios": per_round,
               "median_round_ratio": {k: float(np.median(v)) for k, v in per_round.items()}, "times_s": times}
    return grid, scaling


def two_worker_ceiling(one_worker_s: float, serial_s: float, kernel_ratio: float) -> dict:
    """Amdahl's bound on the whole-process 2-worker ratio, from this run's own measurements: a 1-worker run of
    ``one_worker_s`` [s] whose first ``serial_s`` [s] (interpreter, imports, sweep, kernel load: the time to the
    first kernel step, which 2 workers cannot share) stay serial, and whose rest, part writes included, is
    assumed to scale perfectly (``perfect_second_core``) or as the bare kernel did on 2 processes in the same run
    (``kernel_scaling``, the median of its rounds). Both are upper bounds: the parent's writes, the pool and the
    last chunk's tail are taken as free."""
    parallel_s = one_worker_s - serial_s
    return {"serial_s": serial_s, "one_worker_s": one_worker_s, "kernel_ratio": kernel_ratio,
            "perfect_second_core": one_worker_s / (serial_s + parallel_s / 2),
            "kernel_scaling": one_worker_s / (serial_s + parallel_s / kernel_ratio)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small workloads (smoke test)")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" / "benchmarks.json"))
    ap.add_argument("--table", action="store_true", help="print the README's Markdown table from --out, run nothing")
    ap.add_argument("--probe", action="store_true", help="only the kernel lines and the reference probe beside them "
                    "(../shared/bench/probe.py), into results/benchmarks/probe_<cpu>.json; a couple of minutes")
    ap.add_argument("--vehicles", action="store_true", help="only the vehicle kinds side by side (the pitch plane per "
                    "axle-step, the whole vehicle with 3, 4, 6 axles per wheel-step) and each kind's first-call compile "
                    "time, into results/benchmarks/vehicles_<cpu>.json; a few minutes")
    args = ap.parse_args(argv)
    if args.vehicles:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        cpu = names[0] if names else platform.machine()
        res = {"machine": {"cpu": cpu, "cores": os.cpu_count(), "clock_hz": cpu_clock_hz()}}
        print("vehicle kinds, 1 core ...", flush=True)
        res["kinds"] = vehicle_kinds(2_000 if args.quick else 10_000)
        for name, line in res["kinds"].items():
            print(f"{line['traj_steps_per_s'] / 1e6:7.3f} M traj-steps/s, {line['ns_per_wheel_step']:6.1f} ns per "
                  f"wheel-step ({line['per_wheel_step_over_pitch_plane_axle_step']:.2f}x the pitch plane's): {name}")
        print("first-call compile of each kind (empty numba cache) ...", flush=True)
        res["compile"] = kind_compile_times()
        for name, t in res["compile"].items():
            print(f"  {name}: cold {t['cold_s']:.1f} s, cached {t['cached_s']:.2f} s")
        tag = re.sub(r"[^a-z0-9]+", "-", cpu.lower()).strip("-")
        path = ROOT / "results" / "benchmarks" / f"vehicles_{tag}.json"
        path.write_text(json.dumps(res, indent=2))
        print(f"-> {path}")
        return
    if args.table:
        print(markdown_table(json.loads(Path(args.out).read_text())))
        return
    q = args.quick
    # Whole-process timings assume Python's bytecode cache, as after a regular `pip install`. An editable
    # install under PYTHONDONTWRITEBYTECODE=1 (this machine's environment) never writes it, so each start
    # would compile hpsweep's sources (~50 ms): write it once, explicitly.
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "hpsweep")], check=True)
    res: dict = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                             "python": platform.python_version(), "platform": platform.platform()},
                 "contenders": {}}
    with open("/proc/cpuinfo") as f:
        names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
    res["machine"]["cpu"] = names[0] if names else res["machine"]["cpu"]
    from hpsweep._numba import INTERLEAVE, VECTOR_WIDTH

    res["machine"]["vector_width_bits"] = VECTOR_WIDTH
    res["machine"]["interleave"] = INTERLEAVE  # vectors of a lane loop side by side (hpsweep._numba)
    res["machine"]["clock_hz"] = cpu_clock_hz()
    C = res["contenders"]
    start_cpu = cpu_times()

    print("hpsweep kernel, 1 core ...", flush=True)
    n = 2_000 if q else 20_000
    # Best of 7: on a shared machine the minimum is the least disturbed measurement.
    kernel_lines = {  # name: (trajectories, steps, workload, repeats)
        "hpsweep kernel (1 core, 1 point x 256 seeds)": (256, n, engine(1, 256, n), 7),
        "hpsweep kernel (1 core, 7 points x 256 seeds, shared noise)": (7 * 256, n // 4, engine(7, 256, n // 4), 2),
        "hpsweep kernel + comfort filters (1 core, 1 point x 256 seeds)": (256, n, engine(1, 256, n, True), 3),
        F32: (256, n, engine(1, 256, n, precision="float32"), 7),
        "hpsweep kernel float32 + comfort filters (1 core, 1 point x 256 seeds)": (
            256, n, engine(1, 256, n, True, "float32"), 3),
    }
    best = dict.fromkeys(kernel_lines, float("inf"))
    for _ in range(2):  # two passes over all lines, best of both: a disturbance of a few seconds cannot set one
        for name, (trajectories, steps, workload, repeats) in kernel_lines.items():
            best[name] = min(best[name], timed(workload, repeats))
    for name, (trajectories, steps, _, _) in kernel_lines.items():
        C[name] = rate(trajectories, steps, best[name])
    base = C["hpsweep kernel (1 core, 1 point x 256 seeds)"]["traj_steps_per_s"]
    if res["machine"]["clock_hz"]:
        lanes = VECTOR_WIDTH // 64
        res["machine"]["cycles_per_traj_step"] = res["machine"]["clock_hz"] / base
        res["machine"]["cycles_per_vector_step"] = lanes * res["machine"]["clock_hz"] / base
    print("reference probe (../shared/bench/probe.py 512 20), 1 core ...", flush=True)
    res["probe"] = probe_ratios(base)
    if args.probe:
        tag = re.sub(r"[^a-z0-9]+", "-", res["machine"]["cpu"].lower()).strip("-") + _family_tag()
        path = ROOT / "results" / "benchmarks" / f"probe_{tag}.json"
        path.write_text(json.dumps(res, indent=2))
        for name in kernel_lines:
            print(f"{C[name]['traj_steps_per_s'] / 1e6:8.2f} M traj-steps/s  {name}")
        for kind, line in res["probe"].items():
            if isinstance(line, dict):
                print(f"{line['traj_steps_per_s'] / 1e6:8.2f} M traj-steps/s  probe, fastmath={line['fastmath']}: "
                      f"kernel / probe = {line['kernel_over_probe']:.3f}")
        print(f"-> {path}")
        return

    print("pitch-plane vehicle, 1 core ...", flush=True)
    from hpsweep.vehicle import PitchPlane, run_vehicle

    steps = 2_000 if q else 20_000
    pp_run = Run(dt=DT, duration=steps * DT, warmup=DT, seeds=256, comfort=False)
    line = rate(256, steps, timed(lambda: run_vehicle(PitchPlane(), ROAD, pp_run, 0, 256), 3))
    line["axle_steps_per_s"] = 3 * line["traj_steps_per_s"]
    C["hpsweep pitch-plane kernel (1 core, 3 axles, 256 seeds)"] = line

    print("hpsweep grid, 2 workers, Tables 1+2 ...", flush=True)
    C["hpsweep grid (2 workers, Tables 1+2 as shipped, end to end)"] = grid_end_to_end(2, 64 if q else 256, 30.0 if q else 120.0)
    # A sweep long enough (~1e9 trajectory-steps) that the ~1 s process start-up is a small part: sustained throughput.
    print("hpsweep grid, 1 and 2 workers, Table 2 x 2048 seeds ...", flush=True)
    for w in (1, 2):
        C[f"hpsweep grid ({w} worker{'s' if w > 1 else ''}, Table 2 x 2048 seeds, no comfort, end to end)"] = grid_end_to_end(
            w, 128 if q else 2048, 30.0 if q else 120.0, sweeps=("damping",), warm=False, comfort=False)

    print("one point x 2048 seeds x 60 s: hpsweep grid on 1 and 2 workers, and the kernel alone on 1 and 2 processes ...",
          flush=True)
    grid, scaling = two_workers(256 if q else 2048, 10.0 if q else 60.0, 2 if q else 5)
    for w, line in grid.items():
        C[f"hpsweep grid ({w} worker{'s' if w > 1 else ''}, 1 point x 2048 seeds x 60 s, whole process)"] = line
    res["two_workers"] = {"kernel_only": scaling, "whole_process_ratio": grid[1]["wall_s"] / grid[2]["wall_s"]}
    print("start-up: time to the first kernel step, and a ladder of run sizes ...", flush=True)
    res["start_up"] = time_to_first_step(2 if q else 5)
    res["two_workers"]["ceiling"] = two_worker_ceiling(grid[1]["wall_s"], res["start_up"]["first_step_s"],
                                                       scaling["median_round_ratio"]["kernel"])
    res["run_size_ladder"] = run_size_ladder([(16, 10.0), (128, 30.0)] if q else
                                             [(16, 10.0), (128, 30.0), (512, 60.0), (2048, 120.0)])

    print("straightforward numba ...", flush=True)
    n = 1_000 if q else 5_000
    # This machine shares its cores (measured speeds drift by +-20 % over minutes), so each peer's
    # ratio is also taken against a kernel measurement made right before it ("adjacent").
    adjacent, adjacent32 = {}, {}
    kernel_now = engine(1, 256, 2_000 if q else 10_000)
    kernel32_now = engine(1, 256, 2_000 if q else 10_000, precision="float32")

    def base_now(name):
        """The float64 and float32 kernels measured right before the peer ``name``."""
        adjacent[name] = rate(256, 2_000 if q else 10_000, timed(kernel_now, 5))["traj_steps_per_s"]
        adjacent32[name] = rate(256, 2_000 if q else 10_000, timed(kernel32_now, 5))["traj_steps_per_s"]

    base_now("numba, per trajectory (libm pow, RNG in loop)")
    C["numba, per trajectory (libm pow, RNG in loop)"] = rate(64, n, timed(lambda: peers.numba_naive(MODEL, ROAD, DT, n, 64, 1)))
    print("numpy vectorised RK4 ...", flush=True)
    n = 200 if q else 1_000
    base_now("numpy RK4 vectorised over 256 trajectories")
    C["numpy RK4 vectorised over 256 trajectories"] = rate(256, n, timed(lambda: peers.numpy_rk4(MODEL, ROAD, DT, n, 256, 1)))
    print("scipy solve_ivp ...", flush=True)
    n = 200 if q else 1_000
    base_now("scipy solve_ivp per trajectory (RK45, max_step=dt)")
    C["scipy solve_ivp per trajectory (RK45, max_step=dt)"] = rate(1, n, timed(lambda: peers.scipy_trajectory(MODEL, ROAD, DT, n, 1)))
    try:
        import jax  # noqa: F401

        print("JAX ...", flush=True)
        n = 1_000 if q else 5_000
        fn = peers.jax_rk4(MODEL, ROAD, DT, n, 256, 1)
        key = jax.random.PRNGKey(0)
        t0 = time.perf_counter()
        fn(key).block_until_ready()
        jax_compile = time.perf_counter() - t0
        base_now("JAX (float64, lax.scan, 256 trajectories)")
        C["JAX (float64, lax.scan, 256 trajectories)"] = rate(256, n, timed(lambda: fn(key).block_until_ready(), 2))
        C["JAX (float64, lax.scan, 256 trajectories)"]["compile_s"] = jax_compile
    except ImportError:
        print("JAX not installed: skipped (pip install '.[bench]')", flush=True)
        res["skipped"] = {"JAX": "not installed; pip install '.[bench]'"}

    base32 = C[F32]["traj_steps_per_s"]
    for v in C.values():
        v["engine_over_this"] = base / v["traj_steps_per_s"]
        v["engine_f32_over_this"] = base32 / v["traj_steps_per_s"]
    for k, kernel_rate in adjacent.items():
        if k in C:
            C[k]["adjacent_kernel_traj_steps_per_s"] = kernel_rate
            C[k]["adjacent_engine_over_this"] = kernel_rate / C[k]["traj_steps_per_s"]
            C[k]["adjacent_f32_kernel_traj_steps_per_s"] = adjacent32[k]
            C[k]["adjacent_f32_engine_over_this"] = adjacent32[k] / C[k]["traj_steps_per_s"]

    print("compile times ...", flush=True)
    res["compile"] = compile_times()
    print("scaling ladder ...", flush=True)
    n = 1_000 if q else 5_000
    res["batch_ladder"] = {str(b): rate(b, n, timed(engine(1, b, n)))["traj_steps_per_s"]
                           for b in (16, 64, 256, 1024, 4096)}
    res["grid_ladder"] = {str(p): rate(p * 64, n, timed(engine(p, 64, n)))["traj_steps_per_s"] for p in (1, 2, 4, 8)}
    print("one million trajectories ...", flush=True)
    res["million"] = million_trajectories(10, 1_000, 0.2) if q else million_trajectories()

    end_cpu = cpu_times()
    if start_cpu and end_cpu:
        delta = [b - a for a, b in zip(start_cpu, end_cpu)]
        # Time the hypervisor gave to other guests while ours wanted the CPU: why speeds drift here.
        res["machine"]["steal_fraction"] = delta[7] / max(1, sum(delta))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    chart(res, out.with_suffix(".png"))
    print_table(res)


def markdown_table(res) -> str:
    """The README's table of contenders (``python -m benchmarks.run --table``), from a run's JSON."""
    lines = ["| contender | M trajectory-steps/s | simulated s per wall s | kernel ÷ this | adjacent kernel ÷ this "
             "| float32 kernel ÷ this | adjacent float32 kernel ÷ this |",
             "|---|---|---|---|---|---|---|"]
    for k, v in res["contenders"].items():
        adj = f"{v['adjacent_engine_over_this']:.3g}" if "adjacent_engine_over_this" in v else ""
        adj32 = f"{v['adjacent_f32_engine_over_this']:.3g}" if "adjacent_f32_engine_over_this" in v else ""
        f32 = f"{v['engine_f32_over_this']:.3g}" if "engine_f32_over_this" in v else ""
        lines.append(f"| {k} | {v['traj_steps_per_s'] / 1e6:.3g} | {v['sim_s_per_wall_s']:,.0f} | "
                     f"{v['engine_over_this']:.3g} | {adj} | {f32} | {adj32} |")
    return "\n".join(lines)


def print_table(res):
    m = res["machine"]
    print(f"\nmachine: {m['cpu']}, {m['cores']} cores, {m.get('vector_width_bits')}-bit vectors "
          f"x {m.get('interleave', 1)} side by side, "
          f"CPU steal during the run: {100 * m.get('steal_fraction', float('nan')):.1f} %")
    if m.get("cycles_per_traj_step"):
        print(f"kernel: {m['cycles_per_traj_step']:.0f} cycles per trajectory-step, {m['cycles_per_vector_step']:.0f} "
              f"per {m['vector_width_bits'] // 64}-lane vector step at {m['clock_hz'] / 1e9:.2f} GHz")
    print(f"{'contender':72s} {'Mtraj-steps/s':>14s} {'sim s / wall s':>15s} {'engine ×':>9s} {'adjacent ×':>11s} "
          f"{'f32 ×':>7s} {'adj. f32 ×':>11s}")
    for k, v in res["contenders"].items():
        adj = f"{v['adjacent_engine_over_this']:11.1f}" if "adjacent_engine_over_this" in v else " " * 11
        adj32 = f"{v['adjacent_f32_engine_over_this']:11.1f}" if "adjacent_f32_engine_over_this" in v else " " * 11
        print(f"{k:72s} {v['traj_steps_per_s'] / 1e6:14.3f} {v['sim_s_per_wall_s']:15.0f} {v['engine_over_this']:9.1f} "
              f"{adj} {v.get('engine_f32_over_this', float('nan')):7.1f} {adj32}")
    print(f"compile: cold {res['compile']['cold_s']:.1f} s, cached {res['compile']['cached_s']:.2f} s")
    print("batch ladder (Mtraj-steps/s):", {k: round(v / 1e6, 1) for k, v in res["batch_ladder"].items()})
    print("grid ladder, 64 seeds (Mtraj-steps/s):", {k: round(v / 1e6, 1) for k, v in res["grid_ladder"].items()})
    for k, v in res["contenders"].items():
        if "in_process_s" in v:
            print(f"{k}: {v['wall_s']:.1f} s end to end, {v['in_process_s']:.1f} s inside the CLI "
                  f"({v['in_process_traj_steps_per_s'] / 1e6:.1f} M traj-steps/s)")
    if "two_workers" in res:
        w = res["two_workers"]
        print(f"2 workers against 1, one point x 2048 x 60 s: whole process {w['whole_process_ratio']:.2f}x; the kernel "
              f"alone on 2 processes {w['kernel_only']['ratio']:.2f}x ({w['kernel_only']['one_process_s']:.2f} s / "
              f"{w['kernel_only']['two_processes_s']:.2f} s)")
        if "per_round_ratios" in w["kernel_only"]:
            rounds = w["kernel_only"]["per_round_ratios"]
            median = w["kernel_only"]["median_round_ratio"]
            print("  per round (1 worker / 2 workers in the same round): whole process "
                  f"{', '.join(f'{r:.2f}' for r in rounds['grid'])} (median {median['grid']:.2f}x); kernel alone "
                  f"{', '.join(f'{r:.2f}' for r in rounds['kernel'])} (median {median['kernel']:.2f}x)")
        if "ceiling" in w:
            c = w["ceiling"]
            print(f"  Amdahl's bound with {c['serial_s']:.2f} s serial before the first kernel step: "
                  f"{c['perfect_second_core']:.2f}x with a perfect second core, {c['kernel_scaling']:.2f}x at the "
                  f"kernel's own 2-process scaling ({c['kernel_ratio']:.2f}x)")
    s = res["start_up"]
    print(f"start-up: first kernel step {s['first_step_s']:.2f} s after interpreter start, tiny run {s['process_s']:.2f} s "
          f"whole process")
    if "vehicle" in s:
        v = s["vehicle"]
        print(f"start-up, pitch-plane vehicle: first kernel step {v['first_step_s']:.2f} s, tiny run {v['process_s']:.2f} s "
              f"({'numba imported' if v['numba_imported'] else 'no numba'})")
    print("run-size ladder, whole process, 2 workers:",
          {k: f"{v['wall_s']:.2f} s ({v['traj_steps_per_s'] / 1e6:.1f} M/s)" for k, v in res["run_size_ladder"].items()})
    m = res["million"]
    print(f"{m['trajectories']:,} trajectories x {m['steps_each']} steps: {m['wall_s']:.1f} s, peak RSS {m['peak_rss_mb']:.0f} MB")


def chart(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(res["contenders"])
    values = [res["contenders"][k]["traj_steps_per_s"] for k in names]
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    ax.barh(names[::-1], values[::-1], color=["tab:blue" if "hpsweep" in k else "tab:gray" for k in names[::-1]])
    ax.set_xscale("log")
    ax.set_xlabel("trajectory-steps per second (log scale)")
    ax.set_title(f"HP quarter car, dt = 1 ms, noise included — {res['machine']['cpu']}, {res['machine']['cores']} cores",
                 fontsize=9)
    for y, v in enumerate(values[::-1]):
        ax.text(v, y, f" {v / 1e6:.3g} M", va="center", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
