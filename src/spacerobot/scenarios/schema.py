"""Scenario files: one TOML file describes one simulation run, every value explicit, validated on load.

A scenario holds the plant (``[robot]``), the actuator (``[actuator.dead_zone]``, optional
``[actuator.saturation]``), the controller with every gain (``[controller]``, with its own nominal robot
``[controller.nominal]`` when it uses a model, its ``[controller.funnel]`` and ``[controller.network]``), the
reference (``[reference]``), the initial state (``[initial_state]``) and the integrator (``[solver]``).
Model uncertainty is the difference between ``[robot]`` (the plant simulated) and ``[controller.nominal]``
(what the controller believes).

Loading is two-staged:

1. the TOML text is checked against pydantic models (``extra="forbid"``, strict types): unknown keys, wrong
   types and missing keys are rejected;
2. the values are turned into the frozen spacerobot objects (:class:`~spacerobot.Robot`, the controllers,
   :class:`~spacerobot.Actuator`, ...), whose own validation rejects impossible values.

Either way the error is one :class:`~spacerobot.errors.ConfigError` whose message names the file and the key
path, e.g. ``mbft.toml: controller.K3: must have 3 entries (one per coordinate: base, joint1, joint2), got 2``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from ..actuators import Actuator, DeadZone, Saturation
from ..control.base import Controller
from ..errors import ConfigError
from ..model import Robot
from ..reference import Quintic, Reference, SumOfSines
from ..result import SimulationResult, coordinate_names

SCHEMA_VERSION = 1
NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
CONTROLLER_TYPES = ("pd", "smc", "mbft", "nnft", "pnn")
REFERENCE_TYPES = ("sum_of_sines", "quintic")


# -- value types with our own, readable messages ---------------------------------------------------------------
def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _number(x: Any) -> float:
    if not _is_number(x):
        raise ValueError(f"must be a number, got {_show(x)}")
    return float(x)


def _optional_number(x: Any) -> float | None:
    return None if x is None else _number(x)


def _numbers(x: Any) -> list[float]:
    if not isinstance(x, list):
        raise ValueError(f"must be a list of numbers, got {_show(x)}")
    for i, v in enumerate(x):
        if not _is_number(v):
            raise ValueError(f"entry {i} must be a number, got {_show(v)}")
    return [float(v) for v in x]


def _number_or_numbers(x: Any) -> float | list[float]:
    if _is_number(x):
        return float(x)
    if isinstance(x, list):
        return _numbers(x)
    raise ValueError(f"must be a number or a list of numbers, got {_show(x)}")


def _matrix(x: Any) -> list[list[float]]:
    if not isinstance(x, list) or not x:
        raise ValueError(f"must be a non-empty list of lists of numbers, got {_show(x)}")
    rows = []
    for i, row in enumerate(x):
        if not isinstance(row, list):
            raise ValueError(f"row {i} must be a list of numbers, got {_show(row)}")
        rows.append(_numbers(row))
    return rows


def _levels_or_matrix(x: Any) -> list[float] | list[list[float]]:
    if isinstance(x, list) and x and all(isinstance(r, list) for r in x):
        return _matrix(x)
    return _numbers(x)


def _integer(x: Any) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        raise ValueError(f"must be an integer, got {_show(x)}")
    return x


def _text(x: Any) -> str:
    if not isinstance(x, str):
        raise ValueError(f"must be a string, got {_show(x)}")
    return x


def _strings(x: Any) -> list[str]:
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        raise ValueError(f"must be a list of strings, got {_show(x)}")
    return list(x)


def _show(x: Any) -> str:
    kind = {bool: "a boolean", str: "a string", list: "a list", dict: "a table", int: "an integer",
            float: "a number"}.get(type(x), type(x).__name__)
    text = repr(x)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{text} ({kind})" if not isinstance(x, dict) else "a table"


Num = Annotated[float, BeforeValidator(_number)]
OptNum = Annotated[float | None, BeforeValidator(_optional_number)]
Vec = Annotated[list[float], BeforeValidator(_numbers)]
NumOrVec = Annotated[float | list[float], BeforeValidator(_number_or_numbers)]
Mat = Annotated[list[list[float]], BeforeValidator(_matrix)]
Int = Annotated[int, BeforeValidator(_integer)]
IntOrVec = Annotated[float | list[float], BeforeValidator(_number_or_numbers)]
Text = Annotated[str, BeforeValidator(_text)]
Texts = Annotated[list[str], BeforeValidator(_strings)]
Levels = Annotated[list[float] | list[list[float]], BeforeValidator(_levels_or_matrix)]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


# -- sections ----------------------------------------------------------------------------------------------
class RobotSpec(_Spec):
    """A planar free-floating chain, base first (see :class:`spacerobot.Robot`)."""

    masses: Vec
    inertias: Vec
    lengths: Vec
    com_offsets: Vec


class DeadZoneSpec(_Spec):
    b_right: Vec
    b_left: Vec
    h_right: Vec
    h_left: Vec


class SaturationSpec(_Spec):
    lower: Vec
    upper: Vec


class ActuatorSpec(_Spec):
    dead_zone: DeadZoneSpec
    saturation: SaturationSpec | None = None


class FunnelSpec(_Spec):
    Ts: NumOrVec
    sigma: NumOrVec
    order: IntOrVec
    lower_offset: NumOrVec
    lower_amplitude: NumOrVec
    upper_offset: NumOrVec
    upper_amplitude: NumOrVec
    frequency: NumOrVec


class NetworkSpec(_Spec):
    n_nodes: Int
    width: NumOrVec
    inputs: Texts
    centres: Levels


class PDSpec(_Spec):
    type: Literal["pd"]
    kp: Vec
    kd: Vec


class SMCSpec(_Spec):
    type: Literal["smc"]
    nominal: RobotSpec
    lam: Vec
    ks: Vec
    k_sw: Vec
    switching: Literal["sign", "saturation", "tanh"]
    boundary: Num


class MBFTSpec(_Spec):
    type: Literal["mbft"]
    nominal: RobotSpec
    funnel: FunnelSpec
    dead_zone: DeadZoneSpec
    K1: Vec
    K2: Vec
    K3: Vec
    K4: Vec
    c_eta: Num
    c_e2: Num


class NNFTSpec(_Spec):
    type: Literal["nnft"]
    funnel: FunnelSpec
    network: NetworkSpec
    K1: Vec
    K2: Vec
    K3: Vec
    K4: Vec
    gamma: Vec
    sigma_w: Num
    c_eta: Num
    c_e2: Num


class PNNSpec(_Spec):
    type: Literal["pnn"]
    nominal: RobotSpec
    network: NetworkSpec
    kd: Vec
    lam: Vec
    gamma_h: Num
    Gamma: Num


ControllerSpec = Annotated[PDSpec | SMCSpec | MBFTSpec | NNFTSpec | PNNSpec, Field(discriminator="type")]


class SumOfSinesSpec(_Spec):
    type: Literal["sum_of_sines"]
    amplitude: Mat
    frequency: Mat
    phase: Mat
    offset: Vec


class QuinticSpec(_Spec):
    type: Literal["quintic"]
    start: Vec
    goal: Vec
    t_start: Num
    t_end: Num


ReferenceSpec = Annotated[SumOfSinesSpec | QuinticSpec, Field(discriminator="type")]


class InitialStateSpec(_Spec):
    q0: Vec
    dq0: Vec


class SolverSpec(_Spec):
    method: Literal["rk4", "dopri5"]
    t_final: Num
    dt: Num
    record_dt: Num
    dt_min: Num
    state_limit: Num
    rtol: OptNum = None
    atol: OptNum = None
    sample_period: OptNum = None


class ScenarioSpec(_Spec):
    """The whole file."""

    schema_version: Int
    name: Text
    title: Text
    description: Text
    robot: RobotSpec
    actuator: ActuatorSpec
    controller: ControllerSpec
    reference: ReferenceSpec
    initial_state: InitialStateSpec
    solver: SolverSpec


# -- the loaded scenario -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SolverSettings:
    """Integrator settings of a scenario (units: s; see :func:`spacerobot.simulate`)."""

    method: str
    t_final: float
    dt: float
    record_dt: float
    dt_min: float
    state_limit: float
    rtol: float | None = None
    atol: float | None = None
    sample_period: float | None = None

    def simulate_kwargs(self) -> dict[str, Any]:
        kw: dict[str, Any] = {"method": self.method, "t_final": self.t_final, "dt": self.dt,
                              "record_dt": self.record_dt, "dt_min": self.dt_min, "state_limit": self.state_limit,
                              "sample_period": self.sample_period}
        if self.rtol is not None:
            kw["rtol"] = self.rtol
        if self.atol is not None:
            kw["atol"] = self.atol
        return kw


@dataclass(frozen=True, eq=False)
class Scenario:
    """One validated simulation run (immutable).

    Attributes:
        name, title, description: identification (``name`` is also the file stem of a shipped scenario).
        robot: the plant; controller: the controller (its nominal robot, if any, is ``controller.nominal``).
        actuator, reference: as passed to :func:`spacerobot.simulate`.
        q0, dq0: initial state [rad, rad/s]; solver: :class:`SolverSettings`.
        raw: the parsed TOML (a plain dict), from which :meth:`override` and :meth:`to_toml` work.
        source: where it was read from (a path or "<string>").
    """

    name: str
    title: str
    description: str
    robot: Robot
    controller: Controller
    actuator: Actuator
    reference: Reference
    q0: np.ndarray
    dq0: np.ndarray
    solver: SolverSettings
    raw: Mapping[str, Any]
    source: str = "<string>"

    @property
    def controller_type(self) -> str:
        return str(self.raw["controller"]["type"])

    @property
    def nominal(self) -> Robot | None:
        """The controller's nominal robot (None for controllers without a model)."""
        return getattr(self.controller, "nominal", None)

    @property
    def funnel(self) -> Any:
        """The controller's funnel (None for controllers without one)."""
        return getattr(self.controller, "funnel", None)

    def simulate(self, **overrides: Any) -> SimulationResult:
        """Run the scenario (keyword overrides go to :func:`spacerobot.simulate`)."""
        from ..sim import simulate

        kw = {"q0": self.q0, "dq0": self.dq0, "actuator": self.actuator, **self.solver.simulate_kwargs()}
        kw.update(overrides)
        res = simulate(self.robot, self.controller, self.reference, **kw)
        res.meta["scenario"] = {"name": self.name, "title": self.title, "source": self.source}
        return res

    def override(self, changes: Mapping[str, Any]) -> Scenario:
        """A new, re-validated scenario with dotted keys changed, e.g. ``{"solver.t_final": 3.0}``.

        A key whose table is absent from this scenario (e.g. ``controller.funnel.Ts`` for a PD scenario) is an
        error; use :meth:`has` to test first.
        """
        raw = _deep_copy(self.raw)
        for key, value in changes.items():
            parts = key.split(".")
            node = raw
            for p in parts[:-1]:
                if not isinstance(node.get(p), dict):
                    raise ConfigError(f"{self.name}: cannot override {key}: no table {p!r}")
                node = node[p]
            if parts[-1] not in node:
                raise ConfigError(f"{self.name}: cannot override {key}: no such key")
            node[parts[-1]] = value
        return from_dict(raw, source=self.source)

    def has(self, key: str) -> bool:
        """True if the dotted key exists in this scenario."""
        node: Any = self.raw
        for p in key.split("."):
            if not isinstance(node, dict) or p not in node:
                return False
            node = node[p]
        return True

    def to_toml(self) -> str:
        """The scenario as TOML text (the same data as the file, comments not kept); loads back identically."""
        return dumps_toml(self.raw)


def _deep_copy(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _deep_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deep_copy(v) for v in x]
    return x


# -- error formatting --------------------------------------------------------------------------------------
def _key_path(loc: tuple[Any, ...]) -> str:
    out = ""
    skip_next = False
    for i, part in enumerate(loc):
        if skip_next:
            skip_next = False
            continue
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        out += ("." if out else "") + str(part)
        # a discriminated union inserts the tag after the field name: drop it
        if part in ("controller", "reference") and i + 1 < len(loc) and \
                loc[i + 1] in CONTROLLER_TYPES + REFERENCE_TYPES:
            skip_next = True
        if part in ("nominal", "dead_zone", "saturation", "funnel", "network") and i + 1 < len(loc) and \
                loc[i + 1] in ("RobotSpec", "DeadZoneSpec", "SaturationSpec"):
            skip_next = True
    return out or "(top level)"


def _allowed_keys(loc: tuple[Any, ...], raw: Mapping[str, Any]) -> list[str]:
    """The keys allowed in the table that contains ``loc``'s last element."""
    model: Any = ScenarioSpec
    node: Any = raw
    parts = [p for p in loc[:-1]]
    i = 0
    while i < len(parts):
        p = parts[i]
        if isinstance(p, int):
            i += 1
            continue
        fld = model.model_fields.get(p) if isinstance(model, type) and issubclass(model, BaseModel) else None
        if fld is None:
            return []
        node = node.get(p, {}) if isinstance(node, Mapping) else {}
        ann = fld.annotation
        candidates = _models_in(ann)
        if len(candidates) > 1:  # discriminated union: pick by tag
            tag = node.get("type") if isinstance(node, Mapping) else None
            candidates = [c for c in candidates if _tag_of(c) == tag]
            if i + 1 < len(parts) and parts[i + 1] == tag:
                i += 1
        if not candidates:
            return []
        model = candidates[0]
        i += 1
    if isinstance(model, type) and issubclass(model, BaseModel):
        return list(model.model_fields)
    return []


def _models_in(ann: Any) -> list[type[BaseModel]]:
    import typing

    args = typing.get_args(ann)
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    out: list[type[BaseModel]] = []
    for a in args:
        out.extend(_models_in(a))
    return out


def _tag_of(model: type[BaseModel]) -> Any:
    import typing

    fld = model.model_fields.get("type")
    if fld is None:
        return None
    args = typing.get_args(fld.annotation)
    return args[0] if args else None


def _format_error(err: Mapping[str, Any], raw: Mapping[str, Any]) -> str:
    loc = tuple(err.get("loc", ()))
    path = _key_path(loc)
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    inp = err.get("input")
    if kind == "extra_forbidden":
        allowed = _allowed_keys(loc, raw)
        hint = f" (allowed here: {', '.join(allowed)})" if allowed else ""
        return f"{path}: unknown key{hint}"
    if kind == "missing":
        return f"{path}: missing (required)"
    if kind == "union_tag_not_found":
        return f"{path}.type: missing; choose one of {_tags_for(path)}"
    if kind == "union_tag_invalid":
        return f"{path}.type: {inp.get('type')!r} is not one of {_tags_for(path)}" if isinstance(inp, dict) \
            else f"{path}.type: invalid"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{path}: must be a table, got {_show(inp)}"
    if kind == "literal_error":
        return f"{path}: must be one of {ctx.get('expected', '?')}, got {_show(inp)}"
    if kind == "value_error":
        msg = str(err.get("msg", ""))
        return f"{path}: {msg.removeprefix('Value error, ')}"
    return f"{path}: {err.get('msg', 'invalid')}"


def _tags_for(path: str) -> str:
    return ", ".join(REFERENCE_TYPES if path.startswith("reference") else CONTROLLER_TYPES)


@contextmanager
def _at(path: str, keys: Iterable[str] = ()) -> Iterator[None]:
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


# -- stage 2: lengths and ranges the pydantic layer cannot know ----------------------------------------------
def _check(spec: ScenarioSpec) -> None:
    m = len(spec.robot.masses)
    names = coordinate_names(m) if m >= 1 else []
    per = f"one per coordinate: {', '.join(names)}"

    def need(path: str, vec: list[float] | None, what: str = per) -> None:
        if vec is not None and len(vec) != m:
            raise ConfigError(f"{path}: must have {m} entries ({what}), got {len(vec)}")

    def pos_scalar(path: str, x: float | None, strict: bool = True) -> None:
        if x is None:
            return
        if not math.isfinite(x) or (x <= 0 if strict else x < 0):
            raise ConfigError(f"{path}: must be a finite number {'>' if strict else '>='} 0, got {x!r}")

    if not re.match(NAME_PATTERN, spec.name):
        raise ConfigError(f"name: must match {NAME_PATTERN} (lower case, digits, underscores), got {spec.name!r}")
    if spec.schema_version != SCHEMA_VERSION:
        raise ConfigError(f"schema_version: this spacerobot reads version {SCHEMA_VERSION}, got "
                          f"{spec.schema_version}")
    if m < 2:
        raise ConfigError(f"robot.masses: must list the base and at least one link (>= 2 entries), got {m}")
    bodies = "one per body, base first, like robot.masses"
    for key in ("inertias", "lengths", "com_offsets"):
        need(f"robot.{key}", getattr(spec.robot, key), bodies)
    for key in ("b_right", "b_left", "h_right", "h_left"):
        need(f"actuator.dead_zone.{key}", getattr(spec.actuator.dead_zone, key))
    if spec.actuator.saturation is not None:
        need("actuator.saturation.lower", spec.actuator.saturation.lower)
        need("actuator.saturation.upper", spec.actuator.saturation.upper)
    c = spec.controller
    if hasattr(c, "nominal"):
        for key in ("masses", "inertias", "lengths", "com_offsets"):
            need(f"controller.nominal.{key}", getattr(c.nominal, key),
                 f"one per body: the controller's model of the same {m}-body robot")
    for key in ("kp", "kd", "lam", "ks", "k_sw", "K1", "K2", "K3", "K4", "gamma"):
        if key in type(c).model_fields:
            need(f"controller.{key}", getattr(c, key))
    if isinstance(c, PNNSpec):
        need("controller.kd", c.kd)
        need("controller.lam", c.lam)
    if isinstance(c, MBFTSpec):
        for key in ("b_right", "b_left", "h_right", "h_left"):
            need(f"controller.dead_zone.{key}", getattr(c.dead_zone, key))
    if hasattr(c, "funnel"):
        for key in type(c.funnel).model_fields:
            val = getattr(c.funnel, key)
            if isinstance(val, list):
                need(f"controller.funnel.{key}", val, f"a number for every joint, or {per}")
    r = spec.reference
    if isinstance(r, SumOfSinesSpec):
        for key in ("amplitude", "frequency", "phase"):
            rows = getattr(r, key)
            if len(rows) not in (1, m):
                raise ConfigError(f"reference.{key}: must have 1 row (shared) or {m} rows ({per}), got {len(rows)}")
            widths = {len(row) for row in rows}
            if len(widths) != 1 or 0 in widths:
                raise ConfigError(f"reference.{key}: every row must list the same, non-zero number of terms")
        need("reference.offset", r.offset)
    else:
        need("reference.start", r.start)
        need("reference.goal", r.goal)
    need("initial_state.q0", spec.initial_state.q0)
    need("initial_state.dq0", spec.initial_state.dq0)
    s = spec.solver
    for key in ("t_final", "dt", "record_dt", "dt_min", "state_limit", "rtol", "atol", "sample_period"):
        pos_scalar(f"solver.{key}", getattr(s, key))
    if s.dt > s.t_final:
        raise ConfigError(f"solver.dt: {s.dt} s must not exceed solver.t_final = {s.t_final} s")
    if s.record_dt > s.t_final:
        raise ConfigError(f"solver.record_dt: {s.record_dt} s must not exceed solver.t_final = {s.t_final} s")
    if s.dt_min > s.dt:
        raise ConfigError(f"solver.dt_min: {s.dt_min} s must not exceed solver.dt = {s.dt} s")
    if s.method == "rk4":
        for key in ("rtol", "atol"):
            if getattr(s, key) is not None:
                raise ConfigError(f"solver.{key}: only used by method = \"dopri5\"; remove it for rk4")
        for key, val in (("t_final", s.t_final), ("record_dt", s.record_dt)) + (
                (("sample_period", s.sample_period),) if s.sample_period is not None else ()):
            k = val / s.dt
            if abs(k - round(k)) > 1e-6 * max(1.0, k):
                raise ConfigError(f"solver.{key}: {val} s must be a whole multiple of solver.dt = {s.dt} s "
                                  "with rk4")
    else:
        for key in ("rtol", "atol"):
            if getattr(s, key) is None:
                raise ConfigError(f"solver.{key}: missing (required for method = \"dopri5\")")
        if s.sample_period is not None:
            raise ConfigError("solver.sample_period: the zero-order hold needs method = \"rk4\"")


# -- stage 3: frozen objects ------------------------------------------------------------------------------------
_MODULES = {"Funnel": "funnel", "RBFNetwork": "rbf", "PD": "pd", "SMC": "smc", "MBFT": "mbft", "NNFT": "nnft",
            "PNN": "pnn"}


def control_class(name: str) -> Any:
    """A class of :mod:`spacerobot.control` by name (from the package, or its defining module)."""
    import importlib

    from .. import control

    obj = getattr(control, name, None)
    if obj is None:
        try:
            obj = getattr(importlib.import_module(f"spacerobot.control.{_MODULES[name]}"), name, None)
        except ImportError:
            obj = None
    if obj is None:
        raise ConfigError(f"this spacerobot has no controller class {name}")
    return obj


def _robot(spec: RobotSpec, path: str) -> Robot:
    with _at(path, RobotSpec.model_fields):
        return Robot(masses=spec.masses, inertias=spec.inertias, lengths=spec.lengths,
                     com_offsets=spec.com_offsets)


def _dead_zone(spec: DeadZoneSpec, path: str) -> DeadZone:
    with _at(path, DeadZoneSpec.model_fields):
        return DeadZone(spec.b_right, spec.b_left, spec.h_right, spec.h_left)


def _funnel(spec: FunnelSpec, path: str) -> Any:
    Funnel = control_class("Funnel")
    kw = spec.model_dump()
    if isinstance(kw["order"], float):
        if kw["order"] != round(kw["order"]):
            raise ConfigError(f"{path}.order: must be an integer >= 1, got {kw['order']}")
        kw["order"] = round(kw["order"])
    with _at(path, FunnelSpec.model_fields):
        return Funnel(**kw)


def _network(spec: NetworkSpec, path: str) -> Any:
    RBFNetwork = control_class("RBFNetwork")
    if spec.n_nodes < 1:
        raise ConfigError(f"{path}.n_nodes: must be >= 1, got {spec.n_nodes}")
    if len(spec.centres) != spec.n_nodes:
        raise ConfigError(f"{path}.centres: must have n_nodes = {spec.n_nodes} entries (one level or one row per "
                          f"node), got {len(spec.centres)}")
    with _at(path, NetworkSpec.model_fields):
        return RBFNetwork(centres=spec.centres, width=spec.width, n_nodes=spec.n_nodes, inputs=tuple(spec.inputs))


def _controller(spec: Any, m: int) -> Controller:
    path = "controller"
    keys = [k for k in type(spec).model_fields if k != "type"]
    if isinstance(spec, PDSpec):
        with _at(path, keys):
            ctrl: Controller = control_class("PD")(kp=spec.kp, kd=spec.kd)
    elif isinstance(spec, SMCSpec):
        nominal = _robot(spec.nominal, "controller.nominal")
        with _at(path, keys):
            ctrl = control_class("SMC")(nominal=nominal, lam=spec.lam, ks=spec.ks, k_sw=spec.k_sw,
                               switching=spec.switching, boundary=spec.boundary)
    elif isinstance(spec, MBFTSpec):
        nominal = _robot(spec.nominal, "controller.nominal")
        funnel = _funnel(spec.funnel, "controller.funnel")
        dz = _dead_zone(spec.dead_zone, "controller.dead_zone")
        with _at(path, keys):
            ctrl = control_class("MBFT")(nominal=nominal, funnel=funnel, K1=spec.K1, K2=spec.K2, K3=spec.K3, K4=spec.K4,
                                c_eta=spec.c_eta, c_e2=spec.c_e2, dead_zone=dz)
    elif isinstance(spec, NNFTSpec):
        funnel = _funnel(spec.funnel, "controller.funnel")
        net = _network(spec.network, "controller.network")
        with _at(path, keys):
            ctrl = control_class("NNFT")(funnel=funnel, K1=spec.K1, K2=spec.K2, K3=spec.K3, K4=spec.K4,
                                         gamma=spec.gamma, sigma_w=spec.sigma_w, network=net, c_eta=spec.c_eta,
                                         c_e2=spec.c_e2)
    elif isinstance(spec, PNNSpec):
        nominal = _robot(spec.nominal, "controller.nominal")
        net = _network(spec.network, "controller.network")
        with _at(path, keys):
            ctrl = control_class("PNN")(nominal=nominal, network=net, kd=spec.kd, lam=spec.lam, gamma_h=spec.gamma_h,
                               Gamma=spec.Gamma)
    else:  # pragma: no cover - the union is closed
        raise ConfigError(f"controller.type: unknown {spec!r}")
    with _at(path, keys):
        ctrl.check_compatible(m)
    return ctrl


def _reference(spec: Any) -> Reference:
    with _at("reference", type(spec).model_fields):
        if isinstance(spec, SumOfSinesSpec):
            return SumOfSines(spec.amplitude, spec.frequency, spec.phase, spec.offset)
        return Quintic(spec.start, spec.goal, t_end=spec.t_end, t_start=spec.t_start)


def from_dict(raw: Mapping[str, Any], *, source: str = "<string>") -> Scenario:
    """Validate a parsed scenario (a dict as read from TOML) and build the :class:`Scenario`."""
    prefix = f"{source}: " if source else ""
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError(f"{prefix}the scenario is empty (expected the tables robot, actuator, controller, "
                          "reference, initial_state and solver)")
    try:
        spec = ScenarioSpec.model_validate(dict(raw))
    except ValidationError as exc:
        errs = exc.errors()
        msgs = [_format_error(e, raw) for e in errs]
        more = f" (and {len(msgs) - 3} more)" if len(msgs) > 3 else ""
        raise ConfigError(prefix + "; ".join(msgs[:3]) + more) from None
    try:
        _check(spec)
        m = len(spec.robot.masses)
        robot = _robot(spec.robot, "robot")
        dz = _dead_zone(spec.actuator.dead_zone, "actuator.dead_zone")
        sat = None
        if spec.actuator.saturation is not None:
            with _at("actuator.saturation", SaturationSpec.model_fields):
                sat = Saturation(upper=spec.actuator.saturation.upper, lower=spec.actuator.saturation.lower)
        actuator = Actuator(dead_zone=dz, saturation=sat)
        controller = _controller(spec.controller, m)
        reference = _reference(spec.reference)
        s = spec.solver
        solver = SolverSettings(method=s.method, t_final=s.t_final, dt=s.dt, record_dt=s.record_dt,
                                dt_min=s.dt_min, state_limit=s.state_limit, rtol=s.rtol, atol=s.atol,
                                sample_period=s.sample_period)
        with _at("reference"):
            reference.pack(m)
            if s.t_final > reference.duration_limit() * (1 + 1e-12):
                raise ConfigError(f"runs past the end of the reference (solver.t_final = {s.t_final} s)")
    except ConfigError as exc:
        raise ConfigError(prefix + str(exc)) from None
    q0 = np.array(spec.initial_state.q0)
    dq0 = np.array(spec.initial_state.dq0)
    q0.setflags(write=False)
    dq0.setflags(write=False)
    return Scenario(name=spec.name, title=spec.title, description=spec.description, robot=robot,
                    controller=controller, actuator=actuator, reference=reference, q0=q0, dq0=dq0,
                    solver=solver, raw=_deep_copy(dict(raw)), source=source)


def loads(text: str, *, source: str = "<string>") -> Scenario:
    """Parse and validate scenario TOML text."""
    prefix = f"{source}: " if source else ""
    if not text.strip():
        raise ConfigError(f"{prefix}the file is empty (expected a scenario in TOML)")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{prefix}not valid TOML: {exc}") from None
    return from_dict(raw, source=source)


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file; every problem is one ConfigError naming the file and the key."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: no such file")
    if not p.is_file():
        raise ConfigError(f"{p}: not a file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not valid TOML: the file is not UTF-8 text") from None
    return loads(text, source=p.name)


# -- a small TOML writer for the restricted structure of scenarios ------------------------------------------------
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
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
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
