"""``DIR/report.html`` of a tuning search: one self-contained page (figures embedded as base64 PNG).

Every number is computed: from the stored evaluations (counts, convergence, trade-off, top settings) and from
runs made here:

- the tuned setting, the base scenario's gains and the reproduction's settings of the same controller type
  (NNFT: the paper's printed gains and ``NNFT.strong()``; MBFT, PD, SMC: the reproduction's scenario) on every
  plant of the spec, in one batch: every metric, worst over the plants;
- the paper's claims (:mod:`spacerobot.report.claims`) with the tuned setting in its roles, against the
  reproduction's other runs, all simulated with the spec's integrator (records every 1 ms), via
  :func:`spacerobot.report.tuned.claims_with`.
"""

from __future__ import annotations

import base64
import io
import math
import re
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._files import atomic_write
from ..campaigns.variants import VariantPool
from ..errors import ChatterWarning
from ..metrics import JOINT_METRICS, UNITS
from ..report._format import esc as _e
from ..report._format import table as _table
from ..scenarios import from_dict as scenario_from_dict
from ..scenarios import get_path, load_shipped, set_path, shipped_names
from ..sim.chatter import chatter_reason
from .objective import score
from .outputs import convergence_figure, top_table, tradeoff_figure
from .spec import TuneSpec

__all__ = ["PRESETS", "write_report"]

#: controller type -> (label, shipped scenario) of the reproduction's settings it is compared with
PRESETS = {"nnft": (("paper gains", "nnft_paper_case1"), ("strong gains", "nnft_strong_case1")),
           "mbft": (("reproduction", "mbft"),), "pd": (("reproduction", "pd"),), "smc": (("reproduction", "smc"),),
           "pnn": (("reproduction", "pnn"),)}

_CSS = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}
td,th{border:1px solid #ddd;padding:2px 6px;text-align:right;vertical-align:top}th{background:#f3f3f3}
td:first-child,th:first-child{text-align:left}.big{font-size:1.4em;font-weight:bold}.note{color:#555}
.warn{background:#fde2e2;padding:0.5em;border:1px solid #e99}code{background:#f4f4f4;padding:1px 3px}
.verdict{font-weight:bold;padding:0 4px;border-radius:3px}.verdict.ok{background:#d4f4d4}
.verdict.partly{background:#fff2c4}.verdict.no{background:#fde2e2}.verdict.na{background:#eee}
.reason{font-size:0.85em;color:#555;text-align:left}img{max-width:100%}
"""


def _n(x: Any, digits: int = 4) -> str:
    try:
        f = float(x)
    except (TypeError, ValueError):
        return _e(x)
    if math.isnan(f):
        return "–"
    return f"{f:.{digits}g}"


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode("ascii")}">'


def same_problem(spec: TuneSpec, scenario: str) -> bool:
    """Whether a shipped scenario tracks the same reference with a robot of the same size (then its settings
    and the reproduction's claims are comparable with the spec's)."""
    sc = load_shipped(scenario)
    return sc.robot.n_dof == spec.base.robot.n_dof and sc.raw.get("reference") == spec.base_raw.get("reference")


def preset_values(spec: TuneSpec, scenario: str) -> dict[str, Any] | None:
    """The values a shipped scenario has at the spec's gain paths (None if any path is missing there, or the
    scenario is not the same problem)."""
    if not same_problem(spec, scenario):
        return None
    raw = load_shipped(scenario).raw
    out: dict[str, Any] = {}
    for g in spec.gains:
        try:
            v = get_path(raw, g.paths[0])
        except Exception:
            return None
        out[g.name] = v
    return out


def _apply_any(spec: TuneSpec, raw: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    new = dict(raw)
    for g in spec.gains:
        for p in g.paths:
            new = set_path(new, p, values[g.name])
    return new


def comparators(spec: TuneSpec, best: pd.Series) -> dict[str, dict[str, Any]]:
    """label -> gain values: the tuned setting, the base scenario's and the reproduction's presets."""
    out: dict[str, dict[str, Any]] = {"tuned": {g.name: float(best[g.name]) for g in spec.gains}}
    base = {g.name: get_path(spec.base_raw, g.paths[0]) for g in spec.gains}
    base_label = "base scenario"
    for label, name in PRESETS.get(spec.base.controller_type, ()):
        if name in shipped_names():
            vals = preset_values(spec, name)
            if vals is None:
                continue
            if vals == base:
                base_label = f"base scenario = {label}"
            else:
                out[label] = vals
    return {"tuned": out.pop("tuned"), base_label: base, **out}


def _compare_section(spec: TuneSpec, comps: dict[str, dict[str, Any]], pool: VariantPool) -> str:
    raws = []
    for _label, vals in comps.items():
        for _k, plant in enumerate(spec.plants):
            r = _apply_any(spec, dict(plant.raw), vals)
            r["name"] = f"cmp_{len(raws)}"
            raws.append(r)
    table = pool.evaluate(raws)
    n_p = len(spec.plants)
    sc = score(spec, table, len(comps))
    rows = []
    rows.append(["feasible (every constraint on every plant)"] + [
        "yes" if bool(sc["feasible"][i]) else f"no (violation {_n(sc['violation'][i])})" for i in range(len(comps))])
    rows.append(["cost"] + [_n(sc["cost"][i]) for i in range(len(comps))])
    rows.append(["plants completed"] + [f"{int(sc['plants_ok'][i])} of {n_p}" for i in range(len(comps))])
    for m in JOINT_METRICS:
        for c in spec.coordinates:
            arr = table[f"{m}.{c}"].to_numpy(dtype=float).reshape(len(comps), n_p)
            if m == "in_funnel_after_ts":
                cells = [f"{int(np.nansum(a == 1))} of {n_p} plants" for a in arr]
            else:
                cells = [_n(np.nan if np.isnan(a).any() else a.max()) for a in arr]
            rows.append([f"{m}.{c} [{UNITS.get(m, '')}]", *cells])
    gains = [[f"<code>{_e(g.name)}</code>"] + [_e(v[g.name] if not isinstance(v[g.name], float) else f"{v[g.name]:.5g}")
                                                 for v in comps.values()] for g in spec.gains]
    return ("<h2>The tuned setting against the base and the reproduction's settings, on every plant</h2>"
            + _table(["gain", *comps], gains)
            + "<p class='note'>Each metric: the worst (largest) over the plants; in funnel after Ts: on how many "
              "plants. Runs on the spec's integrator and record grid.</p>"
            + _table(["metric", *comps], rows))


def _claims_section(spec: TuneSpec, best: pd.Series, comps: dict[str, dict[str, Any]]) -> str:
    """The paper's claims with the tuned setting (and each preset) in the roles of its controller type."""
    from ..paper import load_runs, report_parameters, roles
    from ..report.tuned import ROLES_OF, claims_with, role_scenarios, run_metrics

    kind = spec.base.controller_type
    if kind not in ROLES_OF or kind not in PRESETS or not same_problem(spec, PRESETS[kind][0][1]):
        return ("<h2>The paper's claims</h2><p class='note'>Not evaluated: the base scenario is not the "
                "reproduction's problem (another robot size or reference).</p>")
    params = report_parameters(False, spec.peak_torque)
    solver = dict(spec.base_raw["solver"])
    solver["record_dt"] = min(float(solver.get("record_dt", 0.01)), 0.001)
    on_own: dict[str, str] = {}  # run -> why it ran on its own integrator, not the spec's

    def with_solver(raw: dict[str, Any], name: str) -> Any:
        sc, why = claims_scenario(raw, name, solver)
        if why:
            on_own[name] = why
        return sc

    rl = roles("paper")
    with warnings.catch_warnings():  # a law that jumps on dopri5: run on its own rk4 (said below), else the
        warnings.simplefilter("ignore", ChatterWarning)  # spec's notes already name the chattering plants
        base_scen = {role: with_solver(load_runs(False)[name].raw, name) for role, name in rl.items()}
        baseline, _ = run_metrics(base_scen, params)
        cols: dict[str, list[Any]] = {}
        for label, vals in comps.items():
            raw = _apply_any(spec, dict(load_shipped(PRESETS[kind][0][1]).raw), vals)
            sc = with_solver(raw, "claims_" + re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_"))
            mets, _ = run_metrics(role_scenarios(sc), params)
            cols[label] = claims_with(baseline, mets, params, label)
    rows = []
    first = next(iter(cols.values()))
    for i, cr in enumerate(first):
        cells = []
        for label in cols:
            v = cols[label][i].verdict
            cls = {"reproduced": "ok", "partly": "partly", "not reproduced": "no"}.get(v.verdict, "na")
            cells.append(f"<span class='verdict {cls}'>{_e(v.verdict)}</span><div class='reason'>{_e(v.reason)}</div>")
        rows.append([str(i + 1), _e(cr.claim.text), *cells])
    n_ok = {label: sum(1 for c in crs if c.verdict.verdict == "reproduced") for label, crs in cols.items()}
    summary = "; ".join(f"{_e(k)}: {v} of {len(first)} reproduced" for k, v in n_ok.items())
    return (f"<h2>The paper's claims with this controller's settings</h2><p>The settings in the {_e(kind.upper())} "
            f"role(s) ({_e(', '.join(ROLES_OF[kind]))}) of the reproduction's claims, the other roles being the "
            f"reproduction's runs, all on the reproduction's plant with this spec's integrator "
            f"{_own_integrator(on_own)}(records every {solver['record_dt']:g} s), actuator limit "
            f"{params.actuator_limit:g} N·m. {summary}.</p>" + _table(["#", "claim", *cols], rows))


def claims_scenario(raw: dict[str, Any], name: str, solver: dict[str, Any]) -> tuple[Any, str]:
    """The scenario ``raw`` (named ``name``) for the claims section: with the spec's ``solver``, unless its law's
    torque jumps on that integrator (dopri5 would crawl, and stop at max_steps: SMC's sign switching at 7.5 s of
    30 s, after a minute); then with its own integrator (the reproduction's, at the spec's t_final and record
    interval), if that one does not chatter. Returns the scenario and why it kept its own integrator ("" if not).
    """
    r = {**raw, "solver": solver, "name": name}
    sc = scenario_from_dict(r, source=name)
    reason = chatter_reason(sc.controller, sc.actuator, sc.solver.method)
    own = raw.get("solver")
    if reason is None or not isinstance(own, dict):
        return sc, ""
    mine = {**own, "record_dt": min(float(own.get("record_dt", solver["record_dt"])), float(solver["record_dt"]))}
    if "t_final" in solver:
        mine["t_final"] = solver["t_final"]
    alt = scenario_from_dict({**r, "solver": mine}, source=name)
    if chatter_reason(alt.controller, alt.actuator, alt.solver.method) is not None:
        return sc, ""
    return alt, f"{alt.solver.method} at dt = {alt.solver.dt:g} s: {sc.controller.discontinuity(sc.actuator)}"


def _own_integrator(on_own: dict[str, str]) -> str:
    """The clause of the claims paragraph naming the runs that kept their own integrator."""
    if not on_own:
        return ""
    return ("(except " + "; ".join(f"<code>{_e(n)}</code>, on its own {_e(why)}" for n, why in on_own.items())
            + "; as in the reproduction, since on dopri5 such a run crawls and stops at max_steps) ")


def write_report(out: Path, spec: TuneSpec, evals: pd.DataFrame, best: pd.Series, feasible: bool,
                 pool: VariantPool, *, method: str, note: str = "") -> Path:
    """Write ``out/report.html``; returns its path."""
    n = len(evals)
    ok = evals["feasible"].to_numpy(dtype=bool) & np.isfinite(evals["cost"].to_numpy(dtype=float))
    parts = [f"<h1>Tuning {_e(spec.name)}: {_e(spec.title)}</h1>"]
    if spec.description.strip():
        parts.append(f"<p>{_e(spec.description.strip())}</p>")
    if note:
        parts.append(f"<p class='warn'>{_e(note)}</p>")
    sv = spec.base.solver
    cons = []
    if spec.completed:
        cons.append("every run completes")
    if spec.peak_torque is not None:
        cons.append(f"peak |tau| <= {spec.peak_torque:g} N·m on every coordinate")
    if spec.in_funnel:
        cons.append("inside the funnel after Ts on every coordinate")
    if spec.requirement is not None:
        cons.append(f"<code>{_e(spec.requirement.text)}</code>")
    weights = " + ".join(f"{w:g} x {m}" for m, w in spec.weights)
    parts.append(_table(["", ""], [
        ["base scenario", f"<code>{_e(spec.scenario)}</code> ({_e(spec.base.title)}), controller "
                          f"{_e(spec.base.controller_type)}"],
        ["integrator", _e(f"{sv.method}, t_final {sv.t_final:g} s, records every {sv.record_dt:g} s")],
        ["cost", _e(f"{spec.plant_agg} over the plants of ({weights}), each metric reduced by {spec.coord_agg} "
                    "over the coordinates")],
        ["constraints (on every plant)", "; ".join(cons) or "none"],
        ["plants", f"{len(spec.plants)}: {_e(', '.join(p.name for p in spec.plants))}"],
        ["optimiser", _e(f"{method} (spec: {spec.method}, restarts {spec.restarts}), seed {spec.seed}, budget "
                         f"{spec.budget}")],
        ["evaluations", f"{n} candidates x {len(spec.plants)} plants = {n * len(spec.plants)} runs"],
        ["spec hash", f"<code>{spec.hash[:16]}</code>"], ["written", _e(time.strftime("%Y-%m-%d %H:%M:%S"))]]))
    parts.append("<h2>Result</h2>")
    vals = ", ".join(f"{g.name} = {float(best[g.name]):.5g}" for g in spec.gains)
    if feasible:
        parts.append(f"<p class='big'>{int(ok.sum())} of {n} candidates were feasible; the best feasible has cost "
                     f"{_n(best['cost'])} (evaluation {int(best['eval'])}).</p><p>{_e(vals)}. Scenario: "
                     "<code>tuned.toml</code> (<code>spacerobot run tuned.toml</code>).</p>")
    else:
        parts.append(f"<p class='warn big'>No candidate of {n} met every constraint on every plant.</p><p>The "
                     f"least-violating one (evaluation {int(best['eval'])}, violation {_n(best['violation'])}) is "
                     f"written as <code>least_violating.toml</code>; it is NOT a solution. {_e(vals)}.</p>")
    parts.append(_png(convergence_figure(spec, evals)))
    parts.append(_png(tradeoff_figure(spec, evals)))
    top = top_table(spec, evals)
    parts.append("<h2>Top settings</h2>" + _table(list(top.columns), [[_n(v) if not isinstance(v, bool | np.bool_)
                                                                       else ("yes" if v else "no") for v in r]
                                                                      for r in top.itertuples(index=False)]))
    comps = comparators(spec, best)
    parts.append(_compare_section(spec, comps, pool))
    parts.append(_claims_section(spec, best, comps))
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>tuning {_e(spec.name)}</title>"
            f"<style>{_CSS}</style></head><body>{''.join(parts)}</body></html>")
    path = out / "report.html"
    atomic_write(path, lambda fh: fh.write(page.encode("utf-8")))
    return path
