"""The command line's rich consoles: a reader that closes stdout early (``spacerobot list | head -3``) ends the
command quietly with status 141 (128 + SIGPIPE, what a shell reports for a command a closed pipe stopped), not
rich's silent status 1, which the command line documents as "a run that did not complete"."""

from __future__ import annotations

import os
import sys
from typing import Any

from rich.console import Console

EXIT_BROKEN_PIPE = 141  #: 128 + SIGPIPE


def quiet_broken_pipe() -> None:
    """Point stdout at /dev/null (Python's own flush at exit would fail again) and exit 141."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real stdout (captured): nothing to redirect
        pass
    raise SystemExit(EXIT_BROKEN_PIPE)


class _Console(Console):
    def on_broken_pipe(self) -> None:
        self.quiet = True
        quiet_broken_pipe()


def console(**kwargs: Any) -> Console:
    """A rich Console (``kwargs`` as rich's) that ends the command with status 141 when stdout's reader is gone."""
    return _Console(**kwargs)
