"""Console-script entry point: interrupts are handled before the heavy imports start.

``hpsweep`` imports numba and its CLI libraries before any command runs; a Ctrl-C
in that time must not print an import traceback, so this leaf module installs
quiet handlers first and only then imports the CLI.
"""

from __future__ import annotations

import os
import signal
import sys


def _quiet_exit(signum, frame):
    sys.stderr.write(f"interrupted ({signal.Signals(signum).name}) while starting; nothing was written\n")
    sys.stderr.flush()
    os._exit(128 + signum)


def main(argv: list[str] | None = None):
    """Run the CLI. As the console script (``argv`` None) it ends with ``os._exit``: see :func:`_fast_exit`."""
    signal.signal(signal.SIGINT, _quiet_exit)
    signal.signal(signal.SIGTERM, _quiet_exit)
    try:
        from .cli import main as cli_main
    except Exception as e:  # an environment the package cannot start in: one line, exit 2, no traceback
        _cannot_start(e)

    if argv is not None:  # called from Python: a normal SystemExit
        cli_main(argv)
        return
    try:
        cli_main(sys.argv[1:])
    except SystemExit as e:
        _fast_exit(e.code)
    _fast_exit(0)


def _cannot_start(error: Exception) -> None:
    """The package failed while importing, before any command: almost always the environment (an invalid
    ``HPSWEEP_*`` or ``NUMBA_*`` variable, an unwritable cache folder). One line naming it, and exit 2."""
    settings = ", ".join(f"{k}={v}" for k, v in sorted(os.environ.items()) if k.startswith(("HPSWEEP_", "NUMBA_")))
    sys.stderr.write(f"error: hpsweep cannot start: {type(error).__name__}: {error}"
                     f"{f' (environment: {settings})' if settings else ''}\n")
    _fast_exit(2)


def _fast_exit(code) -> None:
    """Exit without the interpreter's teardown.

    Finalising numba, llvmlite, pandas and pyarrow takes a noticeable part of a short command and does
    nothing a finished command needs: its parts are closed and fsynced, its workers joined, its Dask
    cluster closed. Only standard output and error are flushed.
    """
    if code is None:
        code = 0
    elif not isinstance(code, int):
        sys.stderr.write(f"{code}\n")
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing left to say
            pass
    os._exit(code)


if __name__ == "__main__":
    main()
