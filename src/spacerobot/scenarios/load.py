"""Loading scenarios: text or dict in, a validated, immutable :class:`Scenario` out.

:func:`from_dict` runs the three stages in file order: keys and types (:mod:`.specs`, with the controller
table checked by :mod:`.controllers`), lengths and ranges (:mod:`.build`, :func:`.controllers.check_controller`),
then the objects. Every problem becomes one :class:`~spacerobot.errors.ConfigError` naming the source and
the key path.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from .._frozen import KeepsParsedFiles
from .._toml_files import parse_toml, read_text
from .._validate import check_call_keywords
from ..control.base import Controller
from ..environment import Environment
from ..errors import ConfigError
from ..model import Robot
from ..reference import Reference
from ..result import SimulationResult
from . import build
from .build import SolverSettings
from .controllers import build_controller, check_controller, controller_spec_errors
from .errors import format_errors, join_messages
from .notes import scenario_notes
from .paths import ALIASES, canonical, get_path, parse_override, set_path
from .specs import ScenarioSpec
from .toml import dumps_toml

__all__ = ["Scenario", "ScenarioSummary", "from_dict", "load", "loads", "summarize"]


@dataclass(frozen=True, eq=False)
class Scenario(KeepsParsedFiles):
    """One validated simulation run (immutable).

    Attributes:
        name, title, description: identification (``name`` is also the file stem of a shipped scenario).
        robot: the plant; controller: the controller (its nominal robot, if any, is ``controller.nominal``).
        actuator, reference: as passed to :func:`spacerobot.simulate`.
        q0, dq0: initial state [rad, rad/s]; solver: :class:`SolverSettings`.
        environment: the ``[environment]`` section (disturbance, measurement noise, input delay) as an
            :class:`~spacerobot.environment.Environment`, or None when the file has none (every part off).
        raw: the parsed TOML, from which :meth:`override` and :meth:`to_toml` work; read-only
            (:mod:`spacerobot._frozen`): change a copy with :meth:`override`.
        source: where it was read from (a path or "<string>").
    """

    name: str
    title: str
    description: str
    robot: Robot
    controller: Controller
    actuator: Any
    reference: Reference
    q0: np.ndarray
    dq0: np.ndarray
    solver: SolverSettings
    raw: Mapping[str, Any]
    source: str = "<string>"
    environment: Environment | None = None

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
        if self.environment is not None:
            kw["environment"] = self.environment
        kw.update(overrides)
        scenario = {"name": self.name, "title": self.title, "source": self.source, "notes": scenario_notes(self)}
        meta = {**kw.pop("meta", {}), "scenario": scenario}  # in the result from the start: results are frozen
        return simulate(self.robot, self.controller, self.reference, meta=meta, **kw)

    @check_call_keywords
    def override(self, changes: Mapping[str, Any]) -> Scenario:
        """A new, re-validated scenario with some values changed, e.g. ``{"solver.t_final": 3.0}``.

        The keys are the paths of ``spacerobot run --set`` (:mod:`spacerobot.scenarios.paths`): dotted table keys
        of the file, their aliases (``plant.masses``) and indices (``plant.masses[1]``, ``initial.q0[0]``). A key
        this scenario does not have (e.g. ``controller.funnel.Ts`` for a PD scenario) is an error naming the keys
        there; use :meth:`has` to test first.
        """
        raw: Mapping[str, Any] = self.raw
        for key, value in changes.items():
            try:
                raw = set_path(raw, key, value)
            except ConfigError as exc:
                raise ConfigError(f"{self.name}: cannot override {key}: {exc}") from None
        return from_dict(raw, source=self.source)

    @check_call_keywords
    def has(self, key: str) -> bool:
        """True if this scenario has the value at ``key`` (a path as for :meth:`override`)."""
        try:
            get_path(self.raw, key)
        except ConfigError:
            return False
        return True

    @check_call_keywords
    def to_toml(self) -> str:
        """The scenario as TOML text (the same data as the file, comments not kept); loads back identically."""
        return dumps_toml(self.raw)


def _spec_errors(raw: Mapping[str, Any]) -> tuple[ScenarioSpec | None, list[str]]:
    """Stage 1: the spec, or the messages of every key/type problem in file order (controller ones included)."""
    data = dict(raw)
    try:
        spec = ScenarioSpec.model_validate(data)
        errors: list[Any] = []
    except ValidationError as exc:
        spec, errors = None, exc.errors()
    msgs = format_errors(errors, ScenarioSpec, data)
    table = data.get("controller")
    ctrl = controller_spec_errors(table) if isinstance(table, dict) else []
    if ctrl:  # pydantic lists problems field by field: the controller's go where [controller] is
        fields = list(ScenarioSpec.model_fields)
        before = set(fields[:fields.index("controller")])
        k = 0
        while k < len(errors) and errors[k]["loc"] and errors[k]["loc"][0] in before:
            k += 1
        msgs[k:k] = ctrl
    return (None if msgs else spec), msgs


def from_dict(raw: Mapping[str, Any], *, source: str = "<string>", overrides: Sequence[str] = ()) -> Scenario:
    """Validate a parsed scenario (a dict as read from TOML) and build the :class:`Scenario`.

    ``overrides`` are ``PATH=VALUE`` strings (:func:`.paths.parse_override`, e.g. ``"solver.t_final=10"`` or
    ``"plant.masses[1]=5"``) applied to ``raw`` first, as ``spacerobot run --set`` does; the result is validated
    like a file, and an error caused by an override names it: ``--set plant.masses[1]=-5: plant.masses: ...``.
    """
    if overrides:
        return _with_overrides(raw, overrides, source)
    return _from_dict(raw, source)


def _from_dict(raw: Mapping[str, Any], source: str) -> Scenario:
    prefix = f"{source}: " if source else ""
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError(f"{prefix}the scenario is empty (expected the tables robot, actuator, controller, "
                          "reference, initial_state and solver)")
    spec, msgs = _spec_errors(raw)
    if spec is None:
        raise ConfigError(join_messages(msgs, prefix))
    try:
        m = build.check_plant(spec)
        check_controller(spec.controller, m)
        build.check_run(spec, m)
        build.check_environment(spec, m)
        robot = build.robot(spec.robot, "robot")
        actuator = build.actuator(spec, m)
        environment = build.environment(spec.environment, m)
        controller = build_controller(spec.controller, m, plant_dead_zone=actuator.dead_zone, plant=robot)
        if actuator.free_base and getattr(controller, "needs_base_actuation", False):
            raise ConfigError(f"actuator.free_base: the {spec.controller['type']} controller needs the base "
                              "attitude actuated; a free-floating base (free_base = true) needs a joint-space "
                              "law such as pd")
        reference = build.reference(spec, m, plant=robot)
        solver = build.solver_settings(spec)
        build.check_reference_covers(reference, m, solver)
        q0 = np.array(build.broadcast(spec.initial_state.q0, m), dtype=np.float64)
        dq0 = np.array(build.broadcast(spec.initial_state.dq0, m), dtype=np.float64)
        for key, x in (("q0", q0), ("dq0", dq0)):  # named here, with the file: simulate() would say only "q0"
            if not np.all(np.isfinite(x)):
                raise ConfigError(f"initial_state.{key}: must be finite, got {x.tolist()}")
    except ConfigError as exc:  # the file's name added; a user's exception behind it kept (SPACEROBOT_DEBUG)
        raise ConfigError(prefix + str(exc)) from exc.__cause__
    q0.setflags(write=False)
    dq0.setflags(write=False)
    return Scenario(name=spec.name, title=spec.title, description=spec.description, robot=robot,
                    controller=controller, actuator=actuator, reference=reference, q0=q0, dq0=dq0,
                    solver=solver, raw=raw, source=source, environment=environment)


def _with_overrides(raw: Mapping[str, Any], overrides: Sequence[str], source: str) -> Scenario:
    new: Mapping[str, Any] = raw
    paths: list[tuple[str, str]] = []  # (override as written, its path)
    for text in overrides:
        try:
            path, value = parse_override(text)
        except ConfigError as exc:
            raise ConfigError(f"--set {exc}") from None
        try:
            new = set_path(new, path, value, create=True)
        except ConfigError as exc:
            raise ConfigError(f"--set {text}: {exc}") from None
        paths.append((text, path))
    try:
        return _from_dict(new, source)
    except ConfigError as exc:
        msg = str(exc).removeprefix(f"{source}: " if source else "")
        err_key = _leading_key(msg)
        culprits = [(t, p) for t, p in paths if _related(_leading_key(canonical(p)), err_key)]
        if not culprits:
            _from_dict(raw, source)  # the file's own problem? then it says so, as without overrides
            culprits = paths
        if len(culprits) == 1:
            msg = _in_users_words(msg, culprits[0][1])
        raise ConfigError(" ".join(f"--set {t}" for t, _ in culprits) + ": " + msg) from None


def _leading_key(text: str) -> str:
    """The dotted key a message or path starts with, indices dropped: ``robot.masses[1] = ...`` -> robot.masses."""
    m = re.match(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*", text)
    return m.group(0) if m else ""


def _related(a: str, b: str) -> bool:
    return bool(a and b) and (a == b or a.startswith(b + ".") or b.startswith(a + "."))


def _in_users_words(msg: str, path: str) -> str:
    """Write the message's leading key with the alias the override used (robot.masses -> plant.masses)."""
    alias = path.split(".", 1)[0].split("[", 1)[0]
    if alias not in ALIASES:
        return msg
    table = ".".join(ALIASES[alias])
    return alias + msg[len(table):] if msg.startswith(table + ".") or msg.startswith(table + ":") else msg


def loads(text: str, *, source: str = "<string>", overrides: Sequence[str] = ()) -> Scenario:
    """Parse and validate scenario TOML text (``overrides``: as for :func:`from_dict`)."""
    return from_dict(parse_toml(text, source, "a scenario"), source=source, overrides=overrides)


def load(path: str | Path, *, overrides: Sequence[str] = ()) -> Scenario:
    """Read and validate a scenario file; every problem is one ConfigError naming the file and the key.

    ``overrides``: ``PATH=VALUE`` strings applied before validation, as for :func:`from_dict`.
    """
    p = Path(path)
    return loads(read_text(p), source=p.name, overrides=overrides)


def no_such_input(arg: str, what: str, names: Sequence[str], listing: str,
                  elsewhere: Sequence[tuple[str, str, Sequence[str]]] = ()) -> ConfigError:
    """The one-line error for a command's input ``arg`` that is neither a file nor a shipped ``what``'s name.

    It lists the shipped names (``listing``: the command that lists them, e.g. "spacerobot list") and suggests
    the close ones; ``elsewhere`` holds (kind, command, names) of the other shipped inputs, so that the name of,
    say, a shipped scenario given where a campaign is expected says which command takes it.
    """
    p = Path(arg)
    shown = f"shipped {what}s: {', '.join(names)} ({listing})"
    if p.suffix or len(p.parts) != 1:  # a file's name: say no more than that, unless it is a shipped name + .toml
        if len(p.parts) == 1 and p.suffix == ".toml" and p.stem in names:
            return ConfigError(f"{arg}: no such file (a shipped {what} is named without .toml: {p.stem!r})")
        return ConfigError(f"{arg}: no such file")
    hint = ""
    close = [n for n in names if n.startswith(arg)][:3] or difflib.get_close_matches(arg, names, n=3, cutoff=0.75)
    if close:
        said = [repr(n) for n in close]
        hint = f" (did you mean {said[0] if len(said) == 1 else ', '.join(said[:-1]) + ' or ' + said[-1]}?)"
    for kind, command, others in elsewhere:
        if arg in others:
            hint += f"; {arg!r} is a shipped {kind}: {command} {arg}"
            break
    return ConfigError(f"{arg}: no such file, and no shipped {what} is named {arg!r}{hint}; {shown}")


@dataclass(frozen=True, eq=False)
class ScenarioSummary:
    """What a listing shows of a scenario file (``spacerobot list``): its name and title, the controller type,
    the number of generalised coordinates, q0 [rad] (broadcast), t_final [s] and the ``[environment]``."""

    name: str
    title: str
    controller_type: str
    n_dof: int
    q0: np.ndarray
    t_final: float
    environment: Environment | None


def summarize(path: str | Path) -> ScenarioSummary:
    """The listing facts of a scenario file, checked as far as they need: every key and type, and the plant.

    Nothing is built: no controller (an NNFT's network, say) and no task-space reference (whose inverse
    kinematics compiles on first use, about 5 s), so listing every shipped scenario costs milliseconds. A file
    that summarizes may still fail :func:`load` (a reference that leaves the workspace, a gain the controller
    refuses); tests/test_scenarios.py checks that each shipped one loads with the same facts.
    """
    p = Path(path)
    raw = parse_toml(read_text(p), p.name, "a scenario")
    prefix = f"{p.name}: "
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError(f"{prefix}the scenario is empty")
    spec, msgs = _spec_errors(raw)
    if spec is None:
        raise ConfigError(join_messages(msgs, prefix))
    try:
        m = build.check_plant(spec)
        environment = build.environment(spec.environment, m)
        t_final = build.solver_settings(spec).t_final
    except ConfigError as exc:
        raise ConfigError(prefix + str(exc)) from None
    q0 = np.array(build.broadcast(spec.initial_state.q0, m))
    q0.setflags(write=False)
    return ScenarioSummary(name=spec.name, title=spec.title, controller_type=str(raw["controller"]["type"]),
                           n_dof=m, q0=q0, t_final=t_final, environment=environment)
