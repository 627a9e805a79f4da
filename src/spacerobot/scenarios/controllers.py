"""Everything controller-specific in scenario files: the ``[controller]`` sections and building the controller.

The rest of the scenario machinery treats ``[controller]`` as an opaque table and reaches it only through three
functions, called in this order while a file is loaded:

1. :func:`controller_spec_errors` (keys and types; the messages join those of the other sections),
2. :func:`check_controller` (lengths against the robot's ``m`` coordinates),
3. :func:`build_controller` (the frozen :class:`~spacerobot.control.base.Controller`; its own validation rejects
   impossible values).

Each takes the raw table as read from TOML. Two kinds of ``type``:

* the built-in names below have strict pydantic specs here (exact types, every key named in errors);
* any other ``type`` names a :class:`~spacerobot.control.base.Controller` class by its import path
  (``"package.module:Class"``) or by the ``type_name`` it registered: the table goes to that class's
  ``from_dict``, so the class validates its own parameters, and its errors are reported under ``controller.``
  with the key they name. An import that fails is a one-line error. No edit here is needed for a new controller.

The types: ``pd`` (:class:`~spacerobot.control.PD`: ``kp``, ``kd``), ``smc`` (``[controller.nominal]``, ``lam``,
``ks``, ``k_sw``, ``switching``, ``boundary``), ``mbft`` (``[controller.nominal]``, ``[controller.funnel]``,
``[controller.dead_zone]``, ``K1``-``K4``, ``c_eta``, ``c_e2``), ``nnft`` (``[controller.funnel]``,
``[controller.network]``, ``K1``-``K4``, ``gamma``, ``sigma_w``, ``c_eta``, ``c_e2``) and ``pnn``
(``[controller.nominal]``, ``[controller.network]``, ``kd``, ``lam``, ``gamma_h``, ``Gamma``).
``[controller.dead_zone]`` is the dead zone MBFT inverts; left out, it is the plant's ``[actuator.dead_zone]``.

Gains (``kp``, ``kd``, ``lam``, ``ks``, ``k_sw``, ``K1``-``K4``, ``gamma``) are one number for every coordinate
(broadcast to the robot's m coordinates) or a list of m; ``sigma_w`` likewise (kept as written). A list of another
length is an error naming the key and both lengths.

Presets (:func:`preset_names`): ``preset = "NAME"`` instead of the gains builds the controller with the class's
classmethod of that name, e.g. ``type = "pd"``, ``preset = "default"`` is ``PD.default(robot, wn, zeta)``:

* the robot the preset is designed for is ``[controller.nominal]``: required for the types with a model (smc,
  mbft, pnn: it is also their model); optional for pd and nnft, whose preset is then designed for the plant
  ``[robot]`` itself (:func:`~spacerobot.scenarios.scenario_notes` says so);
* the preset's own parameters (PD.default's ``wn`` [rad/s], ``zeta`` [-]) are keys of ``[controller]``;
* every other key that the table gives **overrides** the preset's value (like ``NNFT.strong(K3=...)`` in Python):
  ``preset = "strong"`` with ``K3 = 15.0`` is the strong preset with K3 = 15 N m on every coordinate. A partial
  ``[controller.funnel]`` or ``[controller.network]`` changes only the keys it gives;
* MBFT's inverted dead zone is the plant's unless ``[controller.dead_zone]`` is given, as without a preset.

A preset that does not fit the robot (e.g. one with three-entry gains on a 4-link arm) is a one-line error on
``controller.preset`` naming the gain and both lengths; overriding that gain fixes it.

Why ~500 lines: it is the one place that knows the built-in controllers' scenario tables (five strict pydantic
specs with their length checks and builders), so that the rest of the scenario machinery knows none of them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, create_model

from ..actuators import DeadZone
from ..control.base import Controller, builtin_names, config_from_table
from ..control.base import controller_class as controller_class_by_name
from ..errors import ConfigError
from ..model import Robot
from .build import broadcast, dead_zone, need_length, need_per_coordinate, per_coordinate, robot
from .errors import at, format_errors
from .specs import DeadZoneSpec, RobotSpec
from .types import Int, IntOrVec, Levels, Num, NumOrVec, Spec, Text, Texts, show

__all__ = ["CONTROLLER_TYPES", "PRESET_CANDIDATES", "build_controller", "check_controller", "control_class",
           "controller_spec_errors", "preset_names"]

CONTROLLER_TYPES = ("pd", "smc", "mbft", "nnft", "pnn")


class FunnelSpec(Spec):
    """``[controller.funnel]`` (eq. 11-12): each entry one number for every joint, or one per coordinate."""

    Ts: NumOrVec
    sigma: NumOrVec
    order: IntOrVec
    lower_offset: NumOrVec
    lower_amplitude: NumOrVec
    upper_offset: NumOrVec
    upper_amplitude: NumOrVec
    frequency: NumOrVec


class NetworkSpec(Spec):
    """``[controller.network]``: the RBF network (eq. 4-5)."""

    n_nodes: Int
    width: NumOrVec
    inputs: Texts
    centres: Levels


class PDSpec(Spec):
    type: Literal["pd"]
    kp: NumOrVec
    kd: NumOrVec


class SMCSpec(Spec):
    type: Literal["smc"]
    nominal: RobotSpec
    lam: NumOrVec
    ks: NumOrVec
    k_sw: NumOrVec
    switching: Literal["sign", "saturation", "tanh"]
    boundary: Num


class MBFTSpec(Spec):
    type: Literal["mbft"]
    nominal: RobotSpec
    funnel: FunnelSpec
    dead_zone: DeadZoneSpec | None = None  #: the dead zone MBFT inverts; default: the plant's
    K1: NumOrVec
    K2: NumOrVec
    K3: NumOrVec
    K4: NumOrVec
    c_eta: Num
    c_e2: Num


class NNFTSpec(Spec):
    type: Literal["nnft"]
    funnel: FunnelSpec
    network: NetworkSpec
    K1: NumOrVec
    K2: NumOrVec
    K3: NumOrVec
    K4: NumOrVec
    gamma: NumOrVec
    sigma_w: NumOrVec
    c_eta: Num
    c_e2: Num


class PNNSpec(Spec):
    type: Literal["pnn"]
    nominal: RobotSpec
    network: NetworkSpec
    kd: NumOrVec
    lam: NumOrVec
    gamma_h: Num
    Gamma: Num


ControllerSpec = Annotated[PDSpec | SMCSpec | MBFTSpec | NNFTSpec | PNNSpec, Field(discriminator="type")]
_SPECS: dict[str, type[Spec]] = {"pd": PDSpec, "smc": SMCSpec, "mbft": MBFTSpec, "nnft": NNFTSpec, "pnn": PNNSpec}

#: Per-coordinate gains: one number for every coordinate (broadcast to the robot's m coordinates when the
#: controller is built) or one per coordinate, checked against m.
_GAINS = ("kp", "kd", "lam", "ks", "k_sw", "K1", "K2", "K3", "K4", "gamma")
#: Per-coordinate values kept as written (one number stays one number in the controller): lengths checked only.
_PER_COORDINATE = ("sigma_w",)
#: Controller types with a model of the robot (``[controller.nominal]`` is required, also with a preset).
_MODEL_BASED = ("smc", "mbft", "pnn")
_CLASSES = {"pd": "PD", "smc": "SMC", "mbft": "MBFT", "nnft": "NNFT", "pnn": "PNN"}

#: ``[controller] preset = NAME`` names a classmethod of the controller's class; these are the names it may use.
#: The presets of a type are those its class has (:func:`preset_names`): today ``PD.default``, ``SMC.default``,
#: ``PNN.default``, ``MBFT.paper`` and ``NNFT.paper``/``NNFT.strong`` (the last three sized to the robot).
PRESET_CANDIDATES = ("default", "paper", "strong")


class _Table(Spec):
    """Wrapper so that error locations start with ``controller``, as in the file."""

    controller: ControllerSpec


# -- presets -----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Preset:
    """A preset's classmethod and what it takes: the robot (its first parameter), named parameters, changes."""

    cls: Any
    name: str
    robot_arg: bool  #: the method's first parameter is the robot it designs the gains for
    params: tuple[str, ...]  #: its own named parameters that are not controller keys (e.g. PD.default's wn, zeta)
    field_params: tuple[str, ...]  #: controller keys it takes by name
    takes_changes: bool  #: it takes ``**changes`` (controller keys passed through to the constructor)

    @property
    def label(self) -> str:
        return f"{self.cls.__name__}.{self.name}"


def _class_presets(cls: type) -> tuple[str, ...]:
    """The :data:`PRESET_CANDIDATES` a controller class has as classmethods."""
    return tuple(n for n in PRESET_CANDIDATES if isinstance(inspect.getattr_static(cls, n, None), classmethod))


def _preset_signature(fn: Any) -> tuple[bool, list[str], bool]:
    """A preset classmethod's parameters: (its first one takes the robot the gains are designed for, the names of
    the others, it takes ``**changes``)."""
    ps = list(inspect.signature(fn).parameters.values())
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    robot_arg = bool(ps) and ps[0].kind in positional and (ps[0].name in ("robot", "nominal")
                                                          or ps[0].default is inspect.Parameter.empty)
    rest = ps[1:] if robot_arg else ps
    named = [p.name for p in rest if p.kind in (*positional, inspect.Parameter.KEYWORD_ONLY)]
    return robot_arg, named, any(p.kind == inspect.Parameter.VAR_KEYWORD for p in rest)


def preset_names(ctype: str) -> tuple[str, ...]:
    """The presets of a built-in controller type: the :data:`PRESET_CANDIDATES` its class has as classmethods."""
    return _class_presets(control_class(_CLASSES[ctype]))


def _is_preset(table: Mapping[str, Any]) -> bool:
    return "preset" in table and table.get("type") in CONTROLLER_TYPES


def _preset(table: Mapping[str, Any], path: str) -> _Preset:
    """The preset a ``[controller]`` table names; a one-line ConfigError if the type has no such preset."""
    ctype, name = table["type"], table["preset"]
    names = preset_names(ctype)
    choice = f"one of {', '.join(names)}" if names else "none: this type has no preset, write the gains out"
    if not isinstance(name, str):
        raise ConfigError(f"{path}.preset: must be a string ({choice}), got {show(name)}")
    if name not in names:
        raise ConfigError(f"{path}.preset: {name!r} is not a preset of {ctype}; choose {choice}")
    cls = control_class(_CLASSES[ctype])
    robot_arg, named, takes_changes = _preset_signature(getattr(cls, name))
    fields = set(_SPECS[ctype].model_fields)
    return _Preset(cls=cls, name=name, robot_arg=robot_arg, params=tuple(n for n in named if n not in fields),
                   field_params=tuple(n for n in named if n in fields), takes_changes=takes_changes)


@functools.cache
def _partial(model: type[Spec]) -> type[Spec]:
    """``model`` with every key optional (left out: None, the preset's value)."""
    fields: dict[str, Any] = {k: (f.rebuild_annotation(), None) for k, f in model.model_fields.items()}
    return create_model(f"{model.__name__.removesuffix('Spec')}PresetSpec", __base__=Spec, **fields)


@functools.cache
def _preset_table(ctype: str, params: tuple[str, ...]) -> type[Spec]:
    """The wrapper model of a ``[controller]`` with a preset: every key optional but ``type`` and ``preset`` (and
    ``nominal`` for the types with a model), sub-tables partial, plus the preset's own parameters."""
    base = _SPECS[ctype]
    fields: dict[str, Any] = {"type": (base.model_fields["type"].rebuild_annotation(), ...), "preset": (Text, ...)}
    for k, f in base.model_fields.items():
        if k == "type":
            continue
        ann = {"funnel": _partial(FunnelSpec), "network": _partial(NetworkSpec)}.get(k, f.rebuild_annotation())
        fields[k] = (ann, ... if k == "nominal" else None)
    if ctype not in _MODEL_BASED:
        fields["nominal"] = (RobotSpec, None)  # the robot the preset designs the gains for (default: the plant)
    for k in params:
        fields[k] = (NumOrVec, None)
    spec = create_model(f"{base.__name__.removesuffix('Spec')}PresetSpec", __base__=Spec, **fields)
    return create_model("_PresetTable", __base__=Spec, controller=(spec, ...))


def _parse_any(table: Mapping[str, Any], path: str) -> tuple[Any, _Preset | None, type[Spec]]:
    """(the validated spec, its preset or None, the wrapper model it was validated with)."""
    if _is_preset(table):
        pre = _preset(table, path)
        wrapper = _preset_table(table["type"], pre.params)
        return wrapper.model_validate({"controller": dict(table)}).controller, pre, wrapper
    return _Table.model_validate({"controller": dict(table)}).controller, None, _Table


def _parse(table: Mapping[str, Any]) -> Any:
    return _parse_any(table, "controller")[0]


def _given(spec: Any) -> dict[str, Any]:
    """The keys a preset table gives (left-out keys are None), without ``type`` and ``preset``."""
    return {k: v for k, v in spec if v is not None and k not in ("type", "preset")}


def _rename(msg: str, path: str) -> str:
    return path + msg[len("controller"):] if path != "controller" and msg.startswith("controller") else msg


def _plugin(table: Mapping[str, Any]) -> bool:
    """True for a ``[controller]`` whose type is not one of the built-in specs (a class found by import path)."""
    return isinstance(table.get("type"), str) and table["type"] not in CONTROLLER_TYPES


def _plugin_class(table: Mapping[str, Any], path: str) -> type[Controller]:
    try:
        cls = controller_class_by_name(table["type"])
    except ConfigError as exc:
        raise ConfigError(f"{path}.type: {exc}") from None
    if cls.__module__.startswith("spacerobot.") and cls.type_name != table["type"]:  # a built-in, by import path
        raise ConfigError(f"{path}.type: {table['type']!r} is the built-in {cls.__name__}: write type = "
                          f"\"{cls.type_name}\" (its scenario table is checked key by key)")
    return cls


def controller_spec_errors(table: Mapping[str, Any], path: str = "controller") -> list[str]:
    """The key and type problems of a ``[controller]`` table, one ``path.key: ...`` message each ([] if none)."""
    if not isinstance(table.get("type"), str):  # the same choices as for an unknown name (pydantic's list lacks some)
        got = "missing" if "type" not in table else f"must be a string, got {show(table['type'])}"
        return [f"{path}.type: {got}; choose one of {builtin_names()} or an import path 'package.module:Class'"]
    if _plugin(table):
        try:
            _plugin_class(table, path)
        except ConfigError as exc:
            return [str(exc)]
        return []
    wrapper: type[Spec] = _Table
    try:
        if _is_preset(table):
            wrapper = _preset_table(table["type"], _preset(table, path).params)
        _parse_any(table, path)
    except ConfigError as exc:
        return [str(exc)]
    except ValidationError as exc:
        return [_rename(m, path) for m in format_errors(exc, wrapper, {"controller": table})]
    return []


def check_controller(table: Mapping[str, Any], m: int, path: str = "controller") -> None:
    """Check the lengths of a valid ``[controller]`` table against a robot with ``m`` coordinates.

    Every per-coordinate value may be one number (for every coordinate) or a list of m; a list of another length
    is an error naming the key and both lengths. With a preset, only the keys given are checked here.
    """
    if _plugin(table):  # the class checks its own lengths (check_compatible) when it is built
        return
    c, pre, _ = _parse_any(table, path)
    nominal = getattr(c, "nominal", None)
    if nominal is not None:
        what = "the controller's model" if table["type"] in _MODEL_BASED else "the robot the preset is designed for"
        for key in RobotSpec.model_fields:
            need_length(f"{path}.nominal.{key}", getattr(nominal, key), m,
                        f"one per body: {what} of the same {m}-body robot")
    for key in (*_GAINS, *_PER_COORDINATE):
        if key in type(c).model_fields:
            need_per_coordinate(f"{path}.{key}", getattr(c, key), m)
    if pre is not None:
        for key in pre.params:
            need_per_coordinate(f"{path}.{key}", getattr(c, key), m)
    dz = getattr(c, "dead_zone", None)
    if dz is not None:
        for key in DeadZoneSpec.model_fields:
            need_per_coordinate(f"{path}.dead_zone.{key}", getattr(dz, key), m)
    funnel = getattr(c, "funnel", None)
    if funnel is not None:
        for key in FunnelSpec.model_fields:
            val = getattr(funnel, key)
            if isinstance(val, list):
                need_length(f"{path}.funnel.{key}", val, m, f"a number for every joint, or {per_coordinate(m)}")


# -- building --------------------------------------------------------------------------------------------------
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


def _funnel(spec: FunnelSpec, path: str) -> Any:
    with at(path, FunnelSpec.model_fields):
        return control_class("Funnel")(**spec.model_dump())


def _network(spec: NetworkSpec, path: str) -> Any:
    if spec.n_nodes < 1:
        raise ConfigError(f"{path}.n_nodes: must be >= 1, got {spec.n_nodes}")
    if len(spec.centres) != spec.n_nodes:
        raise ConfigError(f"{path}.centres: must have n_nodes = {spec.n_nodes} entries (one level or one row per "
                          f"node), got {len(spec.centres)}")
    with at(path, NetworkSpec.model_fields):
        return control_class("RBFNetwork")(centres=spec.centres, width=spec.width, n_nodes=spec.n_nodes,
                                           inputs=tuple(spec.inputs))


def _gain(value: float | list[float], m: int) -> list[float]:
    """A gain given as one number for every coordinate, as m entries (a list is kept as it is)."""
    return broadcast(value, m)


def build_controller(table: Mapping[str, Any], m: int, path: str = "controller", *,
                     plant_dead_zone: DeadZone | None = None, plant: Robot | None = None) -> Controller:
    """The controller of a valid, length-checked ``[controller]`` table, for a robot with ``m`` coordinates.

    ``plant_dead_zone`` (the plant's ``[actuator.dead_zone]``) is the default of a controller that inverts a dead
    zone (MBFT's ``[controller.dead_zone]``). ``plant`` (the plant's ``[robot]``) is the robot a preset of a
    controller without a model (PD, NNFT) designs its gains for when the table has no ``[controller.nominal]``.
    Gains given as one number are broadcast to the m coordinates.
    """
    if _plugin(table):
        return _build_plugin(table, m, path, plant)
    spec, pre, _ = _parse_any(table, path)
    if pre is not None:
        return _build_preset(spec, pre, m, path, plant_dead_zone=plant_dead_zone, plant=plant)
    keys = [k for k in type(spec).model_fields if k != "type"]
    if isinstance(spec, PDSpec):
        with at(path, keys):
            ctrl: Controller = control_class("PD")(kp=_gain(spec.kp, m), kd=_gain(spec.kd, m))
    elif isinstance(spec, SMCSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        with at(path, keys):
            ctrl = control_class("SMC")(nominal=nominal, lam=_gain(spec.lam, m), ks=_gain(spec.ks, m),
                                        k_sw=_gain(spec.k_sw, m), switching=spec.switching, boundary=spec.boundary)
    elif isinstance(spec, MBFTSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        funnel = _funnel(spec.funnel, f"{path}.funnel")
        dz = plant_dead_zone if spec.dead_zone is None else dead_zone(spec.dead_zone, f"{path}.dead_zone", m)
        with at(path, keys):
            ctrl = control_class("MBFT")(nominal=nominal, funnel=funnel, K1=_gain(spec.K1, m), K2=_gain(spec.K2, m),
                                         K3=_gain(spec.K3, m), K4=_gain(spec.K4, m), c_eta=spec.c_eta,
                                         c_e2=spec.c_e2, dead_zone=dz)
    elif isinstance(spec, NNFTSpec):
        funnel = _funnel(spec.funnel, f"{path}.funnel")
        net = _network(spec.network, f"{path}.network")
        with at(path, keys):
            ctrl = control_class("NNFT")(funnel=funnel, K1=_gain(spec.K1, m), K2=_gain(spec.K2, m),
                                         K3=_gain(spec.K3, m), K4=_gain(spec.K4, m), gamma=_gain(spec.gamma, m),
                                         sigma_w=spec.sigma_w, network=net, c_eta=spec.c_eta, c_e2=spec.c_e2)
    elif isinstance(spec, PNNSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        net = _network(spec.network, f"{path}.network")
        with at(path, keys):
            ctrl = control_class("PNN")(nominal=nominal, network=net, kd=_gain(spec.kd, m), lam=_gain(spec.lam, m),
                                        gamma_h=spec.gamma_h, Gamma=spec.Gamma)
    else:  # pragma: no cover - the union is closed
        raise ConfigError(f"{path}.type: unknown {spec!r}")
    with at(path, keys):
        ctrl.check_compatible(m)
    return ctrl


def _preset_error(exc: ConfigError, pre: _Preset, given: Mapping[str, Any], path: str) -> ConfigError:
    """A ConfigError of building a preset: on the key it names if the table gives that key, else on the preset."""
    msg = str(exc)
    for key in sorted(given, key=len, reverse=True):
        if msg.startswith(key + " "):
            return ConfigError(f"{path}.{key}: {msg[len(key) + 1:]}")
    return ConfigError(f"{path}.preset: {pre.label}: {msg}")


def _build_preset(spec: Any, pre: _Preset, m: int, path: str, *, plant_dead_zone: DeadZone | None,
                  plant: Robot | None) -> Controller:
    """``cls.<preset>(design robot, **parameters)``, then every key the table gives overrides the preset's value.

    A partial ``[controller.funnel]`` or ``[controller.network]`` changes only the keys it gives. MBFT's dead zone is
    the plant's unless ``[controller.dead_zone]`` is given, as without a preset.
    """
    given = _given(spec)
    if spec.nominal is not None:
        design = robot(spec.nominal, f"{path}.nominal")
    elif plant is not None:
        design = plant
    else:
        raise ConfigError(f"{path}.preset: no robot to design the gains for (give [{path}.nominal])")
    params: dict[str, Any] = {}
    for k in pre.params:
        v = getattr(spec, k)
        if v is not None:
            params[k] = np.asarray(v, dtype=np.float64) if isinstance(v, list) else v
    changes: dict[str, Any] = {}
    for k, v in given.items():
        if k in ("nominal", "funnel", "network", "dead_zone") or k in pre.params:
            continue
        changes[k] = _gain(v, m) if k in _GAINS else v
    if "dead_zone" in given:
        changes["dead_zone"] = dead_zone(spec.dead_zone, f"{path}.dead_zone", m)
    elif pre.cls.__name__ == "MBFT":
        changes["dead_zone"] = plant_dead_zone
    args = (design,) if pre.robot_arg else ()
    method = getattr(pre.cls, pre.name)

    def call(**kw: Any) -> Controller:
        direct = {k: v for k, v in kw.items() if pre.takes_changes or k in pre.field_params}
        late = {k: v for k, v in kw.items() if k not in direct}
        try:
            ctrl = method(*args, **params, **direct)
            return ctrl.replace(**late) if late else ctrl
        except ConfigError as exc:
            raise _preset_error(exc, pre, given, path) from None
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{path}.preset: {pre.label}: {exc}") from None

    for sub in ("funnel", "network"):
        part = getattr(spec, sub, None)
        if part is None:
            continue
        mine = {k: v for k, v in part if v is not None}
        base = getattr(call(**{k: v for k, v in changes.items() if k not in ("funnel", "network")}), sub).to_dict()
        if sub == "network" and "n_nodes" in mine and "centres" not in mine:
            base["centres"] = None  # the default levels of the new number of nodes
        cls_name = "Funnel" if sub == "funnel" else "RBFNetwork"
        merged = {**base, **mine}
        if sub == "network":
            merged["inputs"] = tuple(merged["inputs"])
        with at(f"{path}.{sub}", type(part).model_fields):
            changes[sub] = control_class(cls_name)(**merged)
    ctrl = call(**changes)
    try:
        ctrl.check_compatible(m)
    except ConfigError as exc:
        raise _preset_error(exc, pre, given, path) from None
    return ctrl


def _robot_tables(cls: type[Controller], table: Mapping[str, Any], path: str) -> dict[str, Any]:
    """``table`` with each sub-table of a field annotated as a Robot built as a ``[robot]`` section is (every key
    checked and named in errors, e.g. ``controller.nominal.mass: unknown key``)."""
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # unresolvable annotations: leave the tables to the class
        hints = {}
    out = dict(table)
    for key, value in table.items():
        hint = hints.get(key)
        if isinstance(value, dict) and (hint is Robot or Robot in typing.get_args(hint)):
            out[key] = _robot_from_table(value, f"{path}.{key}")
    return out


def _robot_from_table(value: Mapping[str, Any], where: str) -> Robot:
    """A ``[robot]``-like sub-table (e.g. ``[controller.nominal]``) as a Robot, its problems named by key."""
    wrapper = create_model("_RobotTable", __base__=Spec, section=(RobotSpec, ...))
    try:
        spec = wrapper.model_validate({"section": value}).section
    except ValidationError as exc:
        msgs = format_errors(exc, wrapper, {"section": value})
        raise ConfigError("; ".join(where + m.removeprefix("section") for m in msgs)) from None
    return robot(spec, where)


def _plugin_preset(cls: type[Controller], table: Mapping[str, Any], path: str, plant: Robot | None) -> Controller:
    """``cls.<preset>(robot, **its parameters)`` then ``.replace(**the other keys)``: a user's class has presets
    as the built-in ones do (the classmethods named in :data:`PRESET_CANDIDATES`). The robot passed (if the
    method's first parameter takes one) is ``[controller.nominal]``, else the plant."""
    name = table["preset"]
    names = _class_presets(cls)
    choice = f"one of {', '.join(names)}" if names else f"none: {cls.__name__} has no preset, write its parameters out"
    if not isinstance(name, str) or name not in names:
        raise ConfigError(f"{path}.preset: {name!r} is not a preset of {cls.__name__}; choose {choice}")
    method = getattr(cls, name)
    robot_arg, named, takes_any = _preset_signature(method)
    own = set(named)
    kw = {k: v for k, v in table.items() if k not in ("type", "preset")}
    args: tuple[Any, ...] = ()
    if robot_arg:
        design = kw.pop("nominal", None) if "nominal" not in own else kw.get("nominal")
        if design is None:
            design = plant
        if design is None:
            raise ConfigError(f"{path}.preset: no robot to design the gains for (give [{path}.nominal])")
        if isinstance(design, Mapping):  # [controller.nominal] of a class without a Robot field: the preset's robot
            design = _robot_from_table(design, f"{path}.nominal")
            if "nominal" in own:
                kw["nominal"] = design
        args = (design,)
    direct = {k: v for k, v in kw.items() if takes_any or k in own}
    late = {k: v for k, v in kw.items() if k not in direct}
    ctrl = method(*args, **direct)
    if late:
        fields = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
        unknown = sorted(set(late) - fields)
        if unknown:
            raise ConfigError(f"unknown {cls.__name__}.{name} parameter(s) {unknown}; expected some of "
                              f"{sorted(own | fields)}")
        hints = typing.get_type_hints(cls)
        ctrl = ctrl.replace(**{k: config_from_table(k, hints.get(k), v) if isinstance(v, dict) else v
                               for k, v in late.items()})
    return ctrl


def _build_plugin(table: Mapping[str, Any], m: int, path: str, plant: Robot | None = None) -> Controller:
    """A controller class found by import path, built by its own ``from_dict`` (its own validation), or by one
    of its presets (``preset = "default"``: :func:`_plugin_preset`)."""
    cls = _plugin_class(table, path)
    fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []

    def located(exc: ConfigError) -> ConfigError:
        msg = str(exc)
        if msg.startswith(path + ".") or msg.startswith(path + ":"):
            return exc
        head = msg.replace(":", " ").split(" ", 1)[0]
        if head in fields:  # the message names a parameter: report it as that key
            rest = msg[len(head):].lstrip(" :")
            return ConfigError(f"{path}.{head}: {rest}")
        return ConfigError(f"{path}: {msg}")

    step = f"{cls.__name__}.from_dict"
    try:
        table = _robot_tables(cls, table, path)
        if "preset" in table:
            step = f"{cls.__name__}.{table['preset']}"
            ctrl = _plugin_preset(cls, table, path, plant)
        else:
            ctrl = cls.from_dict(dict(table))
        step = f"{cls.__name__}.check_compatible({m})"
        ctrl.check_compatible(m)
    except ConfigError as exc:
        raise located(exc) from None
    except (TypeError, ValueError) as exc:  # a constructor that raises something else: still one line
        raise ConfigError(f"{path}: {cls.__name__}: {exc}") from exc  # chained: its traceback, for SPACEROBOT_DEBUG
    except Exception as exc:  # a user's code (a typo, an IndexError...): its fault, named, not an internal error
        text = " ".join(str(exc).split())
        raise ConfigError(f"{path}: {step} failed: {type(exc).__name__}: {text[:300]}") from exc
    return ctrl
