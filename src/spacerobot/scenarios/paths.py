"""Value paths into a raw scenario (the parsed TOML dict): read, replace, and parse ``PATH=VALUE`` overrides.

A path names one value by the scenario's own table names, dots between tables and ``[i]`` for list entries::

    solver.t_final            robot.masses[1]            reference.amplitude[0][1]
    controller.funnel.Ts[2]   controller.nominal.inertias

Friendly aliases (see :data:`ALIASES`) may stand for a table's full name: ``plant.`` is ``robot.`` (the simulated
robot), ``dead_zone.`` is ``actuator.dead_zone.`` (the plant's dead zone, not the one the controller inverts,
which is ``controller.dead_zone.``) and ``initial.`` is ``initial_state.``. So ``plant.masses[1]`` and
``robot.masses[1]`` are the same value.

Indexing a number that the scenario broadcasts (a gain or a funnel parameter given once for every coordinate,
the network width given once for every node) expands it to the full list first, when the list's length can be read
from the same scenario; see :data:`BROADCAST`. Indexing any other number is an error.

Nothing here validates values: build the scenario from the new dict (:func:`spacerobot.scenarios.from_dict`) for
that. Every function raises a one-line :class:`~spacerobot.errors.ConfigError` naming the path as written.
"""

from __future__ import annotations

import functools
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["ALIASES", "BROADCAST", "canonical", "contains", "get_path", "parse_override", "parse_path", "set_path",
           "set_paths"]

#: Alias -> table path it stands for (only as the first part of a path).
ALIASES: dict[str, tuple[str, ...]] = {
    "plant": ("robot",),
    "dead_zone": ("actuator", "dead_zone"),
    "initial": ("initial_state",),
}


def _coordinates(raw: Mapping[str, Any]) -> int | None:
    masses = raw.get("robot", {}).get("masses") if isinstance(raw.get("robot"), Mapping) else None
    return len(masses) if isinstance(masses, list) else None


def _nodes(raw: Mapping[str, Any]) -> int | None:
    ctrl = raw.get("controller")
    net = ctrl.get("network") if isinstance(ctrl, Mapping) else None
    n = net.get("n_nodes") if isinstance(net, Mapping) else None
    return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None


_PER_COORDINATE = ("one per coordinate (robot.masses)", _coordinates)

#: Tables/keys whose numbers broadcast to a list, with the function that reads the list's length from the
#: scenario (None: unknown). A key of ``"*"`` matches every key of that table. Every per-coordinate value a file
#: may write as one number is here (the scalar gains of every controller type, dead zones, torque limits,
#: initial state, reference offsets, environment parameters); the robot's per-body lists are not (they are lists).
BROADCAST: dict[tuple[str, ...], tuple[str, Callable[[Mapping[str, Any]], int | None]]] = {
    ("controller", "funnel", "*"): _PER_COORDINATE,
    ("controller", "network", "width"): ("one per node (controller.network.n_nodes)", _nodes),
    **{("controller", key): _PER_COORDINATE for key in ("kp", "kd", "lam", "ks", "k_sw", "K1", "K2", "K3", "K4",
                                                         "gamma", "sigma_w", "wn", "zeta")},
    ("controller", "dead_zone", "*"): _PER_COORDINATE,
    ("actuator", "dead_zone", "*"): _PER_COORDINATE,
    ("actuator", "saturation", "*"): _PER_COORDINATE,
    ("initial_state", "*"): _PER_COORDINATE,
    **{("reference", key): _PER_COORDINATE for key in ("offset", "start", "goal")},
    **{("environment", "disturbance", key): _PER_COORDINATE for key in ("torque", "amplitude", "frequency",
                                                                        "phase", "rms")},
    **{("environment", "noise", key): _PER_COORDINATE for key in ("sigma_q", "sigma_dq", "resolution")},
}

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[^\]]*\])*)$")
_INDEX = re.compile(r"\[([^\]]*)\]")

Token = str | int


def parse_path(path: str) -> tuple[Token, ...]:
    """Split a path into keys (str) and list indices (int), aliases not yet resolved.

    >>> parse_path("plant.masses[1]")
    ('plant', 'masses', 1)
    """
    if not isinstance(path, str):
        raise ConfigError(f"{path!r}: empty value path (expected e.g. solver.t_final or robot.masses[1])")
    return _parse_path(path)


@functools.lru_cache(maxsize=4096)  # a pure function of a string, called for every value a campaign run sets
def _parse_path(path: str) -> tuple[Token, ...]:
    if not path.strip():
        raise ConfigError(f"{path!r}: empty value path (expected e.g. solver.t_final or robot.masses[1])")
    out: list[Token] = []
    for part in path.strip().split("."):
        m = _PART.match(part)
        if m is None:
            raise ConfigError(f"{path}: not a value path (expected names separated by dots, each optionally "
                              "followed by [index], e.g. robot.masses[1])")
        out.append(m.group(1))
        for idx in _INDEX.findall(m.group(2)):
            if not idx.strip().isdigit():
                raise ConfigError(f"{path}: index [{idx}] must be a whole number >= 0")
            out.append(int(idx))
    return tuple(out)


def canonical(path: str) -> str:
    """The path with an alias replaced by the table's own name: ``plant.masses[1]`` -> ``robot.masses[1]``."""
    return _join(_resolve(parse_path(path)))


def contains(outer: str, inner: str) -> bool:
    """True if the value at path ``inner`` is, or lies inside, the value at path ``outer`` (aliases resolved):
    ``contains("plant.masses", "robot.masses[1]")`` is True. Two paths that set the same number overlap when
    either contains the other, whether the value is written as a list or as one number for every entry."""
    a, b = canonical(outer), canonical(inner)
    return b == a or (b.startswith(a) and b[len(a)] in "[.")


def _resolve(tokens: tuple[Token, ...]) -> tuple[Token, ...]:
    head = tokens[0]
    if isinstance(head, str) and head in ALIASES:
        return ALIASES[head] + tokens[1:]
    return tokens


def _join(tokens: tuple[Token, ...]) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else ("." if out else "") + t
    return out or "(top level)"


def _broadcast_rule(keys: tuple[str, ...]) -> tuple[str, Callable[[Mapping[str, Any]], int | None]] | None:
    if keys in BROADCAST:
        return BROADCAST[keys]
    return BROADCAST.get((*keys[:-1], "*")) if keys else None


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _walk(raw: Mapping[str, Any], path: str, tokens: tuple[Token, ...], *, write: bool, create: bool
          ) -> tuple[Any, Token]:
    """Follow ``tokens`` to the container of the last one; returns (container, last token).

    With ``write``, broadcast numbers met on the way are expanded in place (``raw`` must be a private copy)
    and, with ``create``, missing keys are added.
    """
    node: Any = raw
    parent: Any = None
    done: tuple[Token, ...] = ()
    for i, tok in enumerate(tokens):
        last = i == len(tokens) - 1
        where = _join(done)
        if isinstance(tok, str):
            if not isinstance(node, Mapping):
                raise ConfigError(f"{path}: {where} is not a table, it has no key {tok!r}")
            if last:
                if tok not in node and not create:
                    raise ConfigError(f"{path}: no key {tok!r} in {where}; keys there: {_keys(node)}"
                                      f"{_preset(node, tok)}")
                return node, tok
            if tok not in node:
                if create and isinstance(tokens[i + 1], str):
                    node[tok] = {}
                else:
                    raise ConfigError(f"{path}: no key {tok!r} in {where}; keys there: {_keys(node)}"
                                      f"{_preset(node, tok)}")
            parent, node = node, node[tok]
        else:
            if _is_number(node):
                keys = tuple(t for t in done if isinstance(t, str))
                rule = _broadcast_rule(keys)
                if rule is None:
                    raise ConfigError(f"{path}: {where} is a number ({node!r}), not a list; it has no [{tok}]")
                what, length = rule
                n = length(raw)
                if n is None:
                    raise ConfigError(f"{path}: {where} = {node!r} is one number for all entries and the number "
                                      f"of entries ({what}) is unknown here; write {where} as a list")
                node = [node] * n
                if write:  # expand the broadcast number in the copy being written
                    parent[done[-1]] = node
            if not isinstance(node, list):
                raise ConfigError(f"{path}: {where} is {'a table' if isinstance(node, Mapping) else 'not a list'}"
                                  f"; it has no [{tok}]")
            if tok >= len(node):
                raise ConfigError(f"{path}: index [{tok}] is out of range, {where} has {len(node)} entries")
            if last:
                return node, tok
            parent, node = node, node[tok]
        done = (*done, tok)
    raise AssertionError("unreachable")  # pragma: no cover - tokens is never empty


def _keys(node: Mapping[str, Any]) -> str:
    return ", ".join(node) if node else "(none)"


def _preset(node: Mapping[str, Any], key: str) -> str:
    """For a table with a ``preset``: where a value it supplies can be set (it has no key of its own)."""
    if "preset" not in node:
        return ""
    return (f" (preset = {node['preset']!r} supplies the values not written here: to vary or tune {key}, write "
            f"{key} = ... in this table next to the preset)")


def get_path(raw: Mapping[str, Any], path: str) -> Any:
    """The value at ``path`` in a raw scenario (a broadcast number read at an index gives that number).

    >>> get_path({"robot": {"masses": [40.0, 4.0, 3.0]}}, "plant.masses[1]")
    4.0
    """
    tokens = _resolve(parse_path(path))
    container, last = _walk(raw, path, tokens, write=False, create=False)
    return container[last]


def set_path(raw: Mapping[str, Any], path: str, value: Any, *, create: bool = False) -> dict[str, Any]:
    """A copy of ``raw`` with the value at ``path`` replaced (``raw`` itself is not changed).

    A missing key is an error naming the keys that exist there, unless ``create`` is true: then the key (and
    any missing tables on the way) is added, e.g. ``solver.rtol`` for a file that omits it; validation of the
    new scenario then rejects a key the schema does not know.
    """
    return set_paths(raw, [(path, value)], create=create)


def set_paths(raw: Mapping[str, Any], items: Iterable[tuple[str, Any]], *, create: bool = False) -> dict[str, Any]:
    """A copy of ``raw`` with each ``(path, value)`` of ``items`` set in turn: the same as chaining
    :func:`set_path` (a later path sees the earlier values), with one copy of ``raw`` instead of one per path."""
    new = _deep_copy(raw)
    for path, value in items:
        container, last = _walk(new, path, _resolve(parse_path(path)), write=True, create=create)
        container[last] = _deep_copy(value)
    return new


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``PATH=VALUE`` and parse VALUE as a TOML value: ``"solver.t_final=10"`` -> ``("solver.t_final", 10)``.

    Strings must be quoted as in TOML (``solver.method="dopri5"``); lists are written ``[1.0, 2.0]``. The path
    is returned as written (aliases kept) after checking its syntax.
    """
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"{text}: an override must be PATH=VALUE, e.g. solver.t_final=10")
    path, _, value_text = text.partition("=")
    path = path.strip()
    try:
        parse_path(path)
    except ConfigError as exc:
        raise ConfigError(f"{text}: {str(exc).removeprefix(path + ': ')}") from None
    value_text = value_text.strip()
    if not value_text:
        raise ConfigError(f"{text}: no value after '='")
    try:
        doc: dict[str, Any] | None = tomllib.loads(f"v = {value_text}")
    except tomllib.TOMLDecodeError:
        doc = None
    if doc is None or list(doc) != ["v"]:  # not TOML, or a newline followed by another key: not one value
        hint = f" (quote a string: {path}=\"{value_text}\")" if re.fullmatch(r"[\w.:-]+", value_text) else ""
        raise ConfigError(f"{text}: {value_text!r} is not a TOML value{hint}")
    return path, doc["v"]


def _deep_copy(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _deep_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deep_copy(v) for v in x]
    return x
