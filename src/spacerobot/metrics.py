"""Per-joint performance metrics of one simulation run, and their CSV / JSON tables.

Every metric is computed from the recorded samples of a :class:`~spacerobot.result.SimulationResult` (a uniform
grid of ``record_dt``; the shipped scenarios record every 1 ms). Definitions, per coordinate ``j`` with the
tracking error ``e = q - q_d`` [rad]:

``rmse``
    ``sqrt(mean(e^2))`` over every recorded sample of the run [rad].
``rmse_after_ts``
    the same over the samples with ``t >= Ts`` (NaN if the run recorded none) [rad]. "After Ts" does not apply
    when ``Ts >= t_final`` (the planned run ends before the funnel's fixed time): then this metric,
    ``max_abs_error_after_ts`` and ``in_funnel_after_ts`` are n/a (NaN, None) and :attr:`RunMetrics.notes` says
    why.
``variance``
    the (population) variance of the error over the whole run, ``mean((e - mean(e))^2)`` [rad^2]. This is our
    reading of the paper's Fig. 18 ("variance comparison"), which does not define it; note
    ``rmse^2 = variance + mean(e)^2``.
``max_abs_error_after_ts``
    ``max |e|`` over ``t >= Ts`` (NaN if no sample) [rad].
``settling_time``
    the time from which the error stays strictly inside the funnel ``-Yl(t) < e < Yu(t)`` for the rest of the
    planned run [s]: the first sample after the last violation (0 if there is none). NaN when the error never
    settles: the last sample is outside, or the run stopped before its planned end. Controllers without a funnel
    of their own are checked against a reference funnel (the paper's).
``in_funnel_after_ts``
    true iff the run reached its planned end and every sample with ``t >= Ts`` is strictly inside the funnel
    (false when a run that stopped early recorded no sample after ``Ts``; None, n/a, when ``Ts >= t_final``).
``peak_command``, ``peak_torque``
    ``max |v|`` (controller command) and ``max |tau|`` (actuator torque, after the dead zone; an external
    disturbance is not part of it) [N m].
``peak_torque_initial``
    ``max |tau|`` over ``t <= initial_window`` (the "initial stage" of the paper's Example 4) [N m].
``effort``
    ``integral tau^2 dt`` by the trapezoidal rule [N^2 m^2 s].
``total_variation``
    ``sum_k |v_{k+1} - v_k|`` of the command on the record grid [N m], a chattering index. Peaks and total
    variation are sampled on the record grid: a finer grid can only raise them.

Run-level fields: ``status`` (the simulator's), ``status_time``, ``t_end`` (last recorded time), ``notes``
(caveats such as an n/a metric, with the reason) and, for
controllers whose internal state holds neural-network weights, per joint column ``i`` the norm ``|W_i|(t)``
summaries ``weight_norm_max`` (over the run), ``weight_growth`` (max over the last third of the run divided by
the max over the middle third; > 1 means still growing) and ``weight_period_change``
(``max |(|W_i|(t) - |W_i|(t - P))|`` over the last period ``P`` of the reference, divided by ``max |W_i|`` over
the last two periods: 0 when the weights have converged to the periodic steady state that a periodic reference
produces, NaN if the run is shorter than two periods).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ._files import atomic_write
from ._validate import check_call_keywords
from .errors import ConfigError
from .result import SimulationResult

#: the per-joint metric names, in table order
JOINT_METRICS = (
    "rmse",
    "rmse_after_ts",
    "variance",
    "max_abs_error_after_ts",
    "settling_time",
    "in_funnel_after_ts",
    "peak_command",
    "peak_torque",
    "peak_torque_initial",
    "effort",
    "total_variation",
)
#: units of each metric, for tables and the report
UNITS = {
    "rmse": "rad",
    "rmse_after_ts": "rad",
    "variance": "rad²",
    "max_abs_error_after_ts": "rad",
    "settling_time": "s",
    "in_funnel_after_ts": "",
    "peak_command": "N·m",
    "peak_torque": "N·m",
    "peak_torque_initial": "N·m",
    "effort": "N²·m²·s",
    "total_variation": "N·m",
    "weight_norm_max": "N·m",  # the largest norm of a weight column |W_i| (the network outputs torque)
    "weight_growth": "",
    "weight_period_change": "",
}
WEIGHT_METRICS = ("weight_norm_max", "weight_growth", "weight_period_change")


class FunnelLike(Protocol):
    """Anything with ``Ts`` [s] (scalar or per joint) and ``bounds(t, m) -> (Yl, Yu)`` of shape (len(t), m) [rad]
    (e.g. :class:`spacerobot.control.Funnel`)."""

    Ts: Any

    def bounds(self, t: Any, m: int | None = None) -> tuple[Any, Any]: ...


@dataclass(frozen=True)
class JointMetrics:
    """The metrics of one coordinate of one run (units in :data:`UNITS`)."""

    rmse: float
    rmse_after_ts: float
    variance: float
    max_abs_error_after_ts: float
    settling_time: float
    in_funnel_after_ts: bool | None  #: None: n/a (Ts >= t_final)
    peak_command: float
    peak_torque: float
    peak_torque_initial: float
    effort: float
    total_variation: float
    weight_norm_max: float = math.nan
    weight_growth: float = math.nan
    weight_period_change: float = math.nan


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run: run-level facts and one :class:`JointMetrics` per coordinate (base first)."""

    run: str
    controller: str
    status: str
    status_time: float
    t_end: float
    t_final: float
    Ts: float
    joints: dict[str, JointMetrics] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  #: caveats, e.g. why a metric is n/a

    @property
    def completed(self) -> bool:
        """True if the run reached its planned end with status "ok"."""
        return self.status == "ok"

    @property
    def names(self) -> list[str]:
        return list(self.joints)

    def values(self, metric: str) -> np.ndarray:
        """One metric over the coordinates, as a float array (booleans as 0/1, n/a as NaN)."""
        if metric not in JointMetrics.__dataclass_fields__:
            raise ConfigError(f"unknown metric {metric!r}; expected one of {list(JointMetrics.__dataclass_fields__)}")
        return np.array([math.nan if (v := getattr(jm, metric)) is None else float(v)
                         for jm in self.joints.values()])

    def replace_metric(self, metric: str, values: Sequence[Any]) -> RunMetrics:
        """A copy with one per-joint metric replaced (used to test that verdicts follow the metrics)."""
        vals = list(values)
        if len(vals) != len(self.joints):
            raise ConfigError(f"{metric}: need {len(self.joints)} values, got {len(vals)}")
        joints = {}
        for (name, jm), val in zip(self.joints.items(), vals, strict=True):
            d = asdict(jm)
            if metric not in d:
                raise ConfigError(f"unknown metric {metric!r}")
            d[metric] = val
            joints[name] = JointMetrics(**d)
        return RunMetrics(run=self.run, controller=self.controller, status=self.status,
                          status_time=self.status_time, t_end=self.t_end, t_final=self.t_final, Ts=self.Ts,
                          joints=joints, notes=self.notes)

    def with_status(self, status: str, status_time: float | None = None) -> RunMetrics:
        """A copy with another status (for tests of the verdict rules)."""
        return RunMetrics(run=self.run, controller=self.controller, status=status,
                          status_time=self.status_time if status_time is None else status_time,
                          t_end=self.t_end, t_final=self.t_final, Ts=self.Ts, joints=dict(self.joints),
                          notes=self.notes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (NaN and n/a as None; ``notes`` only when there are any)."""
        d: dict[str, Any] = {
            "run": self.run,
            "controller": self.controller,
            "status": self.status,
            "status_time": _json_float(self.status_time),
            "t_end": _json_float(self.t_end),
            "t_final": _json_float(self.t_final),
            "Ts": _json_float(self.Ts),
            "joints": {name: {k: (_json_float(v) if isinstance(v, float) else v) for k, v in asdict(jm).items()}
                       for name, jm in self.joints.items()},
        }
        if self.notes:
            d["notes"] = list(self.notes)
        return d

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> RunMetrics:
        """Inverse of :meth:`to_dict`."""
        def f(x: Any) -> float:
            return math.nan if x is None else float(x)

        joints = {}
        for name, jd in d["joints"].items():
            kw = {k: ((None if v is None else bool(v)) if k == "in_funnel_after_ts" else f(v)) for k, v in jd.items()}
            joints[name] = JointMetrics(**kw)
        return cls(run=d["run"], controller=d["controller"], status=d["status"], status_time=f(d["status_time"]),
                   t_end=f(d["t_end"]), t_final=f(d["t_final"]), Ts=f(d["Ts"]), joints=joints,
                   notes=tuple(d.get("notes", ())))


def _json_float(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def weight_index(labels: Sequence[str], m: int, nz: int) -> np.ndarray | None:
    """Where the NN weights are in a controller state of ``nz`` entries labelled ``labels``: the column of
    ``W[node, joint]``, an int array (n_nodes, m); None if the state is not a full set of weights.

    The NN controllers label their state ``W[node,joint]`` (row-major over nodes, then joints); any other
    state layout is not treated as weights.
    """
    if not labels or nz == 0 or nz % m or len(labels) != nz:
        return None
    if not all(lab.startswith("W[") for lab in labels):
        return None
    n_nodes = nz // m
    index = np.full((n_nodes, m), -1, dtype=np.int64)
    for col, lab in enumerate(labels):
        try:
            a, b = (int(x) for x in lab[2:-1].split(","))
        except ValueError:
            return None
        if not (0 <= a < n_nodes and 0 <= b < m):
            return None
        index[a, b] = col
    if (index < 0).any():
        return None
    return index


def weight_columns(res: SimulationResult) -> np.ndarray | None:
    """The controller state as NN weights, shape (N, n_nodes, m), or None if the run has no weights (see
    :func:`weight_index`) or a recorded weight is NaN."""
    index = weight_index(res.state_labels, res.n_dof, res.z.shape[1])
    if index is None:
        return None
    W = res.z[:, index]
    return None if np.isnan(W).any() else W


def compute_metrics(
    res: SimulationResult,
    *,
    run: str,
    funnel: FunnelLike,
    t_final: float | None = None,
    initial_window: float = 2.0,
    period: float = 2 * math.pi,
) -> RunMetrics:
    """Compute the metrics of ``res`` (see the module docstring for the definitions).

    Args:
        res: a simulation result (possibly stopped early).
        run: the run's name (a scenario name).
        funnel: the funnel the error is checked against (the controller's own, or the paper's).
        t_final: the planned end of the run [s] (default: from ``res.meta``, else the last record).
        initial_window: length of the "initial stage" for ``peak_torque_initial`` [s].
        period: the reference's period, for ``weight_period_change`` [s] (2 pi for q_d = sin t).
    """
    if res.t.shape[0] < 1:
        raise ConfigError(f"run {run!r} recorded no sample; metrics need at least one")
    if not (initial_window > 0 and period > 0):
        raise ConfigError("initial_window and period must be > 0 s")
    t = res.t
    e = res.e
    m = res.n_dof
    if t_final is None:
        t_final = float(res.meta.get("settings", {}).get("t_final", t[-1]))
    Ts_j = np.broadcast_to(np.atleast_1d(np.asarray(funnel.Ts, dtype=float)), (m,))
    lo, hi = funnel.bounds(t, m)
    lo = np.broadcast_to(np.asarray(lo, dtype=float).reshape(t.shape[0], -1), e.shape)
    hi = np.broadcast_to(np.asarray(hi, dtype=float).reshape(t.shape[0], -1), e.shape)
    inside = (e > -lo) & (e < hi)
    completed = res.status == "ok"
    init = t <= initial_window
    W = weight_columns(res)
    wnorm = None if W is None else np.sqrt(np.sum(W * W, axis=1))  # (N, m)
    joints: dict[str, JointMetrics] = {}
    not_applicable = Ts_j >= t_final  # the planned run ends before the fixed time: "after Ts" does not apply
    for j, name in enumerate(res.names):
        ej = e[:, j]
        after = t >= Ts_j[j]
        rmse = float(np.sqrt(np.mean(ej * ej)))
        var = float(np.var(ej))
        in_f: bool | None
        if not_applicable[j]:
            rmse_a = maxa = math.nan
            in_f = None
        elif after.any():
            ea = ej[after]
            rmse_a = float(np.sqrt(np.mean(ea * ea)))
            maxa = float(np.max(np.abs(ea)))
            in_f = bool(completed and inside[after, j].all())
        else:
            rmse_a = maxa = math.nan
            in_f = False
        outside = np.nonzero(~inside[:, j])[0]
        if not completed:
            settle = math.nan
        elif outside.size == 0:
            settle = float(t[0])
        elif outside[-1] == t.shape[0] - 1:
            settle = math.nan
        else:
            settle = float(t[outside[-1] + 1])
        tau_j = res.tau[:, j]
        v_j = res.v[:, j]
        wkw = weight_summaries(t, wnorm[:, j], period) if wnorm is not None else {}
        joints[name] = JointMetrics(
            rmse=rmse,
            rmse_after_ts=rmse_a,
            variance=var,
            max_abs_error_after_ts=maxa,
            settling_time=settle,
            in_funnel_after_ts=in_f,
            peak_command=float(np.max(np.abs(v_j))),
            peak_torque=float(np.max(np.abs(tau_j))),
            peak_torque_initial=float(np.max(np.abs(tau_j[init]))) if init.any() else math.nan,
            effort=float(np.trapezoid(tau_j * tau_j, t)),
            total_variation=float(np.sum(np.abs(np.diff(v_j)))),
            **wkw,
        )
    assert len(joints) == m
    notes = not_applicable_notes(Ts_j, t_final, res.names)
    return RunMetrics(run=run, controller=str(res.meta.get("controller", {}).get("type", "?")),
                      status=res.status, status_time=float(res.status_time), t_end=float(t[-1]),
                      t_final=float(t_final), Ts=float(Ts_j.max()), joints=joints, notes=notes)


def weight_summaries(t: np.ndarray, w: np.ndarray, period: float) -> dict[str, float]:
    """``weight_norm_max``, ``weight_growth`` and ``weight_period_change`` of one joint's weight norm ``w`` on the
    record times ``t`` [s] (module docstring); ``period`` [s]."""
    t_end = t[-1]
    mid = (t >= t_end / 3) & (t < 2 * t_end / 3)
    last = t >= 2 * t_end / 3
    mid_max = float(w[mid].max()) if mid.any() else math.nan
    return {"weight_norm_max": float(w.max()),
            "weight_growth": (float(w[last].max()) / mid_max if mid_max > 0 else
                              (1.0 if last.any() and w[last].max() == 0 else math.inf)),
            "weight_period_change": _period_change(t, w, period)}


def not_applicable_notes(Ts_j: np.ndarray, t_final: float, names: Sequence[str]) -> tuple[str, ...]:
    """The note of a run whose ``Ts`` (per joint [s]) is at or past its planned end ``t_final`` [s] (none if
    no joint is affected)."""
    not_applicable = Ts_j >= t_final
    if not not_applicable.any():
        return ()
    which = "every joint" if not_applicable.all() else ", ".join(
        n for n, na in zip(names, not_applicable, strict=True) if na)
    return (f"Ts = {_seconds(Ts_j[not_applicable])} >= t_final = {t_final:g} s ({which}): the run ends "
            "before the funnel's fixed time, so rmse_after_ts, max_abs_error_after_ts and "
            "in_funnel_after_ts do not apply (n/a)",)


def _seconds(x: np.ndarray) -> str:
    vals = sorted({float(v) for v in x})
    return (f"{vals[0]:g}" if len(vals) == 1 else "(" + ", ".join(f"{v:g}" for v in vals) + ")") + " s"


def _period_change(t: np.ndarray, w: np.ndarray, period: float) -> float:
    """max |w(t) - w(t - P)| over the last period, relative to max |w| over the last two (NaN if too short)."""
    if t.shape[0] < 3 or t[-1] - t[0] < 2 * period:
        return math.nan
    step = float(t[1] - t[0])
    k = round(period / step)
    if k < 1 or abs(k * step - period) > 0.5 * step:
        return math.nan
    last = t >= t[-1] - period
    idx = np.nonzero(last)[0]
    idx = idx[idx >= k]
    scale = float(np.max(np.abs(w[t >= t[-1] - 2 * period])))
    if scale == 0.0:
        return 0.0
    return float(np.max(np.abs(w[idx] - w[idx - k]))) / scale


# -- tables ------------------------------------------------------------------------------------------------
def metrics_rows(runs: Iterable[RunMetrics]) -> list[dict[str, Any]]:
    """Long format: one row per (run, joint) with the run-level fields and every metric."""
    rows = []
    for rm in runs:
        for name, jm in rm.joints.items():
            row: dict[str, Any] = {"run": rm.run, "controller": rm.controller, "joint": name,
                                   "status": rm.status, "status_time": rm.status_time}
            row.update(asdict(jm))
            rows.append(row)
    return rows


def metrics_dataframe(runs: Iterable[RunMetrics]):
    """The long table of :func:`metrics_rows` as a pandas DataFrame."""
    import pandas as pd

    return pd.DataFrame(metrics_rows(runs))


def _atomic_write(path: Path, text: str) -> None:
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def write_metrics(runs: Sequence[RunMetrics], directory: str | os.PathLike[str],
                  stem: str = "metrics") -> tuple[Path, Path]:
    """Write ``<stem>.csv`` (long format) and ``<stem>.json`` (nested by run) into ``directory``."""
    d = Path(directory)
    df = metrics_dataframe(runs)
    csv_path = d / f"{stem}.csv"
    json_path = d / f"{stem}.json"
    _atomic_write(csv_path, df.to_csv(index=False, float_format="%.10g"))
    payload = {"definitions": __doc__, "units": UNITS, "runs": {rm.run: rm.to_dict() for rm in runs}}
    _atomic_write(json_path, json.dumps(payload, indent=1, allow_nan=False))
    return csv_path, json_path


def read_metrics_json(path: str | os.PathLike[str]) -> list[RunMetrics]:
    """Read a file written by :func:`write_metrics`."""
    p = Path(path)
    try:
        payload = json.loads(p.read_text(encoding="utf-8"))
        return [RunMetrics.from_dict(d) for d in payload["runs"].values()]
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise ConfigError(f"{p} is not a spacerobot metrics file ({exc})") from None
