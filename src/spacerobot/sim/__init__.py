"""The closed-loop simulator: compiled integrators and the Python entry points."""

from .options import SolverOptions
from .simulate import BatchResult, simulate, simulate_batch, simulate_metrics
from .status import Status
from .streaming import MetricsRequest, StreamedMetrics

__all__ = ["BatchResult", "MetricsRequest", "SolverOptions", "Status", "StreamedMetrics", "simulate",
           "simulate_batch", "simulate_metrics"]
