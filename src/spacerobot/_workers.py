"""Worker processes that end with their parent: the campaign pool's and the reproduction's.

A ``kill -9`` of the command (or an out-of-memory kill) gives a ``ProcessPoolExecutor`` no chance to stop its
workers: they are re-parented and stay blocked on their call queue forever, holding ~300 MB each and the
parent's stdout/stderr pipes (a script waiting for the command's output then hangs). :func:`exit_with_parent`,
run in each worker as the pool's initializer, ends the worker once its parent is gone.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable

__all__ = ["PARENT_POLL_S", "exit_with_parent"]

#: seconds between a worker's checks that its parent is still alive
PARENT_POLL_S = 0.5


def exit_with_parent(parent: int, poll_s: float = PARENT_POLL_S, cleanup: Callable[[], object] | None = None) -> None:
    """End this process (``os._exit``) once ``parent`` (the pid of the process that made the pool, passed in:
    read here, ``os.getppid()`` may already be 1 when the parent died while a spawned worker was importing) is no
    longer its parent, at once if it already is not, else from a daemon thread polling every ``poll_s`` s.
    ``cleanup`` runs first (e.g. removing files the dead parent would have removed); its errors are ignored."""
    import threading
    import time

    def end() -> None:
        if cleanup is not None:
            with contextlib.suppress(Exception):
                cleanup()
        os._exit(1)

    if os.getppid() != parent:
        end()

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                end()

    threading.Thread(target=watch, name="spacerobot-exit-with-parent", daemon=True).start()
