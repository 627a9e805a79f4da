"""Metrics computed inside the compiled loop (metric mode): what :func:`spacerobot.sim.simulate_metrics` and
``simulate(..., metrics=...)`` return, without storing the trajectory.

The driver (sim/driver.py) runs as usual but, instead of storing each record, folds it into per-coordinate
accumulators, on the very record grid (``record_dt``) a recorded run would have; :func:`finish` then turns them
into the metrics of :mod:`spacerobot.metrics`, with the same definitions. They equal
:func:`~spacerobot.metrics.compute_metrics` on the recorded run to rounding: maxima, the funnel checks and the
settling time are exact, sums are compensated (Neumaier), the variance is Welford's with a compensated M2
(tests/test_streaming_metrics.py checks 1e-12 relative). Memory per run: the record times (8 bytes per record)
and, for a network controller, one weight norm per coordinate and record (``weight_growth`` compares windows that
depend on when the run ends, so their norms are kept; the summaries are then computed by metrics.py itself).

The error is checked against the request's funnel, else the controller's own, else the paper's (as
``spacerobot run`` and the campaigns do).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import check_keywords
from ..control import Funnel
from ..errors import ConfigError
from ..metrics import (
    JOINT_METRICS,
    WEIGHT_METRICS,
    JointMetrics,
    RunMetrics,
    not_applicable_notes,
    weight_index,
    weight_summaries,
)
from ..result import coordinate_names
from . import driver
from .status import STATUS_BY_CODE

__all__ = ["METRIC_NAMES", "MetricsRequest", "StreamedMetrics", "buffers", "finish", "metric_parameters",
           "paper_funnel"]

#: every per-coordinate metric, in :class:`~spacerobot.metrics.JointMetrics` order
METRIC_NAMES = (*JOINT_METRICS, *WEIGHT_METRICS)
_C = {name: i for i, name in enumerate(driver.ACC_COLUMNS)}


@functools.cache
def paper_funnel() -> Funnel:
    """The funnel runs of controllers without one are checked against (built once per process; immutable)."""
    return Funnel.paper()


@check_keywords
@dataclass(frozen=True)
class MetricsRequest:
    """What a run in metric mode computes (the arguments of :func:`~spacerobot.metrics.compute_metrics`).

    Args:
        funnel: the funnel the error is checked against [rad] (None: the controller's own, else the paper's).
        initial_window: length of the "initial stage" for ``peak_torque_initial`` [s], > 0.
        period: the reference's period for ``weight_period_change`` [s], > 0 (2 pi for q_d = sin t).
        run: the run's name in the result.
    """

    funnel: Any = None
    initial_window: float = 2.0
    period: float = 2 * math.pi
    run: str = "run"

    def __post_init__(self) -> None:
        for name in ("initial_window", "period"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, int | float) or not (math.isfinite(x) and x > 0):
                raise ConfigError(f"{name} must be a finite number of seconds > 0, got {x!r}")
            object.__setattr__(self, name, float(x))
        f = self.funnel
        if f is not None and not (hasattr(f, "pack") and hasattr(f, "Ts")):
            raise ConfigError(f"funnel must be a spacerobot Funnel (or None), got {type(f).__name__}")
        if not isinstance(self.run, str):
            raise ConfigError(f"run must be a string, got {type(self.run).__name__}")

    def funnel_for(self, controller: Any) -> Any:
        """The funnel of a run of ``controller``: this request's, else the controller's own, else the paper's."""
        if self.funnel is not None:
            return self.funnel
        own = getattr(controller, "funnel", None)
        return paper_funnel() if own is None else own


@dataclass(frozen=True, eq=False)
class StreamedMetrics(RunMetrics):
    """:class:`~spacerobot.metrics.RunMetrics` of a run in metric mode, with the simulator's sentence
    (``message``, empty when ok) and counts (``stats``: n_steps, n_rejected, n_rhs)."""

    message: str = ""
    stats: Mapping[str, int] = field(default_factory=dict)


def metric_parameters(funnel: Any, m: int, state_labels: Sequence[str], nz: int, initial_window: float
                      ) -> np.ndarray:
    """The driver's packed metric parameters ``mp`` (sim/driver.py ``_accumulate``): the funnel packed (10
    per coordinate), ``initial_window`` [s], the number of network nodes (0: no weights) and the state column
    of each weight ``W[node, joint]`` (node-major)."""
    key = (m, tuple(state_labels), nz, float(initial_window))
    if funnel is paper_funnel() and key in _PAPER_MP:  # the same for every run of a campaign without a funnel
        return _PAPER_MP[key]
    index = weight_index(state_labels, m, nz)
    tail = np.zeros(0) if index is None else index.ravel().astype(np.float64)
    mp = np.concatenate([funnel.pack(m), [float(initial_window), 0.0 if index is None else index.shape[0]], tail])
    if funnel is paper_funnel():
        _PAPER_MP[key] = mp  # shared by the runs: the driver only reads it (a read-only flag would not match
        # the compiled signature)
    return mp


_PAPER_MP: dict[tuple[Any, ...], np.ndarray] = {}


def buffers(mp: np.ndarray, m: int, ny: int, n_records: int) -> tuple[np.ndarray, ...]:
    """The driver's outputs in metric mode, in its argument order: ``T (n_records)``, one-row ``Y``, ``V``,
    ``TAU``, ``REF``, ``info (8)``, then ``mp``, the accumulators ``MACC (m, NACC)`` and the weight norms ``WN``
    (n_records x m with weights, else empty)."""
    A = np.zeros((m, driver.NACC))
    A[:, _C["inside_after"]] = 1.0
    n_nodes = int(mp[10 * m + 1])
    return (np.zeros(n_records), np.zeros((1, ny)), np.zeros((1, m)), np.zeros((1, m)), np.zeros((1, 3 * m)),
            np.zeros(8), mp, A, np.zeros((n_records if n_nodes else 0, m)))


def _total(s: float, c: float) -> float:
    """A compensated sum's value (a non-finite sum is its own value: its compensation is meaningless)."""
    return s + c if math.isfinite(s) else s


def finish(request: MetricsRequest, funnel: Any, out: tuple[np.ndarray, ...], *, t_final: float, controller: str,
           message: str) -> StreamedMetrics:
    """The metrics of a run in metric mode from the driver's outputs ``out`` (as made by :func:`buffers`);
    ``t_final`` [s] is the planned end, ``controller`` the controller's type name, ``message`` the simulator's."""
    T, info, A, WN = out[0], out[5], out[7], out[8]
    m = A.shape[0]
    status, t_stop, k = int(info[0]), float(info[1]), int(info[3])
    t = T[:k]
    completed = status == driver.ST_OK
    Ts = np.broadcast_to(np.atleast_1d(np.asarray(funnel.Ts, dtype=float)), (m,))
    weights = WN.shape[0] > 0 and not np.isnan(WN[:k]).any()
    names = coordinate_names(m)
    c = _C
    joints = {}
    for j, name in enumerate(names):
        a = A[j]
        nj, na = a[c["n"]], a[c["n_after"]]
        rmse_a = maxa = math.nan
        in_f: bool | None = None
        if Ts[j] >= t_final:  # n/a: the planned run ends before the funnel's fixed time
            pass
        elif na > 0:
            rmse_a = math.sqrt(_total(a[c["sum_e2_after"]], a[c["c_e2_after"]]) / na)
            maxa = float(a[c["max_abs_e_after"]])
            in_f = bool(completed and a[c["inside_after"]] == 1.0)
        else:
            in_f = False
        if not completed or a[c["outside_last"]] == 1.0:
            settle = math.nan
        else:
            settle = float(t[0]) if a[c["outside_any"]] == 0.0 else float(a[c["settle_t"]])
        joints[name] = JointMetrics(
            rmse=math.sqrt(_total(a[c["sum_e2"]], a[c["c_e2"]]) / nj),
            rmse_after_ts=rmse_a,
            variance=_total(a[c["m2_e"]], a[c["c_m2_e"]]) / nj,
            max_abs_error_after_ts=maxa,
            settling_time=settle,
            in_funnel_after_ts=in_f,
            peak_command=float(a[c["peak_v"]]),
            peak_torque=float(a[c["peak_tau"]]),
            peak_torque_initial=float(a[c["peak_tau_initial"]]),  # the record at t = 0 is always in the window
            effort=_total(a[c["effort"]], a[c["c_effort"]]),
            total_variation=_total(a[c["tv"]], a[c["c_tv"]]),
            **(weight_summaries(t, WN[:k, j], request.period) if weights else {}),
        )
    return StreamedMetrics(run=request.run, controller=controller, status=str(STATUS_BY_CODE[status]),
                           status_time=t_stop if not completed else float(t_final), t_end=float(t[-1]),
                           t_final=float(t_final), Ts=float(Ts.max()), joints=joints,
                           notes=not_applicable_notes(Ts, t_final, names), message=message,
                           stats={"n_steps": int(info[4]), "n_rejected": int(info[5]), "n_rhs": int(info[6])})
