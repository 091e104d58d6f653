"""hpsweep._numba: results do not depend on the SIMD width or the interleave count; its choices and fallback."""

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


@pytest.mark.slow
def test_results_are_bit_identical_across_interleave_counts():
    side_by_side, one_at_a_time = run_with("auto", "2"), run_with("auto", "1")
    assert (side_by_side[1], one_at_a_time[1]) == (2, 1)
    # Interleaving reorders independent lanes, never the operations within one: the same bits.
    assert side_by_side[2] == one_at_a_time[2]


def test_without_numbas_compiler_class_the_kernels_compile_without_interleave_and_say_so_once(monkeypatch):
    # A numba release that moves numba.core.compiler.Compiler must not break hpsweep: one warning, no pipeline
    # option, and a function jitted with the remaining options compiles and runs.
    import types
    import warnings

    import numba

    from hpsweep import _numba

    for moved in (types.SimpleNamespace(), types.SimpleNamespace(Compiler=type("Compiler", (), {}))):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert _numba._kernel_compiler(moved) is None
        assert len(caught) == 1 and "compiled without it" in str(caught[0].message)
    monkeypatch.setattr(_numba, "KernelCompiler", None)
    options = _numba.options()
    assert "pipeline_class" not in options
    twice = numba.njit(**{**options, "cache": False})(lambda x: 2.0 * x)
    assert twice(1.5) == 3.0
    assert _numba._kernel_compiler() is not None  # this numba has it


def test_the_vector_width_choice():
    from hpsweep._numba import choose_cpu_features

    avx512 = "+avx,+avx2,+fma,+avx512f,+avx512dq"
    assert choose_cpu_features(avx512, "auto", None) == (avx512 + ",-prefer-256-bit", 512)
    assert choose_cpu_features(avx512, "256", None) == (avx512, 256)
    assert choose_cpu_features("+avx,+avx2,+fma,-avx512f", "auto", None)[1] == 256
    assert choose_cpu_features("+sse2,-avx", "auto", None)[1] == 128
    assert choose_cpu_features(avx512, "auto", "+avx2") == ("+avx2", 256)  # NUMBA_CPU_FEATURES wins
    with pytest.raises(ValueError, match="HPSWEEP_VECTOR_WIDTH"):
        choose_cpu_features(avx512, "1024", None)


def test_without_a_folder_to_cache_in_the_kernels_compile_uncached_and_say_so_once(monkeypatch):
    # A read-only install with an unwritable home: numba raises "cannot cache function" when a cached function is
    # decorated, which on 0fe447d was a traceback at import, even for --help. Now: compiled without the cache, one
    # warning.
    import warnings

    import numba

    from hpsweep import _numba

    real = numba.njit

    def no_cache_folder(*args, **kwargs):
        if kwargs.get("cache"):
            def fail(fn):
                raise RuntimeError(f"cannot cache function {fn.__name__!r}: no locator available for file 'x.py'")
            return fail
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", no_cache_folder)
    monkeypatch.setattr(_numba, "_UNCACHED", [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")

        @_numba.jit
        def twice(x):
            return 2.0 * x

        @_numba.jit(inline="always")
        def thrice(x):
            return 3.0 * x

    assert twice(2.0) == 4.0 and thrice(1.0) == 3.0
    said = [w for w in caught if "no folder to cache" in str(w.message)]
    assert len(said) == 1 and "NUMBA_CACHE_DIR" in str(said[0].message)


@pytest.mark.parametrize("variable, value, words", [("HPSWEEP_VECTOR_WIDTH", "300", ["auto, 512 or 256"]),
                                                     ("HPSWEEP_INTERLEAVE", "x", ["1 to 8"]),
                                                     ("NUMBA_NUM_THREADS", "0", ["threads", "NUMBA_NUM_THREADS=0"])])
def test_an_invalid_environment_variable_is_one_line_and_exit_2(variable, value, words):
    # On 0fe447d each was an import traceback, even for --help.
    env = {**os.environ, variable: value}
    out = subprocess.run([sys.executable, "-m", "hpsweep", "--help"], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and out.stderr.count("\n") == 1
    assert all(w in out.stderr for w in words) and variable in out.stderr


def test_the_lean_inliner_is_numbas_own_with_its_two_edits_and_only_while_the_package_compiles():
    # numba's inliner deep-copies each callee's IR twice, block by block (numba issues 8989, 9204): 70 % of the
    # quarter car's cold compile. hpsweep._numba swaps in numba's own inline_ir with two edits, made on its source,
    # only while one of its functions compiles; where the source is another one, nothing is swapped.
    import numba
    from numba.core.inline_closurecall import InlineWorker

    from hpsweep import _numba

    own = InlineWorker.inline_ir
    lean = _numba.lean_inline_ir()
    if numba.__version__.startswith("0.68."):  # the release the edits were made for
        assert lean is not None and lean.__code__.co_filename == own.__code__.co_filename
    if lean is not None:
        with _numba.lean_inlining():
            with _numba.lean_inlining():  # nested compilations
                assert InlineWorker.inline_ir is _numba._LEAN_INLINE_IR
            assert InlineWorker.inline_ir is _numba._LEAN_INLINE_IR
        assert InlineWorker.inline_ir is own  # user code compiles with numba's own

    class Changed:  # another numba's inline_ir: no edit applies, nothing is swapped
        def inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs=None):
            return copy_everything(callee_ir)  # noqa: F821

    assert _numba.lean_inline_ir(Changed) is None

    @numba.njit(inline="always")
    def inner(x):
        return x * 2.0 if x > 0.0 else -x

    @_numba.jit(cache=False)
    def outer(x):
        return inner(x) + inner(x + 1.0)  # two inline sites of one callee: its variables renamed apart

    assert outer(1.5) == 3.0 + 5.0 and outer(-3.0) == 3.0 + 2.0


@pytest.mark.slow
def test_the_fallback_without_the_lean_inliner_compiles_and_gives_the_same_bits(tmp_path):
    # HPSWEEP_LEAN_INLINE=0 (and any numba release but CHECKED_NUMBA's) compiles with numba's own inliner: the quarter
    # car's trace kernel compiled that way, in a process of its own with no cache, integrates a nonlinear trajectory to
    # the same bits as this process's kernels (compiled with the lean inliner, or loaded from their cache).
    import numpy as np

    from hpsweep import Model, Road
    from hpsweep.core import kernel
    from hpsweep.engine import pack_point

    dt, n = 1e-3, 2000
    t = np.arange(n + 1) * dt
    road = lambda tt: 0.05 * np.sin(2 * np.pi * 1.9 * tt) + 0.02 * np.sin(2 * np.pi * 7.3 * tt)
    prm = pack_point(Model(charge_pressure=3e6), Road(), dt)
    out = np.empty((n + 1, kernel.N_TRACE))
    assert kernel.trace(np.zeros(4), road(t), road(t[:-1] + dt / 2), prm, dt, out) == kernel.OK
    np.save(tmp_path / "here.npy", out)
    script = f"""
import numpy as np
from hpsweep import Model, Road, _numba
from hpsweep.core import kernel
from hpsweep.engine import pack_point
assert _numba._LEAN_INLINE_IR is None  # numba's own inliner
dt, n = {dt!r}, {n}
t = np.arange(n + 1) * dt
road = lambda tt: 0.05 * np.sin(2 * np.pi * 1.9 * tt) + 0.02 * np.sin(2 * np.pi * 7.3 * tt)
prm = pack_point(Model(charge_pressure=3e6), Road(), dt)
out = np.empty((n + 1, kernel.N_TRACE))
assert kernel.trace(np.zeros(4), road(t), road(t[:-1] + dt / 2), prm, dt, out) == kernel.OK
np.save({str(tmp_path / "there.npy")!r}, out)
"""
    env = {**os.environ, "HPSWEEP_LEAN_INLINE": "0", "HPSWEEP_NUMBA_CACHE": "0"}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert np.array_equal(np.load(tmp_path / "here.npy"), np.load(tmp_path / "there.npy"), equal_nan=True)
