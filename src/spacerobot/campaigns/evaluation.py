"""Metrics of many scenario variants: the one function campaigns (and gain tuning) call per batch of runs.

:func:`evaluate` simulates each scenario as its file says (its ``[solver]``: a campaign sets a coarse record
grid, 10 ms by default) and returns the metrics of :mod:`spacerobot.metrics` on that grid, against the
scenario's own funnel or, for a controller without one, the paper's (as ``spacerobot run`` does). The metrics
are computed inside the compiled loop (``Scenario.simulate(metrics=...)``, :mod:`spacerobot.sim.streaming`): no
trajectory is stored, and the values equal :func:`~spacerobot.metrics.compute_metrics` on the recorded run to
rounding (1e-12 relative, tests/test_streaming_metrics.py). When trajectories are requested the run is recorded
and its metrics are computed from the records. The interface is deliberately small, a list of scenarios in and
one flat dict per run out.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ChatterWarning
from ..metrics import RunMetrics, compute_metrics
from ..result import coordinate_names
from ..scenarios import Scenario
from ..sim.streaming import METRIC_NAMES, MetricsRequest, paper_funnel
from .requirement import PER_COORDINATE

__all__ = ["RUN_FIELDS", "evaluate", "metric_columns"]

#: run-level fields of every row (besides the metric columns)
RUN_FIELDS = ("status", "status_time", "message", "n_steps", "n_rejected")


def metric_columns(n_dof: int) -> list[str]:
    """The metric column names ``<metric>.<coordinate>`` for ``n_dof`` coordinates, in table order."""
    return [f"{m}.{c}" for m in PER_COORDINATE for c in coordinate_names(n_dof)]


def evaluate(variants: Sequence[Scenario], *, initial_window: float = 2.0, period: float = 2 * math.pi,
             trajectories: Sequence[str] = (), stride: int = 1) -> list[dict[str, Any]]:
    """Simulate every scenario and return its metrics, one flat dict per run, in order.

    Each dict holds ``status`` (``"ok"``, ``"diverged"``, ``"left the funnel"``, ...), ``status_time`` [s] (when
    the run stopped; t_final if it completed), ``message`` (the simulator's sentence, empty when ok),
    ``n_steps`` and ``n_rejected`` (integrator counts) and one float per metric and coordinate,
    ``<metric>.<coordinate>`` (e.g. ``rmse_after_ts.joint1`` [rad]; see :mod:`spacerobot.metrics` for the
    definitions and units). ``in_funnel_after_ts`` is 1.0 / 0.0, and NaN when it does not apply (Ts >=
    t_final); a metric that does not exist for the run (weights of a controller without a network, RMSE after
    Ts of a run that stopped before Ts) is NaN. ``initial_window`` [s] (``peak_torque_initial``) and ``period``
    [s] (``weight_period_change``) are as for :func:`~spacerobot.metrics.compute_metrics`.

    ``trajectories`` (names among q, dq, qd, e, v, tau) adds ``"trajectory"``: {name: float32 array of every
    ``stride``-th record, (records, coordinates)}; the run's record times are ``"trajectory_t"``.
    """
    request = MetricsRequest(initial_window=initial_window, period=period)  # the funnel: each scenario's
    with warnings.catch_warnings():  # the spec loaders check for chatter (refuse_chatter); a row's n_steps shows it
        warnings.simplefilter("ignore", ChatterWarning)
        return [_evaluate_one(sc, request, initial_window, period, trajectories, stride) for sc in variants]


def _evaluate_one(sc: Scenario, request: MetricsRequest, initial_window: float, period: float,
                  trajectories: Sequence[str], stride: int) -> dict[str, Any]:
    row: dict[str, Any]
    rm: RunMetrics
    if trajectories:
        res = sc.simulate()
        funnel = sc.funnel if sc.funnel is not None else paper_funnel()
        rm = compute_metrics(res, run=sc.name, funnel=funnel, t_final=sc.solver.t_final,
                             initial_window=initial_window, period=period)
        row = {"status": str(res.status), "status_time": float(res.status_time), "message": res.message,
               "n_steps": int(res.stats.get("n_steps", 0)), "n_rejected": int(res.stats.get("n_rejected", 0)),
               "trajectory": {name: np.asarray(getattr(res, name)[::stride], dtype=np.float32)
                              for name in trajectories},
               "trajectory_t": np.asarray(res.t[::stride])}
    else:
        sm = sc.simulate(metrics=request)
        rm = sm
        row = {"status": sm.status, "status_time": float(sm.status_time), "message": sm.message,
               "n_steps": int(sm.stats["n_steps"]), "n_rejected": int(sm.stats["n_rejected"])}
    for coord, jm in rm.joints.items():
        for metric in METRIC_NAMES:
            v = getattr(jm, metric)
            row[f"{metric}.{coord}"] = math.nan if v is None else float(v)
    return row
