"""The shipped tuning study (docs/tuning.md): summaries of the four searches, and the claims of every NNFT
candidate the search evaluated.

``python -m spacerobot.tuning.study DIR_NNFT DIR_MBFT DIR_PD DIR_SMC --out docs/tuning-study`` writes, from
the searches' own folders:

- ``<controller>_evals.csv``: every candidate (gains, cost, violation, feasible, worst metrics);
- ``summary.csv``: per controller: evaluations, feasible ones, the best feasible (or least-violating) RMSE
  after Ts and its peak |tau|;
- ``nnft_claims.csv``: for every NNFT candidate, each claim's verdict with the candidate in the NNFT roles
  (its runs on the plants ``base``, ``case2``, ``case3``: the reproduction's plant from Example 2's three
  initial conditions, so they are the claims' ``nnft``/``case1``..``case3`` runs), against the reproduction's
  MBFT, PD, SMC and PNN simulated here with the study's integrator.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..metrics import JointMetrics, RunMetrics
from ..result import coordinate_names
from . import store
from .run import best_row

__all__ = ["candidate_claims", "metrics_from_row", "summarise"]


def metrics_from_row(row: pd.Series, coords: list[str], t_final: float, Ts: float, controller: str) -> RunMetrics:
    """A :class:`RunMetrics` from one row of a tuning folder's runs table."""
    joints = {}
    for c in coords:
        kw: dict[str, Any] = {}
        for f in JointMetrics.__dataclass_fields__:
            v = float(row[f"{f}.{c}"])
            kw[f] = (None if math.isnan(v) else bool(v == 1.0)) if f == "in_funnel_after_ts" else v
        joints[c] = JointMetrics(**kw)
    st = float(row["status_time"])
    return RunMetrics(run=f"eval {int(row['eval'])} {row['plant']}", controller=controller, status=str(row["status"]),
                      status_time=st, t_end=st, t_final=t_final, Ts=Ts, joints=joints)


def candidate_claims(folder: Path, baseline: dict[str, RunMetrics], params: Any) -> pd.DataFrame:
    """Each NNFT candidate's verdict on every claim (rows: candidates; columns: claim ids)."""
    from ..report.claims import CLAIMS, evaluate

    runs = store.read_runs(folder)
    man = store.read_manifest(folder)
    base = man["base_scenario"]
    coords = coordinate_names(len(base["robot"]["masses"]))
    t_final, Ts = float(base["solver"]["t_final"]), float(base["controller"]["funnel"]["Ts"])
    plant_role = {"base": ("nnft", "case1"), "case2": ("case2",), "case3": ("case3",)}
    out = []
    for ev, grp in runs.groupby("eval", sort=True):
        roles: dict[str, RunMetrics] = {}
        for _, row in grp.iterrows():
            for role in plant_role.get(row["plant"], ()):
                roles[role] = metrics_from_row(row, coords, t_final, Ts, "nnft")
        verdicts = evaluate({**baseline, **roles}, params, setting="candidate", claims=CLAIMS)
        out.append({"eval": int(ev), **{v.claim.id: v.verdict.verdict for v in verdicts}})
    return pd.DataFrame(out)


def _min_peak_in_funnel(folder: Path) -> float:
    """The lowest worst-plant peak |tau| among candidates whose runs all completed inside the funnel after Ts."""
    runs = store.read_runs(folder)
    inside = runs[[c for c in runs.columns if c.startswith("in_funnel_after_ts.")]].eq(1.0).all(axis=1)
    ok = (runs["status"] == "ok") & inside
    peak = runs[[c for c in runs.columns if c.startswith("peak_torque.")]].max(axis=1)
    per = pd.DataFrame({"eval": runs["eval"], "ok": ok, "peak": peak}).groupby("eval").agg(ok=("ok", "all"),
                                                                                             peak=("peak", "max"))
    return float(per.loc[per["ok"], "peak"].min()) if per["ok"].any() else math.nan


def summarise(folders: dict[str, Path]) -> pd.DataFrame:
    rows = []
    for kind, d in folders.items():
        ev = store.read_evals(d)
        ok = ev["feasible"].to_numpy(bool) & np.isfinite(ev["cost"].to_numpy(float))
        best, _ = best_row(ev)  # the candidate `spacerobot tune` ships (the first of equals), not a sort's pick
        rows.append({"controller": kind, "evaluations": len(ev), "plants": int(ev["plants_ok"].max()),
                     "feasible": int(ok.sum()), "best_is_feasible": bool(ok.any()), "best_eval": int(best["eval"]),
                     "best_worst_rmse_after_ts_rad": float(best["worst_rmse_after_ts"]),
                     "best_worst_peak_torque_Nm": float(best["worst_peak_torque"]),
                     "best_violation": float(best["violation"]),
                     "min_worst_peak_torque_completed_Nm": float(ev.loc[ev["plants_ok"] == ev["plants_ok"].max(),
                                                                        "worst_peak_torque"].min()),
                     "min_worst_peak_torque_in_funnel_Nm": _min_peak_in_funnel(d),
                     "restarts": int(ev["restart"].max())})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description="summarise the shipped tuning study")
    ap.add_argument("folders", nargs=4, type=Path, help="the nnft, mbft, pd and smc tuning folders")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    from ..paper import load_runs, report_parameters, roles
    from ..report.tuned import run_metrics
    from ..scenarios import from_dict

    folders = dict(zip(("nnft", "mbft", "pd", "smc"), a.folders, strict=True))
    a.out.mkdir(parents=True, exist_ok=True)
    for kind, d in folders.items():
        store.read_evals(d).to_csv(a.out / f"{kind}_evals.csv", index=False)
    summarise(folders).to_csv(a.out / "summary.csv", index=False)
    solver = store.read_manifest(folders["nnft"])["base_scenario"]["solver"]
    params = report_parameters(False, 100.0)
    rl = roles("paper")
    scen = {}
    for role in ("mbft", "pd", "smc", "pnn"):
        raw = dict(load_runs(False)[rl[role]].raw)
        raw["solver"] = solver
        scen[role] = from_dict(raw, source=role)
    baseline, _ = run_metrics(scen, params)
    cc = candidate_claims(folders["nnft"], baseline, params)
    cc.to_csv(a.out / "nnft_claims.csv", index=False)
    met = {c: int((cc[c] == "reproduced").sum()) for c in cc.columns if c != "eval"}
    all_met = int((cc.drop(columns="eval") == "reproduced").all(axis=1).sum())
    print(f"NNFT candidates meeting every claim: {all_met} of {len(cc)}; per claim: {met}")


if __name__ == "__main__":
    main()
