"""Every numba option of the project, decided once.

- ``cache=True``: numba writes each compiled kernel to its cache (``__pycache__``
  beside the sources, or ``NUMBA_CACHE_DIR``), so only the first run of a fresh
  install on a CPU pays for the compilation. ``HPSWEEP_NUMBA_CACHE=0`` compiles
  afresh (needed for ``inspect_asm()`` / ``inspect_llvm()``).
- ``error_model="numpy"``: a division by zero gives inf/NaN instead of raising.
  The default ``"python"`` model puts a branch on every division, which blocks
  SIMD vectorisation of the batch loop; the kernels report NaN through a status
  code instead of raising.
- ``fastmath={"contract"}``: only FMA contraction, no reassociation, no
  approximate functions. Every trajectory runs in a lane group of fixed size,
  so each one always goes through the same vectorised code and its result is
  bit-identical whatever its position in a batch (the tests check).
  ``HPSWEEP_FMA=0`` turns contraction off (results then differ in the last bits).
- ``nogil=True``: kernels release the GIL, so threads (e.g. Dask's) can overlap.
- **Vector width.** LLVM's tuning for AVX-512 CPUs (Intel from Skylake-SP on)
  prefers 256-bit vectors even where 512-bit ones exist; the batch kernel is
  then latency-bound on half-width vectors. On a host with AVX-512 the target
  features get ``-prefer-256-bit`` so the lane loop uses zmm registers. The
  results are bit-identical across widths: each lane does the same IEEE
  operations in the same order (``tests/test_vector_width.py``).
  ``HPSWEEP_VECTOR_WIDTH`` overrides: ``auto`` (default), ``512``, ``256``
  (LLVM's own choice on such a host). An explicit ``NUMBA_CPU_FEATURES`` always
  wins. Numba keys its cache on the CPU features, so each width has its own
  cache entry.
- **Interleave.** LLVM's cost model runs the big lane loops one vector at a
  time (interleave count 1): each vector is a long dependent chain (four force
  evaluations per step, each a log, an exp and two square roots), longer than
  the out-of-order window. Compiling with LLVM's ``-force-vector-interleave=2``
  puts two vectors side by side. The option is global in LLVM, so it is set
  only while numba compiles one of this package's functions (the
  :data:`KernelCompiler` pipeline) and restored afterwards: user code jitted in
  the same process keeps LLVM's own choice. Interleaving changes the order in
  which independent lanes are computed, never the operations of a lane, so the
  results are bit-identical (``tests/test_vector_width.py``).
  ``HPSWEEP_INTERLEAVE=N`` overrides (``1``: LLVM's choice); numba's cache does
  not key on it, so compare with ``HPSWEEP_NUMBA_CACHE=0``. The pipeline is a
  subclass of numba's ``Compiler``; if a numba release changes what it relies
  on, the kernels compile without interleave and a warning says so once.
- **Inlining without the redundant copies.** The laws are ``inline="always"``
  (inlined in numba's IR, so that LLVM sees one lane loop to vectorise; as
  separate functions the quarter car's kernel ran 3x slower), and numba's
  inliner deep-copies the callee's IR twice at every call site, block by block
  with a fresh memo, so that each block copies the function's whole scope
  (numba issues 8989 and 9204): 70 % of the quarter car's cold compile on AMD
  Zen 3. While this package's functions compile (:data:`KernelCompiler`),
  ``InlineWorker.inline_ir`` is numba's own with two edits, made on its source
  text (:func:`lean_inline_ir`): the unmutated callee it returns is the one it
  was given (every caller in numba discards it), and the callee's blocks are
  copied with one memo (one scope, as in the function copied). The compiled
  code is the same bit for bit (the golden frames did not move); the first
  quarter-car compile takes 16 s instead of 36 (docs/benchmarks.md). The edits
  are made only on the numba releases they were read against
  (:data:`CHECKED_NUMBA`; pyproject bounds numba to them) and only where the
  source is the one they were made for; elsewhere numba's own method runs
  (slower compile, same results). ``HPSWEEP_LEAN_INLINE=0`` turns them off,
  the path a test compiles one kernel by and compares bit for bit. User code
  jitted in the same process compiles with numba's own.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import textwrap
import warnings

import llvmlite.binding as llvm
import numba
from numba.extending import intrinsic

__all__ = ["CPU_FEATURES", "INTERLEAVE", "KernelCompiler", "VECTOR_WIDTH", "intrinsic", "jit", "options", "record_reader"]

_FASTMATH = {"contract"} if os.environ.get("HPSWEEP_FMA", "1") == "1" else False
_CACHE = os.environ.get("HPSWEEP_NUMBA_CACHE", "1") != "0"


def choose_cpu_features(host_features: str, wanted: str, given: str | None) -> tuple[str, int]:
    """The target features the kernels compile for, and their SIMD width in bits (512, 256 or 128).

    ``host_features``: LLVM's feature string of this CPU; ``wanted``: ``HPSWEEP_VECTOR_WIDTH``;
    ``given``: ``NUMBA_CPU_FEATURES`` if the user set it (then it is used as it is).
    """
    wanted = wanted.strip().lower()
    if wanted not in ("auto", "512", "256"):
        raise ValueError(f"HPSWEEP_VECTOR_WIDTH = {wanted!r}: must be auto, 512 or 256")
    features = given or host_features
    if not given and "+avx512f" in features.split(",") and wanted in ("auto", "512"):
        features += ",-prefer-256-bit"
    flags = features.split(",")
    if "+avx512f" in flags and "-prefer-256-bit" in flags:
        return features, 512
    if "+avx" in flags or "+avx2" in flags:
        return features, 256
    return features, 128


CPU_FEATURES, VECTOR_WIDTH = choose_cpu_features(llvm.get_host_cpu_features().flatten(),
                                                 os.environ.get("HPSWEEP_VECTOR_WIDTH", "auto"),
                                                 os.environ.get("NUMBA_CPU_FEATURES") or None)
"""The target features the kernels are compiled for, and their SIMD width in bits."""
if numba.config.CPU_FEATURES is None:  # read when numba's CPU target first loads (after this module's import)
    numba.config.CPU_FEATURES = CPU_FEATURES


def _interleave_count() -> int:
    wanted = os.environ.get("HPSWEEP_INTERLEAVE", "2").strip()
    if not wanted.isdigit() or not 1 <= int(wanted) <= 8:
        raise ValueError(f"HPSWEEP_INTERLEAVE = {wanted!r}: must be an integer from 1 to 8")
    return int(wanted)


INTERLEAVE = _interleave_count()
"""Vectors of one lane loop that LLVM computes side by side (its ``-force-vector-interleave``)."""
# LLVM vectorises a loop over arrays it cannot prove apart only behind a bounded number of runtime overlap checks
# (its defaults: 8, and 128 for -vectorize-memory-check-threshold). The pitch-plane kernel's controlled lane loop
# reads the road ring buffer at 18 runtime offsets beside the work rows and needs more (256 was not enough); under
# the defaults it ran scalar, 5x slower. LLVM also stops merging the accesses of one array into one checked range
# after 100 of them (-memory-check-merge-threshold): past that, the controlled loop (more work rows than the
# passive one) needed too many checks again and ran scalar (2.1 instead of 9.0 M trajectory-steps/s). The checks
# run once per entry of the lane loop, once per step.
MEMORY_CHECKS = 1000
_compiling = 0  # depth of nested compilations (a kernel compiles the jitted functions it calls)


def _say_once(message: str) -> None:
    warnings.warn(f"hpsweep: {message}; the kernels are compiled without it (same results, slower)",
                  RuntimeWarning, stacklevel=3)


@contextlib.contextmanager
def forced_interleave():
    """LLVM's ``-force-vector-interleave`` at :data:`INTERLEAVE` for the duration (numba compiles under a
    global lock, so no other compilation sees it); LLVM's cost model (0) again once the outermost ends."""
    global _compiling
    if _compiling == 0:
        llvm.set_option("hpsweep", f"-force-vector-interleave={INTERLEAVE}")
        llvm.set_option("hpsweep", f"-runtime-memory-check-threshold={MEMORY_CHECKS}")
        llvm.set_option("hpsweep", f"-vectorize-memory-check-threshold={MEMORY_CHECKS}")
        llvm.set_option("hpsweep", f"-memory-check-merge-threshold={MEMORY_CHECKS}")
    _compiling += 1
    try:
        yield
    finally:
        _compiling -= 1
        if _compiling == 0:
            llvm.set_option("hpsweep", "-force-vector-interleave=0")
            llvm.set_option("hpsweep", "-runtime-memory-check-threshold=8")  # LLVM's defaults again
            llvm.set_option("hpsweep", "-vectorize-memory-check-threshold=128")
            llvm.set_option("hpsweep", "-memory-check-merge-threshold=100")


# numba's InlineWorker.inline_ir (numba/core/inline_closurecall.py, as in numba 0.68): the two edits lean_inline_ir
# makes on its source (the second in two parts), each old text of which must appear exactly once.
_INLINE_EDITS = (
    ("""            kernel_copy.blocks = {}
            for block_label, block in the_ir.blocks.items():
                new_block = copy.deepcopy(the_ir.blocks[block_label])
                kernel_copy.blocks[block_label] = new_block
            return kernel_copy""",
     """            kernel_copy.blocks = copy.deepcopy(the_ir.blocks)  # hpsweep: one memo, one scope
            return kernel_copy"""),
    ("""        callee_ir = copy_ir(callee_ir)
""",
     """        callee_ir_original = callee_ir  # hpsweep: unmutated (the copy below is what gets mutated)
        callee_ir = copy_ir(callee_ir)
"""),
    ("""        # save an unmutated copy of the callee_ir to return
        callee_ir_original = copy_ir(callee_ir)
""", ""),
)


CHECKED_NUMBA = ("0.68.",)  # the numba releases whose inliner the edits were read against (pyproject bounds numba too)


def lean_inline_ir(worker_class=None):
    """numba's ``InlineWorker.inline_ir`` with the edits of :data:`_INLINE_EDITS` (see the module's docstring), or
    None where its source is not the one they were made for or cannot be read, and for numba's own inliner (no
    ``worker_class`` given) in any numba release but those of :data:`CHECKED_NUMBA`: a later release that kept the
    lines but changed what they mean is not patched."""
    try:
        if worker_class is None:
            if not numba.__version__.startswith(CHECKED_NUMBA):
                return None
            from numba.core.inline_closurecall import InlineWorker as worker_class
        module = inspect.getmodule(worker_class)
        source = inspect.getsource(worker_class.inline_ir)  # indented as in the class, as the edits are
    except (ImportError, AttributeError, OSError, TypeError):
        return None
    for old, new in _INLINE_EDITS:
        if source.count(old) != 1:
            return None
        source = source.replace(old, new)
    namespace: dict = {}
    exec(compile(textwrap.dedent(source), inspect.getsourcefile(worker_class) or "<numba>", "exec"), vars(module),
         namespace)
    return namespace["inline_ir"]


_LEAN_INLINE_IR = lean_inline_ir() if os.environ.get("HPSWEEP_LEAN_INLINE", "1") != "0" else None
_inlining = 0  # depth of nested compilations under lean_inlining


@contextlib.contextmanager
def lean_inlining():
    """numba's inliner with :func:`lean_inline_ir` for the duration (numba compiles under a global lock), its own
    again once the outermost ends; nothing where that is None."""
    global _inlining
    if _LEAN_INLINE_IR is None:
        yield
        return
    from numba.core.inline_closurecall import InlineWorker

    if _inlining == 0:
        own = InlineWorker.inline_ir
        InlineWorker.inline_ir = _LEAN_INLINE_IR
    _inlining += 1
    try:
        yield
    finally:
        _inlining -= 1
        if _inlining == 0:
            InlineWorker.inline_ir = own


def _kernel_compiler(compiler=None):
    """numba's standard pipeline under :func:`forced_interleave`, or None (with one warning) where this numba's
    ``compiler`` module (``numba.core.compiler``) has no ``Compiler`` class with the two entry points it overrides."""
    if compiler is None:
        import numba.core.compiler as compiler
    Compiler = getattr(compiler, "Compiler", None)
    if not isinstance(Compiler, type) or not all(callable(getattr(Compiler, m, None))
                                                 for m in ("compile_extra", "compile_ir")):
        _say_once(f"numba {numba.__version__} has no numba.core.compiler.Compiler pipeline to set the interleave in")
        return None

    class KernelCompiler(Compiler):
        """Numba's standard pipeline, run with this package's LLVM options (:func:`forced_interleave`): the LLVM
        module is optimised while the pipeline runs, so the option covers the function and everything inlined."""

        def compile_extra(self, func):
            with forced_interleave(), lean_inlining():
                return super().compile_extra(func)

        def compile_ir(self, func_ir, lifted=(), lifted_from=None):
            with forced_interleave(), lean_inlining():
                return super().compile_ir(func_ir, lifted, lifted_from)

    return KernelCompiler


KernelCompiler = _kernel_compiler()


def options() -> dict:
    """The numba options of every jitted function of the package."""
    pipeline = {} if KernelCompiler is None else {"pipeline_class": KernelCompiler}
    return dict(cache=_CACHE, nogil=True, error_model="numpy", fastmath=_FASTMATH, **pipeline)


def jit(fn=None, **overrides):
    """Decorator for every jitted function of the package (``@jit`` or ``@jit(inline="always")``).

    Where numba finds no folder to cache in (a read-only install with an unwritable home and no
    ``NUMBA_CACHE_DIR``: it raises "cannot cache function" at import), the function is compiled without its cache,
    and one warning says so: every run then compiles the kernels afresh, with the same results."""
    chosen = {**options(), **overrides}

    def decorate(f):
        try:
            return numba.njit(**chosen)(f)
        except RuntimeError as e:
            if not (chosen.get("cache") and "cannot cache" in str(e)):
                raise
            _say_uncached(e)
            return numba.njit(**{**chosen, "cache": False})(f)

    return decorate(fn) if fn is not None else decorate


_UNCACHED: list[str] = []


def _say_uncached(error: Exception) -> None:
    if not _UNCACHED:
        _UNCACHED.append(str(error))
        warnings.warn(f"hpsweep: numba has no folder to cache the kernels in ({error}); they are compiled on every "
                      "run (set NUMBA_CACHE_DIR to a writable folder to keep them)", RuntimeWarning, stacklevel=3)


def record_reader(record, ftype=None):
    """A jitted ``read(prm, base)`` that returns the coefficient record ``record`` (a named tuple of
    :mod:`hpsweep.coefficients`) stored in the flat vector ``prm`` from offset ``base`` on, field by field in the
    record's order, each converted to ``ftype`` where given (``np.float32``: the float32 kernels).

    The reader is generated from the record's fields, so no kernel writes an offset by hand; it is inlined
    into its caller (``inline="always"``) and compiles to the loads a hand-written tuple would, so the kernels'
    code and results do not depend on it. It is not cached on its own: it is only ever compiled inside the
    (cached) kernels that call it, and generated source has no file numba could key a cache on.
    """
    value = (lambda i: f"ftype(prm[base + {i}])") if ftype is not None else (lambda i: f"prm[base + {i}]")
    source = f"def read(prm, base):\n    return record({', '.join(value(i) for i in range(len(record._fields)))})\n"
    namespace = {"record": record, "ftype": ftype}
    exec(compile(source, f"<hpsweep.{record.__name__} reader>", "exec"), namespace)
    return jit(namespace["read"], inline="always", cache=False)
