"""Ctrl-C for a compiled run: stop within one step instead of at t_final.

A compiled driver call holds the main thread in machine code, where Python cannot run its SIGINT handler, so a
KeyboardInterrupt used to wait for the run's end (minutes for a long or stiff run). Instead, a long run executes
in a helper thread (the driver releases the GIL) while the main thread waits in an interruptible join; on any
exception there (KeyboardInterrupt) the main thread sets the run's ``info[INFO_STOP]``, which the driver polls at
the start of every step (sim/driver.py), waits for the driver to return, and re-raises.

Only where it matters: in the main thread with a Python SIGINT handler installed (not in campaign or reproduction
workers, which ignore SIGINT; not in simulate_batch's own threads), and only for runs that can be long (any
dopri5 run, whose step count is unknown in advance; rk4 with at least :data:`THREAD_FROM_STEPS` steps): a
hand-off to a thread costs ~0.1-0.15 ms on a 2-core machine, noise next to such a run.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from .driver import INFO_STOP

#: rk4 runs with fewer steps than this (a few tens of ms of compute) run in the calling thread
THREAD_FROM_STEPS = 20_000


def python_handles_sigint() -> bool:
    """True in the main thread when SIGINT has a Python handler (which cannot run while compiled code runs)."""
    return threading.current_thread() is threading.main_thread() and callable(signal.getsignal(signal.SIGINT))


def worth_a_thread(method: str, n_steps: float) -> bool:
    """True if a run of ``method`` with ``n_steps`` planned steps (rk4; t_final / dt, for dopri5 unused) can last
    long enough to need stopping."""
    return method != "rk4" or n_steps >= THREAD_FROM_STEPS


def request_stop(infos: Iterable[np.ndarray]) -> None:
    """Ask every run whose ``info`` array is given to stop at its next step (any thread may call this)."""
    for info in infos:
        info[INFO_STOP] = 1.0


def call_stoppable(fn: Callable[..., None], args: Sequence[Any], info: np.ndarray) -> None:
    """``fn(*args)`` (a compiled driver entry writing ``info``) in a helper thread, the caller waiting; an exception
    in the caller while it waits (Ctrl-C) stops the run at its next step, then propagates. The entry's own
    exception, if any, is raised here."""
    failure: list[BaseException] = []
    done = threading.Event()

    def target() -> None:
        try:
            fn(*args)
        except BaseException as exc:  # handed to the waiting thread
            failure.append(exc)
        finally:
            done.set()

    threading.Thread(target=target, name="spacerobot-run", daemon=True).start()
    # an Event, not Thread.join: on Python 3.11 a join interrupted by Ctrl-C marks the thread as stopped while it
    # runs (bpo-45274's handling), and the next join returns at once
    try:
        done.wait()
    except BaseException:
        request_stop([info])
        done.wait()  # within one step; a second Ctrl-C leaves it to stop by itself (the flag is set)
        raise
    if failure:
        raise failure[0]
