"""A small TOML writer for the restricted structure of scenarios: nested tables of numbers, strings and lists.

The standard library reads TOML (``tomllib``) but does not write it; scenarios need only this subset, so a
dependency (``tomli-w``) is not worth it. Output loads back to the same dict with ``tomllib``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["dumps_toml"]

#: characters a TOML basic string must escape (other control characters are written as \uXXXX)
_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"cannot write the non-finite number {v} to TOML")
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_ESCAPES.get(c, c if c == "\t" or (c >= " " and c != "\x7f") else f"\\u{ord(c):04x}")
                             for c in v) + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write nested tables of numbers, strings and lists as TOML (scalars before sub-tables, as TOML needs)."""
    lines: list[str] = []

    def table(node: Mapping[str, Any], prefix: str) -> None:
        scalars = [(k, v) for k, v in node.items() if not isinstance(v, Mapping)]
        subs = [(k, v) for k, v in node.items() if isinstance(v, Mapping)]
        if prefix and (scalars or not subs):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs:
            table(v, f"{prefix}.{k}" if prefix else k)

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
