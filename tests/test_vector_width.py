"""hpsweep._numba: results do not depend on the SIMD width or the interleave count; the command's numba start-up."""

import os
import subprocess
import sys

import pytest

from hpsweep._numba import VECTOR_WIDTH

SCRIPT = """
import hashlib, sys
from hpsweep import Model, Road, Run, simulate
from hpsweep._numba import INTERLEAVE, VECTOR_WIDTH
frames = [simulate(m, Road(iso_class="E"), Run(seeds=40, duration=4.0, warmup=1.0))
          for m in (Model(charge_pressure=3e6), Model(strut="physical"))]
blob = b"".join(f.drop(columns="status").to_numpy().tobytes() + f.status.astype(str).str.cat().encode() for f in frames)
print(VECTOR_WIDTH, INTERLEAVE, hashlib.sha256(blob).hexdigest())
"""


def run_with(width: str, interleave: str = "2") -> tuple[int, int, str]:
    env = {**os.environ, "HPSWEEP_VECTOR_WIDTH": width, "HPSWEEP_INTERLEAVE": interleave}
    env.pop("NUMBA_CPU_FEATURES", None)
    if interleave != "2":  # numba's cache does not key on the interleave count: compile afresh
        env["HPSWEEP_NUMBA_CACHE"] = "0"
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600, check=True)
    bits, interleave, digest = out.stdout.split()
    return int(bits), int(interleave), digest


@pytest.mark.skipif(VECTOR_WIDTH != 512, reason="the host has no AVX-512: only one vector width to compare")
def test_results_are_bit_identical_across_vector_widths():
    wide, narrow = run_with("512"), run_with("256")
    assert (wide[0], narrow[0]) == (512, 256)
    # Same IEEE operations per lane in the same order, with FMA either way: the same bits.
    assert wide[2] == narrow[2]


def test_results_are_bit_identical_across_interleave_counts():
    side_by_side, one_at_a_time = run_with("auto", "2"), run_with("auto", "1")
    assert (side_by_side[1], one_at_a_time[1]) == (2, 1)
    # Interleaving reorders independent lanes, never the operations within one: the same bits.
    assert side_by_side[2] == one_at_a_time[2]


def test_the_command_loads_numba_without_its_blas_probe_and_scipy_still_works():
    # hpsweep._entry hides scipy.linalg while numba loads its CPU target (start-up, issue 13): afterwards numba
    # reports no BLAS, the kernel still runs, and scipy.linalg imports normally.
    script = """
import sys
from hpsweep._numba import load_target_without_blas
load_target_without_blas()
import numba.np.arraymath as arraymath
from hpsweep import Model, Road, Run, simulate
ok = (simulate(Model(), Road(), Run(seeds=16, duration=1.0, warmup=0.5)).status == "ok").all()
import scipy.linalg
print(arraymath._HAVE_BLAS, bool(ok), scipy.linalg.cholesky([[4.0]])[0][0])
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600, check=True)
    assert out.stdout.split() == ["False", "True", "2.0"]
