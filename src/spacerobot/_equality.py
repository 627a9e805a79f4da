"""Configuration objects compare and hash by value.

The configuration classes are frozen dataclasses whose fields hold NumPy arrays, where the dataclass ``__eq__``
would raise ("the truth value of an array is ambiguous"), so they are declared ``eq=False`` and would otherwise
compare by identity: ``PD(kp=1, kd=1) == PD(kp=1, kd=1)`` was False, a ``to_dict``/``from_dict`` round trip
could not be checked with ``==``, and two equal controllers were two entries of a set. :class:`ByValue` gives
them value semantics: equal when of the same class with equal fields (arrays equal in shape and every entry,
nested configuration objects equal by value), and a hash consistent with that. Only the dataclass fields count
(not caches or bookkeeping attributes set beside them), and which parameters are left to be derived (``_derived``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np


def value_key(x: Any) -> Any:
    """A hashable value that is equal for equal configurations."""
    if isinstance(x, np.ndarray):
        return ("ndarray", x.shape, tuple(x.ravel().tolist()))
    if isinstance(x, ByValue):
        return x._value_key()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, list | tuple):
        return (type(x).__name__, tuple(value_key(v) for v in x))
    if isinstance(x, Mapping):  # a dict, or a read-only MappingProxyType
        return ("dict", tuple(sorted((str(k), value_key(v)) for k, v in x.items())))
    return x


class ByValue:
    """Mixin of a frozen dataclass declared ``eq=False``: ``==`` and ``hash`` by the values of its fields."""

    __slots__ = ()

    def _value_key(self) -> tuple[Any, ...]:
        fields = dataclasses.fields(self)  # type: ignore[arg-type]
        # the parameters left to be derived count too (a controller's ``_derived``): replace() derives them again,
        # so two controllers equal in value but not in them would become different under replace(nominal=...)
        derived = tuple(sorted(getattr(self, "_derived", ())))
        return (type(self).__qualname__, tuple((f.name, value_key(getattr(self, f.name))) for f in fields), derived)

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self is other or self._value_key() == other._value_key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._value_key())


def generic_to_dict_for_users(cls: type, base: type) -> None:
    """For ``base.__init_subclass__``: a user's subclass of a built-in class (a ``PD`` with a field of its own)
    would inherit the built-in's ``to_dict``, which writes the built-in's type and fields. It gets ``base``'s
    generic ``to_dict`` instead (every dataclass field, under the subclass's own type), which ``from_dict`` and a
    result's replay read back. A ``to_dict`` of the user's own, on the class or on a user's base, is kept."""
    if cls.__module__.startswith("spacerobot."):
        return
    owner = next(k for k in cls.__mro__ if "to_dict" in k.__dict__)
    if owner is not base and owner.__module__.startswith("spacerobot."):
        cls.to_dict = base.__dict__["to_dict"]  # type: ignore[attr-defined]
