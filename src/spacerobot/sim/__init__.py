"""The closed-loop simulator: compiled integrators and the Python entry points."""

from .simulate import BatchResult, simulate, simulate_batch

__all__ = ["BatchResult", "simulate", "simulate_batch"]
