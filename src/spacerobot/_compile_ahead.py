"""Compile what a run needs on two cores at once: a helper process shares a cold cache's compile work.

A first run on an empty Numba cache spends nearly all its time compiling a handful of independent *units*: the
driver's entry, its stage and record helpers, the controller's law and the reference kernel, each compiled for a
fixed signature (first-class function arguments: none needs another compiled first). Numba compiles one function
at a time in a process (one compiler lock, and mostly Python), so :func:`compile_ahead` starts one helper
process that compiles some units into the shared on-disk cache while this process compiles the others; this
process then loads the helper's units from the cache as any warm run does. The code is the same either way: a
cached function is the compiled function.

The work is shared dynamically. Both processes walk the units in the same order and take the next one not taken
by creating its claim file (``O_CREAT | O_EXCL``): first the units only this process may compile, then the rest
largest first (a static estimate from the bytecode size, :func:`estimated_seconds`). The helper starts about a
second later (it imports the package), so this process takes the largest unit and the helper the next, as in
list scheduling.

**Only the package's own functions go to the helper** (:data:`FARMED_PACKAGES`, :func:`_farmable`). Numba
freezes the module globals a function reads when it compiles it, and the helper imports the module afresh: a
user's law reading a global that the user's script has set would be compiled there with the file's value and
then loaded here (a probe measured exactly that), and the user's module's top-level code would run twice. A
user's law is compiled here, first.

Nothing depends on the helper: a unit it failed to compile, one it claimed when it crashed or stalled, is
compiled here by the ordinary path afterwards (which also reports a law that does not compile, in one line). A
unit that does not compile, in either process, ends the sharing at once, so that an error is reported about as
soon as without the helper. This process waits for the helper's unfinished units at most :data:`HELPER_WAIT_S`
plus four times their estimate. The helper is started only when it can help and is safe to start: two or more
usable cores (the CPU affinity and a cgroup quota), ``sys.executable`` a Python interpreter (not the host
application of an embedded one), at least two units missing from the cache, one of them the package's, and at
least :data:`MIN_SECONDS` of estimated work. A warm cache starts nothing (it costs one index read per unit, once
per process and combination). ``SPACEROBOT_COMPILE_AHEAD=0`` turns the helper off. The helper ends with this
process (:func:`spacerobot._workers.exit_with_parent`), removing the claim folder if this process was killed
outright, and it is stopped once it has ended every unit it took, or when this process is interrupted. Its
output goes to a log in the claim folder, never to the terminal.

Measured on this 2-core machine (docs/derivation.md section 14, ``make bench``): the first ``simulate()`` of a
built-in controller on an empty cache, import included, took 0.55-0.82 of the time it takes without the helper.
"""

from __future__ import annotations

import contextlib
import dis
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from numba.core.dispatcher import Dispatcher

__all__ = ["MIN_SECONDS", "CompileReport", "compile_ahead", "estimated_seconds", "last_report"]

#: the environment variable that turns the helper process off ("0")
ENV = "SPACEROBOT_COMPILE_AHEAD"
#: the packages whose compiled functions the helper may compile (:func:`_farmable`)
FARMED_PACKAGES: tuple[str, ...] = ("spacerobot",)
#: the least estimated compile work [s] worth a helper (its start-up costs about a second of a core)
MIN_SECONDS = 2.5
#: how long [s] this process waits for the helper after finishing its own units, beyond 4 times the estimated
#: compile time of the units the helper has not ended, before it stops the helper and compiles them itself
HELPER_WAIT_S = 20.0
#: the longest this process ever waits for the helper [s]
HELPER_TIMEOUT_S = 300.0

_SECONDS_PER_BYTE = 8e-4  # fitted on the driver's units and the built-in laws (2-core machine, 2026-12-21)
_SECONDS_BASE = 0.15

_CHILD_CODE = ("import pickle, sys; job = pickle.load(open(sys.argv[1], 'rb')); sys.path[:] = job['path']; "
               "from spacerobot._compile_ahead import _helper_main; _helper_main(sys.argv[1], job)")


@dataclass(frozen=True)
class CompileReport:
    """What one :func:`compile_ahead` call did: the units (``module.qualname``) found missing, those the helper
    process compiled, whether it was started, the wall time [s] (0 when nothing was missing) and why no helper
    was started (``notes``)."""

    missing: tuple[str, ...] = ()
    by_helper: tuple[str, ...] = ()
    helper_started: bool = False
    wall_s: float = 0.0
    notes: tuple[str, ...] = ()


_LAST: list[CompileReport] = [CompileReport()]
_DONE: set[tuple[Any, ...]] = set()  # (id(fn), sig) pairs known compiled or cached in this process


def last_report() -> CompileReport:
    """The report of the last :func:`compile_ahead` call in this process (a first run of a combination makes one;
    a later run of the same combination in the process none)."""
    return _LAST[0]


def _name(fn: Dispatcher) -> str:
    return f"{fn.py_func.__module__}.{fn.py_func.__qualname__}"


def estimated_seconds(fn: Dispatcher) -> float:
    """A static estimate of ``fn``'s compile time [s] on this machine kind: bytecode size of ``fn`` and of every
    compiled function it names, transitively (Numba's front end costs roughly per statement). Used only to order
    and gate the work, never for a result."""
    seen: set[int] = set()
    size = 0
    todo = [fn]
    while todo:
        f = todo.pop()
        if id(f) in seen:
            continue
        seen.add(id(f))
        code = f.py_func.__code__
        size += len(code.co_code)
        glb = f.py_func.__globals__
        for ins in dis.get_instructions(code):
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME") and isinstance(glb.get(ins.argval), Dispatcher):
                todo.append(glb[ins.argval])
    return _SECONDS_BASE + _SECONDS_PER_BYTE * size


def _cached(fn: Dispatcher, sig: Any) -> bool | None:
    """Whether ``fn`` is compiled for ``sig`` in this process or in Numba's cache: True, False, or None when
    that cannot be told (no on-disk cache for it, or a Numba whose cache is laid out otherwise)."""
    if sig.args in fn.overloads:
        return True
    try:
        cache = fn._cache
        index = cache._cache_file
        key = cache._index_key(sig, fn.targetctx.codegen())
        return key in index._load_index()
    except Exception:  # NullCache (cache=False), or another Numba layout: leave it to the ordinary path
        return None


def _farmable(fn: Dispatcher) -> bool:
    """Whether the helper may compile ``fn``: a module-level function of one of :data:`FARMED_PACKAGES`.

    A user's module stays here. Numba freezes the module globals a function reads when it compiles it, and the
    helper imports the module afresh: a global the user's script has set (``mymodule.GAIN = 0.5``) would be
    compiled, and then loaded here, with its value in the file. Importing a user's module again would also run
    its top-level code a second time (side effects, slow imports)."""
    py = fn.py_func
    module = py.__module__ or ""
    return (any(module == p or module.startswith(p + ".") for p in FARMED_PACKAGES)
            and "<locals>" not in py.__qualname__)


def _is_python(executable: str) -> bool:
    """Whether ``executable`` names a Python interpreter (python, python3.11, python.exe, pypy3, ...)."""
    name = (executable or "").replace("\\", "/").rsplit("/", 1)[-1].lower()
    return name.startswith(("python", "pypy"))


def _usable_cores() -> float:
    """The cores this process may use: its CPU affinity, and a cgroup CPU quota (a container's ``--cpus``), which
    the affinity does not show."""
    try:
        cores: float = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    quota = _cgroup_cpu_quota()
    return min(cores, quota) if quota is not None else cores


def _cgroup_cpu_quota(root: str = "/sys/fs/cgroup") -> float | None:
    """The CPU quota in cores of cgroup v2 (``cpu.max``: "QUOTA PERIOD" or "max PERIOD") or v1
    (``cpu/cpu.cfs_quota_us`` / ``cpu.cfs_period_us``, -1 for none); None without a quota or a readable file."""
    try:
        with open(os.path.join(root, "cpu.max")) as f:
            quota, period = f.read().split()[:2]
        return None if quota == "max" else float(quota) / float(period)
    except (OSError, ValueError):
        pass
    try:
        with open(os.path.join(root, "cpu", "cpu.cfs_quota_us")) as f:
            q = float(f.read())
        with open(os.path.join(root, "cpu", "cpu.cfs_period_us")) as f:
            per = float(f.read())
        return None if q <= 0 or per <= 0 else q / per
    except (OSError, ValueError):
        return None


def compile_ahead(units: Iterable[tuple[Dispatcher, Any]]) -> CompileReport:
    """Make sure every ``(dispatcher, signature)`` in ``units`` is compiled in this process, sharing a cold
    cache's work with one helper process (module docstring). Compile errors are not raised here: the caller's
    ordinary compile of that unit raises them. Returns what it did (also :func:`last_report`)."""
    todo = []
    seen: set[tuple[int, Any]] = set()
    for fn, sig in units:
        if not isinstance(fn, Dispatcher) or (id(fn), sig) in _DONE or not getattr(fn, "_can_compile", True):
            continue
        if (id(fn), sig) in seen:  # the same unit named by several runs
            continue
        seen.add((id(fn), sig))
        state = _cached(fn, sig)
        if state:
            _DONE.add((id(fn), sig))
        elif state is False:
            todo.append((fn, sig))
    if not todo:
        _LAST[0] = CompileReport()
        return _LAST[0]
    t0 = time.perf_counter()
    # units only this process may compile first (False sorts first), then the rest largest first
    ranked = sorted((_farmable(fn), -estimated_seconds(fn), k) for k, (fn, _) in enumerate(todo))
    todo = [todo[k] for _, _, k in ranked]
    seconds = [-minus for _, minus, _ in ranked]
    farm = [i for i, (farmable, _, _) in enumerate(ranked) if farmable]
    names = tuple(_name(fn) for fn, _ in todo)
    why = _no_helper_reason(len(todo), farm, sum(seconds))
    if why:
        report = CompileReport(missing=names, notes=(why,))
    else:
        try:
            report = _with_helper(todo, farm, names, seconds)
        except OSError as exc:  # no temporary folder or no process to start: the ordinary path compiles it all
            report = CompileReport(missing=names, notes=(f"no helper process: {exc}",))
    _LAST[0] = report = replace(report, wall_s=time.perf_counter() - t0)
    return report


def _no_helper_reason(n_missing: int, farm: Sequence[int], seconds: float) -> str:
    if os.environ.get(ENV, "1").strip() == "0":
        return f"{ENV}=0"
    if n_missing < 2:
        return "one missing unit"
    if _usable_cores() < 2:
        return "fewer than two usable cores"
    if not _is_python(sys.executable):  # an embedded interpreter: sys.executable may be the host application
        return f"sys.executable ({sys.executable or 'empty'}) is not a Python interpreter"
    if not farm:
        return "no missing unit of the package (a user's own functions are compiled here)"
    if seconds < MIN_SECONDS:
        return "too little work"
    return ""


def _claim(folder: str, i: int) -> bool:
    try:
        os.close(os.open(_marker(folder, i, "claim"), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    except FileExistsError:
        return False
    return True


_FOLDER_PREFIX = "spacerobot-compile-"


def _sweep_stale_folders() -> None:
    """Remove claim folders whose parent (the pid in the name) and helper both died without removing them."""
    with contextlib.suppress(OSError):
        for entry in os.scandir(tempfile.gettempdir()):
            head, _, rest = entry.name.partition(_FOLDER_PREFIX)
            pid = rest.split("-", 1)[0]
            if head or not pid.isdigit() or int(pid) == os.getpid() or not entry.is_dir(follow_symlinks=False):
                continue
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                shutil.rmtree(entry.path, ignore_errors=True)
            except OSError:  # alive (another user's), or cannot tell: leave it
                pass


def _marker(folder: str, i: int, kind: str) -> str:
    """The path of unit ``i``'s marker: "claim" (taken), "done" or "failed" (ended by the helper)."""
    return os.path.join(folder, f"{i}.{kind}")


def _ended(folder: str, i: int) -> bool:
    return os.path.exists(_marker(folder, i, "done")) or os.path.exists(_marker(folder, i, "failed"))


def _with_helper(todo: list[tuple[Dispatcher, Any]], farm: list[int], names: tuple[str, ...],
                 seconds: list[float]) -> CompileReport:
    _sweep_stale_folders()
    folder = tempfile.mkdtemp(prefix=f"{_FOLDER_PREFIX}{os.getpid()}-")
    proc = None
    try:
        job = {"path": list(sys.path), "parent": os.getpid(),
               "units": [(i, todo[i][0].py_func.__module__, todo[i][0].py_func.__qualname__,
                          todo[i][0].py_func.__code__.co_filename, todo[i][1]) for i in farm]}
        job_file = os.path.join(folder, "job.pickle")
        with open(job_file, "wb") as f:
            pickle.dump(job, f)
        env = {**os.environ, ENV: "0"}
        with open(os.path.join(folder, "helper.log"), "wb") as log:
            proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE, job_file], env=env, stdin=subprocess.DEVNULL,
                                    stdout=log, stderr=log)
        mine = []
        failed = ""
        for i, (fn, sig) in enumerate(todo):
            failed = failed or _failed_in_helper(folder, farm, names)
            if failed:  # a unit does not compile: the caller's own compile says why, now, not after the others
                break
            if _claim(folder, i):
                mine.append(i)
                try:
                    fn.compile(sig)
                except Exception:  # the ordinary path compiles it again and says why
                    failed = names[i]
        if not failed:
            theirs = [i for i in range(len(todo)) if i not in mine]
            _wait_for(proc, folder, theirs, HELPER_WAIT_S + 4.0 * sum(seconds[i] for i in theirs))
            failed = _failed_in_helper(folder, farm, names)
        by_helper = tuple(names[i] for i in farm if os.path.exists(_marker(folder, i, "done")))
        for fn, sig in todo:
            if (id(fn), sig) not in _DONE and sig.args in fn.overloads:
                _DONE.add((id(fn), sig))
        notes = (f"{failed} did not compile: the rest was left to the ordinary path",) if failed else ()
        return CompileReport(missing=names, by_helper=by_helper, helper_started=True, notes=notes)
    finally:
        if proc is not None and proc.poll() is None:  # done with it (or interrupted while waiting)
            proc.kill()
            with contextlib.suppress(Exception):
                proc.wait(timeout=10)
        shutil.rmtree(folder, ignore_errors=True)


def _failed_in_helper(folder: str, farm: Sequence[int], names: Sequence[str]) -> str:
    """The name of a unit the helper could not compile ("" if none so far)."""
    return next((names[i] for i in farm if os.path.exists(_marker(folder, i, "failed"))), "")


def _wait_for(proc: subprocess.Popen[bytes], folder: str, theirs: Sequence[int], limit_s: float) -> None:
    """Wait until the helper has ended every unit it claimed (its ``.done`` or ``.failed`` marker, written after
    Numba's cache save), or has exited, or ``limit_s`` has passed (a stalled helper: the caller stops it and the
    ordinary path compiles what it did not end). Not for its exit: a process that has loaded Numba takes about
    half a second to end, and every unit is claimed by now, so it has nothing left to do."""
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < min(limit_s, HELPER_TIMEOUT_S):
        if all(_ended(folder, i) for i in theirs):
            return
        time.sleep(0.01)


def _helper_main(job_file: str, job: dict[str, Any]) -> None:
    """The helper process: compile the units it claims into Numba's cache, then exit."""
    import importlib

    from ._workers import exit_with_parent

    folder = os.path.dirname(job_file)
    # a parent killed outright (SIGKILL, SIGTERM, SIGHUP) cannot remove the claim folder: the helper does
    exit_with_parent(job["parent"], poll_s=0.2, cleanup=lambda: shutil.rmtree(folder, ignore_errors=True))
    for i, module, qualname, filename, sig in job["units"]:
        if not _claim(folder, i):
            continue
        try:
            obj: Any = importlib.import_module(module)
            for part in qualname.split("."):
                obj = getattr(obj, part)
            obj = getattr(obj, "__func__", obj)
            if not isinstance(obj, Dispatcher) or obj.py_func.__code__.co_filename != filename:
                raise TypeError("not the parent's compiled function")
            obj.compile(sig)
        except Exception as exc:  # the parent compiles it again and reports it
            print(f"{module}.{qualname}: {type(exc).__name__}: {exc}", file=sys.stderr)
            end = "failed"
        else:
            end = "done"
        with open(_marker(folder, i, end), "wb"):
            pass
