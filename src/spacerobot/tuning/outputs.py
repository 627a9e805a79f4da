"""What a tuning search writes besides its shards: the tuned scenario, the top settings, two figures.

- ``tuned.toml``: the base scenario with the best feasible gains (``spacerobot run DIR/tuned.toml``); if no
  candidate was feasible, ``least_violating.toml`` instead, saying so in its title and description;
- ``top.csv``: the best settings, feasible ones first (by cost), then the least-violating infeasible ones;
- ``convergence.png``: the best feasible cost against the evaluations (restarts marked);
- ``tradeoff.png``: the worst peak |tau| against the worst RMSE after Ts (the RMSE over the run if no run has a
  sample after Ts) over every candidate whose runs all completed, feasible ones in colour, the Pareto front
  (smaller is better in both) marked.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .._files import atomic_write
from ..scenarios import from_dict as scenario_from_dict
from .spec import TuneSpec

__all__ = ["convergence", "pareto_mask", "top_table", "write_outputs"]

N_TOP = 10


def convergence(evals: pd.DataFrame) -> np.ndarray:
    """The best feasible cost after each evaluation (NaN until the first feasible one)."""
    c = np.where(evals["feasible"].to_numpy(dtype=bool), evals["cost"].to_numpy(dtype=float), np.nan)
    c = np.where(np.isfinite(c), c, np.inf)
    run = np.minimum.accumulate(c) if c.size else c
    return np.where(np.isfinite(run), run, np.nan)


def pareto_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True for the points no other point beats in both (smaller-or-equal in both, smaller in one); NaN: False."""
    ok = np.isfinite(x) & np.isfinite(y)
    mask = np.zeros(x.shape[0], dtype=bool)
    idx = np.flatnonzero(ok)
    order = idx[np.lexsort((y[idx], x[idx]))]
    best_y = math.inf
    for i in order:  # sorted by x, then y: a point is on the front if its y beats every earlier one
        if y[i] < best_y:
            mask[i] = True
            best_y = y[i]
    return mask


def top_table(spec: TuneSpec, evals: pd.DataFrame, n: int = N_TOP) -> pd.DataFrame:
    """The ``n`` best settings: feasible by cost, then infeasible by violation."""
    ok = evals["feasible"].to_numpy(dtype=bool) & np.isfinite(evals["cost"].to_numpy(dtype=float))
    feas = evals[ok].sort_values(["cost", "eval"], kind="stable")
    infeas = evals[~ok].sort_values(["violation", "eval"], kind="stable")
    top = pd.concat([feas, infeas]).head(n)
    cols = ["eval", "feasible", "cost", "violation", "plants_ok", "worst_rmse_after_ts", "worst_peak_torque",
            "worst_effort", "worst_total_variation", *[g.name for g in spec.gains]]
    top = top[cols].reset_index(drop=True)
    top.insert(0, "rank", np.arange(1, len(top) + 1))
    return top


def _save(fig: object, path: Path) -> None:
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=100, bbox_inches="tight"))  # type: ignore


def convergence_figure(spec: TuneSpec, evals: pd.DataFrame) -> object:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.add_subplot()
    n = np.arange(1, len(evals) + 1)
    best = convergence(evals)
    ax.step(n, best, where="post", color="tab:blue", label="best feasible cost")
    fc = np.where(evals["feasible"].to_numpy(dtype=bool), evals["cost"].to_numpy(dtype=float), np.nan)
    ax.plot(n, fc, ".", ms=3, color="tab:gray", alpha=0.5, label="feasible candidates")
    starts = evals.index[evals["restart"].diff().fillna(0).to_numpy() != 0]
    for k, i in enumerate(starts):
        ax.axvline(i + 1, color="tab:red", lw=0.6, ls=":", label="restart" if k == 0 else None)
    if np.isfinite(fc).any() and np.nanmin(fc) > 0 and np.nanmax(fc) / np.nanmin(fc) > 20:
        ax.set_yscale("log")
    ax.set_xlabel("evaluations (candidates, each on every plant)")
    ax.set_ylabel("cost")
    nf = int(np.isfinite(fc).sum())
    ax.set_title(f"{spec.name}: best feasible cost ({nf} of {len(evals)} feasible)", fontsize=10)
    if nf == 0:
        ax.text(0.5, 0.5, "no feasible candidate", transform=ax.transAxes, ha="center", va="center", color="red")
    ax.legend(fontsize=8)
    return fig


def tradeoff_figure(spec: TuneSpec, evals: pd.DataFrame) -> object:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    done = evals["plants_ok"].to_numpy() == len(spec.plants)
    x = np.where(done, evals["worst_peak_torque"].to_numpy(dtype=float), np.nan)
    ymetric = "rmse_after_ts"
    y = np.where(done, evals["worst_rmse_after_ts"].to_numpy(dtype=float), np.nan)
    if not np.isfinite(y).any():  # no sample after Ts (Ts >= t_final): the RMSE over the run instead
        ymetric = "rmse"
        y = np.where(done, evals["worst_rmse"].to_numpy(dtype=float), np.nan)
    both = np.isfinite(x) & np.isfinite(y)
    x, y = np.where(both, x, np.nan), np.where(both, y, np.nan)
    feas = evals["feasible"].to_numpy(dtype=bool)
    ax.scatter(x[~feas], y[~feas], s=8, color="tab:gray", alpha=0.5, label="infeasible")
    ax.scatter(x[feas], y[feas], s=10, color="tab:blue", label="feasible")
    pm = pareto_mask(x, y)
    order = np.argsort(x[pm])
    ax.plot(x[pm][order], y[pm][order], "-o", color="tab:orange", ms=4, lw=1, label="Pareto front")
    if spec.peak_torque is not None:
        ax.axvline(spec.peak_torque, color="tab:red", ls="--", lw=1, label=f"limit {spec.peak_torque:g} N·m")
    for v, setter in ((x, ax.set_xscale), (y, ax.set_yscale)):
        pos = v[np.isfinite(v) & (v > 0)]
        if pos.size > 1 and pos.min() > 0 and pos.max() / pos.min() > 20:
            setter("log")
    ax.set_xlabel("peak |tau| [N·m] (max over coordinates and plants)")
    ax.set_ylabel(f"{ymetric.replace('_', ' ').replace('rmse', 'RMSE').replace(' ts', ' Ts')} [rad] "
                  "(max over coordinates and plants)")
    if not both.any():
        ax.text(0.5, 0.5, "no completed candidate", transform=ax.transAxes, ha="center", va="center", color="red")
    ax.set_title(f"{spec.name}: torque against tracking, {int(np.isfinite(x).sum())} completed candidates",
                 fontsize=10)
    ax.legend(fontsize=8)
    return fig


def tuned_toml(spec: TuneSpec, best: pd.Series, feasible: bool, n_evals: int, n_feasible: int) -> str:
    """The TOML text of the tuned scenario (validated by building it)."""
    vals = {g.name: float(best[g.name]) for g in spec.gains}
    gains = ", ".join(f"{k} = {v:.6g}" for k, v in vals.items())
    if feasible:
        note = (f"Best feasible of {n_evals} candidates ({n_feasible} feasible) on {len(spec.plants)} plants: "
                f"cost {float(best['cost']):.6g}; {gains}.")
    else:
        note = (f"NO candidate of {n_evals} was feasible on all {len(spec.plants)} plants: this is the LEAST "
                f"VIOLATING one (violation {float(best['violation']):.4g}), not a solution; {gains}.")
    raw = spec.tuned_raw(vals, note)
    if not feasible:
        raw["name"] = f"least_violating_{spec.name}"
        raw["title"] = f"{spec.base.title} - least violating, NOT feasible ({spec.name})"
    sc = scenario_from_dict(raw, source=raw["name"])
    return sc.to_toml()


def write_outputs(out: Path, spec: TuneSpec, evals: pd.DataFrame, best: pd.Series, feasible: bool) -> Path:
    """Write the tuned scenario, top.csv and the two figures; returns the scenario's path."""
    n_feasible = int((evals["feasible"].to_numpy(dtype=bool) & np.isfinite(evals["cost"].to_numpy(float))).sum())
    text = tuned_toml(spec, best, feasible, len(evals), n_feasible)
    path = out / ("tuned.toml" if feasible else "least_violating.toml")
    stale = out / ("least_violating.toml" if feasible else "tuned.toml")
    stale.unlink(missing_ok=True)
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    top = top_table(spec, evals)
    atomic_write(out / "top.csv", lambda fh: fh.write(top.to_csv(index=False).encode("utf-8")))
    _save(convergence_figure(spec, evals), out / "convergence.png")
    _save(tradeoff_figure(spec, evals), out / "tradeoff.png")
    return path
