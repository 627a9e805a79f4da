"""Error messages of scenario validation: pydantic errors as ``key.path: what is wrong`` lines.

:func:`format_errors` turns a pydantic ``ValidationError`` into one message per problem, e.g.
``controller.K5: unknown key (allowed here: type, nominal, funnel, ...)`` or ``controller.type: 'lqr' is not one
of pd, smc, mbft, nnft, pnn``. It reads the allowed keys and the choices of a tagged union from the models
themselves, so it knows nothing about any particular section. :func:`at` attaches the key path to a
:class:`~spacerobot.errors.ConfigError` raised while a spacerobot object is built from a section.
"""

from __future__ import annotations

import typing
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import ConfigError
from .types import show

__all__ = ["at", "format_errors", "join_messages"]


def _models_in(ann: Any) -> list[type[BaseModel]]:
    """The pydantic models in an annotation (one for a section, several for a union), in order."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    out: list[type[BaseModel]] = []
    for a in typing.get_args(ann):
        out.extend(_models_in(a))
    return out


#: the keys that tag a member of a union (``[controller] type``, ``[environment.disturbance] kind``)
TAG_KEYS = ("type", "kind")


def _tag_key(models: Iterable[type[BaseModel]]) -> str:
    """The key that tags the members of a union: ``type`` or ``kind``."""
    for model in models:
        for key in TAG_KEYS:
            if key in model.model_fields:
                return key
    return TAG_KEYS[0]


def _tag_of(model: type[BaseModel]) -> Any:
    """The ``type`` (or ``kind``) literal of a member of a tagged union (None if it has none)."""
    fld = model.model_fields.get(_tag_key([model]))
    if fld is None:
        return None
    args = typing.get_args(fld.annotation)
    return args[0] if args else None


def _walk(loc: tuple[Any, ...], root: type[BaseModel], raw: Any
          ) -> tuple[str, list[type[BaseModel]], Any]:
    """Follow a pydantic error location through the models.

    Returns the key path as the user writes it (the tag or class name pydantic inserts after a union field is
    dropped), the candidate models of the last field (several for a union whose member is unknown) and the raw
    value there.
    """
    out = ""
    candidates: list[type[BaseModel]] = [root]
    node: Any = raw
    i = 0
    while i < len(loc):
        part = loc[i]
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            candidates = []
            i += 1
            continue
        out += ("." if out else "") + str(part)
        model = candidates[0] if len(candidates) == 1 else None
        fld = model.model_fields.get(part) if model is not None else None
        candidates = _models_in(fld.annotation) if fld is not None else []
        node = node.get(part) if isinstance(node, Mapping) else None
        if len(candidates) > 1:
            nxt = loc[i + 1] if i + 1 < len(loc) else None
            chosen = [c for c in candidates if nxt is not None and nxt in (_tag_of(c), c.__name__)]
            if chosen:  # pydantic names the union member it tried: not part of the user's key path
                candidates = chosen
                i += 1
            elif i + 1 < len(loc):
                tag = node.get(_tag_key(candidates)) if isinstance(node, Mapping) else None
                candidates = [c for c in candidates if _tag_of(c) == tag]
        i += 1
    return out or "(top level)", candidates, node


def _format_one(err: Mapping[str, Any], root: type[BaseModel], raw: Any) -> str:
    loc = tuple(err.get("loc", ()))
    path, candidates, _ = _walk(loc, root, raw)
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    inp = err.get("input")
    if kind == "extra_forbidden":
        _, owner, _ = _walk(loc[:-1], root, raw)
        allowed = list(owner[0].model_fields) if len(owner) == 1 else []
        hint = f" (allowed here: {', '.join(allowed)})" if allowed else ""
        return f"{path}: unknown key{hint}"
    if kind == "missing":
        return f"{path}: missing (required)"
    tags = ", ".join(str(_tag_of(c)) for c in candidates)
    tag = _tag_key(candidates)
    if kind == "union_tag_not_found":
        return f"{path}.{tag}: missing; choose one of {tags}"
    if kind == "union_tag_invalid":
        return f"{path}.{tag}: {inp.get(tag)!r} is not one of {tags}" if isinstance(inp, dict) \
            else f"{path}.{tag}: invalid"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{path}: must be a table, got {show(inp)}"
    if kind == "literal_error":
        return f"{path}: must be one of {ctx.get('expected', '?')}, got {show(inp)}"
    if kind == "value_error":
        msg = str(err.get("msg", ""))
        return f"{path}: {msg.removeprefix('Value error, ')}"
    return f"{path}: {err.get('msg', 'invalid')}"


def format_errors(errors: ValidationError | list[Any], root: type[BaseModel], raw: Any) -> list[str]:
    """One ``key.path: message`` line per problem of a validation of ``raw`` against ``root``.

    ``errors`` is the ``ValidationError`` or its ``errors()`` list; the order is pydantic's (the fields').
    """
    items = errors.errors() if isinstance(errors, ValidationError) else errors
    return [_format_one(e, root, raw) for e in items]


def join_messages(msgs: list[str], prefix: str = "") -> str:
    """The first three problems on one line, and how many more there are."""
    more = f" (and {len(msgs) - 3} more)" if len(msgs) > 3 else ""
    return prefix + "; ".join(msgs[:3]) + more


@contextmanager
def at(path: str, keys: Iterable[str] = ()) -> Iterator[None]:
    """Prefix a ConfigError raised while building the object at ``path`` with that key path.

    A message that starts with one of ``keys`` (the table's key names, as the spacerobot classes name their
    parameters) is attached to that key: "masses must be > 0" at "robot" becomes "robot.masses: must be > 0".
    """
    try:
        yield
    except ConfigError as exc:
        msg = str(exc)
        for key in sorted(keys, key=len, reverse=True):
            if msg.startswith(key + " "):
                raise ConfigError(f"{path}.{key}: {msg[len(key) + 1:]}") from None
            if msg.startswith(key + "["):
                raise ConfigError(f"{path}.{msg}") from None
        raise ConfigError(f"{path}: {msg}") from None
