"""The command line's progress bars (reproduce, campaign, tune): a rich bar on stderr that leaves nothing behind
when the command fails or the bar never showed a task.

A rich ``Progress`` that is not transient prints its final state when it stops; where stderr is not a terminal
(a pipe, a log file, a test) a bar without tasks prints an empty line. A command that failed before its first
task (a folder it refuses to replace, an unreachable scheduler) therefore wrote an empty line before its one-line
error (``Progress.stop`` also adds one of its own there). :func:`progress_bar` makes the bar transient when the
block raises or has added no task, and stops it without that line; an interruption that should keep the bar stops
it first (:func:`stop`), as the campaign and tuning commands do.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["progress_bar", "stop"]


@contextmanager
def progress_bar(*columns: Any) -> Iterator[Any]:
    """A started ``rich.progress.Progress`` with these columns on stderr, stopped at the end of the block.

    To keep the bar's last state above an interruption's line, call :func:`stop` before raising."""
    from rich.console import Console
    from rich.progress import Progress

    bar = Progress(*columns, console=Console(stderr=True), transient=False)
    bar.start()
    try:
        yield bar
    except BaseException:
        bar.live.transient = True  # an error is its one line on stderr, without the bar above it
        raise
    finally:
        if not bar.tasks:
            bar.live.transient = True  # nothing was shown: nothing to leave
        stop(bar)


def stop(bar: Any) -> None:
    """Stop ``bar``, leaving its last state (unless it is transient) and nothing else.

    Where stderr is not a terminal, ``Progress.stop`` ends the last state's line with a newline, which is an
    empty line when nothing is left; a transient bar is stopped without it."""
    if bar.live.transient:
        bar.live.stop()
    else:
        bar.stop()
