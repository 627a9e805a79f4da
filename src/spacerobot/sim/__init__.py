"""The closed-loop simulator: compiled integrators and the Python entry points."""

from .options import SolverOptions
from .replay import reference_from_dict, replay_inputs
from .simulate import BatchResult, simulate, simulate_batch, simulate_metrics
from .status import Status
from .streaming import MetricsRequest, StreamedMetrics

__all__ = ["BatchResult", "MetricsRequest", "SolverOptions", "Status", "StreamedMetrics", "reference_from_dict",
           "replay_inputs", "simulate", "simulate_batch", "simulate_metrics"]
