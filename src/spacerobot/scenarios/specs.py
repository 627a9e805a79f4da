"""The sections of a scenario file as pydantic models (stage 1 of loading: keys and types).

Every model forbids unknown keys and is frozen. The ``[controller]`` table is kept as a plain table here: its
sections (gains, ``[controller.nominal]``, ``[controller.funnel]``, ...) are validated by
:mod:`.controllers`, which owns everything controller-specific. Lengths and ranges are checked later, in
:mod:`.build`, where the number of coordinates is known.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .types import Int, Mat, Num, OptNum, Spec, Table, Text, Vec

__all__ = ["NAME_PATTERN", "REFERENCE_TYPES", "SCHEMA_VERSION", "ActuatorSpec", "DeadZoneSpec",
           "InitialStateSpec", "QuinticSpec", "ReferenceSpec", "RobotSpec", "SaturationSpec", "ScenarioSpec",
           "SolverSpec", "SumOfSinesSpec"]

SCHEMA_VERSION = 1
NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
REFERENCE_TYPES = ("sum_of_sines", "quintic")


class RobotSpec(Spec):
    """A planar free-floating chain, base first (see :class:`spacerobot.Robot`): kg, kg m^2, m, m."""

    masses: Vec
    inertias: Vec
    lengths: Vec
    com_offsets: Vec


class DeadZoneSpec(Spec):
    """Input dead zone of every actuator (eq. 2), one entry per coordinate [N m, -]."""

    b_right: Vec
    b_left: Vec
    h_right: Vec
    h_left: Vec


class SaturationSpec(Spec):
    """Torque limits per coordinate [N m]."""

    lower: Vec
    upper: Vec


class ActuatorSpec(Spec):
    dead_zone: DeadZoneSpec
    saturation: SaturationSpec | None = None


class SumOfSinesSpec(Spec):
    type: Literal["sum_of_sines"]
    amplitude: Mat
    frequency: Mat
    phase: Mat
    offset: Vec


class QuinticSpec(Spec):
    type: Literal["quintic"]
    start: Vec
    goal: Vec
    t_start: Num
    t_end: Num


ReferenceSpec = Annotated[SumOfSinesSpec | QuinticSpec, Field(discriminator="type")]


class InitialStateSpec(Spec):
    q0: Vec
    dq0: Vec


class SolverSpec(Spec):
    """``[solver]`` [s]. Keys left out get the simulator's defaults (:func:`.build.solver_defaults`)."""

    method: Literal["rk4", "dopri5"]
    t_final: Num
    dt: Num
    record_dt: OptNum = None
    dt_min: OptNum = None
    state_limit: OptNum = None
    rtol: OptNum = None
    atol: OptNum = None
    sample_period: OptNum = None


class ScenarioSpec(Spec):
    """The whole file (the ``controller`` table is validated by :mod:`.controllers`)."""

    schema_version: Int
    name: Text
    title: Text
    description: Text = ""
    robot: RobotSpec
    actuator: ActuatorSpec
    controller: Table
    reference: ReferenceSpec
    initial_state: InitialStateSpec
    solver: SolverSpec
