"""The closed-loop simulator: compiled integrators and the Python entry points."""

from .options import SolverOptions
from .simulate import BatchResult, simulate, simulate_batch
from .status import Status

__all__ = ["BatchResult", "SolverOptions", "Status", "simulate", "simulate_batch"]
