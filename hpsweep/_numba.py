"""Every numba option of the project, decided once.

- ``cache=True``: compiled kernels are written next to the sources (or to
  ``NUMBA_CACHE_DIR``), so only the first run of a fresh install pays for the
  compilation.
- ``error_model="numpy"``: a division by zero gives inf/NaN instead of raising.
  The default ``"python"`` model puts a branch on every division, which blocks
  SIMD vectorisation of the batch loop; the kernels report NaN through a status
  code instead of raising.
- ``fastmath={"contract"}``: only FMA contraction (+35 % on the kernel), no
  reassociation, no approximate functions. Every trajectory runs in a 16-lane
  group, so each one always goes through the same vectorised code and its
  result is bit-identical whatever its position in a batch (the tests check).
  ``HPSWEEP_FMA=0`` turns contraction off (results then differ in the last bits).
- ``nogil=True``: kernels release the GIL, so threads (e.g. Dask's) can overlap.
- **Vector width.** LLVM's tuning for AVX-512 CPUs (Intel from Skylake-SP on)
  prefers 256-bit vectors even where 512-bit ones exist; the batch kernel is
  then latency-bound on half-width vectors. On a host with AVX-512 the target
  features get ``-prefer-256-bit`` so the lane loop uses zmm registers (+40-50 %
  on an Intel Xeon, measured). The results are bit-identical across widths:
  each lane does the same IEEE operations in the same order (and FMA either
  way); ``tests/test_vector_width.py`` checks it. ``HPSWEEP_VECTOR_WIDTH``
  overrides: ``auto`` (default), ``512``, ``256`` (LLVM's own choice on such a
  host). An explicit ``NUMBA_CPU_FEATURES`` always wins. Numba keys its cache
  on the CPU features, so each width has its own cache entry.
- **Interleave.** LLVM's cost model runs the big lane loops one vector at a
  time (interleave count 1): a 16-lane group is two zmm iterations, each a
  ~730-instruction dependent chain (four force evaluations per step, each a
  log, an exp and two square roots), longer than the out-of-order window, so
  the two chains barely overlap. Compiling with LLVM's
  ``-force-vector-interleave=2`` puts both vectors of a group side by side,
  instruction by instruction (+20 % on the quarter car, +8-13 % with comfort
  filters and on the vehicle, Intel Xeon, measured in one process each); 4
  spills registers and is slower. The option is global in LLVM, so it is set
  only while numba compiles one of this package's functions (the
  :class:`KernelCompiler` pipeline) and restored afterwards: user code jitted in
  the same process keeps LLVM's own choice. Interleaving changes the order in
  which independent lanes are computed, never the operations of a lane, so the
  results are bit-identical (``tests/test_vector_width.py``).
  ``HPSWEEP_INTERLEAVE=N`` overrides (``1``: LLVM's choice); numba's cache does
  not key on it, so compare with ``HPSWEEP_NUMBA_CACHE=0``.
- **numba is imported when first needed.** ``jit`` and ``intrinsic`` return
  :class:`Lazy` stand-ins, so importing hpsweep (and ``hpsweep grid`` running
  kernels from the native cache, :mod:`hpsweep.core.native`) never imports
  numba (0.3 s with its CPU target). The first call of any stand-in imports
  numba, makes every stand-in's real dispatcher (the same options, so numba's
  cache entries are the same) and swaps the real objects into every module's
  globals, tuples there and closure cells, which is where numba looks for the
  functions a kernel calls; a stand-in numba meets elsewhere is typed as its
  dispatcher. Once numba is loaded, ``jit`` returns real dispatchers directly.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading

# HPSWEEP_NUMBA_CACHE=0 compiles afresh (needed for inspect_asm()/inspect_llvm()); it also bypasses the native cache.
_FASTMATH = {"contract"} if os.environ.get("HPSWEEP_FMA", "1") == "1" else False
_CACHE = os.environ.get("HPSWEEP_NUMBA_CACHE", "1") != "0"


def _host_features() -> str:
    import llvmlite.binding as llvm

    return llvm.get_host_cpu_features().flatten()


@functools.lru_cache(maxsize=1)
def _choose_cpu_features() -> tuple[str, int]:
    """The target features the kernels compile for, and the SIMD width in bits (decided once, on first use)."""
    wanted = os.environ.get("HPSWEEP_VECTOR_WIDTH", "auto").strip().lower()
    if wanted not in ("auto", "512", "256"):
        raise ValueError(f"HPSWEEP_VECTOR_WIDTH = {wanted!r}: must be auto, 512 or 256")
    features = os.environ.get("NUMBA_CPU_FEATURES") or None  # given: the user decides
    if features is None:
        features = _host_features()
        if "+avx512f" in features.split(",") and wanted in ("auto", "512"):
            features = features + ",-prefer-256-bit"
    flags = features.split(",")
    if "+avx512f" in flags and "-prefer-256-bit" in flags:
        return features, 512
    if "+avx" in flags or "+avx2" in flags:
        return features, 256
    return features, 128


def __getattr__(name: str):
    """``CPU_FEATURES`` (the target features the kernels are compiled for) and ``VECTOR_WIDTH`` (their SIMD width
    in bits: 512, 256 or 128), decided on first use: reading the host's features imports llvmlite.binding (40 ms),
    which a run from the native cache does not need."""
    if name in ("CPU_FEATURES", "VECTOR_WIDTH"):
        return _choose_cpu_features()[0 if name == "CPU_FEATURES" else 1]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def cpu_fingerprint() -> str:
    """What :data:`CPU_FEATURES` and numba's code generation are decided from, without llvmlite: the environment
    (``HPSWEEP_VECTOR_WIDTH`` and every ``NUMBA_*`` setting but the cache folder: ``NUMBA_CPU_NAME``,
    ``NUMBA_CPU_FEATURES``, ``NUMBA_OPT``, ...) and the processor's identity and flags (``/proc/cpuinfo``; elsewhere
    LLVM's view, through llvmlite). Equal fingerprints mean the same features, so the native cache can key on it."""
    settings = sorted((k, v) for k, v in os.environ.items()
                      if (k.startswith("NUMBA_") and k != "NUMBA_CACHE_DIR") or k == "HPSWEEP_VECTOR_WIDTH")
    env = "|".join(f"{k}={v}" for k, v in settings)
    try:
        with open("/proc/cpuinfo") as f:
            first = f.read().split("\n\n", 1)[0]
    except OSError:
        first = ""
    keep = ("vendor_id", "cpu family", "model", "model name", "flags")
    lines = [line for line in first.splitlines() if line.split(":", 1)[0].strip() in keep]
    if len(lines) < len(keep):  # not Linux's format: ask LLVM
        import llvmlite.binding as llvm

        lines = [llvm.get_host_cpu_name(), _host_features()]
    return env + "\n" + "\n".join(lines)


def _interleave_count() -> int:
    wanted = os.environ.get("HPSWEEP_INTERLEAVE", "2").strip()
    if not wanted.isdigit() or not 1 <= int(wanted) <= 8:
        raise ValueError(f"HPSWEEP_INTERLEAVE = {wanted!r}: must be an integer from 1 to 8")
    return int(wanted)


INTERLEAVE = _interleave_count()
"""Vectors of one lane loop that LLVM computes side by side (its ``-force-vector-interleave``)."""
_compiling = 0  # depth of nested compilations (a kernel compiles the jitted functions it calls)


def _set_interleave(count: int) -> None:
    import llvmlite.binding as llvm

    llvm.set_option("hpsweep", f"-force-vector-interleave={count}")  # 0: LLVM's cost model decides


@contextlib.contextmanager
def forced_interleave():
    """LLVM's ``-force-vector-interleave`` at :data:`INTERLEAVE` for the duration (numba compiles under a
    global lock, so no other compilation sees it); LLVM's cost model (0) again once the outermost ends."""
    global _compiling
    if _compiling == 0:
        _set_interleave(INTERLEAVE)
    _compiling += 1
    try:
        yield
    finally:
        _compiling -= 1
        if _compiling == 0:
            _set_interleave(0)


# --- numba, loaded on first use ----------------------------------------------------------------------------------
HIDE_BLAS = False  # set by the command-line entry point: numba's BLAS probe is skipped (load_target_without_blas)
_numba = None
_LOADING = threading.RLock()
KernelCompiler = None  # numba's standard pipeline under forced_interleave (made when numba is loaded)


def _configure_numba():
    """Import numba and set it up for this package: the CPU features (before its CPU target first loads),
    the kernel pipeline."""
    global KernelCompiler
    import numba

    if KernelCompiler is not None:
        return numba
    from numba.core.compiler import Compiler

    if numba.config.CPU_FEATURES is None:  # read lazily when the CPU target is first used
        numba.config.CPU_FEATURES = __getattr__("CPU_FEATURES")

    class _KernelCompiler(Compiler):
        """Numba's standard pipeline, run with this package's LLVM options (:func:`forced_interleave`): the LLVM
        module is optimised while the pipeline runs, so the option covers the function and everything inlined."""

        def compile_extra(self, func):
            with forced_interleave():
                return super().compile_extra(func)

        def compile_ir(self, func_ir, lifted=(), lifted_from=None):
            with forced_interleave():
                return super().compile_ir(func_ir, lifted, lifted_from)

    _KernelCompiler.__name__ = _KernelCompiler.__qualname__ = "KernelCompiler"
    KernelCompiler = _KernelCompiler
    return numba


def load_numba():
    """numba, configured (:func:`_configure_numba`), with every stand-in of the package made real (once; threads
    that ask at the same time, e.g. Dask's, wait for the first)."""
    global _numba
    if _numba is not None:
        return _numba
    with _LOADING:
        if _numba is not None:
            return _numba
        numba = _configure_numba()
        if _numba is not None:  # importing numba ran _NumbaImportHook, which got here first (same thread: re-entrant)
            return _numba
        if HIDE_BLAS:
            load_target_without_blas()
        _register_lazy_typeof(numba)
        _materialize(numba)
        _numba = numba  # last: another thread seeing it set finds every stand-in real
    return _numba


class _NumbaImportHook:
    """Makes the stand-ins real as soon as anyone finishes importing numba: user code jitted after that sees
    numba's dispatchers, never a stand-in (numba inlines ``inline="always"`` callees by looking at them)."""

    def find_spec(self, name, path, target=None):
        if name != "numba":
            return None
        sys.meta_path.remove(self)
        import importlib.util

        spec = importlib.util.find_spec("numba")
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            load_numba()

        spec.loader.exec_module = exec_module
        return spec


def options() -> dict:
    """The numba options of every jitted function of the package (imports and configures numba)."""
    _configure_numba()
    return dict(cache=_CACHE, nogil=True, error_model="numpy", fastmath=_FASTMATH, pipeline_class=KernelCompiler)


class Lazy:
    """A jitted function (or intrinsic) of the package before numba is loaded; the real one once it is."""

    def __init__(self, make, wrapped):
        self._make, self._real, self.__wrapped__ = make, None, wrapped
        self.__name__ = getattr(wrapped, "__name__", "lazy")
        self.__qualname__ = getattr(wrapped, "__qualname__", self.__name__)
        self.__doc__, self.__module__ = getattr(wrapped, "__doc__", None), getattr(wrapped, "__module__", None)

    @property
    def real(self):
        if self._real is None:
            numba = load_numba()
            with _LOADING:
                if self._real is None:  # made while numba was loading: after the sweep of _materialize
                    self._real = self._make(numba)
        return self._real

    def __call__(self, *args, **kwargs):
        return self.real(*args, **kwargs)

    def __getattr__(self, name):  # py_func, signatures, inspect_asm, ...: the real dispatcher's
        if name.startswith("__") or name in ("_make", "_real"):
            raise AttributeError(name)
        return getattr(self.real, name)

    def __repr__(self) -> str:
        return f"<hpsweep lazy {self.__qualname__}{' (loaded)' if self._real is not None else ''}>"


_LAZY: list[Lazy] = []


def jit(fn=None, **overrides):
    """Decorator for every jitted function of the package (``@jit`` or ``@jit(inline="always")``)."""

    def decorate(f):
        if _numba is not None:
            return _numba.njit(**{**options(), **overrides})(f)
        lazy = Lazy(lambda numba: numba.njit(**{**options(), **overrides})(f), f)
        _LAZY.append(lazy)
        return lazy

    return decorate(fn) if fn is not None else decorate


def intrinsic(typer):
    """``numba.extending.intrinsic``, made when numba is loaded (the typer imports ``numba.core.types`` itself)."""
    if _numba is not None:
        from numba.extending import intrinsic as make

        return make(typer)
    lazy = Lazy(lambda numba: __import__("numba.extending", fromlist=["intrinsic"]).intrinsic(typer), typer)
    _LAZY.append(lazy)
    return lazy


def _swap(value):
    if isinstance(value, Lazy):
        return value._real
    if type(value) is tuple and any(isinstance(v, Lazy) for v in value):
        return tuple(_swap(v) for v in value)
    return value


def _materialize(numba) -> None:
    """Make every stand-in's real object, then put the real ones where numba will look for them."""
    for lazy in _LAZY:
        if lazy._real is None:
            lazy._real = lazy._make(numba)
    for module in list(sys.modules.values()):
        namespace = getattr(module, "__dict__", None)
        if not isinstance(namespace, dict):
            continue
        for name, value in list(namespace.items()):
            if isinstance(value, (Lazy, tuple)):
                swapped = _swap(value)
                if swapped is not value:
                    namespace[name] = swapped
    for lazy in _LAZY:
        for cell in getattr(lazy.__wrapped__, "__closure__", None) or ():
            try:
                value = cell.cell_contents
            except ValueError:  # an empty cell
                continue
            swapped = _swap(value)
            if swapped is not value:
                cell.cell_contents = swapped


def _register_lazy_typeof(numba) -> None:
    from numba.core.typing.typeof import typeof_impl

    @typeof_impl.register(Lazy)
    def _typeof_lazy(value, c):  # a stand-in held somewhere _materialize does not look: typed as the real one
        return numba.typeof(value.real)


def load_target_without_blas() -> None:
    """Load numba's CPU target now, telling it that there is no BLAS: for the command-line process only.

    On its first compilation or cache load numba imports its array-math registry, which probes
    for BLAS by importing ``scipy.linalg`` (0.10-0.17 s here, a quarter of the time to the first
    kernel step). No kernel of this package uses BLAS (no ``np.dot``, ``@`` or ``np.linalg`` in
    jitted code), so the ``hpsweep`` command hides ``scipy.linalg`` during that one import and
    restores it at once: scipy itself stays importable, only numba's jitted linear algebra is
    unavailable in this process (and its forked workers). Library users, whose own jitted code may
    need BLAS, never go through here.
    """
    _configure_numba()
    from numba.core.registry import cpu_target

    hide = "scipy.linalg" not in sys.modules
    if hide:
        sys.modules["scipy.linalg"] = None  # import fails with ImportError: numba's probe says "no BLAS"
    try:
        cpu_target.target_context.refresh()
    finally:
        if hide:
            del sys.modules["scipy.linalg"]


if "numba" in sys.modules:  # imported before hpsweep: nothing to save, and user code may already be compiling
    load_numba()
else:
    sys.meta_path.insert(0, _NumbaImportHook())
