"""The ELF loader of the native cache (hpsweep.core.elf) on a small object made here with llvmlite."""

import ctypes
import ctypes.util
import math
import sys

import pytest

from hpsweep.core import elf

pytestmark = pytest.mark.skipif(not (sys.platform.startswith("linux") and ctypes.sizeof(ctypes.c_void_p) == 8
                                     and __import__("platform").machine() == "x86_64"),
                                reason="the loader maps x86-64 ELF objects on Linux")

# A constant table (relocations into the object's own constants), an external call (the C library's cos), a COMMON
# global that must be zero-initialised and writeable, and a second function called through a relocation.
IR = r"""
@table = internal constant [4 x double] [double 1.5, double 2.5, double 3.5, double 4.5]
@counter = common global i64 0, align 8
declare double @cos(double)

define double @scale(double %x) noinline {
  %r = fmul double %x, 2.0
  ret double %r
}

define double @probe(i64 %i, double %x) {
  %p = getelementptr [4 x double], ptr @table, i64 0, i64 %i
  %t = load double, ptr %p
  %c = call double @cos(double %x)
  %n = load i64, ptr @counter
  %n1 = add i64 %n, 1
  store i64 %n1, ptr @counter
  %nf = sitofp i64 %n1 to double
  %s = fadd double %t, %c
  %r = fmul double %s, %nf
  %d = call double @scale(double %r)
  ret double %d
}
"""


def emit(code_model: str = "large") -> bytes:
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    module = llvm.parse_assembly(IR)
    machine = llvm.Target.from_default_triple().create_target_machine(codemodel=code_model, opt=2)
    return machine.emit_object(module)


def libm(name: str) -> int:
    """The address of a C math library function (KeyError for anything else: an unknown symbol)."""
    if name != "cos":
        raise KeyError(name)
    return ctypes.cast(getattr(ctypes.CDLL(ctypes.util.find_library("m")), name), ctypes.c_void_p).value


def test_a_loaded_object_runs_with_its_constants_calls_and_common_data():
    obj = emit()
    assert elf.undefined_symbols(obj) == ["cos"]
    loaded = elf.load_object(obj, libm)
    probe = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_int64, ctypes.c_double)(loaded.addresses["probe"])
    for calls, (i, x) in enumerate([(2, 0.5), (0, -1.25), (3, 3.0)], start=1):
        # the table entry plus cos(x), times the call count (the COMMON counter starts at 0), times 2 (scale)
        assert probe(i, x) == (1.5 + i + math.cos(x)) * calls * 2.0


def test_an_unknown_external_symbol_is_a_key_error_and_nothing_is_returned():
    def resolve(name):
        raise KeyError(name)

    with pytest.raises(KeyError, match="cos"):
        elf.load_object(emit(), resolve)


def test_what_it_cannot_map_is_refused():
    obj = emit()
    for bad in (b"not an object" + bytes(64), obj[:4] + b"\x01" + obj[5:]):  # garbage; an ELF32 header
        with pytest.raises(elf.ObjectError):
            elf.load_object(bad, libm)
    # An unknown relocation type: rewrite the type of the first relocation of a loaded section to R_X86_64_GOTPCREL.
    sections = elf.sections(obj)
    loaded = {s.index for s in sections if s.flags & elf.SHF_ALLOC and s.type != elf.X86_64_UNWIND}
    rela = next(s for s in sections if s.type == elf.SHT_RELA and s.info in loaded)
    patched = bytearray(obj)
    info_at = rela.offset + 8
    info = int.from_bytes(patched[info_at:info_at + 8], "little")
    patched[info_at:info_at + 8] = ((info >> 32 << 32) | 9).to_bytes(8, "little")
    with pytest.raises(elf.ObjectError, match="relocation type 9"):
        elf.load_object(bytes(patched), libm)
