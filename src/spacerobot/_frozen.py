"""Read-only views of parsed files: the ``raw`` tables that scenarios, campaigns and tuning specs keep.

A configuration object is immutable (docs/conventions.md), and that includes the parsed file it was built from:
``scenario.raw["controller"]["Kp"] = 1`` would otherwise change what :meth:`Scenario.to_toml` writes and what a
campaign's hash says, but not the validated controller. :func:`freeze` makes a deep copy whose tables are
:class:`FrozenDict` and whose arrays are :class:`FrozenList`. They are ``dict`` and ``list`` subclasses, so JSON,
TOML, pydantic and ``==`` treat them as the plain types; every method that would change one raises a TypeError
that says how to get a changed copy. ``copy.deepcopy(x)`` (and :func:`thaw`) give a plain, mutable deep copy,
as does :func:`spacerobot.scenarios.set_path`; ``dict(x)`` / ``list(x)`` only a shallow one (the tables inside
stay read-only). The configuration objects that keep them are immutable, so ``copy.deepcopy`` of one returns it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NoReturn

__all__ = ["FrozenDict", "FrozenList", "KeepsParsedFiles", "freeze", "thaw"]

_HOW = ("a parsed file kept by a configuration object is read-only; change a copy (copy.deepcopy(...) gives a "
        "plain one; or Scenario.override, spacerobot.scenarios.set_path) and validate it again")


def _refuse(self: Any, *args: Any, **kwargs: Any) -> NoReturn:
    raise TypeError(f"{type(self).__name__}: {_HOW}")


class FrozenDict(dict):  # type: ignore[type-arg]
    """A ``dict`` that cannot be changed (see the module's docstring)."""

    __slots__ = ()
    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = __ior__ = _refuse

    def __reduce__(self) -> tuple[type, tuple[dict[Any, Any]]]:  # pickle/copy rebuild it whole, never item by item
        return FrozenDict, (dict(self),)

    def __copy__(self) -> FrozenDict:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> dict[Any, Any]:  # a copy is for changing: plain, mutable
        return thaw(self)


class FrozenList(list):  # type: ignore[type-arg]
    """A ``list`` that cannot be changed (see the module's docstring)."""

    __slots__ = ()
    __setitem__ = __delitem__ = append = extend = insert = pop = remove = clear = sort = reverse = _refuse
    __iadd__ = __imul__ = _refuse

    def __reduce__(self) -> tuple[type, tuple[list[Any]]]:
        return FrozenList, (list(self),)

    def __copy__(self) -> FrozenList:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> list[Any]:
        return thaw(self)


def freeze(x: Any) -> Any:
    """A deep, read-only copy of parsed data: mappings become :class:`FrozenDict`, lists and tuples
    :class:`FrozenList`; other values (numbers, strings, booleans) are kept. Already frozen parts are reused."""
    if isinstance(x, FrozenDict | FrozenList):
        return x
    if isinstance(x, Mapping):
        return FrozenDict({k: freeze(v) for k, v in x.items()})
    if isinstance(x, list | tuple):
        return FrozenList(freeze(v) for v in x)
    return x


def thaw(x: Any) -> Any:
    """A plain, mutable deep copy (dicts and lists) of parsed data, frozen or not."""
    if isinstance(x, Mapping):
        return {k: thaw(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [thaw(v) for v in x]
    return x


class KeepsParsedFiles:
    """Mixin of the frozen dataclasses that keep parsed files (a scenario, a campaign or tuning spec): their
    fields named in ``_PARSED`` are made read-only deep copies on construction, and, being immutable, a deep copy
    of one is the object itself."""

    _PARSED: tuple[str, ...] = ("raw",)

    def __post_init__(self) -> None:
        for name in self._PARSED:
            object.__setattr__(self, name, freeze(getattr(self, name)))

    def __deepcopy__(self, memo: dict[int, Any]) -> Any:
        return self
