"""Ctrl-C while the ``spacerobot`` command is still starting: one line and exit 130, not a traceback.

The command line turns an interruption into one line (cli.main), but its handler exists only once the package
and its dependencies are imported, which takes one to two seconds (Numba, SciPy, Matplotlib). A Ctrl-C in that
window printed the import machinery's traceback and exited -2. :func:`install`, run when this module is
imported (the first thing the package imports), sets a handler for that window when this process is the command
(the ``spacerobot`` script or ``python -m spacerobot``); cli.main replaces it with its own. Imported as a
library, nothing changes.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any

__all__ = ["install", "running_as_cli", "uninstall", "worker_of_the_command"]

_LINE = b"spacerobot: error: interrupted while starting; nothing was run or written\n"


def _argv_is_the_command() -> bool:
    if sys.argv and os.path.basename(sys.argv[0]) in ("spacerobot", "spacerobot.exe"):
        return True
    orig = list(getattr(sys, "orig_argv", ()))
    return "-m" in orig and orig[orig.index("-m") + 1:orig.index("-m") + 2] in (["spacerobot"], ["spacerobot.cli"])


#: set by the command for the processes it starts: its pid (a spawned worker imports the package before
#: multiprocessing tells it that it has a parent, with the command's sys.argv)
COMMAND_PID = "SPACEROBOT_COMMAND_PID"


def worker_of_the_command() -> bool:
    """True in a process the ``spacerobot`` command started (a pool's worker, the compile helper)."""
    return os.environ.get(COMMAND_PID) == str(os.getppid())


def running_as_cli() -> bool:
    """True if this process is the ``spacerobot`` command (its script, ``python -m spacerobot`` or
    ``python -m spacerobot.cli``), not one of its pool's workers (which inherit its ``sys.argv``)."""
    import multiprocessing

    return multiprocessing.parent_process() is None and not worker_of_the_command() and _argv_is_the_command()


def _interrupted(signum: int, frame: Any) -> None:
    os.write(2, _LINE)
    os._exit(130)  # nothing has started that needs cleaning up


def uninstall() -> None:
    """Give SIGINT back to Python's default handler if the start-up handler is still set (cli.main calls this
    before it sets its own, so that its restore at the end does not bring the start-up message back)."""
    if signal.getsignal(signal.SIGINT) is _interrupted:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def install() -> None:
    """Set the start-up handler if this process is the command and SIGINT still has Python's default handler; in
    a worker the command spawned, ignore SIGINT from the start (the command handles Ctrl-C and stops its workers;
    a worker's initializer ignores it too, but only after the package is imported, and a Ctrl-C in those 1-2 s
    printed the worker's traceback above the command's one line)."""
    if worker_of_the_command():
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    elif running_as_cli():
        os.environ[COMMAND_PID] = str(os.getpid())  # inherited by the processes it starts
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _interrupted)


install()
