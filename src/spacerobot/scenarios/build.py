"""From validated sections to spacerobot objects: length and range checks (stage 2), then the objects (stage 3).

Stage 2 checks what the pydantic models cannot know: every vector has one entry per coordinate (or per body)
of the robot, the solver's steps fit together. Stage 3 builds the frozen objects (:class:`~spacerobot.Robot`,
:class:`~spacerobot.Actuator`, the reference, :class:`SolverSettings`), whose own validation rejects impossible
values; :func:`.errors.at` attaches the key path to their messages. The controller is checked and built by
:mod:`.controllers`; :mod:`.load` calls both in file order.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from ..actuators import Actuator, DeadZone, Saturation
from ..errors import ConfigError
from ..model import Robot
from ..reference import Quintic, Reference, SumOfSines
from ..result import coordinate_names
from .errors import at
from .specs import NAME_PATTERN, SCHEMA_VERSION, DeadZoneSpec, RobotSpec, SaturationSpec, ScenarioSpec, SumOfSinesSpec

__all__ = [
    "STATE_LIMIT",
    "SolverSettings",
    "actuator",
    "check_plant",
    "check_reference_covers",
    "check_run",
    "dead_zone",
    "need_length",
    "per_coordinate",
    "reference",
    "robot",
    "solver_defaults",
    "solver_settings",
]


# -- stage 2: lengths and ranges ---------------------------------------------------------------------------------
def per_coordinate(m: int) -> str:
    """``one per coordinate: base, joint1, ...`` for a robot with ``m`` coordinates."""
    return f"one per coordinate: {', '.join(coordinate_names(m) if m >= 1 else [])}"


def need_length(path: str, vec: list[Any] | None, m: int, what: str | None = None) -> None:
    """A ConfigError unless ``vec`` (when given) has ``m`` entries; ``what`` says what they are."""
    if vec is not None and len(vec) != m:
        raise ConfigError(f"{path}: must have {m} entries ({what or per_coordinate(m)}), got {len(vec)}")


def check_plant(spec: ScenarioSpec) -> int:
    """Check the name, the schema version, the robot and the actuator; returns the number of coordinates m."""
    m = len(spec.robot.masses)
    if not re.match(NAME_PATTERN, spec.name):
        raise ConfigError(f"name: must match {NAME_PATTERN} (lower case, digits, underscores), got {spec.name!r}")
    if spec.schema_version != SCHEMA_VERSION:
        raise ConfigError(f"schema_version: this spacerobot reads version {SCHEMA_VERSION}, got "
                          f"{spec.schema_version}")
    if m < 2:
        raise ConfigError(f"robot.masses: must list the base and at least one link (>= 2 entries), got {m}")
    bodies = "one per body, base first, like robot.masses"
    for key in ("inertias", "lengths", "com_offsets"):
        need_length(f"robot.{key}", getattr(spec.robot, key), m, bodies)
    for key in DeadZoneSpec.model_fields:
        need_length(f"actuator.dead_zone.{key}", getattr(spec.actuator.dead_zone, key), m)
    if spec.actuator.saturation is not None:
        need_length("actuator.saturation.lower", spec.actuator.saturation.lower, m)
        need_length("actuator.saturation.upper", spec.actuator.saturation.upper, m)
    return m


def check_run(spec: ScenarioSpec, m: int) -> None:
    """Check the reference, the initial state and the solver settings."""
    r = spec.reference
    if isinstance(r, SumOfSinesSpec):
        for key in ("amplitude", "frequency", "phase"):
            rows = getattr(r, key)
            if len(rows) not in (1, m):
                raise ConfigError(f"reference.{key}: must have 1 row (shared) or {m} rows ({per_coordinate(m)}), "
                                  f"got {len(rows)}")
            widths = {len(row) for row in rows}
            if len(widths) != 1 or 0 in widths:
                raise ConfigError(f"reference.{key}: every row must list the same, non-zero number of terms")
        need_length("reference.offset", r.offset, m)
    else:
        need_length("reference.start", r.start, m)
        need_length("reference.goal", r.goal, m)
    need_length("initial_state.q0", spec.initial_state.q0, m)
    need_length("initial_state.dq0", spec.initial_state.dq0, m)
    _solver_values(spec)


#: Default of ``solver.state_limit``: |state| beyond it counts as diverged (as :func:`spacerobot.simulate`).
STATE_LIMIT = 1e6


def solver_defaults(method: str, t_final: float, dt: float) -> dict[str, float]:
    """The values :func:`spacerobot.simulate` uses for ``record_dt``, ``dt_min`` and ``state_limit`` when not given.

    ``record_dt``: 1 ms, rounded to a whole multiple of ``dt`` for rk4 (at least ``dt``), at most ``t_final``;
    ``dt_min``: ``dt / 1024`` for rk4 (ten halvings of the step), ``1e-12 * max(1, t_final)`` for dopri5;
    ``state_limit``: 1e6. Units: s.
    """
    record_dt = dt * max(1, round(1e-3 / dt)) if method == "rk4" else 1e-3
    dt_min = dt / 1024.0 if method == "rk4" else 1e-12 * max(1.0, t_final)
    return {"record_dt": min(record_dt, t_final), "dt_min": dt_min, "state_limit": STATE_LIMIT}


def _solver_values(spec: ScenarioSpec) -> dict[str, Any]:
    """The checked ``[solver]`` values, defaults filled in."""
    s = spec.solver
    for key in ("t_final", "dt", "record_dt", "dt_min", "state_limit", "rtol", "atol", "sample_period"):
        x = getattr(s, key)
        if x is not None and (not math.isfinite(x) or x <= 0):
            raise ConfigError(f"solver.{key}: must be a finite number > 0, got {x!r}")
    v = {key: getattr(s, key) for key in type(s).model_fields}
    for key, default in solver_defaults(s.method, s.t_final, s.dt).items():
        if v[key] is None:
            v[key] = default
    if s.dt > s.t_final:
        raise ConfigError(f"solver.dt: {s.dt} s must not exceed solver.t_final = {s.t_final} s")
    if v["record_dt"] > s.t_final:
        raise ConfigError(f"solver.record_dt: {v['record_dt']} s must not exceed solver.t_final = {s.t_final} s")
    if v["dt_min"] > s.dt:
        raise ConfigError(f"solver.dt_min: {v['dt_min']} s must not exceed solver.dt = {s.dt} s")
    if s.method == "rk4":
        for key in ("rtol", "atol"):
            if getattr(s, key) is not None:
                raise ConfigError(f"solver.{key}: only used by method = \"dopri5\"; remove it for rk4")
        for key, val in (("t_final", s.t_final), ("record_dt", v["record_dt"])) + (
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
    return v


# -- stage 3: frozen objects ------------------------------------------------------------------------------------
def robot(spec: RobotSpec, path: str) -> Robot:
    """The :class:`~spacerobot.Robot` of a ``[robot]``-like section at ``path``."""
    with at(path, RobotSpec.model_fields):
        return Robot(masses=spec.masses, inertias=spec.inertias, lengths=spec.lengths,
                     com_offsets=spec.com_offsets)


def dead_zone(spec: DeadZoneSpec, path: str) -> DeadZone:
    """The :class:`~spacerobot.actuators.DeadZone` of a dead-zone section at ``path``."""
    with at(path, DeadZoneSpec.model_fields):
        return DeadZone(spec.b_right, spec.b_left, spec.h_right, spec.h_left)


def actuator(spec: ScenarioSpec) -> Actuator:
    """The plant's actuator: ``[actuator.dead_zone]`` and the optional ``[actuator.saturation]``."""
    dz = dead_zone(spec.actuator.dead_zone, "actuator.dead_zone")
    sat = None
    if spec.actuator.saturation is not None:
        with at("actuator.saturation", SaturationSpec.model_fields):
            sat = Saturation(upper=spec.actuator.saturation.upper, lower=spec.actuator.saturation.lower)
    return Actuator(dead_zone=dz, saturation=sat)


def reference(spec: ScenarioSpec) -> Reference:
    """The desired trajectory of ``[reference]``."""
    r = spec.reference
    with at("reference", type(r).model_fields):
        if isinstance(r, SumOfSinesSpec):
            return SumOfSines(r.amplitude, r.frequency, r.phase, r.offset)
        return Quintic(r.start, r.goal, t_end=r.t_end, t_start=r.t_start)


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
        """The keyword arguments of :func:`spacerobot.simulate` these settings stand for."""
        kw: dict[str, Any] = {"method": self.method, "t_final": self.t_final, "dt": self.dt,
                              "record_dt": self.record_dt, "dt_min": self.dt_min, "state_limit": self.state_limit,
                              "sample_period": self.sample_period}
        if self.rtol is not None:
            kw["rtol"] = self.rtol
        if self.atol is not None:
            kw["atol"] = self.atol
        return kw


def solver_settings(spec: ScenarioSpec) -> SolverSettings:
    """The :class:`SolverSettings` of ``[solver]``, with :func:`solver_defaults` for the keys left out."""
    return SolverSettings(**_solver_values(spec))


def check_reference_covers(ref: Reference, m: int, solver: SolverSettings) -> None:
    """The reference must fit ``m`` coordinates and be defined up to ``t_final``."""
    with at("reference"):
        ref.pack(m)
        if solver.t_final > ref.duration_limit() * (1 + 1e-12):
            raise ConfigError(f"runs past the end of the reference (solver.t_final = {solver.t_final} s)")
