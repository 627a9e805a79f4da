"""Ctrl-C for a compiled run: stop within one step instead of at t_final.

A compiled driver call holds the main thread in machine code, where Python cannot run its SIGINT handler, so a
KeyboardInterrupt used to wait for the run's end (minutes for a long or stiff run). The driver polls the run's
``info[INFO_STOP]`` at the start of every step (sim/driver.py), and two ways set it:

- **the wakeup fd** (the usual way, no cost per run): Python's C-level signal handler writes the signal's number
  to the fd of :func:`signal.set_wakeup_fd` at once, even while the main thread runs compiled code. A daemon
  thread, started once, reads that fd and sets the flag of the run in progress on SIGINT or SIGTERM; the call
  returns, and the Python handler raises as usual (KeyboardInterrupt). The fd is set only for the duration of
  the call, and only if no other is set;
- **a helper thread** where another wakeup fd is in use (an asyncio event loop owns it): the run executes in a
  thread (the driver releases the GIL) while the main thread waits where the signal can reach it, then sets the
  flag, waits for the run to return and re-raises (~0.15 ms a call, so only for runs that can be long: any
  dopri5 run, rk4 from :data:`THREAD_FROM_STEPS` steps).

Only in the main thread with a Python SIGINT handler (not in campaign or reproduction workers, which ignore
SIGINT; not in simulate_batch's own threads, whose runs the batch stops itself with :func:`request_stop`).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from .driver import INFO_STOP

#: rk4 runs with fewer steps than this (a few tens of ms of compute) run in the calling thread when the helper
#: thread would be needed
THREAD_FROM_STEPS = 20_000
#: the signals whose arrival stops the run in progress (their Python handlers raise: KeyboardInterrupt)
_STOPPING = frozenset({int(signal.SIGINT), int(signal.SIGTERM)})


def python_handles_sigint() -> bool:
    """True in the main thread when SIGINT has a Python handler (which cannot run while compiled code runs)."""
    return threading.get_ident() == threading.main_thread().ident and callable(signal.getsignal(signal.SIGINT))


def worth_a_thread(method: str, n_steps: float) -> bool:
    """True if a run of ``method`` with ``n_steps`` planned steps (rk4; t_final / dt, for dopri5 unused) can last
    long enough to need stopping."""
    return method != "rk4" or n_steps >= THREAD_FROM_STEPS


def request_stop(infos: Iterable[np.ndarray]) -> None:
    """Ask every run whose ``info`` array is given to stop at its next step (any thread may call this)."""
    for info in infos:
        info[INFO_STOP] = 1.0


class RunRaised(Exception):  # noqa: N818 - a carrier, not an error of its own
    """An exception the compiled run itself raised (its law, with Numba's ``raise``), as ``__cause__``: told
    apart from one a signal handler raised in the waiting thread."""


class _Watcher:
    """The wakeup fd's reading end and the daemon thread that stops the run in progress (one per process)."""

    def __init__(self) -> None:
        self.read_fd, self.write_fd = os.pipe()
        os.set_blocking(self.write_fd, False)  # signal.set_wakeup_fd requires it
        self.current: np.ndarray | None = None  # the info array of the run in progress in the main thread
        self.pid = os.getpid()
        threading.Thread(target=self._watch, name="spacerobot-stop-watcher", daemon=True).start()

    def _watch(self) -> None:
        while True:
            try:
                data = os.read(self.read_fd, 64)
            except OSError:
                return
            info = self.current
            if info is not None and _STOPPING.intersection(data):
                info[INFO_STOP] = 1.0


_WATCHER: _Watcher | None = None


def _watcher() -> _Watcher:
    global _WATCHER
    if _WATCHER is None or _WATCHER.pid != os.getpid():  # a forked child has no thread of its parent
        _WATCHER = _Watcher()
    return _WATCHER


def call_stoppable(fn: Callable[..., None], args: Sequence[Any], info: np.ndarray, *, long: bool = True) -> None:
    """``fn(*args)`` (a compiled driver entry writing ``info``), stopped at its next step by Ctrl-C (SIGINT or
    SIGTERM), whose exception then propagates. ``long``: whether the run can last long enough to be worth the
    helper thread, where the wakeup fd is taken. The entry's own exception comes as :class:`RunRaised`."""
    w = _watcher()
    try:
        previous = signal.set_wakeup_fd(w.write_fd)
    except ValueError:  # not the main thread after all
        _call(fn, args)
        return
    if previous not in (-1, w.write_fd):  # another owner (an asyncio loop): give it back, use the thread
        signal.set_wakeup_fd(previous)
        if long:
            _call_in_thread(fn, args, info)
        else:
            _call(fn, args)
        return
    w.current = info
    try:
        _call(fn, args)
    finally:
        w.current = None
        signal.set_wakeup_fd(-1)


def _call(fn: Callable[..., None], args: Sequence[Any]) -> None:
    try:
        fn(*args)
    except Exception as exc:  # the compiled call's own, or a signal handler's that ran as the call returned
        if not _from_a_signal_handler(exc):
            raise RunRaised() from exc
        raise


def _from_a_signal_handler(exc: BaseException) -> bool:
    """True if a frame of ``exc``'s traceback runs one of the process's Python signal handlers (a watchdog on
    SIGALRM that raised as the compiled call returned): its exception is not the run's."""
    codes = set()
    for sig in signal.valid_signals():
        handler = signal.getsignal(sig)
        code = getattr(getattr(handler, "__func__", handler), "__code__", None)
        if code is not None:
            codes.add(code)
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code in codes:
            return True
        tb = tb.tb_next
    return False


def _call_in_thread(fn: Callable[..., None], args: Sequence[Any], info: np.ndarray) -> None:
    """``fn(*args)`` in a helper thread, the caller waiting where a signal reaches it; an exception raised while
    it waits (KeyboardInterrupt) stops the run at its next step, then propagates."""
    failure: list[BaseException] = []
    done = threading.Event()

    def target() -> None:
        try:
            _call(fn, args)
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
