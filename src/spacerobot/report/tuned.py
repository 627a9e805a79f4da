"""The fair comparison: every controller tuned under the same actuator limit, in the reproduction's claims.

The shipped scenarios ``tuned_nnft``, ``tuned_mbft``, ``tuned_pd`` and ``tuned_smc`` hold gains found by
``spacerobot tune`` (the specs in ``spacerobot.tuning.data``: each controller searched with the same budget, the
same plants and the same 100 N·m limit on every coordinate). This module simulates them (the tuned NNFT also
from Example 2's other two initial conditions), computes their metrics exactly as the reproduction does, and
evaluates the paper's claims (:mod:`.claims`) with the tuned runs in place of the paper's:

- "NNFT tuned": only the NNFT roles replaced (against the reproduction's MBFT, PD, SMC and PNN);
- "all tuned": every tuned controller replaced (PNN is not tuned): the same-limit comparison of Example 3.

Nothing here changes the reproduction's own runs or metrics. :func:`claims_with` is also what the tuning report
uses to judge a tuned setting on every claim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..metrics import RunMetrics, compute_metrics
from ..paper import CASES, check_funnel, quick_overrides
from ..scenarios import Scenario, load_shipped, shipped_names
from ._format import esc as _e
from ._format import table as _table
from .claims import CLAIMS, NOT_EVALUABLE, NOT_REPRODUCED, PARTLY, REPRODUCED, ClaimResult, ReportParameters, evaluate

__all__ = ["ROLES_OF", "TUNED_SCENARIOS", "claims_with", "role_scenarios", "run_metrics", "tuned_section"]

#: controller type -> the shipped tuned scenario
TUNED_SCENARIOS = {"nnft": "tuned_nnft", "mbft": "tuned_mbft", "pd": "tuned_pd", "smc": "tuned_smc"}
#: controller type -> the claim roles its runs fill
ROLES_OF = {"nnft": ("nnft", *CASES), "mbft": ("mbft",), "pd": ("pd",), "smc": ("smc",), "pnn": ("pnn",)}
#: Example 2's initial conditions are read from these shipped scenarios
_CASE_SOURCES = {"case1": "nnft_paper_case1", "case2": "nnft_paper_case2", "case3": "nnft_paper_case3"}
_VCLASS = {REPRODUCED: "ok", PARTLY: "partly", NOT_REPRODUCED: "no", NOT_EVALUABLE: "na"}


def role_scenarios(sc: Scenario) -> dict[str, Scenario]:
    """role -> scenario for a (tuned) scenario: an NNFT one from each of Example 2's initial conditions."""
    kind = sc.controller_type
    if kind != "nnft":
        return {r: sc for r in ROLES_OF.get(kind, ())}
    out = {"nnft": sc}
    for case, src in _CASE_SOURCES.items():
        q0 = list(load_shipped(src).q0)
        out[case] = sc.override({"initial_state.q0": q0, "name": f"{sc.name}_{case}"})
    return out


def run_metrics(scenarios: Mapping[str, Scenario], params: ReportParameters, quick: bool = False
                ) -> tuple[dict[str, RunMetrics], dict[str, float]]:
    """Simulate each scenario here (in turn) and compute its metrics against its own funnel or the reference
    one, with the report's windows; returns the metrics and each run's wall time [s]."""
    import time

    mets, walls = {}, {}
    for key, sc in scenarios.items():
        t0 = time.perf_counter()
        res = sc.simulate()
        mets[key] = compute_metrics(res, run=sc.name, funnel=check_funnel(sc, quick), t_final=sc.solver.t_final,
                                    initial_window=params.initial_window, period=params.period)
        walls[key] = time.perf_counter() - t0
    return mets, walls


def claims_with(baseline: Mapping[str, RunMetrics], replaced: Mapping[str, RunMetrics],
                params: ReportParameters, setting: str) -> list[ClaimResult]:
    """Every claim, evaluated on ``baseline`` (role -> metrics) with the roles in ``replaced`` swapped in."""
    return evaluate({**baseline, **replaced}, params, setting=setting, claims=CLAIMS)


def _verdict(v: str) -> str:
    return f'<span class="verdict {_VCLASS.get(v, "na")}">{_e(v)}</span>'


def _vec(vals: Sequence[float], digits: int = 3) -> str:
    return "(" + ", ".join("–" if not np.isfinite(v) else f"{v:.{digits}g}" for v in vals) + ")"


def tuned_section(baseline: Mapping[str, RunMetrics], paper_claims: Sequence[ClaimResult],
                  params: ReportParameters, quick: bool) -> tuple[str, dict[str, Any]]:
    """The report section and a JSON-able record (metrics, claims) of the same-limit comparison.

    ``baseline``: role -> the reproduction's metrics (paper gains); ``paper_claims``: its claims (paper setting).
    """
    limit = params.actuator_limit
    available = [k for k, name in TUNED_SCENARIOS.items() if name in shipped_names()]
    if not available:
        return ("<section id='tuned'><h2>Same-limit comparison (tuned gains)</h2><p>No tuned scenario is "
                "shipped.</p></section>", {})
    scen: dict[str, Scenario] = {}
    for kind in available:
        sc = load_shipped(TUNED_SCENARIOS[kind])
        if quick:
            sc = sc.override(quick_overrides(sc))
        for role, rsc in role_scenarios(sc).items():
            scen[role] = rsc
    mets, walls = run_metrics(scen, params, quick)
    nnft_only = {r: mets[r] for r in ROLES_OF["nnft"] if r in mets}
    c_nnft = claims_with(baseline, nnft_only, params, "nnft tuned")
    c_all = claims_with(baseline, mets, params, "all tuned")
    # per controller: the numbers and the computed verdicts
    rows = []
    record: dict[str, Any] = {"actuator_limit": limit, "runs": {}, "claims": {}}
    for kind in available:
        role = ROLES_OF[kind][0]
        rm = mets[role]
        peak = rm.values("peak_torque")
        within = bool(rm.completed and np.all(peak <= limit))
        inside = rm.values("in_funnel_after_ts")
        rows.append([f"<b>{_e(kind.upper())}</b> <code>{_e(TUNED_SCENARIOS[kind])}</code>",
                     _e(rm.status), _vec(rm.values("rmse_after_ts")), _vec(rm.values("rmse")), _vec(peak),
                     f'<span class="verdict {"ok" if within else "no"}">{"yes" if within else "no"}</span>',
                     "(" + ", ".join("n/a" if np.isnan(v) else "yes" if v == 1 else "no" for v in inside) + ")"])
    for key, rm in mets.items():
        record["runs"][key] = {"scenario": scen[key].name, "wall_s": round(walls[key], 3), **rm.to_dict()}
    ranking = sorted(available, key=lambda k: float(np.max(mets[ROLES_OF[k][0]].values("rmse_after_ts")))
                     if mets[ROLES_OF[k][0]].completed else np.inf)
    ok_kinds = [k for k in available if mets[ROLES_OF[k][0]].completed
                and np.all(mets[ROLES_OF[k][0]].values("peak_torque") <= limit)]
    best = next((k for k in ranking if k in ok_kinds), None)
    claim_rows = []
    for i, (cp, cn, ca) in enumerate(zip(paper_claims, c_nnft, c_all, strict=True)):
        claim_rows.append([str(i + 1), _e(cp.claim.text), _verdict(cp.verdict.verdict) + f"<div class='reason'>"
                           f"{_e(cp.verdict.reason)}</div>", _verdict(cn.verdict.verdict) +
                           f"<div class='reason'>{_e(cn.verdict.reason)}</div>", _verdict(ca.verdict.verdict) +
                           f"<div class='reason'>{_e(ca.verdict.reason)}</div>"])
        record["claims"][cp.claim.id] = {"paper": cp.verdict.verdict, "nnft_tuned": cn.verdict.verdict,
                                         "all_tuned": ca.verdict.verdict}
    n_all = sum(1 for c in c_nnft if c.verdict.verdict == REPRODUCED)
    record["nnft_tuned_all_reproduced"] = n_all == len(c_nnft)
    record["best_within_limit"] = best
    solver = next(iter(scen.values())).solver
    text = (f"<p>Each controller was tuned by <code>spacerobot tune</code> with the same budget, on the same "
            f"plants, under the same limit of <b>{limit:g} N·m</b> on every coordinate (specs: <code>spacerobot "
            f"tune list</code>; the search and its records: docs/tuning.md in spacerobot's source). Here the tuned "
            f"scenarios are simulated "
            f"once more ({_e(solver.method)}, records every {solver.record_dt:g} s) on the reproduction's plant, "
            f"and their metrics are computed as for the paper's runs.</p>"
            f"<p>Within the limit on every coordinate: <b>{_e(', '.join(k.upper() for k in ok_kinds) or 'none')}"
            f"</b>. Smallest worst-coordinate RMSE after Ts among those: <b>{_e(best.upper() if best else 'none')}"
            f"</b>. The tuned NNFT meets {n_all} of {len(c_nnft)} claims against the paper's baselines.</p>")
    if quick:
        text += "<p class='banner'>QUICK MODE: shortened runs; these numbers are not the comparison.</p>"
    html = ("<section id='tuned'><h2>Same-limit comparison: every controller tuned under the actuator limit</h2>"
            + text + _table(["controller", "status", "RMSE after Ts [rad]", "RMSE [rad]", "peak |tau| [N·m]",
                             f"within {limit:g} N·m", "in funnel after Ts"], rows, "metrics")
            + "<h3>The paper's claims with the tuned controllers</h3>"
            + _table(["#", "claim", "paper gains (the reproduction)", "NNFT tuned, others as the reproduction",
                      "all tuned (PNN as the reproduction)"], claim_rows, "claims")
            + "</section>")
    return html, record
