"""Exceptions raised by spacerobot.

Every bad input is reported as a :class:`ConfigError` (a ``ValueError``) whose message names the parameter and
the rule it broke, so that a user never has to read a traceback to learn what was wrong.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from typing import ClassVar


class ConfigError(ValueError):
    """A configuration value broke a rule; the message names the parameter and the rule."""


class SimulationError(RuntimeError):
    """A simulation could not be carried out (raised only when the caller asks for errors over statuses)."""


class WorkersLostError(RuntimeError):
    """A campaign's or tuning run's workers failed it, not its input or its runs: a worker process died (killed,
    out of memory), or a Dask cluster lost every worker (one that cannot import spacerobot leaves at once). The
    finished chunks are kept; the same command resumes. The command line says it in one line (exit 3)."""


class UnknownKeywordError(ConfigError, TypeError):
    """An unknown keyword argument (a TypeError too, as Python raises for any function's unknown keyword)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, raised by a command that has already saved what it could: its message says what was kept and how
    to resume, and the command line prints it instead of its generic "the output folder was left as it was".

    The message is also kept in :attr:`last` (the command line clears it when it starts), because the CLI
    framework (typer) catches a KeyboardInterrupt itself and returns exit status 130 without the exception.
    """

    last: ClassVar[str] = ""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        Interrupted.last = message


class InputDelayWarning(UserWarning):
    """A run's input delay (``Environment.delay_samples`` samples of ``sample_period``) is at least as long as the
    run: no command reaches the actuators before t_final, which apply zero torque until then (a scenario file with
    such a delay is refused when it is loaded)."""


class ResolutionWarning(UserWarning):
    """The run's time grid cannot resolve part of the set-up: a disturbance term faster than rk4's step (it
    aliases: a 1000 Hz sinusoid at dt = 1 ms acts as a constant), or a sample period as long as the run (the
    controller samples once, at t = 0)."""


@contextlib.contextmanager
def warm_up_run() -> Iterator[None]:
    """Context of a deliberately short run (a few steps, to compile or load the code): a scenario's input delay
    or sample period outlasts it by design, so its :class:`InputDelayWarning` or :class:`ResolutionWarning` is not
    shown (the full run shows it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputDelayWarning)
        warnings.simplefilter("ignore", ResolutionWarning)
        yield


class ChatterWarning(UserWarning):
    """An adaptive integrator (dopri5) was given a law whose torque jumps (see ``Controller.discontinuity``): its
    step control will shrink the step at every jump, so the run is very slow; use rk4."""


class CacheLocationWarning(UserWarning):
    """Numba's compiled code is not cached where asked: ``NUMBA_CACHE_DIR`` cannot be written (the package's own
    folders are used, as Numba itself would), or no folder Numba looks in can be written (a read-only install run
    by a user without a writable home: a private temporary folder is used). The message names the folder
    (spacerobot/_jit_cache.py::ensure_cache_location)."""
