"""A process-pool initializer for tests: makes a folder unimportable in the worker, like a Dask worker on a host
that lacks the user's module (tests/test_user_controllers.py)."""

from __future__ import annotations

import sys


def forget(folder: str) -> None:
    """Remove ``folder`` from this process's module search path."""
    while folder in sys.path:
        sys.path.remove(folder)
