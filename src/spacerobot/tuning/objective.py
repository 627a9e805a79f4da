"""From a table of runs (candidates x plants) to each candidate's cost, constraint violation and summary.

Per plant ``p`` of candidate ``k``:

- its cost ``c_p = sum_m w_m agg_coord(metric_m)`` (``agg_coord``: max, mean or sum over the coordinates);
- its violation ``v_p >= 0``, 0 exactly when the plant meets every constraint: ``1 + (1 - status_time /
  t_final)`` if the run had to complete and did not; ``max(0, max|tau| / limit - 1)`` for the torque limit (1
  if the peak is not a number); the fraction of coordinates not inside the funnel after Ts; 1 if the extra
  requirement is false.

Over the plants: ``cost = agg_plant(c_p)`` (max, mean or a quantile; NaN if any plant's cost is NaN) and
``violation = sum_p v_p``. A candidate is *feasible* when its violation is 0; the value told to the optimiser is
the cost of a feasible candidate with a finite cost, and ``PENALTY (1 + violation)`` otherwise, above every
feasible cost, so that the search ranks every feasible candidate before every infeasible one and the
infeasible ones by how far they are from feasibility.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .spec import TuneSpec

__all__ = ["PENALTY", "SUMMARY_METRICS", "score"]

PENALTY = 1e12
#: metrics summarised per candidate (worst over the plants of the max over the coordinates)
SUMMARY_METRICS = ("rmse", "rmse_after_ts", "max_abs_error_after_ts", "peak_torque", "effort", "total_variation",
                   "settling_time")


def _coords(table: pd.DataFrame, metric: str, coords: tuple[str, ...]) -> np.ndarray:
    return np.stack([table[f"{metric}.{c}"].to_numpy(dtype=float) for c in coords], axis=1)


def _reduce(arr: np.ndarray, how: str, axis: int, q: float = 0.9) -> np.ndarray:
    if how == "max":
        return arr.max(axis=axis)
    if how == "mean":
        return arr.mean(axis=axis)
    if how == "sum":
        return arr.sum(axis=axis)
    if np.isnan(arr).any(axis=axis).all():
        return np.full(arr.shape[1 - axis] if arr.ndim == 2 else 1, np.nan)
    out = np.quantile(arr, q, axis=axis)
    return np.where(np.isnan(arr).any(axis=axis), np.nan, out)


def plant_violation(spec: TuneSpec, table: pd.DataFrame) -> np.ndarray:
    """Each run's constraint violation (>= 0; 0 when the run meets every constraint)."""
    n = len(table)
    v = np.zeros(n)
    status = table["status"].to_numpy(dtype=object)
    ok = status == "ok"
    t_final = float(spec.base.solver.t_final)
    if spec.completed:
        st = np.nan_to_num(table["status_time"].to_numpy(dtype=float), nan=0.0)
        v += np.where(ok, 0.0, 1.0 + np.clip(1.0 - st / t_final, 0.0, 1.0))
    if spec.peak_torque is not None:
        peak = _coords(table, "peak_torque", spec.coordinates).max(axis=1)
        over = np.where(np.isfinite(peak), np.maximum(0.0, peak / spec.peak_torque - 1.0), 1.0)
        v += over
    if spec.in_funnel:
        inside = _coords(table, "in_funnel_after_ts", spec.coordinates) == 1.0
        v += 1.0 - inside.mean(axis=1)
    if spec.requirement is not None:
        v += np.where(spec.requirement.evaluate(table), 0.0, 1.0)
    return v


def plant_cost(spec: TuneSpec, table: pd.DataFrame) -> np.ndarray:
    """Each run's cost (the weighted sum of its metrics, each reduced over the coordinates)."""
    c = np.zeros(len(table))
    for metric, w in spec.weights:
        if w == 0:
            continue
        c = c + w * _reduce(_coords(table, metric, spec.coordinates), spec.coord_agg, axis=1)
    return c


def score(spec: TuneSpec, table: pd.DataFrame, n_candidates: int) -> pd.DataFrame:
    """One row per candidate (``table`` holds candidate ``k``'s plants at rows ``k P .. k P + P - 1``):
    ``cost``, ``violation``, ``feasible``, ``f`` (told to the optimiser), ``plants_ok`` and the worst of each
    summary metric (``worst_<metric>``, max over the plants and coordinates)."""
    n_p = len(spec.plants)
    if len(table) != n_candidates * n_p:
        raise ValueError(f"expected {n_candidates * n_p} rows, got {len(table)}")
    vp = plant_violation(spec, table).reshape(n_candidates, n_p)
    cp = plant_cost(spec, table).reshape(n_candidates, n_p)
    cost = _reduce(cp, spec.plant_agg, axis=1, q=spec.quantile)
    violation = vp.sum(axis=1)
    feasible = violation == 0.0
    good = feasible & np.isfinite(cost)
    f = np.where(good, cost, PENALTY * (1.0 + violation))
    out = {"cost": cost, "violation": violation, "feasible": feasible, "f": f,
           "plants_ok": (table["status"].to_numpy(dtype=object) == "ok").reshape(n_candidates, n_p).sum(axis=1)}
    for m in SUMMARY_METRICS:
        arr = _coords(table, m, spec.coordinates).max(axis=1).reshape(n_candidates, n_p)
        with np.errstate(all="ignore"):
            out[f"worst_{m}"] = np.where(np.isnan(arr).any(axis=1), np.nan, np.nanmax(
                np.where(np.isnan(arr), -math.inf, arr), axis=1))
    return pd.DataFrame(out)
