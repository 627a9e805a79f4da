"""Value types of scenario files: strict numbers, vectors, integers and strings with short, readable messages.

Each type is an ``Annotated`` pydantic type whose validator accepts exactly what TOML gives for it (an integer
or a float for a number, never a boolean or a "1.5" string) and raises ``ValueError`` with a message such as
``must be a list of numbers, got 'big' (a string)``; :mod:`.errors` prefixes it with the key path.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict

__all__ = ["Bool", "Int", "IntOrVec", "Levels", "Mat", "Num", "NumOrVec", "OptNum", "Spec", "Table", "Text", "Texts",
           "Vec", "is_number", "show"]


def is_number(x: Any) -> bool:
    """True for an int or float that is not a bool (TOML's numbers)."""
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_integer(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def show(x: Any) -> str:
    """A short description of a bad value for a message: ``'big' (a string)``, ``a table``."""
    kind = {bool: "a boolean", str: "a string", list: "a list", dict: "a table", int: "an integer",
            float: "a number"}.get(type(x), type(x).__name__)
    text = repr(x)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{text} ({kind})" if not isinstance(x, dict) else "a table"


def _number(x: Any) -> float:
    if not is_number(x):
        raise ValueError(f"must be a number, got {show(x)}")
    return float(x)


def _optional_number(x: Any) -> float | None:
    return None if x is None else _number(x)


def _numbers(x: Any) -> list[float]:
    if not isinstance(x, list):
        raise ValueError(f"must be a list of numbers, got {show(x)}")
    for i, v in enumerate(x):
        if not is_number(v):
            raise ValueError(f"entry {i} must be a number, got {show(v)}")
    return [float(v) for v in x]


def _number_or_numbers(x: Any) -> float | list[float]:
    if is_number(x):
        return float(x)
    if isinstance(x, list):
        return _numbers(x)
    raise ValueError(f"must be a number or a list of numbers, got {show(x)}")


def _matrix(x: Any) -> list[list[float]]:
    if not isinstance(x, list) or not x:
        raise ValueError(f"must be a non-empty list of lists of numbers, got {show(x)}")
    rows = []
    for i, row in enumerate(x):
        if not isinstance(row, list):
            raise ValueError(f"row {i} must be a list of numbers, got {show(row)}")
        rows.append(_numbers(row))
    return rows


def _levels_or_matrix(x: Any) -> list[float] | list[list[float]]:
    if isinstance(x, list) and x and all(isinstance(r, list) for r in x):
        return _matrix(x)
    return _numbers(x)


def _integer(x: Any) -> int:
    if not _is_integer(x):
        raise ValueError(f"must be an integer, got {show(x)}")
    return int(x)


def _integer_or_integers(x: Any) -> int | list[int]:
    if _is_integer(x):
        return int(x)
    if isinstance(x, list):
        for i, v in enumerate(x):
            if not _is_integer(v):
                raise ValueError(f"entry {i} must be an integer, got {show(v)}")
        return [int(v) for v in x]
    raise ValueError(f"must be an integer or a list of integers, got {show(x)}")


def _boolean(x: Any) -> bool:
    if not isinstance(x, bool):
        raise ValueError(f"must be true or false, got {show(x)}")
    return x


def _text(x: Any) -> str:
    if not isinstance(x, str):
        raise ValueError(f"must be a string, got {show(x)}")
    return x


def _strings(x: Any) -> list[str]:
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        raise ValueError(f"must be a list of strings, got {show(x)}")
    return list(x)


def _table(x: Any) -> dict[str, Any]:
    if not isinstance(x, dict):
        raise ValueError(f"must be a table, got {show(x)}")
    return x


Num = Annotated[float, BeforeValidator(_number)]
OptNum = Annotated[float | None, BeforeValidator(_optional_number)]
Vec = Annotated[list[float], BeforeValidator(_numbers)]
NumOrVec = Annotated[float | list[float], BeforeValidator(_number_or_numbers)]
Mat = Annotated[list[list[float]], BeforeValidator(_matrix)]
Int = Annotated[int, BeforeValidator(_integer)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
IntOrVec = Annotated[int | list[int], BeforeValidator(_integer_or_integers)]
Text = Annotated[str, BeforeValidator(_text)]
Texts = Annotated[list[str], BeforeValidator(_strings)]
Levels = Annotated[list[float] | list[list[float]], BeforeValidator(_levels_or_matrix)]
#: A TOML table kept as a plain dict (validated elsewhere, e.g. the controller table by :mod:`.controllers`).
Table = Annotated[dict[str, Any], BeforeValidator(_table)]


class Spec(BaseModel):
    """Base of every section: unknown keys are errors, instances are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)
