"""The native cache (hpsweep.core.native): numba's machine code without numba, bit for bit; numba loaded lazily."""

import os
import shutil
import subprocess
import sys

import pytest

from hpsweep.core import native

pytestmark = pytest.mark.skipif(not native.enabled(), reason="the native cache is Linux/ELF only (or turned off)")

# Paper and physical struts, a measured profile with an obstacle (the deterministic road entry), comfort filters on,
# both precisions, and the pitch-plane vehicle (its own bundle) on the same roads: a hash of every returned array.
SCRIPT = """
import hashlib, sys
from pathlib import Path
from hpsweep.engine import run_batch
from hpsweep.params import Model, PitchPlane, Road, Run
profile = Path(sys.argv[1])
points = [(Model(charge_pressure=3e6), Road(iso_class="E")), (Model(strut="physical"), Road()),
          (Model(strut="physical"), Road(profile=str(profile), obstacle="step", obstacle_height=0.1))]
vehicles = [(PitchPlane(), Road(iso_class="E")),
            (PitchPlane(axle_positions=(1.2, -1.2), axle=(("strut", ("physical", "paper")),)),
             Road(profile=str(profile), obstacle="step", obstacle_height=0.1))]
digest = hashlib.sha256()
for precision in ("float64", "float32"):
    run = Run(dt=1e-3, duration=6.0, warmup=1.0, seeds=40, comfort=True, precision=precision)
    result = run_batch(points, run, 3, 43)
    for name in sorted(result):
        digest.update(name.encode() + result[name].tobytes())
for vehicle in vehicles:
    result = run_batch([vehicle], Run(dt=1e-3, duration=4.0, warmup=1.0, seeds=20, comfort=True), 3, 23)
    for name in sorted(result):
        digest.update(name.encode() + result[name].tobytes())
from hpsweep.core import native
print(digest.hexdigest(), all(native.load(b) is not None for b in native.ENTRIES), "numba" in sys.modules)
"""


@pytest.fixture(scope="module")
def profile(tmp_path_factory):
    import numpy as np

    path = tmp_path_factory.mktemp("road") / "track.csv"
    x = np.arange(0.0, 400.0, 0.05)
    np.savetxt(path, np.c_[x, 0.02 * np.sin(x / 3.0) + 0.01 * np.sin(x * 1.7)], delimiter=",",
               header="distance,elevation", comments="")
    return path


def run_script(profile, **env):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(profile)], env={**os.environ, **env}, capture_output=True,
                         text=True, timeout=600, check=True)
    digest, loaded, numba_imported = out.stdout.split()
    return digest, loaded == "True", numba_imported == "True"


def test_native_kernels_are_numbas_bit_for_bit_and_need_no_numba(profile):
    from hpsweep.sweep.executors import warm_up

    for bundle in native.ENTRIES:
        warm_up(bundle)  # builds the native cache where it is missing
    assert all(native.cache_path(bundle).exists() for bundle in native.ENTRIES)
    jitted = run_script(profile, HPSWEEP_NATIVE="0")
    loaded = run_script(profile)
    assert jitted[1:] == (False, True)  # numba ran the kernels
    assert loaded[1:] == (True, False)  # the native cache ran them: numba was never imported
    assert loaded[0] == jitted[0]  # the same machine code: the same bits


def test_a_damaged_or_foreign_cache_file_is_never_used(tmp_path, profile):
    # A truncated file, garbage, or the header of another bundle: load() says None and numba runs the kernels.
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    reference = run_script(profile, HPSWEEP_NATIVE="0", **env)[0]
    subprocess.run([sys.executable, "-c", "from hpsweep.sweep.executors import warm_up; warm_up()"],
                   env={**os.environ, **env}, check=True, timeout=600)
    path = next((tmp_path / "cache" / "hpsweep-native").glob("hpsweep-native-float64-*.bin"))
    good = path.read_bytes()
    other = next((tmp_path / "cache" / "hpsweep-native").glob("hpsweep-native-float32-*.bin"), None)
    damaged = [good[:len(good) // 2], b"\0" * 64, b"not a bundle"] + ([other.read_bytes()] if other else [])
    for data in damaged:
        path.write_bytes(data)
        digest, loaded, _ = run_script(profile, **env)
        assert not loaded and digest == reference
    shutil.rmtree(tmp_path / "cache")


def test_undefined_symbols_are_what_nm_lists(tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("binutils' nm is not installed")
    from hpsweep.core import elf
    from hpsweep.core.native_build import build_object

    _, obj = build_object("float64")
    (tmp_path / "k.o").write_bytes(obj)
    listed = subprocess.run([nm, "-u", str(tmp_path / "k.o")], capture_output=True, text=True, check=True).stdout
    assert elf.undefined_symbols(obj) == sorted({line.split()[-1] for line in listed.splitlines() if line.strip()})


def test_importing_hpsweep_does_not_import_numba_and_user_code_sees_real_dispatchers():
    # The stand-ins (hpsweep._numba.Lazy) become numba's dispatchers as soon as numba is imported (by anyone, before
    # or after hpsweep), so a user's jitted function calling one (inlined: inline="always") compiles as before.
    script = """
import math, sys
first = sys.argv[1]
if first == "numba":
    import numba
import hpsweep.cli, hpsweep.engine, hpsweep.sweep.runner, hpsweep.report.tables
from hpsweep.core.vecmath import log_positive
before = "numba" in sys.modules
import numba
@numba.njit
def mine(x):
    return log_positive(x)
print(before, abs(mine(3.7) - math.log(3.7)) < 1e-15, type(log_positive).__name__)
"""
    for first, imported in (("hpsweep", "False"), ("numba", "True")):
        out = subprocess.run([sys.executable, "-c", script, first], capture_output=True, text=True, timeout=600,
                             check=True)
        assert out.stdout.split() == [imported, "True", "CPUDispatcher"]


def test_threads_that_load_numba_together_share_one_set_of_dispatchers():
    # Dask's threads may call the first kernels at the same moment: numba loads once, every stand-in gets one real
    # dispatcher, and the results are those of a single thread.
    script = """
import sys, threading
from hpsweep.core import kernel
from hpsweep.engine import run_batch
from hpsweep.params import Model, Road, Run
stand_in = [kernel.advance_block]  # in a list: module globals holding stand-ins are swapped for the real ones
out, barrier = {}, threading.Barrier(4)
def work(i):
    barrier.wait()
    out[i] = run_batch([(Model(), Road())], Run(dt=1e-3, duration=2.0, warmup=0.5, seeds=16), 0, 16)["ba_rms"].tobytes()
threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
[t.start() for t in threads]
[t.join() for t in threads]
print(len(set(out.values())), len(out), stand_in[0].real is kernel.advance_block)
"""
    out = subprocess.run([sys.executable, "-c", script], env={**os.environ, "HPSWEEP_NATIVE": "0"}, capture_output=True,
                         text=True, timeout=600, check=True)
    assert out.stdout.split() == ["1", "4", "True"]


def test_a_cache_folder_that_cannot_be_written_leaves_numba_running_the_kernels(tmp_path):
    # A read-only install (here: the cache folder under a plain file) cannot hold the native cache: the run still
    # succeeds, quietly, with numba's kernels.
    (tmp_path / "file").write_text("")
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "ro"\n[run]\nduration = 2.0\nwarmup = 0.5\nseeds = 16\n')
    out = subprocess.run([sys.executable, "-m", "hpsweep", "grid", str(sweep), "--out", str(tmp_path / "o")],
                         env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "file" / "cache")}, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    assert len(list((tmp_path / "o").glob("part-*.parquet"))) == 1


WORKERS_PROBE = """
import os, sys
from hpsweep.sweep import executors
from hpsweep._entry import main
compute = executors.compute_chunk_result
def probed(task):  # runs in the forked workers: did this process import numba, or anything the parent had not?
    before = set(sys.modules)
    result = compute(task)
    imported = ','.join(sorted(set(sys.modules) - before)) or '-'
    with open(sys.argv[1], "a") as f:
        parents = ','.join(m for m in ("rich", "pyarrow", "importlib.metadata") if m in sys.modules) or '-'
        f.write(f"{os.getpid()} {'numba' in sys.modules} {imported} {parents}\\n")
    return result
probed.__module__, probed.__qualname__ = compute.__module__, compute.__qualname__  # pickled by name
executors.compute_chunk_result = probed
try:
    main(sys.argv[2:])
except SystemExit as e:
    assert not e.code, e.code
print("numba" in sys.modules)
"""


@pytest.mark.parametrize("model", ["", 'vehicle = "pitch_plane"\nstrut = "physical"\n'], ids=["quarter_car", "pitch_plane"])
def test_two_workers_from_a_warm_cache_never_import_numba(tmp_path, model):
    # Issue 13: 2 workers never pay the import or the compilation twice. Once the native cache holds a sweep's kernels
    # (the first run writes them), neither the parent nor any worker imports numba, for the quarter car and for the
    # vehicle (its own bundle), and a worker's chunks import nothing: the parent's warm-up did, before the fork.
    # The parent forks before it imports what only it needs (rich for its progress bar, pyarrow for the parts,
    # importlib.metadata for the versions in their footers): no worker holds them.
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'name = "w"\n[model]\n{model}[run]\nduration = 1.0\nwarmup = 0.5\nseeds = 128\n'
                     '[grid]\n"road.speed" = [5.0, 10.0]\n')
    seen = tmp_path / "seen.txt"
    for attempt in ("writes the cache", "from the cache"):
        seen.write_text("")
        out = subprocess.run([sys.executable, "-c", WORKERS_PROBE, str(seen), "grid", str(sweep), "--out",
                              str(tmp_path / "o"), "--workers", "2", "--force"],
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
    chunks = [line.split() for line in seen.read_text().splitlines()]  # pid, numba?, modules imported, the parent's
    assert chunks and {numba for _, numba, _, _ in chunks} == {"False"}, chunks
    assert {imported for _, _, imported, _ in chunks} == {"-"}, chunks
    assert {parents for _, _, _, parents in chunks} == {"-"}, chunks
    assert out.stdout.split()[-1] == "False"


def test_native_callers_refuse_arrays_the_kernel_cannot_take():
    # The ctypes caller passes raw pointers: a wrong dtype or rank, a strided view or a read-only array would be
    # read or written wrongly, so each is a TypeError before the call; an empty array is fine.
    import numpy as np

    from hpsweep.sweep.executors import warm_up

    warm_up("float64")
    kernels = native.load("float64")
    assert kernels is not None
    from hpsweep.core import noise

    keys = noise.stream_keys(7, 0, 16).reshape(-1).copy()
    out, expected = np.zeros(4 * 16), np.zeros(4 * 16)
    kernels.fill_normals(keys, 0, out)  # the good call: numba's result, bit for bit
    noise.fill_normals(keys, 0, expected)
    assert np.isfinite(out).all() and out.tobytes() == expected.tobytes()
    kernels.fill_normals(keys, 0, np.zeros(0))
    read_only = np.zeros(4 * 16)
    read_only.flags.writeable = False
    for bad in (np.zeros(4 * 16, dtype=np.float32), np.zeros((4, 16)), np.zeros(8 * 16)[::2], read_only, [0.0] * 64):
        with pytest.raises(TypeError, match="fill_normals"):
            kernels.fill_normals(keys, 0, bad)
    with pytest.raises(TypeError, match="3 arguments"):
        kernels.fill_normals(keys, 0)


ON_START_PROBE = """
import multiprocessing, sys
from hpsweep.sweep import compute_sweep, load_sweep
seen = []
compute_sweep(load_sweep(sys.argv[1]), sys.argv[2], workers=2, force=True,
              on_start=lambda total, done: seen.append(("numba" in sys.modules, len(multiprocessing.active_children()))))
print(*seen[0], len(seen))
"""


def test_a_run_starts_its_progress_after_the_fork_or_before_numba(tmp_path):
    # on_start (the CLI's progress bar, and rich's import) comes when the chunks start. From the native cache that is
    # after the workers have forked, so nothing it imports is paid before them; when numba must load (or compile) the
    # kernels, it comes before that wait, so the bar shows it. Called once either way.
    from hpsweep.sweep.executors import warm_up

    warm_up("float64")  # the native cache holds the kernels
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "s"\n[run]\nduration = 1.0\nwarmup = 0.5\nseeds = 64\n')
    for env, expected in (({}, "False 2 1"), ({"HPSWEEP_NATIVE": "0"}, "False 0 1")):
        out = subprocess.run([sys.executable, "-c", ON_START_PROBE, str(sweep), str(tmp_path / "o")], capture_output=True,
                             text=True, env={**os.environ, **env}, timeout=600)
        assert out.returncode == 0, out.stderr
        assert out.stdout.split()[-3:] == expected.split(), (env, out.stdout)
