"""Numba's environment variables that make every import fail, refused in one line before Numba is imported.

``NUMBA_NUM_THREADS=0`` (or a negative number) makes ``import numba``'s threading layer raise a ValueError deep in
its import: every ``spacerobot`` command, ``--version`` included, printed a 20-line traceback and exited 1 (the
status of a run that did not complete). The command says so in one line with exit status 2 instead; imported as
a library, the import raises a ConfigError saying the same. Imported by the package right after
:mod:`._start_guard`, before anything imports Numba.
"""

from __future__ import annotations

import os
import sys

from ._start_guard import running_as_cli
from .errors import ConfigError


def check() -> None:
    """Refuse a ``NUMBA_NUM_THREADS`` that is set but not a whole number >= 1."""
    raw = os.environ.get("NUMBA_NUM_THREADS")
    if raw is None or not raw.strip():
        return
    try:
        ok = int(raw) >= 1
    except ValueError:
        ok = False
    if ok:
        return
    msg = (f"NUMBA_NUM_THREADS = {raw!r}: must be a whole number >= 1 (Numba's threads per process; "
           f"this machine has {os.cpu_count()} cores); unset it or set it to a number of threads")
    if running_as_cli():
        sys.stderr.write(f"spacerobot: error: {msg}\n")
        raise SystemExit(2)
    raise ConfigError(msg)


check()
