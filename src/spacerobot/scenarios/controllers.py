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
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError

from ..actuators import DeadZone
from ..control.base import Controller
from ..control.base import controller_class as controller_class_by_name
from ..errors import ConfigError
from .build import dead_zone, need_length, per_coordinate, robot
from .errors import at, format_errors
from .specs import DeadZoneSpec, RobotSpec
from .types import Int, IntOrVec, Levels, Num, NumOrVec, Spec, Texts, Vec

__all__ = ["CONTROLLER_TYPES", "build_controller", "check_controller", "control_class", "controller_spec_errors"]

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
    kp: Vec
    kd: Vec


class SMCSpec(Spec):
    type: Literal["smc"]
    nominal: RobotSpec
    lam: Vec
    ks: Vec
    k_sw: Vec
    switching: Literal["sign", "saturation", "tanh"]
    boundary: Num


class MBFTSpec(Spec):
    type: Literal["mbft"]
    nominal: RobotSpec
    funnel: FunnelSpec
    dead_zone: DeadZoneSpec | None = None  #: the dead zone MBFT inverts; default: the plant's
    K1: Vec
    K2: Vec
    K3: Vec
    K4: Vec
    c_eta: Num
    c_e2: Num


class NNFTSpec(Spec):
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


class PNNSpec(Spec):
    type: Literal["pnn"]
    nominal: RobotSpec
    network: NetworkSpec
    kd: Vec
    lam: Vec
    gamma_h: Num
    Gamma: Num


ControllerSpec = Annotated[PDSpec | SMCSpec | MBFTSpec | NNFTSpec | PNNSpec, Field(discriminator="type")]

#: Per-coordinate gain vectors, checked against the robot's coordinates when the controller type has them.
_GAINS = ("kp", "kd", "lam", "ks", "k_sw", "K1", "K2", "K3", "K4", "gamma")


class _Table(Spec):
    """Wrapper so that error locations start with ``controller``, as in the file."""

    controller: ControllerSpec


def _parse(table: Mapping[str, Any]) -> Any:
    return _Table.model_validate({"controller": dict(table)}).controller


def _rename(msg: str, path: str) -> str:
    return path + msg[len("controller"):] if path != "controller" and msg.startswith("controller") else msg


def _plugin(table: Mapping[str, Any]) -> bool:
    """True for a ``[controller]`` whose type is not one of the built-in specs (a class found by import path)."""
    return isinstance(table.get("type"), str) and table["type"] not in CONTROLLER_TYPES


def _plugin_class(table: Mapping[str, Any], path: str) -> type[Controller]:
    try:
        return controller_class_by_name(table["type"])
    except ConfigError as exc:
        raise ConfigError(f"{path}.type: {exc}") from None


def controller_spec_errors(table: Mapping[str, Any], path: str = "controller") -> list[str]:
    """The key and type problems of a ``[controller]`` table, one ``path.key: ...`` message each ([] if none)."""
    if _plugin(table):
        try:
            _plugin_class(table, path)
        except ConfigError as exc:
            return [str(exc)]
        return []
    try:
        _parse(table)
    except ValidationError as exc:
        return [_rename(m, path) for m in format_errors(exc, _Table, {"controller": table})]
    return []


def check_controller(table: Mapping[str, Any], m: int, path: str = "controller") -> None:
    """Check the lengths of a valid ``[controller]`` table against a robot with ``m`` coordinates."""
    if _plugin(table):  # the class checks its own lengths (check_compatible) when it is built
        return
    c = _parse(table)
    if isinstance(c, SMCSpec | MBFTSpec | PNNSpec):
        for key in RobotSpec.model_fields:
            need_length(f"{path}.nominal.{key}", getattr(c.nominal, key), m,
                        f"one per body: the controller's model of the same {m}-body robot")
    for key in _GAINS:
        if key in type(c).model_fields:
            need_length(f"{path}.{key}", getattr(c, key), m)
    if isinstance(c, MBFTSpec) and c.dead_zone is not None:
        for key in DeadZoneSpec.model_fields:
            need_length(f"{path}.dead_zone.{key}", getattr(c.dead_zone, key), m)
    if isinstance(c, MBFTSpec | NNFTSpec):
        for key in FunnelSpec.model_fields:
            val = getattr(c.funnel, key)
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


def build_controller(table: Mapping[str, Any], m: int, path: str = "controller", *,
                     plant_dead_zone: DeadZone | None = None) -> Controller:
    """The controller of a valid, length-checked ``[controller]`` table, for a robot with ``m`` coordinates.

    ``plant_dead_zone`` (the plant's ``[actuator.dead_zone]``) is the default of a controller that inverts a dead
    zone (MBFT's ``[controller.dead_zone]``).
    """
    if _plugin(table):
        return _build_plugin(table, m, path)
    spec = _parse(table)
    keys = [k for k in type(spec).model_fields if k != "type"]
    if isinstance(spec, PDSpec):
        with at(path, keys):
            ctrl: Controller = control_class("PD")(kp=spec.kp, kd=spec.kd)
    elif isinstance(spec, SMCSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        with at(path, keys):
            ctrl = control_class("SMC")(nominal=nominal, lam=spec.lam, ks=spec.ks, k_sw=spec.k_sw,
                                        switching=spec.switching, boundary=spec.boundary)
    elif isinstance(spec, MBFTSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        funnel = _funnel(spec.funnel, f"{path}.funnel")
        dz = plant_dead_zone if spec.dead_zone is None else dead_zone(spec.dead_zone, f"{path}.dead_zone")
        with at(path, keys):
            ctrl = control_class("MBFT")(nominal=nominal, funnel=funnel, K1=spec.K1, K2=spec.K2, K3=spec.K3,
                                         K4=spec.K4, c_eta=spec.c_eta, c_e2=spec.c_e2, dead_zone=dz)
    elif isinstance(spec, NNFTSpec):
        funnel = _funnel(spec.funnel, f"{path}.funnel")
        net = _network(spec.network, f"{path}.network")
        with at(path, keys):
            ctrl = control_class("NNFT")(funnel=funnel, K1=spec.K1, K2=spec.K2, K3=spec.K3, K4=spec.K4,
                                         gamma=spec.gamma, sigma_w=spec.sigma_w, network=net, c_eta=spec.c_eta,
                                         c_e2=spec.c_e2)
    elif isinstance(spec, PNNSpec):
        nominal = robot(spec.nominal, f"{path}.nominal")
        net = _network(spec.network, f"{path}.network")
        with at(path, keys):
            ctrl = control_class("PNN")(nominal=nominal, network=net, kd=spec.kd, lam=spec.lam,
                                        gamma_h=spec.gamma_h, Gamma=spec.Gamma)
    else:  # pragma: no cover - the union is closed
        raise ConfigError(f"{path}.type: unknown {spec!r}")
    with at(path, keys):
        ctrl.check_compatible(m)
    return ctrl


def _build_plugin(table: Mapping[str, Any], m: int, path: str) -> Controller:
    """A controller class found by import path, built by its own ``from_dict`` (its own validation)."""
    import dataclasses

    cls = _plugin_class(table, path)
    fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []

    def located(exc: ConfigError) -> ConfigError:
        msg = str(exc)
        head = msg.replace(":", " ").split(" ", 1)[0]
        if head in fields:  # the message names a parameter: report it as that key
            rest = msg[len(head):].lstrip(" :")
            return ConfigError(f"{path}.{head}: {rest}")
        return ConfigError(f"{path}: {msg}")

    try:
        ctrl = cls.from_dict(dict(table))
        ctrl.check_compatible(m)
    except ConfigError as exc:
        raise located(exc) from None
    except (TypeError, ValueError) as exc:  # a constructor that raises something else: still one line
        raise ConfigError(f"{path}: {cls.__name__}: {exc}") from None
    return ctrl
