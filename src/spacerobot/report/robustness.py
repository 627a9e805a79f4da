"""The report's section "How robust are the conclusions?" and ``robustness.json``: evidence beside the verdicts.

Three questions the claims' verdicts (report/claims.py, unchanged) cannot answer from the paper's runs alone,
each answered by new runs of the reproduction (:func:`spacerobot.paper.robustness_runs`):

1. *Does the network matter?* NNFT (both settings) with the network frozen (update gain Gamma = 1e-9 from
   W(0) = 0), next to the same run with the network learning, both with dopri5.
2. *Fixed time: settling time against the initial error.* MBFT and NNFT (strong gains) from q0 = k q0(paper).
3. *Chattering at the integration step.* Claim 9 compares the total variation of v on the 1 ms record grid; the
   SMC's sign term switches at the integration step, so the runs are repeated recording every step.

:func:`robustness_record` turns the new runs' results (and the main runs' metrics) into a JSON-ready record; the
``*_findings`` functions write each sub-section's conclusion from the record's numbers only (a changed number
changes the sentence, as a changed metric changes a verdict); :func:`robustness_section` renders the HTML.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..metrics import RunMetrics
from ..paper import (
    ABLATION_TOLERANCE,
    FROZEN_GAMMA,
    ROBUST_DOPRI5,
    SETTING_LABEL,
    SETTINGS,
    STEP_STUDY_SCENARIO,
    SWEEP_K,
    RobustRun,
    roles,
)
from ..result import coordinate_names
from ..scenarios import Scenario
from ._format import esc as _e
from ._format import num as _num
from ._format import table as _table
from ._format import vec as _vec

__all__ = ["ABLATION_METRICS", "FIGURE_STEM", "UNITS", "ablation_findings", "chattering_findings",
           "draw_sweep_figure", "robustness_record", "robustness_section", "sweep_controllers", "sweep_findings"]

#: the metrics the ablation compares (per coordinate)
ABLATION_METRICS = ("rmse_after_ts", "settling_time", "peak_torque")
METRIC_TITLES = {"rmse_after_ts": "RMSE after Ts", "settling_time": "settling time", "peak_torque": "peak |τ|",
                 "nn_output_max": "largest network output |WᵀS|", "weight_abs_max": "largest |W|",
                 "total_variation": "total variation of v"}
UNITS = {"rmse_after_ts": "rad", "settling_time": "s", "peak_torque": "N m", "nn_output_max": "N m",
         "weight_abs_max": "-", "total_variation": "N m", "k": "- (q0 = k q0(paper))", "t_final": "s", "Ts": "s",
         "dt": "s", "record_dt": "s", "gamma": "-", "tolerance": "- (relative)", "ratio": "-"}
FIGURE_STEM = "robustness_initial_error"
DOPRI5_TEXT = (f"{ROBUST_DOPRI5['solver.method']}, rtol = {ROBUST_DOPRI5['solver.rtol']:g}, "
               f"atol = {ROBUST_DOPRI5['solver.atol']:g}")


# -- small helpers --------------------------------------------------------------------------------------------------
def _f(x: Any) -> float | None:
    """A float for JSON (NaN and inf as None)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _fl(v: Any) -> list[float | None]:
    return [_f(x) for x in np.asarray(v, dtype=float).ravel()]


def _arr(v: Sequence[float | None]) -> np.ndarray:
    """A record's list back as floats (None as NaN)."""
    return np.array([math.nan if x is None else float(x) for x in v])


def _g(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _names(names: Sequence[str]) -> str:
    names = list(names)
    if not names:
        return "no coordinate"
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _solver_text(sc: Scenario) -> str:
    s = sc.solver
    if s.method == "dopri5":
        return f"dopri5, rtol = {s.rtol:g}, atol = {s.atol:g}, record every {s.record_dt:g} s"
    return f"{s.method}, dt = {s.dt:g} s, record every {s.record_dt:g} s"


def _settle(v: np.ndarray) -> np.ndarray:
    """Settling times with 'never' (NaN) as +inf."""
    return np.where(np.isnan(v), np.inf, v)


# -- the record -----------------------------------------------------------------------------------------------------
def robustness_record(runs: Mapping[str, RobustRun], results: Mapping[str, Mapping[str, Any]],
                      metrics: Mapping[str, RunMetrics], scenarios: Mapping[str, Scenario],
                      step_study: Mapping[str, Scenario], quick: bool = False) -> dict[str, Any]:
    """The section's numbers (JSON-ready; units in ``units``) and its generated sentences.

    ``runs``: :func:`spacerobot.paper.robustness_runs`; ``results``: name -> what
    :func:`spacerobot.experiments.robust_task` returned; ``metrics``: the main runs' and the step study's.
    """
    rm = {n: RunMetrics.from_dict(dict(r["metrics"])) for n, r in results.items()}
    any_sc = next(iter(scenarios.values()))
    names = coordinate_names(any_sc.robot.n_dof)
    rec: dict[str, Any] = {"quick": bool(quick), "coordinates": names, "units": dict(UNITS)}

    # 1. ablation
    settings: dict[str, Any] = {}
    for s in SETTINGS:
        base = roles(s)["nnft"]
        on = next((r for r in runs.values() if r.kind == "ablation" and r.base == base and not r.frozen), None)
        off = next((r for r in runs.values() if r.kind == "ablation" and r.base == base and r.frozen), None)
        if on is None or off is None:
            continue
        spread_runs = {base: metrics[base]}
        if base == STEP_STUDY_SCENARIO:
            spread_runs.update({n: metrics[n] for n in step_study if n in metrics and metrics[n].completed})
        spread_runs[on.name] = rm[on.name]
        entry: dict[str, Any] = {
            "scenario": base, "label": f"NNFT ({SETTING_LABEL[s]})", "integrator": _solver_text(on.scenario),
            "main_run": {"name": base, "integrator": _solver_text(scenarios[base]),
                         **{k: _fl(metrics[base].values(k)) for k in ABLATION_METRICS}},
            "spread_runs": list(spread_runs),
        }
        for key, r in (("normal", on), ("frozen", off)):
            res = results[r.name]
            entry[key] = {"name": r.name, "status": rm[r.name].status,
                          "gamma": _fl(r.scenario.controller.gamma),
                          **{k: _fl(rm[r.name].values(k)) for k in ABLATION_METRICS},
                          "nn_output_max": _fl(res["nn_output_max"]), "weight_abs_max": _f(res["weight_abs_max"])}
        for k in ABLATION_METRICS:
            vals = np.array([r_.values(k) for r_ in spread_runs.values()], dtype=float)
            if k == "settling_time":
                vals = _settle(vals)
            with np.errstate(invalid="ignore"):
                spread = vals.max(axis=0) - vals.min(axis=0)
            entry.setdefault("spread", {})[k] = _fl(np.where(np.isnan(spread), np.inf, spread))
        settings[s] = entry
    rec["ablation"] = {"frozen_gamma": FROZEN_GAMMA, "tolerance": ABLATION_TOLERANCE, "integrator": DOPRI5_TEXT,
                       "settings": settings}
    rec["ablation"]["findings"] = {s: ablation_findings(e, ABLATION_TOLERANCE, names) for s, e in settings.items()}

    # 2. initial-error sweep
    ctrls = sweep_controllers([r for r in runs.values() if r.kind == "sweep"], results)
    for base, c in ctrls.items():
        c["q0_paper"] = _fl(scenarios[base].q0)
        c["main_run"] = {"settling_time": _fl(metrics[base].values("settling_time")),
                         "integrator": _solver_text(scenarios[base])}
    rec["initial_error_sweep"] = {"k": list(SWEEP_K), "controllers": ctrls,
                                  "findings": [sweep_findings(c) for c in ctrls.values()]}

    # 3. chattering at the integration step
    tv: dict[str, Any] = {}
    for r in runs.values():
        if r.kind != "tv":
            continue
        grid, step = metrics[r.base].values("total_variation"), rm[r.name].values("total_variation")
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = step / grid
        tv[r.base] = {"name": r.name, "status": rm[r.name].status, "dt": r.scenario.solver.dt,
                      "record_dt_main": scenarios[r.base].solver.record_dt, "tv_record_grid": _fl(grid),
                      "tv_step": _fl(step), "ratio": _fl(ratio), "integrator": _solver_text(r.scenario)}
    claim9: dict[str, Any] = {}
    smc = roles(SETTINGS[0])["smc"]
    for s in SETTINGS:
        nn = roles(s)["nnft"]
        if smc in tv and nn in tv:
            a, b = tv[smc], tv[nn]
            claim9[s] = {"smc": smc, "nnft": nn, "label": f"NNFT ({SETTING_LABEL[s]})",
                         "smc_more_record_grid": [bool(x > y) for x, y in zip(_arr(a["tv_record_grid"]),
                                                                              _arr(b["tv_record_grid"]), strict=True)],
                         "smc_more_step": [bool(x > y) for x, y in zip(_arr(a["tv_step"]), _arr(b["tv_step"]),
                                                                       strict=True)]}
    rec["chattering_at_step"] = {"runs": tv, "claim9": claim9,
                                 "findings": {s: chattering_findings(tv[smc], tv[c["nnft"]], c, names)
                                              for s, c in claim9.items()}}
    return rec


def sweep_controllers(sweep: Sequence[RobustRun], results: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """base scenario -> its sweep (label, Ts, integrator, t_final and one row per k, sorted by k)."""
    ctrls: dict[str, Any] = {}
    for r in sweep:
        sc = r.scenario
        c = ctrls.setdefault(r.base, {"scenario": r.base, "label": _sweep_label(r.base), "Ts": _f(sc.funnel.Ts),
                                      "integrator": _solver_text(sc), "t_final": sc.solver.t_final, "runs": []})
        m_ = RunMetrics.from_dict(dict(results[r.name]["metrics"]))
        st, pk = m_.values("settling_time"), m_.values("peak_torque")
        c["runs"].append({"k": r.k, "name": r.name, "q0": _fl(sc.q0), "status": m_.status,
                          "settling_time": _fl(st), "settling_time_max": _f(_settle(st).max()),
                          "peak_torque": _fl(pk), "peak_torque_max": _f(pk.max())})
    for c in ctrls.values():
        c["runs"].sort(key=lambda x: x["k"])
    return ctrls


def _sweep_label(base: str) -> str:
    if base == roles(SETTINGS[0])["mbft"]:
        return "MBFT"
    for s in SETTINGS:
        if base == roles(s)["nnft"]:
            return f"NNFT ({SETTING_LABEL[s]})"
    return base


# -- the sentences (from the record's numbers only) -----------------------------------------------------------------
def ablation_findings(entry: Mapping[str, Any], tolerance: float, names: Sequence[str]) -> str:
    """The ablation's conclusion for one setting: is every compared metric unchanged by freezing the network?

    "Unchanged" per coordinate: the change between the frozen and the learning run (same integrator) is at most
    ``tolerance`` x the learning run's value, or at most the spread the learning run shows across integrators
    (``entry["spread"]``), whichever is larger.
    """
    label = entry["label"]
    changed: list[str] = []
    same: list[str] = []
    worst = 0.0
    for k in ABLATION_METRICS:
        a, b = _arr(entry["normal"][k]), _arr(entry["frozen"][k])
        if k == "settling_time":
            a, b = _settle(a), _settle(b)
        with np.errstate(invalid="ignore"):
            d = np.where(a == b, 0.0, np.abs(b - a))
            allowed = np.maximum(tolerance * np.abs(a), _settle(_arr(entry["spread"][k])))
            rel = np.where(d == 0.0, 0.0, d / np.abs(a))
        bad = [n for n, dj, al in zip(names, d, allowed, strict=True) if not dj <= al]
        if bad:
            changed.append(f"{METRIC_TITLES[k]} on {_names(bad)}")
        else:
            same.append(METRIC_TITLES[k])
        finite = rel[np.isfinite(rel)]
        worst = max(worst, float(finite.max()) if finite.size else 0.0)
    out_on = np.nanmax(_arr(entry["normal"]["nn_output_max"]))
    out_off = np.nanmax(_arr(entry["frozen"]["nn_output_max"]))
    net = (f"the network's largest output is {_g(out_on)} N·m while it learns and {_g(out_off)} N·m frozen")
    if entry["frozen"]["status"] != "ok" or entry["normal"]["status"] != "ok":
        return (f"{label}: a run did not complete (learning: {entry['normal']['status']}, frozen: "
                f"{entry['frozen']['status']}), so the ablation is not conclusive; {net}.")
    if not changed:
        return (f"{label}: freezing the network leaves the RMSE after Ts, the settling time and the peak torque "
                f"unchanged on every coordinate (largest change {worst:.1%}; allowed: {tolerance:.0%} or the spread "
                f"between integrators); {net}. This column's verdicts are earned by K3, K4 and the funnel, not by "
                f"the network.")
    kept = f"leaves the {_names(same)} unchanged but " if same else ""
    return (f"{label}: freezing the network {kept}changes the {'; the '.join(changed)} by more than "
            f"{tolerance:.0%} and more than the learning run's spread across its {len(entry['spread_runs'])} "
            f"integrations; {net}. For these numbers an effect of the network is not ruled out.")


def sweep_findings(c: Mapping[str, Any]) -> str:
    """The sweep's conclusion for one controller: does the settling time stay below Ts over the whole sweep?"""
    label, Ts, rows = c["label"], c["Ts"], c["runs"]
    if not rows:
        return f"{label}: no run."
    ks = [r["k"] for r in rows]
    st = np.array([math.inf if r["settling_time_max"] is None else r["settling_time_max"] for r in rows])
    pk = [r["peak_torque_max"] for r in rows]
    span = f"k = {_g(min(ks))} to {_g(max(ks))} (a {max(ks) / min(ks):.3g}x range of initial errors)"
    torque = (f"the peak |τ| (max over coordinates) goes from {_g(pk[0])} N·m at k = {_g(ks[0])} to "
              f"{_g(pk[-1])} N·m at k = {_g(ks[-1])}")
    late = [k for k, s in zip(ks, st, strict=True) if not s <= Ts]
    if not late:
        return (f"{label}: from {span}, the error settles into the funnel (max over coordinates) after "
                f"{_g(st.min())} to {_g(st.max())} s, every time before Ts = {_g(Ts)} s: over this range the settling "
                f"time stays bounded as the initial error grows, as fixed-time convergence says (the paper's single "
                f"initial condition cannot show this); {torque}.")
    return (f"{label}: from {span}, the error does not settle into the funnel by Ts = {_g(Ts)} s (within the "
            f"{_g(c['t_final'])} s run) from k = {', '.join(_g(k) for k in late)}: the sweep does not support "
            f"fixed-time convergence there; {torque}.")


def chattering_findings(smc: Mapping[str, Any], nn: Mapping[str, Any], c9: Mapping[str, Any],
                        names: Sequence[str]) -> str:
    """Claim 9's chattering check on both grids: does its answer depend on the grid?"""
    def rng(r: Sequence[float | None]) -> str:
        a = _arr(r)
        if not np.isfinite(a).any():
            return "n/a"
        lo, hi = float(np.nanmin(a)), float(np.nanmax(a))
        return f"{lo:.2f}-{hi:.2f}x" if hi < 10 else f"{lo:.3g}-{hi:.3g}x"

    grid = [n for n, h in zip(names, c9["smc_more_record_grid"], strict=True) if h]
    step = [n for n, h in zip(names, c9["smc_more_step"], strict=True) if h]
    head = (f"Recorded every integration step (dt = {_g(smc['dt'])} s) instead of every "
            f"{_g(smc['record_dt_main'])} s, SMC's total variation of v is {rng(smc['ratio'])} its value on the "
            f"record grid and that of {c9['label']} {rng(nn['ratio'])}. Claim 9's chattering check (SMC's total "
            f"variation > NNFT's) holds on {_names(grid)} on the record grid and on {_names(step)} at the "
            f"integration step: ")
    if grid == step:
        return head + "the check does not depend on the grid."
    more = [n for n in step if n not in grid]
    less = [n for n in grid if n not in step]
    tail = "claim 9's verdict (computed on the record grid) depends on the grid"
    if more:
        tail += f": at the integration step SMC chatters more on {_names(more)}{' as well' if grid else ''}"
    if less:
        tail += f"{':' if not more else ';'} at the integration step SMC no longer chatters more on {_names(less)}"
    return head + tail + "."


# -- the figure -----------------------------------------------------------------------------------------------------
def draw_sweep_figure(sweep: Mapping[str, Any]) -> Figure:
    """Settling time and peak torque (max over coordinates) against k, one line per controller."""
    fig = Figure(figsize=(8.0, 3.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    colors = {"MBFT": "tab:blue"}
    for c in sweep["controllers"].values():
        ks = [r["k"] for r in c["runs"]]
        st = [math.nan if r["settling_time_max"] is None else r["settling_time_max"] for r in c["runs"]]
        pk = [math.nan if r["peak_torque_max"] is None else r["peak_torque_max"] for r in c["runs"]]
        col = colors.get(c["label"], "tab:orange")
        ax1.plot(ks, st, "o-", color=col, label=c["label"])
        ax2.plot(ks, pk, "o-", color=col, label=c["label"])
    ax1.set_xlabel("initial error factor k (q0 = k q0,paper) [-]")
    ax1.set_ylabel("settling time, max over coordinates [s]")
    ax1.set_ylim(bottom=0.0)
    ax2.set_xlabel("initial error factor k [-]")
    ax2.set_ylabel("peak |τ|, max over coordinates [N·m]")
    ax2.set_yscale("log")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Initial-error sweep: settling time and peak torque against k", fontsize=10)
    return fig


# -- the HTML -------------------------------------------------------------------------------------------------------
def _pct_change(a: Sequence[float | None], b: Sequence[float | None]) -> str:
    x, y = _arr(a), _arr(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (y - x) / np.abs(x)
    return "(" + ", ".join("–" if not math.isfinite(v) else f"{v:+.1%}" for v in r) + ")"


def robustness_section(rec: Mapping[str, Any], figure_html: str = "") -> str:
    """The section's HTML from the record (``figure_html``: the sweep figure, embedded by the caller)."""
    if not rec:
        return ""
    parts = ['<section id="robustness"><h2>How robust are the conclusions?</h2><p>Evidence beside the verdicts, '
             "from new runs of this reproduction (numbers in <code>robustness.json</code>, units there); the claims' "
             "verdict rules are unchanged. Every sentence in bold is generated from the numbers below it.</p>"]
    if rec.get("quick"):
        parts.append('<p class="banner">QUICK MODE: the new runs are shortened like the others (and the sweep to '
                     "the quick run's length); their numbers are NOT the reproduction's.</p>")
    ab = rec.get("ablation", {})
    rows = []
    for e in ab.get("settings", {}).values():
        for key, title in (("main_run", f"{e['label']}, main run ({e['main_run']['integrator']})"),
                           ("normal", f"{e['label']}, network learning ({e['integrator']})"),
                           ("frozen", f"{e['label']}, network frozen, Γ = {_num(ab['frozen_gamma'])}")):
            r = e[key]
            rows.append([_e(title), *[_vec(r[k]) for k in ABLATION_METRICS],
                         _vec(r["nn_output_max"]) if "nn_output_max" in r else "–",
                         _num(r.get("weight_abs_max")) if "weight_abs_max" in r else "–"])
        rows.append([f"<i>change frozen vs learning; spread across {len(e['spread_runs'])} integrations "
                     f"({_e(', '.join(e['spread_runs']))})</i>",
                     *[f"{_pct_change(e['normal'][k], e['frozen'][k])}; spread {_vec(e['spread'][k], 3)}"
                       for k in ABLATION_METRICS], "", ""])
    findings = "".join(f"<p><b>{_e(t)}</b></p>" for t in ab.get("findings", {}).values())
    parts.append("<h3>1. Does the network matter? (ablation)</h3>"
                 f"<p>NNFT's update law (30) with Γ = {_num(ab.get('frozen_gamma'))} from W(0) = 0: the weights "
                 f"stay of that order, the network's output W<sup>T</sup>S is nil, the rest of the law (K1-K4, the "
                 f"funnel) acts alone. Both the learning and the frozen run use {_e(ab.get('integrator', ''))} (the "
                 "main runs: RK4 at 1e-4 s, first row); the paper-gains run is chaotic, so its numbers are compared "
                 "with the spread of the learning run across integrators (the step-size study and dopri5). "
                 f"Unchanged: within {ABLATION_TOLERANCE:.0%} or within that spread.</p>{findings}"
                 + _table(["run", "RMSE after Ts [rad]", "settling time [s]", "peak |τ| [N·m]",
                           "largest network output [N·m]", "largest |W| [-]"], rows, "robust")
                 + "<p>Per coordinate (base, joint 1, joint 2); largest network output: max over t of "
                   "|W<sub>i</sub><sup>T</sup>S(Z)| on the 1 ms record grid.</p>")
    sw = rec.get("initial_error_sweep", {})
    rows = []
    for c in sw.get("controllers", {}).values():
        for r in c["runs"]:
            rows.append([_e(c["label"]), _num(r["k"]), _vec(r["q0"], 3), _e(r["status"]), _vec(r["settling_time"]),
                         _num(r["settling_time_max"]), _vec(r["peak_torque"]), _num(r["peak_torque_max"])])
    first = next(iter(sw.get("controllers", {}).values()), None)
    how = ""
    if first is not None:
        how = (f"Each run lasts {_num(first['t_final'])} s (the transient is over by then; the settling time is the "
               f"time from which the error stays inside the funnel until the run's end) and uses "
               f"{_e(first['integrator'])}. At k = 1 the main runs ({_e(first['main_run']['integrator'])}, 30 s) "
               + "; ".join(f"{_e(c['label'])}: {_vec(c['main_run']['settling_time'])} s"
                           for c in sw["controllers"].values()) + " serve as a check of the integrator.")
    findings = "".join(f"<p><b>{_e(t)}</b></p>" for t in sw.get("findings", []))
    parts.append("<h3>2. Fixed time: settling time against the initial error</h3>"
                 "<p>Fixed-time convergence means a settling time bounded independently of the initial condition; "
                 "the paper tests it from one q0. Here q0 = k q0(paper), k = "
                 + ", ".join(_num(k) for k in sw.get("k", [])) + f", dq0 = 0. {how}</p>{findings}"
                 + _table(["controller", "k", "q0 [rad]", "status", "settling time [s]", "max [s]", "peak |τ| [N·m]",
                           "max [N·m]"], rows, "robust") + figure_html)
    ch = rec.get("chattering_at_step", {})
    rows = []
    for name, r in ch.get("runs", {}).items():
        rows.append([f"<code>{_e(name)}</code>", _e(r["integrator"]), _vec(r["tv_record_grid"]), _vec(r["tv_step"]),
                     _vec(r["ratio"], 3)])
    findings = "".join(f"<p><b>{_e(t)}</b></p>" for t in ch.get("findings", {}).values())
    parts.append("<h3>3. Chattering measured at the integration step</h3>"
                 "<p>Claim 9 compares the total variation of v summed on the record grid; the SMC's sign term "
                 "switches at the integration step, between the records. The same runs again (same integrator and "
                 "step, so the same trajectory), recorded every step; their metrics are computed inside the "
                 "simulation loop (metric mode: no trajectory is stored). The verdict in the claims table stays the "
                 "record-grid one. Each such run costs as much as a main run, so NNFT is re-run with the paper's gains "
                 f"only (runs: {_e(', '.join(ch.get('runs', {})))}).</p>{findings}"
                 + _table(["run", "integrator", "total variation, record grid [N·m]",
                           "total variation, every step [N·m]", "ratio [-]"], rows, "robust") + "</section>")
    return "".join(parts)
