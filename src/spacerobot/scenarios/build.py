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

from .._validate import whole_multiple
from ..actuators import Actuator, DeadZone, Saturation
from ..environment import Disturbance, Environment, MeasurementNoise, samples_before
from ..errors import ConfigError
from ..model import Robot
from ..reference import Quintic, Reference, Sampled, SumOfSines
from ..result import coordinate_names
from ..sim.options import MAX_RK4_STEPS, MIN_DT, RTOL_RANGE, STATE_LIMIT, solver_defaults
from ..task_space import TaskSpaceReference
from .errors import at
from .specs import (
    NAME_PATTERN,
    SCHEMA_VERSION,
    BandLimitedSpec,
    ConstantSpec,
    DeadZoneSpec,
    EnvironmentSpec,
    NoiseSpec,
    RobotSpec,
    SampledSpec,
    SaturationSpec,
    ScenarioSpec,
    SinusoidSpec,
    SumOfSinesSpec,
    TaskSpaceSpec,
    WaypointsPathSpec,
)

__all__ = [
    "STATE_LIMIT",
    "SolverSettings",
    "actuator",
    "broadcast",
    "check_environment",
    "check_plant",
    "check_reference_covers",
    "check_run",
    "dead_zone",
    "environment",
    "need_length",
    "need_per_coordinate",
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


def need_per_coordinate(path: str, val: float | list[Any] | None, m: int) -> None:
    """A ConfigError unless ``val`` is one number (for every coordinate), None, or a list of ``m`` entries."""
    if isinstance(val, list) and len(val) != m:
        raise ConfigError(f"{path}: must have {m} entries ({per_coordinate(m)}) or be one number for every "
                          f"coordinate, got {len(val)} entries")


def broadcast(val: float | list[float], m: int) -> list[float]:
    """One number for every coordinate -> a list of ``m`` (a checked list is returned as it is)."""
    return [float(val)] * m if not isinstance(val, list) else list(val)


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
        need_per_coordinate(f"actuator.dead_zone.{key}", getattr(spec.actuator.dead_zone, key), m)
    if spec.actuator.saturation is not None:
        need_per_coordinate("actuator.saturation.lower", spec.actuator.saturation.lower, m)
        need_per_coordinate("actuator.saturation.upper", spec.actuator.saturation.upper, m)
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
            widths = sorted({len(row) for row in rows})
            if len(widths) != 1 or 0 in widths:
                raise ConfigError(f"reference.{key}: every row must list the same, non-zero number of terms, got "
                                  f"rows of {' and '.join(map(str, widths))} terms")
        need_per_coordinate("reference.offset", r.offset, m)
    elif isinstance(r, SampledSpec):
        _check_sampled(r, m)
    elif isinstance(r, TaskSpaceSpec):
        _check_task_space(r, m)
    else:
        need_per_coordinate("reference.start", r.start, m)
        need_per_coordinate("reference.goal", r.goal, m)
    need_per_coordinate("initial_state.q0", spec.initial_state.q0, m)
    need_per_coordinate("initial_state.dq0", spec.initial_state.dq0, m)
    _solver_values(spec)


def _check_sampled(r: SampledSpec, m: int) -> None:
    k = len(r.times)
    if len(r.values) != k:
        raise ConfigError(f"reference.values: must have one row per entry of reference.times ({k}), got "
                          f"{len(r.values)} rows")
    for i, row in enumerate(r.values):
        if isinstance(row, list) and len(row) not in (1, m):
            raise ConfigError(f"reference.values[{i}]: must have {m} entries ({per_coordinate(m)}) or 1 (for every "
                              f"coordinate), got {len(row)}")
    widths = sorted({len(row) if isinstance(row, list) else 1 for row in r.values})
    if len(widths) > 1:
        raise ConfigError(f"reference.values: every row must have the same number of entries, got rows of "
                          f"{' and '.join(map(str, widths))} entries")


def _check_task_space(r: TaskSpaceSpec, m: int) -> None:
    xy = "x, y [m]"
    if isinstance(r.path, WaypointsPathSpec):
        for i, row in enumerate(r.path.points):
            need_length(f"reference.path.points[{i}]", row, 2, xy)
        need_length("reference.path.times", r.path.times, len(r.path.points), "one per point of reference.path.points")
    else:
        for key in ("start", "end", "center"):
            need_length(f"reference.path.{key}", getattr(r.path, key, None), 2, xy)
    if isinstance(r.joints_guess, list):
        need_length("reference.joints_guess", r.joints_guess, m - 1, f"one per joint, joint1..joint{m - 1}")


def check_environment(spec: ScenarioSpec, m: int) -> None:
    """Check ``[environment]``: lengths against the m coordinates; noise and delay need a sampled controller, and
    the delay must be shorter than the run (``delay_samples < t_final / sample_period``)."""
    env = spec.environment
    if env is None:
        return
    if env.delay_samples < 0:
        raise ConfigError(f"environment.delay_samples: must be an integer >= 0, got {env.delay_samples}")
    d = env.disturbance
    if d is not None:
        for key in type(d).model_fields:
            if key != "kind":
                need_per_coordinate(f"environment.disturbance.{key}", getattr(d, key), m)
    if env.noise is not None:
        for key in ("sigma_q", "sigma_dq", "resolution"):
            need_per_coordinate(f"environment.noise.{key}", getattr(env.noise, key), m)
    if spec.solver.sample_period is None:
        if env.noise is not None:
            raise ConfigError("environment.noise: measurement noise acts on a sampled controller; set "
                              "solver.sample_period (and method = \"rk4\")")
        if env.delay_samples > 0:
            raise ConfigError("environment.delay_samples: an input delay counts samples of a sampled controller; set "
                              "solver.sample_period (and method = \"rk4\")")
    elif env.delay_samples > 0:
        # the command of sample 0 acts from t = k * sample_period: at or after t_final nothing ever reaches the
        # actuators (the run would end "ok" with zero torque throughout). Checked here, on the planned run, and
        # not in every simulate() call: short warm-up runs of the same scenario (spacerobot run) are fine.
        sp, tf, k = spec.solver.sample_period, spec.solver.t_final, env.delay_samples
        periods = samples_before(tf, sp)
        if k >= periods:
            fix = f"use delay_samples <= {periods - 1}" if periods > 1 else "remove the delay"
            raise ConfigError(f"environment.delay_samples: {k} samples ({k * sp:g} s at solver.sample_period = "
                              f"{sp:g} s) is at least as long as the run (solver.t_final = {tf:g} s, {periods} "
                              f"samples before it): no command would ever reach the actuators; {fix} or lengthen "
                              "the run")


#: Default of ``solver.state_limit``: |state| beyond it counts as diverged (as :func:`spacerobot.simulate`).


def _solver_values(spec: ScenarioSpec) -> dict[str, Any]:
    """The checked ``[solver]`` values, defaults filled in."""
    s = spec.solver
    for key in ("t_final", "dt", "record_dt", "dt_min", "state_limit", "rtol", "atol", "sample_period"):
        x = getattr(s, key)
        if x is not None and (not math.isfinite(x) or x <= 0):
            raise ConfigError(f"solver.{key}: must be a finite number > 0, got {x!r}")
    v = {key: getattr(s, key) for key in type(s).model_fields}
    if s.dt < MIN_DT:  # before the defaults, which divide by it
        raise ConfigError(f"solver.dt: {s.dt:g} s is below {MIN_DT:g} s")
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
        if s.t_final / s.dt > MAX_RK4_STEPS:
            raise ConfigError(f"solver.t_final / solver.dt = {s.t_final / s.dt:.3g} rk4 steps, more than "
                              f"{MAX_RK4_STEPS:.0e} (days of computing): raise dt, shorten t_final, or use dopri5")
        for key, val in (("t_final", s.t_final), ("record_dt", v["record_dt"])) + (
                (("sample_period", s.sample_period),) if s.sample_period is not None else ()):
            if not whole_multiple(val, s.dt):
                raise ConfigError(f"solver.{key}: {val} s must be a whole multiple of solver.dt = {s.dt} s "
                                  "with rk4")
    else:
        for key in ("rtol", "atol"):
            if getattr(s, key) is None:
                raise ConfigError(f"solver.{key}: missing (required for method = \"dopri5\")")
        if not RTOL_RANGE[0] <= s.rtol <= RTOL_RANGE[1]:
            raise ConfigError(f"solver.rtol: {s.rtol:g} must be between {RTOL_RANGE[0]:g} and {RTOL_RANGE[1]:g} "
                              "(below, rounding noise drives the steps; above, the error control no longer follows "
                              "the solution)")
        if s.sample_period is not None:
            raise ConfigError("solver.sample_period: the zero-order hold needs method = \"rk4\"")
    return v


# -- stage 3: frozen objects ------------------------------------------------------------------------------------
def robot(spec: RobotSpec, path: str) -> Robot:
    """The :class:`~spacerobot.Robot` of a ``[robot]``-like section at ``path``."""
    with at(path, RobotSpec.model_fields):
        return Robot(masses=spec.masses, inertias=spec.inertias, lengths=spec.lengths,
                     com_offsets=spec.com_offsets)


def dead_zone(spec: DeadZoneSpec, path: str, m: int) -> DeadZone:
    """The :class:`~spacerobot.actuators.DeadZone` of a dead-zone section at ``path`` (numbers broadcast to m)."""
    with at(path, DeadZoneSpec.model_fields):
        return DeadZone(*(broadcast(getattr(spec, k), m) for k in ("b_right", "b_left", "h_right", "h_left")))


def actuator(spec: ScenarioSpec, m: int) -> Actuator:
    """The plant's actuator: ``[actuator.dead_zone]`` and the optional ``[actuator.saturation]``."""
    dz = dead_zone(spec.actuator.dead_zone, "actuator.dead_zone", m)
    sat = None
    if spec.actuator.saturation is not None:
        with at("actuator.saturation", SaturationSpec.model_fields):
            sat = Saturation(upper=broadcast(spec.actuator.saturation.upper, m),
                             lower=broadcast(spec.actuator.saturation.lower, m))
    return Actuator(dead_zone=dz, saturation=sat, free_base=spec.actuator.free_base)


def reference(spec: ScenarioSpec, m: int, plant: Robot | None = None) -> Reference:
    """The desired trajectory of ``[reference]`` (numbers given for every coordinate broadcast to m); a task-space
    reference is solved on ``plant`` (the scenario's ``[robot]``)."""
    r = spec.reference
    if isinstance(r, TaskSpaceSpec):
        if plant is None:
            raise ConfigError("reference: a task-space reference needs the robot")
        keys = [*TaskSpaceSpec.model_fields, *(f"path.{k}" for k in type(r.path).model_fields),
                *(f"base_attitude.{k}" for k in type(r.base_attitude).model_fields)]
        with at("reference", keys):
            d = r.model_dump(exclude_none=True)
            return TaskSpaceReference.from_dict(plant, d)
    with at("reference", type(r).model_fields):
        if isinstance(r, SumOfSinesSpec):
            return SumOfSines(r.amplitude, r.frequency, r.phase, broadcast(r.offset, m))
        if isinstance(r, SampledSpec):
            rows = [row if isinstance(row, list) else [row] for row in r.values]
            return Sampled(r.times, [row * m if len(row) == 1 else row for row in rows], bc_type=r.bc_type)
        return Quintic(broadcast(r.start, m), broadcast(r.goal, m), t_end=r.t_end, t_start=r.t_start)


def environment(spec: EnvironmentSpec | None, m: int) -> Environment | None:
    """The :class:`~spacerobot.environment.Environment` of ``[environment]`` (None when the section is absent)."""
    if spec is None:
        return None
    dist = None
    d = spec.disturbance
    if d is not None:
        with at("environment.disturbance", type(d).model_fields):
            if isinstance(d, ConstantSpec):
                dist = Disturbance.constant(broadcast(d.torque, m))
            elif isinstance(d, SinusoidSpec):
                dist = Disturbance.sinusoid(broadcast(d.amplitude, m), broadcast(d.frequency, m),
                                            broadcast(d.phase, m))
            elif isinstance(d, BandLimitedSpec):
                dist = Disturbance.band_limited(broadcast(d.rms, m), d.bandwidth, d.seed, d.n_terms)
    noise = None
    if spec.noise is not None:
        n = spec.noise
        with at("environment.noise", NoiseSpec.model_fields):
            # as written: MeasurementNoise broadcasts one number to every coordinate itself
            noise = MeasurementNoise(sigma_q=n.sigma_q, sigma_dq=n.sigma_dq, resolution=n.resolution, seed=n.seed)
    with at("environment", EnvironmentSpec.model_fields):
        return Environment(disturbance=dist, noise=noise, delay_samples=spec.delay_samples)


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
        end = ref.duration_limit()
        if solver.t_final > end * (1 + 1e-12):
            raise ConfigError(f"runs past the end of the reference: it ends at {end:g} s, solver.t_final = "
                              f"{solver.t_final:g} s")
