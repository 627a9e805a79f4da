"""Scenario files: one TOML file describes one simulation run, every value explicit, validated on load.

A scenario holds the plant (``[robot]``), the actuator (``[actuator.dead_zone]``, optional
``[actuator.saturation]``), the controller with every gain (``[controller]``, with its own nominal robot
``[controller.nominal]`` when it uses a model, its ``[controller.funnel]`` and ``[controller.network]``), the
reference (``[reference]``), the initial state (``[initial_state]``) and the integrator (``[solver]``).
Model uncertainty is the difference between ``[robot]`` (the plant simulated) and ``[controller.nominal]``
(what the controller believes).

Loading is staged:

1. the TOML text is checked against pydantic models (``extra="forbid"``, strict types): unknown keys, wrong
   types and missing keys are rejected;
2. lengths are checked against the robot's number of coordinates, and the solver's steps against each other;
3. the values are turned into the frozen spacerobot objects (:class:`~spacerobot.Robot`, the controllers,
   :class:`~spacerobot.Actuator`, ...), whose own validation rejects impossible values.

Either way the error is one :class:`~spacerobot.errors.ConfigError` whose message names the file and the key
path, e.g. ``mbft.toml: controller.K3: must have 3 entries (one per coordinate: base, joint1, joint2), got 2``.

The code is split by responsibility: :mod:`.types` (value types), :mod:`.specs` (the sections),
:mod:`.controllers` (everything controller-specific), :mod:`.errors` (messages), :mod:`.build` (checks and
objects), :mod:`.load` (:class:`Scenario`, :func:`from_dict`, :func:`loads`, :func:`load`), :mod:`.toml` (the
writer) and :mod:`.paths` (values by path, ``--set`` overrides). This module documents the format and keeps the
names it used to define importable from here.
"""

from __future__ import annotations

from .build import SolverSettings
from .controllers import CONTROLLER_TYPES, control_class
from .load import Scenario, from_dict, load, loads
from .specs import NAME_PATTERN, REFERENCE_TYPES, SCHEMA_VERSION
from .toml import dumps_toml

__all__ = ["CONTROLLER_TYPES", "NAME_PATTERN", "REFERENCE_TYPES", "SCHEMA_VERSION", "Scenario", "SolverSettings",
           "control_class", "dumps_toml", "from_dict", "load", "loads"]
