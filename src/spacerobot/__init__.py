"""spacerobot: simulation and control of planar free-floating space manipulators.

Quick start::

    import spacerobot as sr
    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.PD.from_inertia(robot), sr.SumOfSines.paper(),
                      q0=[1.5, 1.0, 1.0], t_final=30.0, actuator=sr.Actuator.paper())
    res.plot("errors")
"""

from . import _jit_cache as _jit_cache  # first: clears a stale Numba cache before any kernel is imported
from . import animation
from .actuators import Actuator, DeadZone, Saturation
from .control import MBFT, NNFT, PNN, SMC, Funnel, RBFNetwork
from .control.open_loop import OpenLoop
from .control.pd import PD
from .errors import ConfigError, SimulationError
from .model import Robot, kinematics
from .model.kinematics import generalized_jacobian, jacobian, jacobian_dot
from .reference import Quintic, Sampled, Sinusoid, SumOfSines
from .result import SimulationResult
from .sim import BatchResult, simulate, simulate_batch

__all__ = [
    "MBFT",
    "NNFT",
    "PD",
    "PNN",
    "SMC",
    "Actuator",
    "BatchResult",
    "ConfigError",
    "DeadZone",
    "Funnel",
    "OpenLoop",
    "Quintic",
    "RBFNetwork",
    "Robot",
    "Sampled",
    "Saturation",
    "SimulationError",
    "SimulationResult",
    "Sinusoid",
    "SumOfSines",
    "animation",
    "generalized_jacobian",
    "jacobian",
    "jacobian_dot",
    "kinematics",
    "simulate",
    "simulate_batch",
]
__version__ = "0.1.0"
