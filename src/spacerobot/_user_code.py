"""Fingerprints of the user's own code that a run depends on (a controller or reference class of their own).

A campaign or tuning folder is resumed only with the spec it was started with; the spec names a user's controller
by import path (``type = "mypkg.ctl:ComputedTorque"``), so a changed law behind the same name would otherwise mix
rows of two laws in one table. :func:`user_code` hashes the source files of every module outside the package that
defines a class of the controller or the reference (their bases too) or the controller's law, and the folders
record it; :func:`changed_code` says what differs. The package's own modules are covered by its version.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["changed_code", "user_code"]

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


def user_code(*objects: Any) -> dict[str, str]:
    """``{module: sha256 of its source file}`` for each of the user's modules behind ``objects`` (controllers,
    references): the modules of their classes and base classes, and of a controller's ``law``, outside the
    package. ``{}`` for the package's own classes."""
    modules: set[str] = set()
    for obj in objects:
        if obj is None:
            continue
        for cls in type(obj).__mro__:
            modules.add(cls.__module__)
        for attr in ("law",):
            fn = getattr(type(obj), attr, None)
            name = _module_of(fn) if fn is not None else None
            if name:
                modules.add(name)
    return {m: _digest(m) for m in sorted(modules) if _is_users(m)}


def changed_code(recorded: Mapping[str, str], now: Mapping[str, str]) -> list[str]:
    """The modules whose recorded fingerprint differs from ``now`` (added or removed ones included)."""
    return sorted(m for m in set(recorded) | set(now) if recorded.get(m) != now.get(m))
