"""Scenario files: one TOML file describes one simulation run, validated on load.

A scenario holds the plant (``[robot]``), the actuator (``[actuator.dead_zone]``, optional
``[actuator.saturation]``), the controller with every gain (``[controller]``, with its own nominal robot
``[controller.nominal]`` when it uses a model, its ``[controller.funnel]`` and ``[controller.network]``), the
reference (``[reference]``), the initial state (``[initial_state]``) and the integrator (``[solver]``).
Model uncertainty is the difference between ``[robot]`` (the plant simulated) and ``[controller.nominal]``
(what the controller believes). An optional ``[environment]`` adds external disturbance torques
(``[environment.disturbance]``), measurement noise (``[environment.noise]``) and an input delay
(``delay_samples``) to the run; each part is off when left out (noise and delay need ``solver.sample_period``).

Robots of any size: ``[robot]`` lists the base and n >= 1 links; every per-coordinate value (gains, dead zones,
limits, initial state, reference offsets, environment parameters) may be one number for every coordinate or a
list of n + 1. ``[controller] preset = "NAME"`` builds the controller with the class's preset classmethod
(:mod:`.controllers`); ``[reference] type = "sampled"`` interpolates a table of q_d. docs/scenarios.md is the
reference for all of it.

Keys that may be left out, and their defaults (the same values :func:`spacerobot.simulate` uses):

* ``description``: ``""``;
* ``solver.record_dt``: 1 ms, rounded to a whole multiple of ``dt`` for rk4 (at least ``dt``, at most
  ``t_final``);
* ``solver.dt_min``: ``dt / 1024`` for rk4, ``1e-12 * max(1, t_final)`` s for dopri5;
* ``solver.state_limit``: 1e6;
* ``[controller.dead_zone]`` (MBFT: the dead zone the controller inverts): the plant's ``[actuator.dead_zone]``.
  A different one is allowed (it is model uncertainty) and :func:`~spacerobot.scenarios.scenario_notes` states it;
* ``solver.rtol``/``atol`` (dopri5 only, then required), ``solver.sample_period``, ``[actuator.saturation]`` and
  ``[environment]``: not used;
* ``[reference] bc_type`` (sampled): ``"not-a-knot"``; ``[environment] delay_samples``: 0; the noise's keys: 0
  (seed 0); ``[environment.disturbance] n_terms`` (band_limited): 64, ``phase`` (sinusoid): 0.

Values can be changed without editing the file: ``load(path, overrides=["solver.t_final=10",
"plant.masses[1]=5"])``, or ``spacerobot run FILE --set solver.t_final=10``; see :mod:`.paths` for the paths
(``plant.``, ``dead_zone.`` and ``initial.`` are aliases of ``robot.``, ``actuator.dead_zone.`` and
``initial_state.``).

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
writer), :mod:`.paths` (values by path, ``--set`` overrides) and :mod:`.notes` (caveats of a valid scenario).
This module documents the format and keeps the names it used to define importable from here.
"""

from __future__ import annotations

from .build import SolverSettings
from .controllers import CONTROLLER_TYPES, control_class
from .load import Scenario, from_dict, load, loads
from .specs import NAME_PATTERN, REFERENCE_TYPES, SCHEMA_VERSION
from .toml import dumps_toml

__all__ = ["CONTROLLER_TYPES", "NAME_PATTERN", "REFERENCE_TYPES", "SCHEMA_VERSION", "Scenario", "SolverSettings",
           "control_class", "dumps_toml", "from_dict", "load", "loads"]
