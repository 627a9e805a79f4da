"""spacerobot: simulation and control of planar free-floating space manipulators.

Quick start::

    import spacerobot as sr
    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.PD.from_inertia(robot), sr.SumOfSines.paper(),
                      q0=[1.5, 1.0, 1.0], t_final=30.0, actuator=sr.Actuator.paper())
    res.plot("errors")
"""

from . import _start_guard as _start_guard  # first: a Ctrl-C while the command starts is one line, exit 130

# isort: split
from . import _numba_environment as _numba_environment  # before Numba: a NUMBA_NUM_THREADS it refuses

# isort: split
from . import _jit_cache as _jit_cache  # clears a stale Numba cache before any kernel is imported
from . import animation
from .actuators import Actuator, DeadZone, Saturation
from .control import (
    LAW_SIGNATURE,
    MBFT,
    NNFT,
    PD,
    PNN,
    SMC,
    Controller,
    Funnel,
    Layout,
    OpenLoop,
    RBFNetwork,
    controller_from_dict,
    per_joint,
    validate_gain,
)
from .environment import Disturbance, Environment, MeasurementNoise
from .errors import ChatterWarning, ConfigError, InputDelayWarning, ResolutionWarning, SimulationError
from .model import Robot, kinematics
from .model.kinematics import generalized_jacobian, jacobian, jacobian_dot
from .reference import Quintic, QuinticHermite, Reference, Sampled, Sinusoid, SumOfSines
from .result import SimulationResult
from .sim import (
    BatchResult,
    MetricsRequest,
    SolverOptions,
    Status,
    reference_from_dict,
    replay_inputs,
    simulate,
    simulate_batch,
    simulate_metrics,
)
from .task_space import AttitudeProfile, CirclePath, LinePath, TaskSpaceReference, WaypointPath

__all__ = [
    "LAW_SIGNATURE",
    "MBFT",
    "NNFT",
    "PD",
    "PNN",
    "SMC",
    "Actuator",
    "AttitudeProfile",
    "BatchResult",
    "ChatterWarning",
    "CirclePath",
    "ConfigError",
    "Controller",
    "DeadZone",
    "Disturbance",
    "Environment",
    "Funnel",
    "InputDelayWarning",
    "Layout",
    "LinePath",
    "MeasurementNoise",
    "MetricsRequest",
    "OpenLoop",
    "Quintic",
    "QuinticHermite",
    "RBFNetwork",
    "Reference",
    "ResolutionWarning",
    "Robot",
    "Sampled",
    "Saturation",
    "SimulationError",
    "SimulationResult",
    "Sinusoid",
    "SolverOptions",
    "Status",
    "SumOfSines",
    "TaskSpaceReference",
    "WaypointPath",
    "animation",
    "controller_from_dict",
    "generalized_jacobian",
    "jacobian",
    "jacobian_dot",
    "kinematics",
    "per_joint",
    "reference_from_dict",
    "replay_inputs",
    "run_campaign",
    "simulate",
    "simulate_batch",
    "simulate_metrics",
    "tune",
    "validate_gain",
]
from ._version import __version__ as __version__


def __getattr__(name: str) -> object:  # run_campaign, tune on first use: campaigns import pandas, scipy.stats, pyarrow
    if name == "run_campaign":
        from .campaigns.run import run_campaign

        return run_campaign
    if name == "tune":  # likewise: tuning imports the campaign machinery
        from .tuning.run import tune

        return tune
    if name in _LAZY_SUBPACKAGES:  # sr.campaigns.read_trajectories(...) without an `import spacerobot.campaigns`
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'spacerobot' has no attribute {name!r}")


#: subpackages that ``spacerobot.<name>`` imports on first use (they load pandas, pyarrow, scipy.stats)
_LAZY_SUBPACKAGES = ("campaigns", "tuning", "scenarios", "experiments", "report", "plotting", "metrics")


def __dir__() -> list[str]:
    """The module's names with the lazy ones (run_campaign, tune and the subpackages above), which dir() and
    tab completion would not otherwise list until first used."""
    return sorted({*globals(), *__all__, *_LAZY_SUBPACKAGES})
