"""The requirement that counts as success: a small expression language over the metric names of one run.

Grammar (Python's expression syntax, restricted; anything else is refused with a one-line error)::

    ok and in_funnel_after_ts and peak_torque <= 100
    rmse_after_ts.joint1 < 0.01 or (status_time > 20 and not ok)
    max(peak_torque) - min(peak_torque) < 50

Names:

- ``ok``: the run reached its planned end (status "ok");
- ``status_time``: when the run stopped [s] (t_final if it completed);
- a per-coordinate metric of :mod:`spacerobot.metrics` (``rmse``, ``rmse_after_ts``, ``peak_torque``, ...),
  bare for every coordinate at once, or with a coordinate: ``peak_torque.joint1``.

Rules:

- A comparison that involves a per-coordinate metric is true or false **per coordinate**, and so are ``not``,
  ``and`` and ``or`` of such values (a per-run value, ``ok`` say, applies to every coordinate). The whole
  requirement holds when it holds on **every** coordinate, so ``peak_torque <= 100`` means "|tau| <= 100 N m on
  every actuator" and ``not (peak_torque > 100)`` means the same. ``any(b)`` / ``all(b)`` reduce a true/false
  value over the coordinates where it stands: ``any(peak_torque > 100)`` is "some actuator above 100 N m".
  ``max(x)``, ``min(x)`` reduce a number over the coordinates (NaN if any coordinate is NaN); ``abs(x)`` is
  elementwise.
- ``in_funnel_after_ts`` (and ``ok``) are true/false; ``in_funnel_after_ts`` is per coordinate like a
  comparison (bare, the whole requirement then needs it on every coordinate).
- ``and``, ``or``, ``not``, ``+ - * /``, numbers, ``true``/``false`` (also ``True``/``False``).
- **n/a is unknown** (three-valued, Kleene logic). A metric that does not exist for a run (n/a, e.g. every
  after-Ts metric when Ts >= t_final, or of a run that stopped before Ts) is NaN, and so is arithmetic on it
  (and ``0 / 0``). A comparison with a NaN, and a bare true/false metric that is n/a, is *unknown*; ``not
  unknown`` is unknown; ``false and unknown`` is false, ``true or unknown`` is true, any other ``and``/``or``
  with an unknown is unknown. Over the coordinates, "holds on every coordinate" and ``all(b)`` are false if one
  coordinate is false, else unknown if one is unknown; ``any(b)`` is true if one is true, else unknown if one is
  unknown. A run meets the requirement only if the whole expression is **true**: unknown counts as not met, so
  ``not (rmse_after_ts > 1e-9)`` and ``rmse_after_ts <= 1e-9`` agree (De Morgan's laws hold).

:meth:`Requirement.evaluate` is the expression alone; a campaign's ``success`` is :meth:`Requirement.success`:
the run completed (status "ok") **and** the expression is true, whatever the expression says about ``ok``.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..metrics import JOINT_METRICS, WEIGHT_METRICS

__all__ = ["BOOL_METRICS", "PER_COORDINATE", "RUN_LEVEL", "Requirement", "parse_requirement"]

#: per-coordinate metric names (columns ``<metric>.<coordinate>`` of the campaign table)
PER_COORDINATE: tuple[str, ...] = JOINT_METRICS + WEIGHT_METRICS
#: run-level names
RUN_LEVEL: tuple[str, ...] = ("ok", "status_time")
#: the names that are true/false
BOOL_METRICS = frozenset({"ok", "in_funnel_after_ts"})
_FUNCS = {"max": "num", "min": "num", "abs": "num", "any": "bool", "all": "bool"}
_CMP = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
        ast.Eq: np.equal, ast.NotEq: np.not_equal}
_ARITH = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide}


@dataclass(frozen=True)
class _Val:
    """A value during evaluation: ``arr`` (float) of shape (R,) or (R, m) (``per`` true), kind "num" or "bool".

    A "bool" holds 1.0 (true), 0.0 (false) or NaN (unknown: it involves an n/a value)."""

    arr: np.ndarray
    per: bool
    kind: str


@dataclass(frozen=True)
class Requirement:
    """A validated requirement expression (see the module docstring); ``evaluate(table)`` -> bool per run."""

    text: str
    coordinates: tuple[str, ...]
    tree: ast.Expression

    @property
    def names(self) -> tuple[str, ...]:
        """The metric names it uses (bare, without the coordinate), in order of first use."""
        out: list[str] = []
        for node in ast.walk(self.tree):
            name = _name_of(node)
            if name is not None and name[0] not in out:
                out.append(name[0])
        return tuple(out)

    def evaluate(self, table: Mapping[str, Any]) -> np.ndarray:
        """True/false per run of ``table`` (a DataFrame or a dict of columns: ``status``, ``status_time`` and
        ``<metric>.<coordinate>``): true where the expression is true; false where it is false or unknown
        (it depends on an n/a value; see the module docstring)."""
        return self.truth(table) == 1.0

    def truth(self, table: Mapping[str, Any]) -> np.ndarray:
        """The three-valued truth of the expression per run: 1.0 (true), 0.0 (false) or NaN (unknown)."""
        status = np.asarray(table["status"], dtype=object)
        val = _eval(self.tree.body, table, self.coordinates, len(status))
        return _every(val)

    def success(self, table: Mapping[str, Any]) -> np.ndarray:
        """A campaign's ``success`` per run: the run completed (status "ok") and the expression is true. A run
        that stopped (diverged, left the funnel, invalid, ...) is never a success, whatever the expression says."""
        status = np.asarray(table["status"], dtype=object)
        return (status == "ok") & self.evaluate(table)


def _name_of(node: ast.AST) -> tuple[str, str | None] | None:
    if isinstance(node, ast.Name):
        return node.id, None
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        return node.value.id, node.attr
    return None


def parse_requirement(text: str, coordinates: Sequence[str], where: str = "requirement") -> Requirement:
    """Parse and check ``text`` for a robot with the given coordinate names; a one-line ConfigError if invalid."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"{where}: empty (write e.g. \"ok and in_funnel_after_ts and peak_torque <= 100\")")
    src = " ".join(text.split())
    pysrc = re.sub(r"\bfalse\b", "False", re.sub(r"\btrue\b", "True", src))
    try:
        tree = ast.parse(pysrc, mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: {src!r} is not an expression ({exc.msg} at column {exc.offset})") from None
    coords = tuple(coordinates)
    kind = _check(tree.body, coords, where, src)
    if kind != "bool":
        raise ConfigError(f"{where}: {src!r} is a number, not true/false (compare it, e.g. {src} <= 100)")
    return Requirement(text=src, coordinates=coords, tree=tree)


def _known() -> str:
    return ", ".join(RUN_LEVEL + PER_COORDINATE)


def _check(node: ast.AST, coords: tuple[str, ...], where: str, src: str) -> str:
    """The kind ("num" or "bool") of ``node``, or a ConfigError naming what is not allowed."""
    seg = ast.unparse(node)
    name = _name_of(node)
    if name is not None:
        base, coord = name
        if base in ("True", "False"):
            return "bool"
        if base not in RUN_LEVEL and base not in PER_COORDINATE:
            raise ConfigError(f"{where}: unknown name {base!r} in {src!r} (known: {_known()})")
        if coord is not None:
            if base in RUN_LEVEL:
                raise ConfigError(f"{where}: {base} is one value per run; it has no coordinate ({seg})")
            if coord not in coords:
                raise ConfigError(f"{where}: {seg}: no coordinate {coord!r} (coordinates: {', '.join(coords)})")
        return "bool" if base in BOOL_METRICS else "num"
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool):
            return "bool"
        if isinstance(node.value, int | float):
            return "num"
        raise ConfigError(f"{where}: {seg}: only numbers and true/false are allowed as constants")
    if isinstance(node, ast.BoolOp):
        for v in node.values:
            if _check(v, coords, where, src) != "bool":
                raise ConfigError(f"{where}: {ast.unparse(v)!r} is a number; 'and'/'or' need true/false "
                                  f"(compare it, e.g. {ast.unparse(v)} <= 100)")
        return "bool"
    if isinstance(node, ast.UnaryOp):
        k = _check(node.operand, coords, where, src)
        if isinstance(node.op, ast.Not):
            if k != "bool":
                raise ConfigError(f"{where}: 'not' needs true/false, got the number {ast.unparse(node.operand)!r}")
            return "bool"
        if isinstance(node.op, ast.USub | ast.UAdd) and k == "num":
            return "num"
        raise ConfigError(f"{where}: {seg!r}: operator not allowed")
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _ARITH:
            raise ConfigError(f"{where}: {seg!r}: only + - * / are allowed")
        for v in (node.left, node.right):
            if _check(v, coords, where, src) != "num":
                raise ConfigError(f"{where}: {seg!r}: arithmetic needs numbers")
        return "num"
    if isinstance(node, ast.Compare):
        for op in node.ops:
            if type(op) not in _CMP:
                raise ConfigError(f"{where}: {seg!r}: only < <= > >= == != compare")
        for v in (node.left, *node.comparators):
            if _check(v, coords, where, src) != "num":
                raise ConfigError(f"{where}: {seg!r}: comparisons need numbers (true/false metrics are used "
                                  "bare: in_funnel_after_ts, not in_funnel_after_ts == 1)")
        return "bool"
    if isinstance(node, ast.Call):
        fname = node.func.id if isinstance(node.func, ast.Name) else None
        if fname not in _FUNCS or len(node.args) != 1 or node.keywords:
            raise ConfigError(f"{where}: {seg!r}: the functions are max(x), min(x), abs(x), any(b), all(b)")
        k = _check(node.args[0], coords, where, src)
        want = "bool" if fname in ("any", "all") else "num"
        if k != want:
            raise ConfigError(f"{where}: {seg!r}: {fname}() needs {'true/false' if want == 'bool' else 'a number'}")
        return "bool" if fname in ("any", "all") else "num"
    raise ConfigError(f"{where}: {seg!r} is not allowed in a requirement")


def _column(table: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    try:
        return np.asarray(table[key], dtype=float).reshape(n)
    except KeyError:
        raise ConfigError(f"requirement: the table has no column {key!r}") from None


def _bools(arr: np.ndarray) -> np.ndarray:
    """A true/false metric's column as three-valued floats: 1.0 where it is 1, NaN where n/a, else 0.0."""
    return np.where(np.isnan(arr), np.nan, (arr == 1.0).astype(float))


def _kleene_all(arr: np.ndarray, axis: int) -> np.ndarray:
    """Kleene conjunction along ``axis``: false if one entry is false, else unknown if one is unknown, else true."""
    return np.where((arr == 0.0).any(axis=axis), 0.0, np.where(np.isnan(arr).any(axis=axis), np.nan, 1.0))


def _kleene_any(arr: np.ndarray, axis: int) -> np.ndarray:
    """Kleene disjunction along ``axis``: true if one entry is true, else unknown if one is unknown, else false."""
    return np.where((arr == 1.0).any(axis=axis), 1.0, np.where(np.isnan(arr).any(axis=axis), np.nan, 0.0))


def _eval(node: ast.AST, table: Mapping[str, Any], coords: tuple[str, ...], n: int) -> _Val:
    name = _name_of(node)
    if name is not None:
        base, coord = name
        if base in ("True", "False"):
            return _Val(np.full(n, float(base == "True")), False, "bool")
        if base == "ok":
            return _Val((np.asarray(table["status"], dtype=object) == "ok").astype(float), False, "bool")
        if base == "status_time":
            return _Val(_column(table, "status_time", n), False, "num")
        kind = "bool" if base in BOOL_METRICS else "num"
        if coord is not None:
            arr = _column(table, f"{base}.{coord}", n)
            return _Val(_bools(arr) if kind == "bool" else arr, False, kind)
        arr = np.stack([_column(table, f"{base}.{c}", n) for c in coords], axis=1)
        return _Val(_bools(arr) if kind == "bool" else arr, True, kind)
    if isinstance(node, ast.Constant):
        return _Val(np.full(n, float(node.value)), False, "bool" if isinstance(node.value, bool) else "num")
    if isinstance(node, ast.BoolOp):  # per coordinate where an operand is per coordinate
        vals = [_eval(v, table, coords, n) for v in node.values]
        per = any(v.per for v in vals)
        arrs = [_per_coordinate(v, len(coords)) if per else v.arr for v in vals]
        stacked = np.stack(arrs, axis=-1)
        kleene = _kleene_all if isinstance(node.op, ast.And) else _kleene_any
        return _Val(kleene(stacked, stacked.ndim - 1), per, "bool")
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, table, coords, n)
        if isinstance(node.op, ast.Not):
            return _Val(1.0 - v.arr, v.per, "bool")  # per coordinate; NaN (unknown) stays unknown
        return _Val(-v.arr if isinstance(node.op, ast.USub) else v.arr, v.per, "num")
    if isinstance(node, ast.BinOp):
        a, b = _eval(node.left, table, coords, n), _eval(node.right, table, coords, n)
        x, y = _broadcast(a, b)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return _Val(_ARITH[type(node.op)](x, y), a.per or b.per, "num")
    if isinstance(node, ast.Compare):
        links: list[_Val] = []  # per coordinate where an operand is: any() and all() reduce them, not this
        left = _eval(node.left, table, coords, n)
        for op, comp in zip(node.ops, node.comparators, strict=True):
            right = _eval(comp, table, coords, n)
            x, y = _broadcast(left, right)
            with np.errstate(invalid="ignore"):
                res = np.where(np.isnan(x) | np.isnan(y), np.nan, _CMP[type(op)](x, y).astype(float))
            links.append(_Val(res, res.ndim == 2, "bool"))
            left = right
        if len(links) == 1:
            return links[0]
        per = any(v.per for v in links)
        stacked = np.stack([_per_coordinate(v, len(coords)) if per else v.arr for v in links], axis=-1)
        return _Val(_kleene_all(stacked, stacked.ndim - 1), per, "bool")
    if isinstance(node, ast.Call):
        fname = node.func.id  # type: ignore[attr-defined]
        v = _eval(node.args[0], table, coords, n)
        if fname == "abs":
            return _Val(np.abs(v.arr), v.per, "num")
        if not v.per:
            return v
        if fname == "max":  # NaN if any coordinate is NaN: the largest value is not known
            return _Val(v.arr.max(axis=1), False, "num")
        if fname == "min":
            return _Val(v.arr.min(axis=1), False, "num")
        return _Val(_kleene_any(v.arr, 1) if fname == "any" else _kleene_all(v.arr, 1), False, "bool")
    raise AssertionError(f"unchecked node {ast.dump(node)}")  # pragma: no cover - _check refused it


def _broadcast(a: _Val, b: _Val) -> tuple[np.ndarray, np.ndarray]:
    x = a.arr if a.per or not b.per else a.arr[:, None]
    y = b.arr if b.per or not a.per else b.arr[:, None]
    return x.astype(float), y.astype(float)


def _per_coordinate(v: _Val, m: int) -> np.ndarray:
    """``v`` as an (R, m) array (a per-run value repeated on every coordinate)."""
    return v.arr if v.per else np.repeat(np.asarray(v.arr, dtype=float)[:, None], m, axis=1)


def _every(v: _Val) -> np.ndarray:
    """A true/false value per run (three-valued): a per-coordinate one holds when it holds on every coordinate."""
    return _kleene_all(v.arr, 1) if v.per else np.asarray(v.arr, dtype=float)
