"""Exceptions meant for the user: a leaf module, so every layer can raise them without importing upward."""

from __future__ import annotations

import math
import os


def is_number(value) -> bool:
    """A finite real number; bools are not numbers here (``True`` is no mass). The one such check of the package."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class InputError(ValueError):
    """Bad input from the user (a sweep file, a profile, a command-line value): the command exits 2 with its message.
    Every error of that kind in the package derives from it."""


class RunError(RuntimeError):
    """A failure while running (exit 1), with a complete message: the file, what happened, what to do."""


class ParameterError(InputError):
    """A parameter value that the model cannot accept; names the parameter, its value and what is allowed."""

    def __init__(self, key: str, value, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key} = {value!r}: {allowed}")


class ParameterWarning(UserWarning):
    """A parameter the model accepts but that is probably not what was meant (a bare number far outside its key's
    physical range, a controller key on a passive strut): the Python API's form of the remarks ``hpsweep`` prints for
    a sweep file (the CLI, which prints its own, ignores these)."""


def memory_limit() -> int:
    """The most memory one array of a command may take [bytes]: a quarter of this machine's (4 GiB where the
    machine does not say). One rule for every command's road tables, ring buffers, histories and samples."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 4
    except (ValueError, OSError, AttributeError):
        return 4 * 2**30


def _size(n_bytes: float) -> str:
    if not math.isfinite(n_bytes):
        return "an unbounded amount"
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} B"


def check_memory(key: str, value, n_bytes: float, what: str) -> None:
    """Raise :class:`ParameterError` naming ``key = value`` when ``what`` would need ``n_bytes`` [B] of memory, more
    than :func:`memory_limit`: checked before the allocation (on 0fe447d ``hpsweep road --length 1e8`` grew to 24 GB and
    was killed by the kernel's OOM killer; others ended in MemoryError naming no key)."""
    limit = memory_limit()
    if not n_bytes <= limit:  # NaN and inf too
        raise ParameterError(key, value, f"needs {_size(n_bytes)} of memory for {what}, more than the {_size(limit)} "
                                         "(a quarter of this machine's memory) one array may take")
