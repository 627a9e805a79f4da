"""Exceptions raised by spacerobot.

Every bad input is reported as a :class:`ConfigError` (a ``ValueError``) whose message names the parameter and
the rule it broke, so that a user never has to read a traceback to learn what was wrong.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value broke a rule; the message names the parameter and the rule."""


class SimulationError(RuntimeError):
    """A simulation could not be carried out (raised only when the caller asks for errors over statuses)."""


class UnknownKeywordError(ConfigError, TypeError):
    """An unknown keyword argument (a TypeError too, as Python raises for any function's unknown keyword)."""


class ChatterWarning(UserWarning):
    """An adaptive integrator (dopri5) was given a law whose torque jumps (see ``Controller.discontinuity``): its
    step control will shrink the step at every jump, so the run is very slow; use rk4."""
