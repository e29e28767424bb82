"""Ctrl-C or SIGTERM while the ``legopt`` command is still importing: one line and the usual exit
status (130, 143), not a traceback from inside an import.  Installed only when the process is the
command (``legopt …`` or ``python -m legopt``), never for a program that imports legopt;
``legopt.cli.main`` replaces it with its own handler once it runs.

The command also runs OpenBLAS on one thread unless the user set ``OPENBLAS_NUM_THREADS``: legopt's
matrices are at most tens of rows, where BLAS threads only cost their start-up and spin on the
other cores (about 30 ms of numpy's import and 150 ms of a second core per invocation, measured)."""
from __future__ import annotations

import os
import signal
import sys


def _early(signum, frame) -> None:
    name = signal.Signals(signum).name
    sys.stderr.write(f"legopt: interrupted by {name}; nothing was exported\n")
    sys.stderr.flush()
    os._exit(128 + signum)


_COMMAND: list[bool] = []


def is_command() -> bool:
    """Whether this process is the ``legopt`` command (decided when legopt was first imported)."""
    return bool(_COMMAND and _COMMAND[0])


def install_if_command() -> None:
    argv0 = sys.argv[0] if sys.argv else ""
    _COMMAND[:] = [argv0 == "-m" or os.path.basename(argv0) == "legopt"]
    if _COMMAND[0]:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _early)
