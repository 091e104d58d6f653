"""Compile every kernel variant into numba's cache, on several cores at once: ``python -m hpsweep._precompile [N]``.

A first run on a CPU compiles each kernel it needs in turn, on one core (the three-axle vehicle's two variants take
minutes on a 2-core machine). This compiles all of them ahead, split over ``N`` processes (default: the CPU cores),
each writing its share to numba's cache (``__pycache__`` beside the sources, or ``NUMBA_CACHE_DIR``); every later
process loads them from there. The results are the same bits as a compile on demand (numba's cache holds the
machine code of the same compilation). CI runs it before the test suite; a user may run it once after installing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

# Each variant a two-step warm-up (hpsweep.engine.warm_up) or history, dealt to the processes in turn, in an order
# that balances two of them by their cold-compile times (AMD EPYC Zen 3: each pitch-plane variant about 50 s, each
# quarter-car pair 30, the whole vehicle's one kernel 47). The quarter car's and the pitch plane's kernels are those
# without seal friction (the default); the passive ones with it are compiled too (the strut-as-built tests run them),
# the controlled ones with it on demand.
VARIANTS = {  # in this order two processes get about 150 and 146 s of the times above
    "pitch plane, passive": "warm_up(PitchPlane(), Road(), RUN)",
    "quarter car float64, passive and controlled": "warm_up(Model(), Road(), RUN); "
                                                   "warm_up(Model(control='skyhook'), Road(), RUN)",
    "quarter car float32, passive and controlled": "warm_up(Model(), Road(), RUN32); "
                                                   "warm_up(Model(control='skyhook'), Road(), RUN32)",
    "pitch plane, controlled": "warm_up(PitchPlane(axle={'control': 'skyhook'}), Road(), RUN)",
    "whole vehicle": "warm_up(FullVehicle(), Road(), RUN)",
    "quarter car trace": "simulate_history(Model(control='skyhook'), Road(), RUN)",
    "quarter car float64 with seal friction": "warm_up(Model(strut='physical', seal_friction=300.0), Road(), RUN)",
    "pitch plane with seal friction": "warm_up(PitchPlane(axle={'seal_friction': [0.0, 0.0, 300.0]}), Road(), RUN)",
}
PRELUDE = ("import time\n"
           "from hpsweep import FullVehicle, Model, PitchPlane, Road, Run, simulate_history\n"
           "from hpsweep.engine import warm_up\n"
           "RUN = Run(duration=0.01, warmup=0.005, seeds=1)\n"
           "RUN32 = RUN.replace(precision='float32')\n")


def _timed(name: str) -> str:
    """The variant's code, printing how long it took (a compile, or a load from the cache)."""
    return (f"t = time.perf_counter()\n{VARIANTS[name]}\n"
            f"print(f'  {name}: {{time.perf_counter() - t:.1f}} s', flush=True)")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    processes = int(argv[0]) if argv else len(os.sched_getaffinity(0))
    names = list(VARIANTS)
    shares = [names[i::processes] for i in range(max(1, processes))]
    started = time.perf_counter()
    running = [subprocess.Popen([sys.executable, "-c", PRELUDE + "\n".join(_timed(n) for n in share)])
               for share in shares if share]
    failed = sum(p.wait() != 0 for p in running)
    print(f"hpsweep: {len(names)} kernel variants compiled (or loaded) on {len(running)} processes in "
          f"{time.perf_counter() - started:.0f} s", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
