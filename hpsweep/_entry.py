"""Console-script entry point: interrupts are handled before the heavy imports start.

``hpsweep`` imports numba, pandas and pyarrow (about a second); a Ctrl-C in that
time must not print an import traceback, so this leaf module installs quiet
handlers first and only then imports the CLI.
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
    signal.signal(signal.SIGINT, _quiet_exit)
    signal.signal(signal.SIGTERM, _quiet_exit)
    from .cli import main as cli_main

    cli_main(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    main()
