"""Fingerprints of the user's own code that a run depends on (a controller or reference class of their own).

A campaign or tuning folder is resumed only with the spec it was started with; the spec names a user's controller
by import path (``type = "mypkg.ctl:ComputedTorque"``), so a changed law behind the same name would otherwise mix
rows of two laws in one table. :func:`user_code` hashes the source files of every module outside the package that
defines a class of the controller or the reference (their bases too) or the controller's law, and of the
user's own modules those import, and the folders record it; :func:`changed_code` says what differs. The
package's own modules are covered by its version.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import os
import sys
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["PACKAGE_KEY", "changed_code", "code_differences", "package_digest", "running_code", "scenario_code",
           "user_code"]

_PACKAGE = __name__.split(".")[0]


def _module_of(obj: Any) -> str | None:
    fn = getattr(obj, "py_func", obj)  # a Numba dispatcher's Python function
    name = getattr(fn, "__module__", None)
    return name if isinstance(name, str) else None


def _is_users(module: str) -> bool:
    return module != _PACKAGE and not module.startswith(_PACKAGE + ".") and module not in ("builtins", "abc")


def _digest(module: str) -> str:
    mod = sys.modules.get(module)
    try:
        path = inspect.getsourcefile(mod) if mod is not None else None
        data = Path(path).read_bytes() if path else None
    except (OSError, TypeError):
        data = None
    if data is None:  # no source file (a module built in memory): its source text if it has one, else unknown
        try:
            data = inspect.getsource(mod).encode() if mod is not None else b""
        except (OSError, TypeError):
            return "unknown"
    return hashlib.sha256(data).hexdigest()


def _installed_roots() -> tuple[str, ...]:
    """The folders of the standard library and of installed packages (site-packages): code there is covered by
    its version, not hashed."""
    import site
    import sysconfig

    roots = {sysconfig.get_paths().get(k, "") for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    with contextlib.suppress(AttributeError):
        roots.update(site.getsitepackages())
    with contextlib.suppress(AttributeError):
        roots.add(site.getusersitepackages())
    return tuple(os.path.realpath(r) + os.sep for r in roots if r)


def _local(module: str, roots: tuple[str, ...]) -> bool:
    """A module of the user's own, from a source file outside the standard library and installed packages."""
    if not _is_users(module):
        return False
    mod = sys.modules.get(module)
    path = getattr(mod, "__file__", None)
    if not path or not str(path).endswith(".py"):
        return False
    return not os.path.realpath(path).startswith(roots)


def _referenced_modules(module: str) -> set[str]:
    """The modules a module's globals refer to: imported modules, and the modules of imported functions,
    classes and compiled functions (``from helpers import f``, ``import gains``)."""
    mod = sys.modules.get(module)
    out: set[str] = set()
    for value in list(vars(mod).values()) if mod is not None else ():
        if isinstance(value, types.ModuleType):
            out.add(value.__name__)
        else:
            name = _module_of(value)
            if name and name != module:
                out.add(name)
    return out


def user_code(*objects: Any) -> dict[str, str]:
    """``{module: sha256 of its source file}`` for each of the user's modules behind ``objects`` (controllers,
    references): the modules of their classes and base classes and of a controller's ``law`` (outside the
    package), and, transitively, the user's own modules those import (source files outside the standard library
    and installed packages: ``import gains``, ``from helpers import f``). ``{}`` for the package's own classes.

    Not seen: code reached only at run time (``importlib.import_module`` inside a function), and data files."""
    modules: set[str] = set()
    for obj in objects:
        if obj is None:
            continue
        modules.update(cls.__module__ for cls in type(obj).__mro__)
        law = _module_of(getattr(type(obj), "law", None))
        if law:
            modules.add(law)
    found = {m for m in modules if _is_users(m)}
    roots = _installed_roots()
    todo = list(found)
    while todo:
        for ref in _referenced_modules(todo.pop()):
            if ref not in found and _local(ref, roots):
                found.add(ref)
                todo.append(ref)
    return {m: _digest(m) for m in sorted(found)}


def scenario_code(scenario: Any) -> dict[str, str]:
    """:func:`user_code` of a scenario's controller and reference (what a campaign or tuning folder records)."""
    return user_code(scenario.controller, scenario.reference)


def changed_code(recorded: Mapping[str, str], now: Mapping[str, str]) -> list[str]:
    """The modules whose recorded fingerprint differs from ``now`` (added or removed ones included)."""
    return sorted(m for m in set(recorded) | set(now) if recorded.get(m) != now.get(m))


#: the key of the package's own source digest in :func:`running_code`
PACKAGE_KEY = f"{_PACKAGE} (its source files)"


@functools.lru_cache(maxsize=1)
def package_digest() -> str:
    """sha256 over the package's own source files (their paths and contents, in sorted order): two processes with
    the same digest run the same spacerobot, whatever their version strings say. Computed once per process."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


def running_code(scenario: Any) -> dict[str, str]:
    """What a worker must run to give this process's rows for ``scenario``: :func:`scenario_code` (the user's
    modules) and the package's :func:`package_digest`."""
    return {**scenario_code(scenario), PACKAGE_KEY: package_digest()}


@functools.cache
def _digest_when_first_seen(module: str) -> str:
    """:func:`_digest` of a module the first time this process checks it (a worker: right after importing it), kept:
    a file edited later is not what the process runs, which stays the code it imported."""
    return _digest(module)


def code_differences(expected: Mapping[str, str]) -> list[str]:
    """In a worker: the entries of ``expected`` (:func:`running_code` of the parent) that this process's code does
    not match, as short phrases ("its my_controllers.py differs", "its spacerobot differs"); [] if none."""
    import importlib

    out = []
    for module, digest in expected.items():
        if module == PACKAGE_KEY:
            if package_digest() != digest:
                out.append(f"its {_PACKAGE} differs (another version or edited source)")
            continue
        if module not in sys.modules:
            with contextlib.suppress(Exception):  # cannot import: require_controller_types says so already
                importlib.import_module(module)
        if _digest_when_first_seen(module) != digest:
            name = Path(getattr(sys.modules.get(module), "__file__", None) or module).name
            out.append(f"its {name} differs")
    return out
