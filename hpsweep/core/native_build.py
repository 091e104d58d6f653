"""Builds the native cache's object (:mod:`hpsweep.core.native`): imports numba.

Each entry becomes a numba ``cfunc`` taking pointers and sizes; its body rebuilds the arrays
with ``carray`` and calls the jitted kernel, whose compiled module is linked in. The cfunc
modules are linked into one LLVM module (the kernels they share, merged) and emitted as an
object with numba's own target machine: the code numba would run itself.

This uses three numba internals (``CFunc._library``, a library's ``_final_module``, its
codegen's ``_tm``); :func:`hpsweep.core.native.save` treats any failure here as "no native
cache" (numba keeps running the kernels), and ``tests/test_native.py`` fails if the cache is
not written.
"""

from __future__ import annotations

from .. import _numba
from . import kernel, noise, pitch_kernel
from .native import ENTRIES, parse_kind

_KERNELS = {"advance_block": kernel, "advance_block_f32": kernel, "fill_normals": noise,
            "deterministic_road_series": kernel, "advance_pitch_block": pitch_kernel,
            "add_front_road_history": pitch_kernel, "start_strut_forces": pitch_kernel}


def _cfunc(name: str, kinds):
    """A numba cfunc of pointers, sizes and scalars (``kinds``) whose body calls the jitted ``name`` on ``carray``
    views: generated source, since a cfunc needs a Python function of fixed arity."""
    _numba.load_numba()
    from numba import carray, cfunc, types

    scalar = {"i64": types.int64, "f64": types.float64, "bool": types.boolean}
    element = {"f64": types.float64, "f32": types.float32, "u64": types.uint64}
    params, call, c_types = [], [], []
    for i, kind in enumerate(kinds):
        base, ndim = parse_kind(kind)
        if ndim:
            shape = [f"n{i}_{d}" for d in range(ndim)]
            params += [f"p{i}", *shape]
            call.append(f"carray(p{i}, ({', '.join(shape)},))")
            c_types += [types.CPointer(element[base])] + [types.int64] * ndim
        else:
            params.append(f"a{i}")
            call.append(f"a{i}")
            c_types.append(scalar[base])
    source = f"def entry_{name}({', '.join(params)}):\n    target({', '.join(call)})\n"
    namespace = {"carray": carray, "target": getattr(_KERNELS[name], name)}  # the real dispatcher: numba is loaded
    exec(compile(source, f"<hpsweep native entry {name}>", "exec"), namespace)
    options = {k: v for k, v in _numba.options().items() if k != "cache"}
    return cfunc(types.void(*c_types), **options)(namespace[f"entry_{name}"])


def build_object(bundle: str) -> tuple[dict[str, str], bytes]:
    """``(entry -> symbol, object code)`` of every entry of ``bundle``."""
    functions = {name: _cfunc(name, kinds) for name, kinds in ENTRIES[bundle].items()}
    libraries = [f._library for f in functions.values()]
    module = libraries[0]._final_module.clone()
    for library in libraries[1:]:
        module.link_in(library._final_module.clone())
    obj = libraries[0]._codegen._tm.emit_object(module)
    return {name: f.native_name for name, f in functions.items()}, obj
