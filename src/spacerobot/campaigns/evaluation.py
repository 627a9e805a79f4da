"""Metrics of many scenario variants: the one function campaigns (and gain tuning) call per batch of runs.

:func:`evaluate` simulates each scenario as its file says (its ``[solver]``: a campaign sets a coarse record
grid, 10 ms by default) and computes :func:`spacerobot.metrics.compute_metrics` from the records, against the
scenario's own funnel or, for a controller without one, the paper's (as ``spacerobot run`` does). Its interface
is deliberately small, a list of scenarios in and one flat dict per run out, so that its inside can become
metrics computed in the compiled loop without changing any caller.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from ..control import Funnel
from ..metrics import compute_metrics
from ..result import coordinate_names
from ..scenarios import Scenario
from .requirement import PER_COORDINATE

__all__ = ["RUN_FIELDS", "evaluate", "metric_columns"]

#: run-level fields of every row (besides the metric columns)
RUN_FIELDS = ("status", "status_time", "message", "n_steps", "n_rejected")


@functools.cache
def _paper_funnel() -> Funnel:
    """The funnel runs of controllers without one are checked against (built once per process; immutable)."""
    return Funnel.paper()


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
    Ts of a run that stopped before Ts) is NaN. ``initial_window`` [s] and ``period`` [s] are passed to
    :func:`~spacerobot.metrics.compute_metrics`.

    ``trajectories`` (names among q, dq, qd, e, v, tau) adds ``"trajectory"``: {name: float32 array of every
    ``stride``-th record, (records, coordinates)}; the run's record times are ``"trajectory_t"``.
    """
    rows = []
    for sc in variants:
        res = sc.simulate()
        funnel = sc.funnel if sc.funnel is not None else _paper_funnel()
        rm = compute_metrics(res, run=sc.name, funnel=funnel, t_final=sc.solver.t_final,
                             initial_window=initial_window, period=period)
        row: dict[str, Any] = {"status": str(res.status), "status_time": float(res.status_time),
                               "message": res.message, "n_steps": int(res.stats.get("n_steps", 0)),
                               "n_rejected": int(res.stats.get("n_rejected", 0))}
        if trajectories:
            row["trajectory"] = {name: np.asarray(getattr(res, name)[::stride], dtype=np.float32)
                                 for name in trajectories}
            row["trajectory_t"] = np.asarray(res.t[::stride])
        for coord, jm in rm.joints.items():
            for metric, v in asdict(jm).items():
                row[f"{metric}.{coord}"] = math.nan if v is None else float(v)
        rows.append(row)
    return rows
