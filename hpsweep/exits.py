"""The command line's exits and signals: one module for how every command ends (docs/architecture.md, Signals).

- exit 0 on success, 2 on bad input (one message on stderr naming the file, key or value), 1 on a failure while
  running, 128 + N on signal N (130 SIGINT, 143 SIGTERM), always with one line and never a traceback:
  :func:`reported` is the one mapping, around each command's work;
- :class:`Stop` is all the signal state: while nothing of a run is saved, a SIGINT/SIGTERM ends the process at
  once with one line; once something is kept the first signal only records itself, and the command stops at its
  next safe point (:func:`check_interrupted`); a second signal exits at once.

The console helpers (:func:`console`, :func:`fail`, :func:`warn`) are here because every exit prints through them.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

import typer

from .errors import InputError, RunError

if TYPE_CHECKING:
    from rich.console import Console


@functools.cache
def console(stderr: bool = False) -> Console:
    """The rich console of stdout (or stderr), made when first used: rich's import (~0.03 s) then falls after a
    run's workers have forked, beside them, instead of before. Tables are wider than 80 columns: they stay
    unwrapped when the output goes to a file or pipe."""
    from rich.console import Console

    return Console(stderr=stderr, width=None if (sys.stderr if stderr else sys.stdout).isatty() else 160)


def escape(text: str) -> str:
    """``text`` with rich's markup escaped (its brackets print as written)."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def fail(message: str, code: int = 2):
    console(stderr=True).print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def warn(message: str):
    console(stderr=True).print(f"[bold yellow]warning:[/] {escape(message)}", highlight=False, soft_wrap=True)


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived and a safe point acts on it; carries the signal number.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` on the way (ours or a
    library's) can swallow it or report it as a failure.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Stop:
    """What the signal handler knows of the running command.

    While nothing of this run is saved, a SIGINT/SIGTERM ends the process at once, with one line: there is nothing
    to lose (a numba compile, an import, a first chunk in flight). Once the command keeps something (``keeping``),
    the first signal only sets ``signum``, which the command checks at safe points (:func:`check_interrupted`:
    after each chunk, when the work returns) and then stops cleanly. A second signal exits at once.
    """

    signum: int | None = None
    keeping = False
    nothing_saved = "no results were saved"  # the line for an exit at once (a folder and its lock may exist)


STOP = Stop()


def handle_signal(signum, frame):
    if STOP.signum is None and STOP.keeping:
        STOP.signum = signum
        return
    sys.stderr.write(f"interrupted ({signal.Signals(signum).name}): "
                     f"{STOP.nothing_saved if STOP.signum is None else 'stopped at once'}\n")
    sys.stderr.flush()
    os._exit(128 + signum)


def interruptible() -> None:
    """Install :func:`handle_signal` for SIGINT and SIGTERM (see :class:`Stop`)."""
    STOP.signum, STOP.keeping, STOP.nothing_saved = None, False, Stop.nothing_saved
    signal.signal(signal.SIGINT, handle_signal)
    signal.signal(signal.SIGTERM, handle_signal)


def check_interrupted() -> None:
    """A safe point: raise :class:`Interrupted` if a signal is waiting."""
    if STOP.signum is not None:
        raise Interrupted(STOP.signum)


def exit_interrupted(signum: int, message: str):
    """One line on stderr, then leave without running exit handlers (no pool may hold the exit up)."""
    sys.stderr.write(f"interrupted ({signal.Signals(signum).name}): {message}\n")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(128 + signum)


@contextlib.contextmanager
def reported(interrupted: Callable[[], str] = lambda: "no results were saved", os_error: int = 1):
    """The one mapping of a command's failures to exit codes: bad input 2 (its message), a signal 128 + N (one line:
    ``interrupted()`` says what is kept), anything else 1 (a failure while running; ``os_error`` for an OSError,
    2 where the command only reads the user's files)."""
    try:
        yield
        check_interrupted()
    except typer.Exit:  # the command's own exit
        raise
    except Interrupted as e:
        exit_interrupted(e.signum, interrupted())
    except InputError as e:
        fail(str(e))
    except RunError as e:  # a failure while running that says what happened and what to do
        fail(str(e), 1)
    except OSError as e:
        fail(f"{e.filename}: {e.strerror or e}" if e.filename else f"{type(e).__name__}: {e}", os_error)
    except Exception as e:  # a failure while running, not bad input
        fail(f"{type(e).__name__}: {e}", 1)
