"""Exceptions meant for the user: a leaf module, so every layer can raise them without importing upward."""

from __future__ import annotations

import math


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
