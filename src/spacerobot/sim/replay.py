"""A run's inputs, rebuilt from its result: ``sr.simulate(**sr.replay_inputs(res))`` runs it again.

A result's ``meta`` records every input of :func:`~spacerobot.simulate` as plain data (it survives
``save``/``load``). :func:`replay_inputs` turns it back into the configuration objects: the plant ``Robot``, the
controller (:func:`~spacerobot.control.base.controller_from_dict`, which also finds a user's controller by its
``type``), the reference, the ``Actuator``, the ``Environment``, the initial state and the solver options. The
replayed run is bit-identical to the recorded one (tests/test_replay.py), so a saved result can be rerun, or
changed one input at a time, from Python as a scenario file allows from the command line.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .._validate import check_call_keywords, import_class
from ..actuators import Actuator
from ..control.base import controller_from_dict
from ..environment import Environment
from ..errors import ConfigError
from ..model import Robot
from ..reference import Quintic, QuinticHermite, Reference, Sampled, SumOfSines
from ..task_space import TaskSpaceReference
from .options import SolverOptions
from .simulate import RECORDED_META

#: the shipped reference classes by the ``type`` their ``to_dict`` writes (a task-space one also needs the robot)
_REFERENCES: dict[str, type[Reference]] = {"sum_of_sines": SumOfSines, "quintic": Quintic, "sampled": Sampled,
                                           "quintic_hermite": QuinticHermite}


@check_call_keywords
def reference_from_dict(d: Mapping[str, Any], robot: Robot | None = None) -> Reference:
    """A reference from its ``to_dict()``, by its ``type``; a task-space reference is solved for ``robot``."""
    if not isinstance(d, Mapping) or not isinstance(d.get("type"), str):
        raise ConfigError(f"a reference description needs a 'type' string, got {d!r}"[:200])
    kind = d["type"]
    if kind == "task_space":
        if robot is None:
            raise ConfigError("a task-space reference is solved for a robot: pass robot=")
        return TaskSpaceReference.from_dict(robot, dict(d))
    if ":" in kind:  # a user's reference, by its import path (Reference.to_dict)
        return import_class(kind, Reference, "reference type").from_dict(dict(d))
    cls = _REFERENCES.get(kind)
    if cls is None:
        raise ConfigError(f"unknown reference type {kind!r}; the types are {sorted([*_REFERENCES, 'task_space'])} "
                          "or an import path 'package.module:Class' (what Reference.to_dict writes for a class of "
                          "your own)")
    kw = {k: v for k, v in d.items() if k != "type"}
    try:
        return cls(**kw)
    except ConfigError:
        raise
    except TypeError as exc:
        raise ConfigError(f"reference ({kind}): {exc}") from None


@check_call_keywords
def replay_inputs(result: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`~spacerobot.simulate` that made ``result`` (a SimulationResult, also one
    loaded from a file), rebuilt from its ``meta``: ``robot``, ``controller``, ``reference``, ``actuator``,
    ``environment`` (if any), ``q0``, ``dq0``, ``z0`` (if given), every solver option and the caller's own
    ``meta`` (if any).

    Change any of them before passing them on (``inputs["controller"] = inputs["controller"].replace(K1=3)``). A
    result without that record (one built by hand, or a part edited) is a one-line ConfigError naming the part.
    """
    meta = getattr(result, "meta", None)
    if not isinstance(meta, Mapping) or not RECORDED_META - {"environment"} <= set(meta):  # environment: if any
        raise ConfigError("this result has no meta record of its inputs (robot, controller, reference, actuator, "
                          "settings), so it cannot be replayed")
    part = "robot"
    try:
        robot = Robot.from_dict(meta["robot"])
        part = "controller"
        out: dict[str, Any] = {"robot": robot, "controller": controller_from_dict(meta["controller"])}
        part = "reference"
        out["reference"] = reference_from_dict(meta["reference"], robot)
        part = "actuator"
        out["actuator"] = Actuator.from_dict(meta["actuator"])
        part = "environment"
        if meta.get("environment") is not None:
            out["environment"] = Environment.from_dict(meta["environment"])
        part = "settings"
        settings = dict(meta["settings"])
        out["q0"] = settings.pop("q0")
        out["dq0"] = settings.pop("dq0")
        if "z0" in settings:
            out["z0"] = settings.pop("z0")
        options = SolverOptions.from_dict(settings)
        derived = SolverOptions(t_final=options.t_final, dt=options.dt, method=options.method)
    except KeyError as exc:
        raise ConfigError(f"this result's meta record of its {part} is damaged: it has no {exc.args[0]!r}") from None
    except ConfigError as exc:
        raise ConfigError(f"this result's meta record of its {part} cannot be rebuilt: {exc}") from None
    # record_dt and dt_min equal to their defaults are left out, so that they are derived again when the caller
    # changes dt, method or t_final (as SolverOptions.replace does; the meta records resolved values only)
    out.update({k: v for k, v in options.to_dict().items()
                if not (k in ("record_dt", "dt_min") and v == getattr(derived, k))})
    extra = {k: v for k, v in meta.items() if k not in RECORDED_META}  # the caller's own (a scenario's name, ...)
    if extra:
        out["meta"] = extra
    return out

