"""The sections of a scenario file as pydantic models (stage 1 of loading: keys and types).

Every model forbids unknown keys and is frozen. The ``[controller]`` table is kept as a plain table here: its
sections (gains, ``[controller.nominal]``, ``[controller.funnel]``, ...) are validated by
:mod:`.controllers`, which owns everything controller-specific. Lengths and ranges are checked later, in
:mod:`.build`, where the number of coordinates is known.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field

from .types import Bool, Int, Levels, Mat, Num, NumOrVec, OptNum, Spec, Table, Text, Vec

__all__ = ["DISTURBANCE_KINDS", "NAME_PATTERN", "REFERENCE_TYPES", "SCHEMA_VERSION", "ActuatorSpec",
           "BandLimitedSpec", "ConstantSpec", "DeadZoneSpec", "DisturbanceSpec", "EnvironmentSpec",
           "InitialStateSpec", "NoiseSpec", "QuinticSpec", "ReferenceSpec", "RobotSpec", "SampledSpec",
           "SaturationSpec", "ScenarioSpec", "SinusoidSpec", "SolverSpec", "SumOfSinesSpec", "TaskSpaceSpec"]

SCHEMA_VERSION = 1
NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
REFERENCE_TYPES = ("sum_of_sines", "quintic", "sampled", "task_space")
DISTURBANCE_KINDS = ("constant", "sinusoid", "band_limited")


class RobotSpec(Spec):
    """A planar free-floating chain, base first (see :class:`spacerobot.Robot`): kg, kg m^2, m, m.

    One entry per body: the base and n links (n >= 1), so the robot has n + 1 coordinates (base, joint1, ...).
    """

    masses: Vec
    inertias: Vec
    lengths: Vec
    com_offsets: Vec


class DeadZoneSpec(Spec):
    """Input dead zone of every actuator (eq. 2): one number for every coordinate, or one per coordinate [N m, -]."""

    b_right: NumOrVec
    b_left: NumOrVec
    h_right: NumOrVec
    h_left: NumOrVec


class SaturationSpec(Spec):
    """Torque limits: one number for every coordinate, or one per coordinate [N m]."""

    lower: NumOrVec
    upper: NumOrVec


class ActuatorSpec(Spec):
    """``free_base = true``: the base attitude has no actuator (free-floating; :class:`spacerobot.Actuator`)."""

    dead_zone: DeadZoneSpec
    saturation: SaturationSpec | None = None
    free_base: Bool = False


class SumOfSinesSpec(Spec):
    type: Literal["sum_of_sines"]
    amplitude: Mat
    frequency: Mat
    phase: Mat
    offset: NumOrVec


class QuinticSpec(Spec):
    type: Literal["quintic"]
    start: NumOrVec
    goal: NumOrVec
    t_start: Num
    t_end: Num


class SampledSpec(Spec):
    """A table of q_d [rad] at ``times`` [s], interpolated by a C2 cubic spline (:class:`spacerobot.Sampled`).

    ``values``: one row per time, each row one number for every coordinate or one per coordinate (or a flat list:
    one number per time, for every coordinate). ``bc_type``: the spline's end conditions ("clamped": at rest).
    """

    type: Literal["sampled"]
    times: Vec
    values: Levels
    bc_type: Literal["not-a-knot", "clamped", "natural"] = "not-a-knot"


class LinePathSpec(Spec):
    """The hand along a straight line from ``start`` to ``end`` [m] in ``duration`` [s] from ``t_start`` [s]."""

    kind: Literal["line"]
    start: Vec
    end: Vec
    duration: Num
    t_start: Num = 0.0


class CirclePathSpec(Spec):
    """An arc about ``center`` [m] of ``radius`` [m], the polar angle from ``start_angle`` by ``sweep`` [rad]."""

    kind: Literal["circle"]
    center: Vec
    radius: Num
    duration: Num
    start_angle: Num = 0.0
    sweep: Num = 2.0 * math.pi
    t_start: Num = 0.0


class WaypointsPathSpec(Spec):
    """Straight segments through ``points`` ([x, y] each, [m]) reached at ``times`` [s], stopping at each."""

    kind: Literal["waypoints"]
    points: Mat
    times: Vec


PathSpec = Annotated[LinePathSpec | CirclePathSpec | WaypointsPathSpec, Field(discriminator="kind")]


class HoldSpec(Spec):
    """The base attitude held at ``angle`` [rad]."""

    kind: Literal["hold"]
    angle: Num = 0.0


class BaseQuinticSpec(Spec):
    """The base attitude from ``start`` to ``goal`` [rad] between ``t_start`` and ``t_end`` [s] (10-15-6 quintic)."""

    kind: Literal["quintic"]
    start: Num
    goal: Num
    t_end: Num
    t_start: Num = 0.0


BaseAttitudeSpec = Annotated[HoldSpec | BaseQuinticSpec, Field(discriminator="kind")]


class TaskSpaceSpec(Spec):
    """A hand path and a base-attitude profile solved into q_d by inverse kinematics on the plant ``[robot]``
    (:class:`spacerobot.TaskSpaceReference`): ``[reference.path]``, ``[reference.base_attitude]``; optional
    ``joints_guess`` [rad] (n joints), ``node_dt`` [s], ``min_singular_value`` [m/rad]."""

    type: Literal["task_space"]
    path: PathSpec
    base_attitude: BaseAttitudeSpec
    joints_guess: NumOrVec | None = None
    node_dt: Num = 0.01
    min_singular_value: OptNum = None


ReferenceSpec = Annotated[SumOfSinesSpec | QuinticSpec | SampledSpec | TaskSpaceSpec, Field(discriminator="type")]


class InitialStateSpec(Spec):
    """q0 [rad], dq0 [rad/s]: one number for every coordinate, or one per coordinate."""

    q0: NumOrVec
    dq0: NumOrVec


class SolverSpec(Spec):
    """``[solver]`` [s]. Keys left out get the simulator's defaults (:func:`spacerobot.sim.options.solver_defaults`)."""

    method: Literal["rk4", "dopri5"]
    t_final: Num
    dt: Num
    record_dt: OptNum = None
    dt_min: OptNum = None
    state_limit: OptNum = None
    rtol: OptNum = None
    atol: OptNum = None
    sample_period: OptNum = None


class ConstantSpec(Spec):
    """``d = torque`` [N m] (:meth:`spacerobot.environment.Disturbance.constant`)."""

    kind: Literal["constant"]
    torque: NumOrVec


class SinusoidSpec(Spec):
    """``d_i = amplitude_i sin(frequency_i t + phase_i)`` [N m, rad/s, rad] (:meth:`~.Disturbance.sinusoid`)."""

    kind: Literal["sinusoid"]
    amplitude: NumOrVec
    frequency: NumOrVec
    phase: NumOrVec = 0.0


class BandLimitedSpec(Spec):
    """A random torque of the given RMS [N m], no content above ``bandwidth`` [Hz], from ``seed``
    (:meth:`~.Disturbance.band_limited`)."""

    kind: Literal["band_limited"]
    rms: NumOrVec
    bandwidth: Num
    seed: Int
    n_terms: Int = 64


DisturbanceSpec = Annotated[ConstantSpec | SinusoidSpec | BandLimitedSpec, Field(discriminator="kind")]


class NoiseSpec(Spec):
    """Measurement noise (:class:`spacerobot.environment.MeasurementNoise`): Gaussian sigma on q [rad] and dq
    [rad/s], the encoder resolution of q [rad] (0: none), the seed of the noise sequence."""

    sigma_q: NumOrVec = 0.0
    sigma_dq: NumOrVec = 0.0
    resolution: NumOrVec = 0.0
    seed: Int = 0


class EnvironmentSpec(Spec):
    """``[environment]`` (:class:`spacerobot.environment.Environment`): each part off when left out."""

    delay_samples: Int = 0
    disturbance: DisturbanceSpec | None = None
    noise: NoiseSpec | None = None


class ScenarioSpec(Spec):
    """The whole file (the ``controller`` table is validated by :mod:`.controllers`)."""

    schema_version: Int
    name: Text
    title: Text
    description: Text = ""
    robot: RobotSpec
    actuator: ActuatorSpec
    environment: EnvironmentSpec | None = None
    controller: Table
    reference: ReferenceSpec
    initial_state: InitialStateSpec
    solver: SolverSpec
