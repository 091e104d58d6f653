"""A minimal loader of relocatable ELF64 x86-64 objects: the native cache's machine code, without LLVM.

:mod:`hpsweep.core.native` writes the object that numba's own target machine emits for the
kernels; loading it with llvmlite's MCJIT needs ``llvmlite.binding`` (libLLVM, 40 ms to
import: a fifth of a grid run's start). The object is simple: numba compiles with the large
code model, so its code and constants refer to each other and to the outside (numba's C
helpers, the C library, the Python C API; used on error paths only) through 64-bit absolute
relocations; its only data are zero-initialised COMMON pointers (numba's environments). This
module maps the allocated sections into fresh memory, gives the COMMON symbols zeroed space,
applies the relocations and makes the code executable: the bytes LLVM emitted, at the addresses
they were relocated for. Anything else (a writeable or TLS section, a relocation type not
listed in :data:`RELOCATIONS`, a 32-bit one out of range, an external symbol ``resolve`` does
not know) raises :class:`ObjectError`, and the caller falls back to numba. The unwind tables
(``.eh_frame``) are not loaded: nothing unwinds through the kernels (they neither raise nor
call back into Python).
"""

from __future__ import annotations

import ctypes
import mmap
import struct
from collections.abc import Callable
from dataclasses import dataclass

SHT_RELA, SHT_NOBITS, SHT_SYMTAB = 4, 8, 2
SHF_WRITE, SHF_ALLOC, SHF_TLS = 0x1, 0x2, 0x400
SHN_UNDEF, SHN_ABS, SHN_COMMON = 0, 0xFFF1, 0xFFF2
X86_64_UNWIND = 0x70000001  # .eh_frame: not loaded
# x86-64 relocation types: (name, the field's struct format, PC-relative). S + A (- P) must fit the field.
RELOCATIONS = {1: ("R_X86_64_64", "<Q", False), 2: ("R_X86_64_PC32", "<i", True), 4: ("R_X86_64_PLT32", "<i", True),
               24: ("R_X86_64_PC64", "<q", True)}
_PAGE = mmap.PAGESIZE


class ObjectError(ValueError):
    """The object is not one this loader can map (the caller runs the kernels with numba instead)."""


@dataclass(frozen=True)
class Section:
    index: int
    type: int
    flags: int
    offset: int
    size: int
    link: int
    info: int
    align: int
    entsize: int


@dataclass(frozen=True)
class Symbol:
    name: str
    value: int
    size: int
    section: int  # the section index, or SHN_UNDEF / SHN_ABS / SHN_COMMON


def sections(elf: bytes) -> list[Section]:
    """The section headers of an ELF64 little-endian relocatable x86-64 object."""
    if elf[:4] != b"\x7fELF" or elf[4] != 2 or elf[5] != 1:
        raise ObjectError("not an ELF64 little-endian object")
    e_type, e_machine = struct.unpack_from("<HH", elf, 0x10)
    if e_type != 1 or e_machine != 62:
        raise ObjectError("not a relocatable x86-64 object")
    shoff, = struct.unpack_from("<Q", elf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", elf, 0x3A)
    out = []
    for i in range(shnum):
        _, sh_type, flags, _, offset, size, link, info, align, entsize = struct.unpack_from(
            "<IIQQQQIIQQ", elf, shoff + i * shentsize)
        out.append(Section(i, sh_type, flags, offset, size, link, info, align, entsize))
    return out


def symbols(elf: bytes, table: list[Section] | None = None) -> list[Symbol]:
    """The symbol table, in order (relocations refer to symbols by index)."""
    table = sections(elf) if table is None else table
    symtab = next((s for s in table if s.type == SHT_SYMTAB), None)
    if symtab is None:
        return []
    strtab = table[symtab.link]
    out = []
    for k in range(symtab.size // symtab.entsize):
        st_name, _, _, st_shndx, st_value, st_size = struct.unpack_from("<IBBHQQ", elf, symtab.offset + k * symtab.entsize)
        start = strtab.offset + st_name
        out.append(Symbol(elf[start:elf.index(b"\0", start)].decode() if st_name else "", st_value, st_size, st_shndx))
    return out


def undefined_symbols(elf: bytes) -> list[str]:
    """Names of the undefined symbols of an ELF64 little-endian relocatable object (``nm -u``)."""
    return sorted({s.name for s in symbols(elf) if s.section == SHN_UNDEF and s.name})


class LoadedObject:
    """An object mapped into this process: :attr:`addresses` of its defined global symbols. The memory stays mapped
    as long as this object lives."""

    def __init__(self, code: mmap.mmap, data: mmap.mmap | None, addresses: dict[str, int]):
        self._maps = (code, data)  # keeps the memory mapped
        self.addresses = addresses


def _aligned(offset: int, align: int) -> int:
    align = max(align, 1)
    return -(-offset // align) * align


def buffer_address(buffer) -> int:
    """The address of a writeable, C-contiguous, non-empty buffer (an mmap, a numpy array): the buffer protocol
    checks the first two (TypeError), ValueError for an empty one."""
    return ctypes.addressof(ctypes.c_char.from_buffer(buffer))


def load_object(elf: bytes, resolve: Callable[[str], int]) -> LoadedObject:
    """Map ``elf``'s allocated sections, relocate them (external symbols through ``resolve(name) -> address``,
    which raises KeyError for an unknown one) and make them executable."""
    table = sections(elf)
    symbol_list = symbols(elf, table)
    loaded = [s for s in table if s.flags & SHF_ALLOC and s.type != X86_64_UNWIND]
    for s in loaded:
        if s.flags & (SHF_WRITE | SHF_TLS) or s.type == SHT_NOBITS:
            raise ObjectError(f"section {s.index} is writeable or thread-local: not supported")
    # One region for code and constants (made read + execute), one for the COMMON symbols (read + write).
    place, size = {}, 0
    for s in loaded:
        size = _aligned(size, s.align)
        place[s.index] = size
        size += s.size
    commons, data_size = {}, 0
    for k, sym in enumerate(symbol_list):
        if sym.section == SHN_COMMON:  # st_value is the alignment
            data_size = _aligned(data_size, sym.value)
            commons[k] = data_size
            data_size += sym.size
    code = mmap.mmap(-1, _aligned(max(size, 1), _PAGE), flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS,
                     prot=mmap.PROT_READ | mmap.PROT_WRITE)
    data = (mmap.mmap(-1, _aligned(data_size, _PAGE), flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS,
                      prot=mmap.PROT_READ | mmap.PROT_WRITE) if data_size else None)  # zero-filled
    base = buffer_address(code)
    data_base = buffer_address(data) if data is not None else 0
    for s in loaded:
        code[place[s.index]:place[s.index] + s.size] = elf[s.offset:s.offset + s.size]

    def address(k: int) -> int:
        sym = symbol_list[k]
        if sym.section == SHN_UNDEF:
            return resolve(sym.name)
        if sym.section == SHN_COMMON:
            return data_base + commons[k]
        if sym.section == SHN_ABS:
            return sym.value
        if sym.section not in place:
            raise ObjectError(f"symbol {sym.name!r} lives in section {sym.section}, which is not loaded")
        return base + place[sym.section] + sym.value

    for rela in table:
        if rela.type != SHT_RELA or rela.info not in place:  # e.g. .rela.eh_frame: its section is not loaded
            continue
        for k in range(rela.size // rela.entsize):
            r_offset, r_info, r_addend = struct.unpack_from("<QQq", elf, rela.offset + k * rela.entsize)
            kind = RELOCATIONS.get(r_info & 0xFFFFFFFF)
            if kind is None:
                raise ObjectError(f"relocation type {r_info & 0xFFFFFFFF} not supported")
            name, field, pc_relative = kind
            where = place[rela.info] + r_offset
            value = address(r_info >> 32) + r_addend - ((base + where) if pc_relative else 0)
            try:
                struct.pack_into(field, code, where, value)
            except struct.error:
                raise ObjectError(f"{name} out of range") from None
    addresses = {sym.name: address(k) for k, sym in enumerate(symbol_list)
                 if sym.name and sym.section not in (SHN_UNDEF, SHN_COMMON, SHN_ABS) and sym.section in place}
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mprotect.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
    if libc.mprotect(base, len(code), mmap.PROT_READ | mmap.PROT_EXEC) != 0:  # e.g. a kernel that forbids it
        raise ObjectError(f"mprotect failed (errno {ctypes.get_errno()})")
    return LoadedObject(code, data, addresses)
