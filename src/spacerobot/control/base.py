"""The public controller interface: how any controller, built in or a user's, plugs into the simulator.

A controller is pyro-style dynamic: an internal state ``z`` (e.g. NN weights) with its initial value, its
derivative, and an output. Its *configuration* is an immutable, validated object (a frozen dataclass subclass of
:class:`Controller`) that declares up front

* its parameters, validated in ``__init__`` (raise :class:`~spacerobot.errors.ConfigError` naming the parameter);
* its internal state: :meth:`Controller.state_size`, :meth:`Controller.initial_state`,
  :meth:`Controller.state_labels` (default: none), integrated by the simulator with the plant, never updated
  inside a right-hand side;
* how its parameters pack into one float64 array (:meth:`Controller.pack`, usually through a :class:`Layout`);
* the float64 scratch its law needs (:meth:`Controller.workspace_size`, default 0);
* its law, the class attribute ``law``: a compiled function with :data:`LAW_SIGNATURE`::

      law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> status

  that writes the command ``v`` [N m] (length m) and the state derivative ``dz`` (length max(nz, 1)) and
  returns 0, or :data:`OUTSIDE_FUNNEL` when a barrier is evaluated outside its feasible set (any other value
  stops the run with status "internal error"). ``cp`` is :meth:`Controller.pack`'s array, ``ws`` scratch. The
  inputs (``q``, ``dq``, ``z``, ``qd``, ``dqd``, ``ddqd``, ``cp``) are the simulator's own buffers: read-only
  (sim/contract.py refuses a law that writes into one). ``law`` may instead be a plain Python/NumPy function
  with the same meaning: :func:`~spacerobot.simulate` then runs the same driver source interpreted (slow, for
  prototyping; docs/custom-controllers.md).

There is no list of controllers anywhere: the simulator calls ``type(controller).law`` through one compiled
driver (sim/driver.py), and scenario files find a class by its ``type_name`` (built-ins: "pd", "mbft", ...) or by
an import path ``"package.module:Class"`` (:func:`controller_class`).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, Self

import numpy as np
from numba import types

from .._equality import ByValue, generic_to_dict_for_users
from .._validate import ArrayLike, check_call_keywords, did_you_mean, from_table, gain, import_class, number_check
from ..errors import ConfigError, UnknownKeywordError

if typing.TYPE_CHECKING:
    from ..actuators import Actuator

_F8A = types.float64[::1]
#: The compiled signature every law has: ``law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> status``
LAW_SIGNATURE = types.int64(types.float64, _F8A, _F8A, _F8A, _F8A, _F8A, _F8A, _F8A, _F8A, _F8A, _F8A)
#: The Numba type of a law as the driver receives it (a first-class function: one compiled driver serves all)
LAW_TYPE = types.FunctionType(LAW_SIGNATURE)
#: law status: evaluated normally
OK = 0
#: law status: the barrier's feasible set was left (g <= 0) at this stage (the RK4 guard then halves the step)
OUTSIDE_FUNNEL = 1

_REGISTRY: dict[str, type[Controller]] = {}


class Layout:
    """Named sections of a packed parameter array, declared once and read by name in the compiled law.

    ``Layout("kp", "kd").pack(kp=..., kd=...)`` returns ``[o_kp, o_kd, kp..., kd...]``: a header with the offset
    of every section, then the sections in order (scalars, vectors or arrays, flattened row-major). The law reads
    section ``name`` at ``int(cp[layout.slot(name)])``; keep the slots as module constants so that Numba freezes
    them (``KP = LAYOUT.slot("kp")`` at module level, then ``o = int(cp[KP])`` in the law). A layout that extends
    another (``Layout(*BASE.names, "extra")``) keeps the base's slots, so laws can share code on a common prefix.
    """

    def __init__(self, *names: str) -> None:
        if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
            raise ConfigError(f"layout names must be distinct non-empty strings, got {names}")
        self.names: tuple[str, ...] = tuple(names)

    def slot(self, name: str) -> int:
        """Index of ``name``'s offset in the header."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ConfigError(f"layout has no section {name!r}; it has {list(self.names)}") from None

    def pack(self, **parts: Any) -> np.ndarray:
        """The packed float64 array: header of offsets, then every section (all must be given, none more)."""
        if set(parts) != set(self.names):
            missing = [n for n in self.names if n not in parts]
            extra = sorted(set(parts) - set(self.names))
            raise ConfigError(f"layout sections missing {missing} / unknown {extra}")
        flat = [np.asarray(parts[n], dtype=np.float64).ravel() for n in self.names]
        offsets = np.cumsum([len(self.names)] + [f.shape[0] for f in flat[:-1]])
        return np.concatenate([offsets.astype(np.float64), *flat])

    def section(self, cp: np.ndarray, name: str) -> np.ndarray:
        """Section ``name`` of a packed array (a view), for tests and analysis."""
        i = self.slot(name)
        start = int(cp[i])
        stop = int(cp[i + 1]) if i + 1 < len(self.names) else cp.shape[0]
        return cp[start:stop]

    def __repr__(self) -> str:
        return f"Layout{self.names}"


class Controller(ByValue):
    """Base of every controller configuration (see the module docstring for the interface).

    Subclasses are frozen dataclasses whose fields are exactly their constructor's parameters, set ``label``
    (for tables and plots), ``law`` (``staticmethod(compiled_law)``) and optionally ``type_name`` (the name in
    scenario files; default ``"module:Class"``).
    """

    label: ClassVar[str] = "controller"
    type_name: ClassVar[str] = ""
    law: ClassVar[Any] = None
    #: the parameters that may be left to be derived (``None`` given, e.g. SMC's ``ks``): what ``"derived"`` in
    #: :meth:`from_dict` may name (empty: any field, for a user's class that does not declare them)
    derivable: ClassVar[tuple[str, ...]] = ()
    #: True if the law drives every coordinate, base included (refuses a free-floating, unactuated base)
    needs_base_actuation: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "type_name" not in cls.__dict__ or not cls.__dict__["type_name"]:
            cls.type_name = f"{cls.__module__}:{cls.__qualname__}"
        _REGISTRY[cls.type_name] = cls
        generic_to_dict_for_users(cls, Controller)

    # -- internal state and scratch ---------------------------------------------------------------------
    def state_size(self, m: int) -> int:
        """Length of the internal state for a robot with m generalised coordinates."""
        return 0

    def initial_state(self, m: int) -> np.ndarray:
        """Initial internal state z(0) (zeros unless overridden)."""
        return np.zeros(self.state_size(m))

    def state_labels(self, m: int) -> list[str]:
        """Names of the internal-state entries (for tables)."""
        return [f"z{i}" for i in range(self.state_size(m))]

    def workspace_size(self, m: int) -> int:
        """float64 scratch entries (``ws``) the law uses for m coordinates."""
        return 0

    # -- parameters -------------------------------------------------------------------------------------
    def pack(self, m: int) -> np.ndarray:  # pragma: no cover - abstract
        """Parameters packed into one float64 array for the compiled law."""
        raise NotImplementedError(f"{type(self).__name__} must define pack(m)")

    def check_compatible(self, m: int) -> None:
        """Raise ConfigError if this controller cannot drive a robot with m coordinates."""

    def discontinuity(self, actuator: Actuator) -> str | None:
        """Why the torque this law makes the plant ``actuator`` apply jumps as the state varies, or None.

        A law with a jump (a sign function, a dead-zone inverse that does not match the plant's dead zone) is
        fine at a fixed step (rk4), but an adaptive step control (dopri5) meets the jump at every crossing and
        shrinks its step there without end: SMC with sign switching took 715,490 steps (261,437 rejected) for
        1 s simulated. :func:`~spacerobot.simulate` warns (:class:`~spacerobot.errors.ChatterWarning`), and
        campaigns and gain tuning refuse dopri5 for such a law (sim/chatter.py). Default: None (no jump); a
        user's law with a jump overrides this with a short reason, e.g. ``"switching = 'sign' (v jumps by 2 k_sw
        when s changes sign)"``.
        """
        return None

    def to_dict(self) -> dict[str, Any]:
        """Every parameter as plain data (numbers, lists, nested dicts), with ``"type"``: the scenario form.

        The default writes every dataclass field (arrays as lists, objects with ``to_dict`` as dicts).
        """
        out: dict[str, Any] = {"type": self.type_name}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            out[f.name] = _plain(getattr(self, f.name))
        return out | self._derived_entry()

    def _derived_entry(self) -> dict[str, Any]:
        """``{"derived": [names]}`` for the parameters left to be derived (``_derived``; :meth:`replace`), else {}.

        :meth:`to_dict` writes their values too (the record of what ran) and :meth:`from_dict` derives them again,
        so that a rebuilt controller equals the original and behaves alike under :meth:`replace`."""
        derived = sorted(getattr(self, "_derived", ()))
        return {"derived": derived} if derived else {}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """Rebuild from :meth:`to_dict`: the entries as keyword arguments, with a table (dict) given for a field
        annotated as a configuration class (Robot, Funnel, DeadZone, RBFNetwork, ...) turned into that object by
        its ``from_dict`` (or its constructor). An unknown key is a ConfigError naming the valid ones."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"{cls.__name__}.from_dict needs a dict (as to_dict writes), got {type(d).__name__}")
        if d.get("type", cls.type_name) != cls.type_name:
            raise ConfigError(f"not a description of {cls.__name__}: type = {d.get('type')!r}")
        kw = {k: v for k, v in d.items() if k not in ("type", "derived")}
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(kw) - set(names))
        if unknown:
            raise ConfigError(f"unknown {cls.__name__} parameter(s) {unknown}; expected some of {names}")
        derived = d.get("derived", [])
        allowed = list(cls.derivable) or names
        if not isinstance(derived, list | tuple) or not all(isinstance(n, str) and n in allowed for n in derived):
            raise ConfigError(f"{cls.__name__}: derived must list parameters {cls.__name__} derives (some of "
                              f"{allowed}), got {derived!r}")
        for name in derived:  # left to be derived again (their written values are the record of what ran)
            kw[name] = None
        try:
            hints = typing.get_type_hints(cls)
        except Exception:  # unresolvable annotations: take the values as they are
            hints = {}
        for k, v in kw.items():
            if isinstance(v, dict):
                kw[k] = config_from_table(k, hints.get(k), v)
        return from_table(cls, kw)  # a required parameter left out: one line naming it

    def replace(self, **changes: Any) -> Self:
        """A copy with some parameters changed (validated again); an unknown name raises ConfigError.

        A parameter that was derived (left at None: e.g. SMC's ``ks`` from the nominal robot and ``lam``, MBFT's
        K3, K4 sized to the nominal robot) stays derived: it is derived again from the new parameters, so it
        never keeps a value computed from an old nominal robot. One that was given stays as given.
        """
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - set(kw))
        if unknown:
            raise UnknownKeywordError(f"unknown {type(self).__name__} parameter(s) {unknown}"
                                      f"{did_you_mean(unknown, list(kw))}; expected some of {sorted(kw)}")
        for name in getattr(self, "_derived", ()):  # derived again (from the new nominal robot, say)
            kw[name] = None
        kw.update(changes)
        return type(self)(**kw)


def config_from_table(name: str, hint: Any, table: dict[str, Any]) -> Any:
    """A configuration object of the class that ``hint`` names (``X`` or ``X | None``) from its table."""
    wanted = [c for c in (hint, *typing.get_args(hint)) if isinstance(c, type) and c is not type(None)]
    for c in wanted:
        if c is dict:
            return table
        maker = getattr(c, "from_dict", None)
        if maker is None and not dataclasses.is_dataclass(c):
            continue  # not a configuration class (a number, an array): a table cannot be one
        try:
            return maker(table) if maker is not None else c(**table)
        except TypeError as exc:
            raise ConfigError(f"{name}: {exc}") from None
    if wanted:
        plain = {np.ndarray: "a number or a list of numbers", float: "a number", int: "an integer", str: "a string"}
        what = " or ".join(plain.get(c, c.__name__) for c in wanted)
        raise ConfigError(f"{name}: must be {what}, got a table {table!r}")
    return table


def _plain(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if hasattr(x, "to_dict"):
        return x.to_dict()
    return x


def controller_class(name: str) -> type[Controller]:
    """The Controller class a scenario names: a built-in ``type_name`` ("pd", "mbft", ...) or an import path
    ``"package.module:Class"``. Raises ConfigError (one line) if it cannot be found or is no Controller."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if ":" not in name:
        raise ConfigError(f"unknown controller type {name!r}; expected one of {builtin_names()} or an import "
                          "path 'package.module:Class'")
    return import_class(name, Controller, "controller type")


def controller_label(type_name: str) -> str:
    """The label tables and plots show for a controller type: its class's ``label`` (e.g. "MBFT", "computed
    torque"), else its class name ("MyCT" for ``"__main__:MyCT"``), else the type name as given."""
    cls = _REGISTRY.get(type_name)
    if cls is not None:
        return cls.label if cls.label != Controller.label else cls.__name__
    return type_name.rpartition(":")[2] or type_name


def builtin_names() -> list[str]:
    """The scenario ``type`` names of the controllers this package ships (no list is kept: every Controller
    subclass defined in a spacerobot module registers itself by its ``type_name`` when it is imported, and
    importing this module imports the package ``spacerobot.control``, which imports the built-in ones)."""
    return sorted(n for n, c in _REGISTRY.items() if c.__module__.startswith("spacerobot."))


@check_call_keywords
def controller_from_dict(d: dict[str, Any]) -> Controller:
    """Rebuild any controller from its ``to_dict()`` (dispatching on ``"type"``, see :func:`controller_class`)."""
    if not isinstance(d, dict) or not isinstance(d.get("type"), str):
        raise ConfigError(f"a controller description needs a 'type' string, got {d!r}"[:200])
    return controller_class(d["type"]).from_dict(d)


class NetworkWeights:
    """Mixin for controllers whose internal state is the weight matrix W (n_nodes x m) of ``self.network``."""

    network: Any

    def state_size(self, m: int) -> int:
        return self.network.n_nodes * m

    def state_labels(self, m: int) -> list[str]:
        return [f"W[{j},{i}]" for j in range(self.network.n_nodes) for i in range(m)]

    def weights(self, z: np.ndarray, m: int) -> np.ndarray:
        """The weight matrices W (..., N, m) from controller states z (..., N m)."""
        za = np.asarray(z)
        return za.reshape(*za.shape[:-1], self.network.n_nodes, m)


@check_call_keywords
def per_joint(name: str, a: np.ndarray, m: int) -> np.ndarray:
    """A gain vector for m coordinates: one entry broadcast to all m, or exactly m entries (a ConfigError naming
    the parameter and both lengths otherwise). Public as ``spacerobot.per_joint``: a user's
    ``check_compatible(m)`` and ``pack(m)`` call it on each gain :func:`validate_gain` returned."""
    if a.shape[0] == 1:
        return np.full(m, a[0])
    if a.shape[0] != m:
        raise ConfigError(f"{name} has {a.shape[0]} entries, the robot has {m} coordinates")
    return np.asarray(a, dtype=np.float64)


@check_call_keywords
def validate_gain(name: str, value: ArrayLike, *, allow_zero: bool = False) -> np.ndarray:
    """A diagonal gain, validated: a number, a per-joint list or a diagonal matrix -> a read-only vector.

    Every entry must be finite and > 0 (>= 0 with ``allow_zero``, e.g. an integral gain that may be off). A
    boolean, a string, a non-diagonal matrix or a non-finite entry is a one-line ConfigError naming ``name``.
    Public as ``spacerobot.validate_gain``, for a user's controller configuration (docs/custom-controllers.md);
    check its length against the robot with :func:`per_joint`.
    """
    number_check(name, value)  # a boolean or a string is not silently a number
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number or a list of numbers, got {value!r}") from None
    return gain(name, arr, arr.shape[0], allow_zero=allow_zero)
