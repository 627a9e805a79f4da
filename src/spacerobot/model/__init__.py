"""The free-floating planar chain: its parameters (:class:`Robot`) and the compiled kernels of its dynamics."""

from . import kinematics
from .kinematics import (
    angular_momentum,
    base_attitude_jacobian,
    end_effector_acceleration,
    end_effector_position,
    end_effector_velocity,
    free_floating_base_attitude,
    generalized_jacobian,
    jacobian,
    jacobian_dot,
)
from .robot import Robot

__all__ = [
    "Robot",
    "angular_momentum",
    "base_attitude_jacobian",
    "end_effector_acceleration",
    "end_effector_position",
    "end_effector_velocity",
    "free_floating_base_attitude",
    "generalized_jacobian",
    "jacobian",
    "jacobian_dot",
    "kinematics",
]
