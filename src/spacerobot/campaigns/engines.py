"""Where campaign chunks run: the built-in process pool (spawn), a Dask cluster, or an executor the caller owns.

:func:`engine` returns an :class:`Engine`: the executor, a description, the Numba thread count for each task,
the environment the pool's processes start with and how to close what was made here. Every worker sets its Numba
thread count once (:func:`set_numba_threads`): the pool's ``cores // workers``; elsewhere ``NUMBA_NUM_THREADS``
if set, else 1 (Dask sets ``OMP_NUM_THREADS=1`` but not Numba's count).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from .._workers import exit_with_parent
from ..errors import ConfigError, WorkersLostError

__all__ = ["Engine", "engine", "environ", "failure_hint", "set_numba_threads", "usable_cores"]

_THREADS_SET = False


#: how long a Dask cluster may have no workers while tasks wait [s], and how often that is looked at [s]
NO_WORKERS_S = 30.0
_POLL_S = 2.0


def collecting_warnings(parent: int, fn: Callable[..., Any], *args: Any
                        ) -> tuple[Any, tuple[tuple[type[Warning], str], ...]]:
    """Worker side: ``fn(*args)`` and the warnings it raised, each distinct (category, message) once, instead of
    written to the worker's stderr (a pool worker's would cut through the progress bar; a Dask worker's stderr
    is not the user's terminal at all). The parent passes them to :func:`reissue`.

    In the parent's own process (``parent``: its pid; an executor of threads) nothing is collected: the warnings
    go where the parent's go, and ``warnings.catch_warnings``, which is not thread-safe, is never entered from
    two of its threads at once."""
    if os.getpid() == parent:
        return fn(*args), ()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args)
    return out, tuple(dict.fromkeys((w.category, str(w.message)) for w in caught))


def reissue(said: Iterable[tuple[type[Warning], str]]) -> None:
    """Parent side: issue a worker's warnings (from :func:`collecting_warnings`) in this process, where the
    command line prints each text once."""
    for category, text in said:
        warnings.warn(text, category, stacklevel=2)


def set_numba_threads(k: int | None) -> None:
    """Numba threads of this worker: ``k``, or NUMBA_NUM_THREADS if set, else 1 (once per process)."""
    global _THREADS_SET
    if _THREADS_SET:
        return
    import numba

    want = k if k is not None else (None if "NUMBA_NUM_THREADS" in os.environ else 1)
    if want is not None:
        numba.set_num_threads(max(1, min(int(want), numba.config.NUMBA_NUM_THREADS)))
    _THREADS_SET = True


def worker_init(threads: int, parent: int) -> None:
    """Process-pool initializer: Ctrl-C is the parent's business; set the Numba thread count; exit when the
    parent (pid ``parent``) is gone (:func:`spacerobot._workers.exit_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent)
    set_numba_threads(threads)


# -- executors --------------------------------------------------------------------------------------------------
def failure_hint(exc: BaseException) -> str:
    """A sentence that says what a task's failure usually means (empty if nothing useful is known): a broken
    built-in pool is a worker process that died, and in a script the usual cause is the missing main guard."""
    from concurrent.futures.process import BrokenProcessPool

    if type(exc).__name__ == "KilledWorker":
        return (" A Dask worker died while running it, as many times as the scheduler allows (killed, out of "
                "memory?): see the workers' logs.")
    if isinstance(exc, BrokenProcessPool):
        return (" A worker process died: it was killed (out of memory?), or this runs from a script without the "
                "`if __name__ == \"__main__\":` guard (the pool spawns its workers and each imports the script "
                "again: 'Safe importing of main module' in Python's multiprocessing docs).")
    return ""


def workers_lost(exc: BaseException) -> bool:
    """True for a task failure that says a worker died rather than that the task raised: the built-in pool's
    BrokenProcessPool, Dask's KilledWorker (a worker lost while running it, as often as the scheduler allows)."""
    from concurrent.futures.process import BrokenProcessPool

    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ == "KilledWorker"


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def environ(**values: str) -> Iterator[None]:
    """Set environment variables for processes started inside the block (restored afterwards)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@dataclass
class Engine:
    executor: Executor
    description: str
    numba_threads: int | None
    env: dict[str, str] = field(default_factory=dict)
    close: Callable[[bool], None] | None = None  #: close(aborting) for executors made here
    #: True when ``close(aborting=True)`` itself ends every pending future (the built-in pool: its thread fails them)
    fails_pending: bool = False
    #: the number of workers the executor has now (a Dask cluster), or None where that cannot be lost
    workers_now: Callable[[], int] | None = None

    def completed(self, futures: Iterable[Future]) -> Iterator[Future]:
        """``as_completed(futures)``, except that a Dask cluster left without workers for :data:`NO_WORKERS_S`
        raises :class:`~spacerobot.errors.WorkersLostError` instead of waiting for ever (a worker that cannot
        import spacerobot leaves the cluster at its first task; all of them killed)."""
        pending = set(futures)
        empty_since: float | None = None
        while pending:
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            yield from done
            if done or self.workers_now is None:
                empty_since = None
                continue
            try:
                n = self.workers_now()
            except Exception:  # the scheduler itself is gone: the futures will say so
                n = 1
            now = time.monotonic()
            if n > 0:
                empty_since = None
            elif empty_since is None:
                empty_since = now
            elif now - empty_since >= NO_WORKERS_S:
                raise WorkersLostError(
                    f"{self.description.split(' (')[0]} has had no workers for {NO_WORKERS_S:g} s with "
                    f"{len(pending)} tasks waiting: start workers (dask worker ADDRESS), or read their logs (a worker "
                    "that cannot import spacerobot leaves the cluster at its first task); the finished chunks are "
                    "kept, run the same command again to resume")

    def release(self, futures: Iterable[Future], aborting: bool) -> None:
        """End this run's ``futures`` and close what was made here; ``aborting``: do not wait for running work.

        The built-in pool is not cancelled future by future when aborting: CPython <= 3.11's pool thread then
        fails its pending futures with BrokenProcessPool and, for one the caller has just cancelled, dies with an
        InvalidStateError traceback on stderr (python/cpython#107219, fixed in 3.12). Its ``close`` ends the
        workers and waits for that thread instead, so every future is done when this returns.
        """
        if not (aborting and self.fails_pending):
            for fut in futures:
                fut.cancel()
        if self.close is not None:
            self.close(aborting)


def _process_pool(workers: int | None) -> Engine:
    import multiprocessing as mp

    cores = usable_cores()
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ConfigError(f"--workers: must be >= 1, got {workers!r}")
    n = int(workers) if workers is not None else cores
    threads = max(1, cores // n)
    pool = ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"), initializer=worker_init,
                               initargs=(threads, os.getpid()))

    def close(aborting: bool) -> None:
        if not aborting:
            pool.shutdown(wait=True, cancel_futures=True)
            return
        # do not wait for running chunks: their work is lost anyway, finished shards are kept. The pool's thread
        # sees its workers die, fails every pending future (none is cancelled: see Engine.release) and ends
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            with contextlib.suppress(Exception):
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=False)

    return Engine(pool, f"process pool: {n} workers (spawn) x {threads} Numba thread(s)", threads,
                   {"NUMBA_NUM_THREADS": str(threads)}, close, fails_pending=True)


def scheduler_address(scheduler: str | None) -> str | None:
    """The Dask scheduler to run on: ``scheduler`` if given, else ``$DASK_SCHEDULER_ADDRESS`` if set and not
    blank, else None (the built-in pool); a ConfigError if it is not an address, an empty ``scheduler`` included
    (checked before anything is loaded or started)."""
    if scheduler is not None:  # given: an empty one is a mistake (``--scheduler "$UNSET"``), not "use the pool"
        address: str | None = scheduler.strip()
    else:  # the environment's, if set and not blank
        address = os.environ.get("DASK_SCHEDULER_ADDRESS", "").strip() or None
    if address is not None and re.match(r"^[A-Za-z0-9.\-]+:\d+$", address):
        address = f"tcp://{address}"  # host:port, as Dask itself reads it
    if address is not None and not re.match(r"^(tcp|tls|ws|wss|ucx|inproc)://\S+$", address):
        raise ConfigError(f"--scheduler: {address!r} is not a Dask scheduler address (e.g. tcp://host:8786)")
    return address


def first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _probe_scheduler(address: str, timeout: float) -> str | None:
    """Open one Dask connection to ``address`` (the comm layer's handshake, then close it), within ``timeout``
    seconds whatever answers there; None if a Dask peer answered, else a short reason.

    ``distributed.Client`` on a port where something else listens (an HTTP server, a dashboard) may read the
    reply as a frame length and fail with ``MemoryError: Unable to allocate 3.07 EiB``, or hang far beyond its
    timeout, and leave a half-made client whose ``__del__`` prints a traceback at exit. The probe runs in a
    daemon thread on its own event loop, so neither can reach the caller: a probe that has not finished after
    the timeout (and a second of grace) is abandoned."""
    import asyncio
    import threading

    from distributed.comm import connect

    outcome: dict[str, BaseException | None] = {}

    async def handshake() -> None:
        comm = await connect(address, timeout=timeout)
        await comm.close()

    def probe() -> None:
        try:
            asyncio.run(asyncio.wait_for(handshake(), timeout))
            outcome["error"] = None
        except BaseException as exc:  # MemoryError included: reported, never raised here
            outcome["error"] = exc

    thread = threading.Thread(target=probe, name="spacerobot-dask-probe", daemon=True)
    thread.start()
    thread.join(timeout + 1.0)
    if "error" not in outcome:
        return f"no Dask answer within {timeout:g} s; is a Dask scheduler listening there?"
    exc = outcome["error"]
    if exc is None:
        return None
    if isinstance(exc, asyncio.TimeoutError | TimeoutError):
        return f"no Dask answer within {timeout:g} s; is a Dask scheduler listening there?"
    if isinstance(exc, OSError):
        return first_line(exc)
    return f"what answers there is not a Dask scheduler: {type(exc).__name__}: {first_line(exc)}"


def _dask(address: str, timeout: float) -> Engine:
    from_env = os.environ.get("DASK_SCHEDULER_ADDRESS", "").strip() == address  # the address came from there
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(f"{'DASK_SCHEDULER_ADDRESS' if from_env else '--scheduler'}: running on a Dask cluster "
                          "needs the dask extra: pip install 'spacerobot[dask]'") from None
    who = f"DASK_SCHEDULER_ADDRESS={address}" if from_env else f"--scheduler {address}"
    problem = _probe_scheduler(address, timeout)
    if problem is not None:
        raise ConfigError(f"{who}: cannot reach the Dask scheduler ({problem})")
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as exc:  # whatever the client raises, it is one line here
        raise ConfigError(f"{who}: cannot reach the Dask scheduler ({first_line(exc)})") from None
    n = len(client.scheduler_info().get("workers", {}))

    def close(aborting: bool) -> None:
        client.close()

    def workers_now() -> int:
        return len(client.nthreads())

    return Engine(client.get_executor(pure=False), f"Dask cluster {address} ({n} workers at start)", None,
                   {}, close, workers_now=workers_now)


def engine(executor: Executor | None, workers: int | None, scheduler: str | None, timeout: float) -> Engine:
    if executor is not None:
        if not isinstance(executor, Executor):
            raise ConfigError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
        return Engine(executor, f"{type(executor).__name__} (given)", None)
    address = scheduler_address(scheduler)
    if address is not None:
        return _dask(address, timeout)
    return _process_pool(workers)


