"""The native cache: the grid kernels (quarter car, pitch-plane vehicle) as machine code, run without numba.

Importing numba and loading its CPU target takes 0.3 s, most of a short run's start-up and
the serial part that keeps 2 workers from a 2x speed-up (issue 13). So after a run has
compiled (or loaded from numba's cache) the kernels a grid run calls, :func:`save` wraps each
in a numba ``cfunc`` of plain pointers and sizes (:data:`ENTRIES`, one bundle per kind of run),
links them into one module and writes its object code, for this CPU, to the native cache. A later process loads
that object with :mod:`hpsweep.core.elf` (:func:`load`, 10 ms; neither numba nor llvmlite is imported) and
calls the kernels through ctypes: the same machine code numba produced from the same LLVM module, so the
results are bit-identical to the jitted path (the golden test runs both).

The cache is keyed on everything that changes the code: the source of every hpsweep module,
the numba and llvmlite versions, the CPU (:func:`hpsweep._numba.cpu_fingerprint`: what the target features
are decided from), and this package's compile options (interleave, FMA). A file that does not match is never used. ``HPSWEEP_NATIVE=0``
(or ``HPSWEEP_NUMBA_CACHE=0``) turns the native cache off; it is Linux/ELF only (elsewhere
numba runs the kernels as before). External symbols of the object (numba's helpers, used only
on error paths, the C library, the Python C API) are resolved explicitly; one that cannot be
found means the cache is not used.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import hashlib
import importlib.util
import json
import os
import struct
import sys
from pathlib import Path

import numpy as np

from .. import _numba
from . import elf

# A bundle (one cache file) per kind of run: the quarter car in "float64" or "float32", or the "pitch_plane" vehicle;
# each holds the entries its runs call. An entry's arguments: arrays ("f64[1]": float64, 1-D; "f64[2]"; "u64[1]";
# "f32[1]") passed as a pointer and their shape, scalars ("i64", "f64", "bool") as they are. The kernel's jitted
# signature is the same list of types.
ENTRIES = {
    "float64": {
        "advance_block": ("f64[1]", "f64[2]", "u64[1]", "i64", "i64", "i64", "f64", "f64[1]", "f64[1]", "bool",
                          "f64[1]", "f64[1]"),
        "fill_normals": ("u64[1]", "i64", "f64[1]"),
        "deterministic_road_series": ("f64[1]", "f64[1]", "f64", "f64", "f64[1]"),
    },
    "pitch_plane": {  # the bounce-and-pitch vehicle (float64 only)
        "advance_pitch_block": ("f64[1]", "f64[1]", "f64[2]", "u64[1]", "i64", "i64", "i64", "f64", "i64", "f64[1]",
                                "f64[1]", "bool", "f64[1]"),
        "fill_normals": ("u64[1]", "i64", "f64[1]"),
        "add_front_road_history": ("f64[1]", "f64[1]", "f64[1]", "f64[1]", "f64", "i64", "i64"),
        "start_strut_forces": ("f64[1]", "f64[1]", "f64[1]"),
    },
}
ENTRIES["float32"] = {**ENTRIES["float64"], "advance_block_f32": (*ENTRIES["float64"]["advance_block"], "f32[1]")}
del ENTRIES["float32"]["advance_block"]

_DTYPES = {"f64": np.float64, "f32": np.float32, "u64": np.uint64}
_SCALARS = {"i64": ctypes.c_int64, "f64": ctypes.c_double, "bool": ctypes.c_bool}
FORMAT = 2


def enabled() -> bool:
    return (os.environ.get("HPSWEEP_NATIVE", "1") != "0" and _numba._CACHE and sys.platform.startswith("linux")
            and sys.byteorder == "little")


def parse_kind(kind: str) -> tuple[str, int]:
    """``"f64[2]"`` -> ``("f64", 2)``; a scalar -> ``(kind, 0)``."""
    if kind.endswith("]"):
        name, ndim = kind[:-1].split("[")
        return name, int(ndim)
    return kind, 0


def c_argtypes(kinds) -> list:
    out = []
    for kind in kinds:
        name, ndim = parse_kind(kind)
        out += [ctypes.c_void_p] + [ctypes.c_int64] * ndim if ndim else [_SCALARS[name]]
    return out


# --- where and under which key ------------------------------------------------------------------------------------
def _package_root() -> Path:
    return Path(__file__).resolve().parents[1]


def _version_file(package: str) -> bytes:
    """A package's ``_version.py``, read (importing numba or llvmlite.binding, or importlib.metadata, costs time)."""
    spec = importlib.util.find_spec(package)
    return Path(spec.origin).with_name("_version.py").read_bytes() if spec and spec.origin else b"none"


@functools.lru_cache(maxsize=1)
def _sources_digest() -> bytes:
    """The digest of every source file of the package (read once per process, whatever the bundles asked for)."""
    h = hashlib.sha256()
    for path in sorted(_package_root().rglob("*.py")):
        h.update(str(path.relative_to(_package_root())).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.digest()


@functools.lru_cache(maxsize=None)
def cache_key(bundle: str) -> str:
    """A digest of everything the machine code depends on (sources, versions, CPU, options)."""
    h = hashlib.sha256(_sources_digest())
    for package in ("numba", "llvmlite"):
        h.update(_version_file(package) + b"\0")
    for part in (bundle, _numba.cpu_fingerprint(), str(_numba.INTERLEAVE), str(_numba._FASTMATH), sys.version,
                 str(FORMAT)):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:24]


def cache_dir() -> Path:
    given = os.environ.get("NUMBA_CACHE_DIR")
    return Path(given) / "hpsweep-native" if given else _package_root() / "core" / "__pycache__"


def cache_path(bundle: str) -> Path:
    return cache_dir() / f"hpsweep-native-{bundle}-{cache_key(bundle)}.bin"


# --- the object file ----------------------------------------------------------------------------------------------
def write_bundle(path: Path, bundle: str, symbols: dict[str, str], obj: bytes) -> None:
    """The object and what it holds (entry -> symbol), written atomically; the loader reads its undefined symbols
    from the object itself."""
    header = json.dumps({"format": FORMAT, "bundle": bundle, "key": path.stem.rsplit("-", 1)[-1],
                         "entries": symbols, "size": len(obj)}).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(struct.pack("<Q", len(header)) + header + obj)
    os.replace(tmp, path)


# --- loading without numba ----------------------------------------------------------------------------------------
def _numba_helpers() -> dict[str, int]:
    """Addresses of numba's C helpers (numba_* and NRT_*), from its two extension modules, loaded by path:
    importing them as ``numba.*`` would import numba itself."""
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.submodule_search_locations:
        return {}
    root = spec.submodule_search_locations[0]
    out = {}
    for prefix, name, pattern in (("numba_", "numba._helperlib", "_helperlib*.so"),
                                  ("NRT_", "numba.core.runtime._nrt_python", os.path.join("core", "runtime", "_nrt_python*.so"))):
        module = sys.modules.get(name)
        if module is None:
            paths = glob.glob(os.path.join(root, pattern))
            if not paths:
                return {}
            file_spec = importlib.util.spec_from_file_location(name, paths[0])
            module = importlib.util.module_from_spec(file_spec)
            file_spec.loader.exec_module(module)
        out.update({prefix + key: address for key, address in module.c_helpers.items()})
    return out


class NativeKernels:
    """The entries of one bundle, callable with numpy arrays (checked: dtype, dimensions, C order)."""

    def __init__(self, loaded: elf.LoadedObject, addresses: dict[str, int], bundle: str):
        self.bundle = bundle
        for name, kinds in ENTRIES[bundle].items():
            function = ctypes.CFUNCTYPE(None, *c_argtypes(kinds))(addresses[name])
            setattr(self, name, _caller(name, kinds, function, loaded))


def _address(value: np.ndarray) -> int:
    """The data pointer of a writeable C-contiguous array (the buffer protocol checks both; 4x faster than
    ``value.ctypes.data``, which counts where a trace calls the kernel once per step)."""
    try:
        return elf.buffer_address(value)
    except ValueError:  # an empty buffer: no element is read or written
        return value.ctypes.data


def _caller(name: str, kinds, function, loaded: elf.LoadedObject):
    """The numpy-checking caller of one entry; it holds ``loaded``, so the machine code stays mapped while any
    caller lives."""
    plan = [(_DTYPES[kind], ndim) if ndim else None for kind, ndim in map(parse_kind, kinds)]

    def call(*args):
        if len(args) != len(plan):
            raise TypeError(f"{name}() takes {len(plan)} arguments ({len(args)} given)")
        flat = []
        for value, array in zip(args, plan):
            if array is None:
                flat.append(value)
                continue
            try:
                if not isinstance(value, np.ndarray) or value.dtype != array[0] or value.ndim != array[1]:
                    raise TypeError
                flat.append(_address(value))  # TypeError or BufferError: read-only or not C-contiguous
            except (TypeError, BufferError):
                raise TypeError(f"{name}(): expected a writeable C-contiguous {np.dtype(array[0]).name}"
                                f"[{array[1]}] array") from None
            flat += value.shape
        function(*flat)

    call.__name__ = name
    call.machine_code = loaded
    return call


_loaded: dict[str, NativeKernels | None] = {}


def load(bundle: str) -> NativeKernels | None:
    """The native kernels of ``bundle`` from the cache, or None (no usable file: numba runs them). Decided once
    per process (each chunk asks), until :func:`save` writes the file."""
    if bundle in _loaded:
        return _loaded[bundle]
    kernels = None
    if enabled() and bundle in ENTRIES:
        try:
            kernels = _load(cache_path(bundle), bundle)
        except (OSError, ValueError, KeyError, struct.error):  # no file, a bad one (elf.ObjectError), a symbol not found
            kernels = None
    _loaded[bundle] = kernels
    return kernels


def _load(path: Path, bundle: str) -> NativeKernels | None:
    data = path.read_bytes()
    (n,) = struct.unpack_from("<Q", data, 0)
    header = json.loads(data[8:8 + n])
    obj = data[8 + n:]
    if (header.get("format") != FORMAT or header.get("bundle") != bundle or header.get("size") != len(obj)
            or header.get("key") != cache_key(bundle) or set(header.get("entries", {})) != set(ENTRIES[bundle])):
        return None
    helpers = _numba_helpers()
    process = ctypes.CDLL(None)

    def resolve(symbol: str) -> int:  # numba's C helpers, else the C library and the Python C API of this process
        address = helpers.get(symbol)
        if address is None:
            try:
                address = ctypes.cast(getattr(process, symbol), ctypes.c_void_p).value
            except AttributeError:
                raise KeyError(symbol) from None
        return address

    loaded = elf.load_object(obj, resolve)
    addresses = {name: loaded.addresses.get(symbol) for name, symbol in header["entries"].items()}
    if not all(addresses.values()):
        return None
    return NativeKernels(loaded, addresses, bundle)


def save(bundle: str) -> Path | None:
    """Compile the native entries of ``bundle`` (numba, from its cache where it can) into the cache; the path,
    or None where the cache is off or its folder cannot be written."""
    if not enabled() or bundle not in ENTRIES:
        return None
    from .native_build import build_object

    path = cache_path(bundle)
    _loaded.pop(bundle, None)  # the next load() looks again
    if path.exists():
        return path
    try:
        symbols, obj = build_object(bundle)
    except Exception:  # noqa: BLE001 - numba internals moved (native_build says which): numba keeps running the kernels
        return None
    try:
        write_bundle(path, bundle, symbols, obj)
    except OSError:  # a read-only install: numba keeps running the kernels
        return None
    for old in path.parent.glob(f"hpsweep-native-{bundle}-*.bin"):  # bundles of earlier sources: never used again
        if old != path:
            with contextlib.suppress(OSError):
                old.unlink()
    return path
