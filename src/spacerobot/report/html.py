"""``report.html``: one self-contained file (figures embedded as base64 PNG) that opens in any browser.

Every number in it that describes the runs is computed from the scenarios, the metrics, the claim rules and the
catalogue (:mod:`spacerobot.paper`) of the reproduction that made it. The typed-in text is explanation (what a
choice is and why it was made) and references into the paper (section, theorem, figure and reference numbers,
its printed symbols); scenario names, roles, examples and figures all come from the catalogue.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import metrics as metrics_mod
from ..metrics import JOINT_METRICS, UNITS, WEIGHT_METRICS, RunMetrics
from ..paper import (
    EXAMPLES,
    FIGURE_SPECS,
    PAPER,
    QUICK_T_FINAL,
    QUICK_TS,
    SETTING_TITLES,
    SETTINGS,
    STEP_STUDY_FLOOR,
    STEP_STUDY_SCENARIO,
    Reproduction,
    labels,
    roles,
)
from ..result import coordinate_names
from ..scenarios import Scenario
from . import claims as claims_mod
from ._format import CHECK_SCRIPT, CSS, plain_doc
from ._format import esc as _e
from ._format import num as _num
from ._format import pct as _pct
from ._format import ratio as _ratio
from ._format import table as _table
from ._format import vec as _vec
from .claims import NOT_EVALUABLE, NOT_REPRODUCED, PARTLY, REPRODUCED, ClaimResult
from .motion import MotionMedia, motion_section
from .robustness import robustness_section

__all__ = ["PAPER", "ReportData", "render_report", "steady_tracking_torque"]

VERDICT_CLASS = {REPRODUCED: "ok", PARTLY: "partly", NOT_REPRODUCED: "no", NOT_EVALUABLE: "na"}


@dataclass
class ReportData:
    """Everything the report shows."""

    reproduction: Reproduction
    manifest: dict[str, Any]
    steady_torque: np.ndarray  #: max |D qdd_d + C qd_d| + dead zone over one period, per coordinate [N m]
    fig_dir: Path
    motion: Sequence[MotionMedia] = ()  #: stroboscopes and clips of MBFT and NNFT (report/motion.py)
    tuned_html: str = ""  #: the same-limit comparison of the tuned controllers (report/tuned.py)
    robustness_figure: dict[str, Any] | None = None  #: the initial-error sweep's figure (stem, png, svg)


def steady_tracking_torque(sc: Scenario, samples: int = 2001) -> np.ndarray:
    """Largest torque that exact tracking of the scenario's reference needs on its plant, plus the dead zone.

    ``max_t |D(q_d) qdd_d + C(q_d, qd_d) qd_d| + max(b_right, -b_left)`` over ``t`` in [0, 2 pi] s (one period of
    the paper's reference) [N m], per coordinate. It sizes the report's actuator limit.
    """
    m = sc.robot.n_dof
    ts = np.linspace(0.0, 2 * np.pi, samples)
    qd, dqd, ddqd = sc.reference.evaluate(ts, m)
    peak = np.zeros(m)
    for k in range(ts.shape[0]):
        tau = sc.robot.mass_matrix(qd[k]) @ ddqd[k] + sc.robot.coriolis_matrix(qd[k], dqd[k]) @ dqd[k]
        peak = np.maximum(peak, np.abs(tau))
    return peak + _dead_zone_width(sc)


def _dead_zone_width(sc: Scenario) -> np.ndarray:
    """max(b_right, -b_left) of the plant's dead zone per coordinate [N m] (zeros without one)."""
    m = sc.robot.n_dof
    dz = sc.actuator.dead_zone
    if dz is None:
        return np.zeros(m)
    br, bl, _, _ = dz._per_joint(m)
    return np.maximum(br, -bl)


def _verdict(v: str) -> str:
    return f'<span class="verdict {VERDICT_CLASS.get(v, "na")}">{_e(v)}</span>'


def _status(rm: RunMetrics) -> str:
    if rm.completed:
        return '<span class="verdict ok">ok</span>'
    return f'<span class="verdict no">{_e(rm.status)} at t = {rm.status_time:.4g} s</span>'


# -- sections --------------------------------------------------------------------------------------------------------
def _claims_section(rep: Reproduction) -> str:
    claims: dict[str, list[ClaimResult]] = rep.claims
    rows = []
    first, second = SETTINGS
    for i, c_paper in enumerate(claims[first]):
        c_strong = claims[second][i]
        claim = c_paper.claim

        def cell(cr: ClaimResult) -> str:
            v = cr.verdict
            nums = "".join(f"<li>{_e(k)}: <b>{_e(val)}</b></li>" for k, val in v.numbers)
            checks = "".join(f'<li class="{"holds" if h else "fails"}">{"✔" if h else "✘"} {_e(c)}</li>'
                             for c, h in v.checks)
            return (f'{_verdict(v.verdict)}<div class="reason">{_e(v.reason)}</div><ul class="nums">{nums}</ul>'
                    f'<details><summary>the {len(v.checks)} checks</summary><ul class="checks">{checks}</ul>'
                    "</details>")

        strong = cell(c_strong) if claim.uses_nnft else (
            '<span class="same">same runs as the paper-gains column (no NNFT involved)</span>')
        rows.append([str(i + 1), f"<b>{_e(claim.text)}</b><div class='where'>{_e(claim.where)}</div>",
                     _e(claim.rule), cell(c_paper), strong])
    counts = {s: {v: sum(1 for c in claims[s] if c.verdict.verdict == v) for v in claims_mod.VERDICTS}
              for s in claims}
    summary = "; ".join(
        f"<b>{_e(s)} gains</b>: " + ", ".join(f"{n} {_e(v)}" for v, n in counts[s].items() if n) for s in claims)
    p = rep.params
    return (f'<section id="claims"><h2>Claims of the paper\'s section 4</h2>'
            f"<p>Each verdict is computed from the metrics by the rule shown (code: "
            f"<code>spacerobot.report.claims</code>); nothing is typed in. {summary}.</p>"
            f"<p>Thresholds (report parameters, the paper gives none): actuator limit "
            f"<b>{p.actuator_limit:g} N·m</b> on every coordinate; initial stage t ≤ {p.initial_window:g} s; "
            f"weights bounded if growth ≤ {p.weight_growth_max:g}, converged if |W| changes by ≤ "
            f"{p.weight_change_max:g} (relative) over the last reference period of {p.period:.4g} s; a small "
            f"error is an RMSE after Ts ≤ {p.small_error:.4g} rad.</p>"
            + _table(["#", "claim (paper)", "rule", "verdict: NNFT paper gains", "verdict: NNFT strong gains"], rows,
                     "claims")
            + f"<details><summary>General rules</summary><pre>{_e(plain_doc(claims_mod.__doc__))}</pre>"
            + "</details></section>")


def _runs_section(rep: Reproduction) -> str:
    rows = []
    for name, sc in {**rep.scenarios, **(getattr(rep, "step_study", {}) or {})}.items():
        rm = rep.metrics[name]
        r = rep.runs[name]
        st = r.get("stats", {})
        rows.append([f"<code>{_e(name)}</code>", _e(sc.title), _e(sc.controller_type.upper()), _vec(sc.q0, 3),
                     _status(rm), _e(r.get("message") or ""), _num(sc.solver.dt), _num(st.get("n_steps")),
                     _num(st.get("n_rejected")), _num(r.get("wall_simulate"), 3)])
    return ('<section id="runs"><h2>Runs</h2><p>A run that stops ("left the funnel": an integrator stage left '
            "the barrier's feasible set even at the smallest step; \"diverged\") is a result, shown as such in "
            "every table and figure. Its metrics cover the recorded part, and the claims treat it as not "
            "completed.</p>"
            + _table(["scenario", "title", "controller", "q0 [rad]", "status", "message", "dt [s]", "steps",
                      "rejected stages", "wall [s]"], rows) + "</section>")


def _step_section(rep: Reproduction) -> str:
    study = getattr(rep, "step_study", {}) or {}
    if not study:
        return ""
    main = rep.scenarios[STEP_STUDY_SCENARIO]
    rows = []
    for name, sc in sorted([(STEP_STUDY_SCENARIO, main), *study.items()], key=lambda kv: -kv[1].solver.dt):
        rm = rep.metrics[name]
        st = rep.runs[name].get("stats", {})
        rows.append([_num(sc.solver.dt), f"<code>{_e(name)}</code>", _status(rm), _num(st.get("n_rejected")),
                     _vec(rm.values("rmse_after_ts")), _vec(rm.values("max_abs_error_after_ts")),
                     _vec(rm.values("peak_torque")), _vec(rm.values("total_variation"))])
    return ('<section id="steps"><h2>Step-size check (NNFT, paper gains)</h2><p>The barrier phase of NNFT with the '
            "paper's gains is stiff and chaotic (spec section 6): trajectories differ between step sizes, "
            "statistics should not. The same scenario at coarser RK4 steps, each with the stage guard (a stage "
            f"outside the barrier's feasible set halves the step, down to dt/{STEP_STUDY_FLOOR}). The reproduction "
            f"uses the finest step, {_num(main.solver.dt)} s, for every run.</p>"
            + _table(["dt [s]", "run", "status", "rejected stages", "RMSE after Ts [rad]",
                      "max |e| after Ts [rad]", "peak |τ| [N·m]", "total variation of v [N·m]"], rows)
            + "</section>")


def _setup_section(rep: Reproduction, data: ReportData) -> str:
    rl = roles(SETTINGS[0])
    sc: Scenario = rep.scenarios[rl["mbft"]]
    plant, nominal = sc.robot, sc.nominal
    rows = []
    for key, unit in (("masses", "kg"), ("inertias", "kg·m²"), ("lengths", "m"), ("com_offsets", "m")):
        a, b = getattr(plant, key), getattr(nominal, key)
        rows.append([_e(key), _e(unit), _vec(b), _vec(a), _pct(a, b)])
    a0p = plant.lengths[0] - plant.com_offsets[0]
    a0n = nominal.lengths[0] - nominal.com_offsets[0]
    rows.append(["base CoM to joint 1, a0 = l0 - d0", "m", _num(a0n), _num(a0p), _pct(np.array([a0p]),
                                                                                          np.array([a0n]))])
    robot_t = _table([f"parameter ({', '.join(coordinate_names(plant.n_dof))})", "unit",
                      "nominal (paper; the controllers' model)", "plant (simulated)", "uncertainty"], rows)
    dz = sc.actuator.dead_zone
    fun = sc.funnel
    ref = sc.reference.to_dict()
    sol = sc.solver
    items = [
        ("dead zone (plant)", f"b_right = {_vec(dz.b_right)}, b_left = {_vec(dz.b_left)} N·m, slopes "
                              f"{_vec(dz.h_right)}, {_vec(dz.h_left)}"),
        ("actuator saturation in the simulation", "none" if sc.actuator.saturation is None else
         _e(sc.actuator.saturation.to_dict())),
        ("funnel", ", ".join(f"{k} = {_e(v)}" for k, v in fun.to_dict().items())
         + f"; half-rise time of ξ: {_vec(np.atleast_1d(fun.half_rise_time()), 3)} s"),
        ("reference", _e(ref)),
        ("duration, integrator", f"t_final = {_num(sol.t_final)} s, {_e(sol.method)}, dt = {_num(sol.dt)} s, "
                                 f"record every {_num(sol.record_dt)} s (metrics use this grid), "
                                 f"stage-guard floor dt_min = {_num(sol.dt_min)} s"),
        ("torque that exact steady tracking of q_d needs on the plant (+ dead zone)",
         f"{_vec(data.steady_torque, 3)} N·m (max over one period of |D(q_d) q̈_d + C(q_d, q̇_d) q̇_d| + the dead "
         f"zone {_vec(_dead_zone_width(sc), 3)} N·m)"),
    ]
    bounds = []
    for name in dict.fromkeys(roles(s)[r] for r in ("mbft", "nnft") for s in SETTINGS):
        s = rep.scenarios.get(name)
        f = getattr(getattr(s, "controller", None), "fixed_time_bound", None)
        if f is None:
            continue
        try:
            b = f(s.robot)
            bounds.append(f"{_e(name)}: T_max = {_num(b.T_max)} s (paper's formula: {_num(b.T_max_paper)} s)")
        except Exception as exc:  # the bound is informative only; a failure is shown, not hidden
            bounds.append(f"{_e(name)}: not computed ({_e(type(exc).__name__)}: {_e(exc)})")
    if bounds:
        items.append(("fixed-time bounds of Theorems 1-2 (corrected; control/bounds.py, default assumptions), "
                      "for comparison with Ts", "; ".join(bounds)
                      + ". The formulas evaluated with the plant's λmax(D), not a bound on the simulated loop: the "
                        "theorems assume c = 0 and (Theorem 1) a controller model equal to the plant, which the "
                        "perturbed plant does not satisfy. They bound the time for V2 (η and e2; Theorem 2: V3 to "
                        "its residual set) to reach zero, not the time for e1 to enter the funnel."))
    lst = "".join(f"<tr><th>{_e(k)}</th><td>{v}</td></tr>" for k, v in items)
    return (f'<section id="setup"><h2>Set-up</h2><p>The paper\'s robot (section 4) as the controllers\' nominal '
            f"model; the simulated plant is perturbed (model uncertainty). All runs share the plant, dead zone, "
            f"reference and integrator; the scenario files (folder <code>scenarios/</code>) hold every value."
            f"</p>{robot_t}<table class='kv'>{lst}</table></section>")


def _choices_section(rep: Reproduction) -> str:
    sc = rep.scenarios
    paper_roles, strong_roles = roles(SETTINGS[0]), roles(SETTINGS[1])
    base = sc[paper_roles["mbft"]]
    mb = base.controller
    nn_p = sc[paper_roles["nnft"]]
    nn_s = sc[strong_roles["nnft"]].controller
    pd = sc[paper_roles["pd"]].controller
    smc = sc[paper_roles["smc"]].raw["controller"]
    pnn = sc[paper_roles["pnn"]].raw["controller"]
    net = nn_p.raw["controller"]["network"]
    z0 = nn_p.controller.initial_state(nn_p.robot.n_dof)
    m = base.robot.n_dof
    _, dqd0, _ = base.reference.evaluate(np.array([0.0]), m)
    d0 = np.diag(base.nominal.mass_matrix(np.zeros(m)))  # diag D(0) of the controllers' nominal model
    wn = np.sqrt(np.asarray(pd.kp) / d0)
    zeta = np.asarray(pd.kd) / (2.0 * wn * d0)
    dz = _dead_zone_width(base)
    order = int(np.max(np.atleast_1d(mb.funnel.to_dict()["order"])))
    plant, nominal = base.robot, base.nominal
    unc = ", ".join(f"{k} {_pct(getattr(plant, k), getattr(nominal, k))}" for k in ("masses", "inertias",
                                                                                       "com_offsets"))
    study = sorted(((s.solver.dt, n) for n, s in (rep.step_study or {}).items()), reverse=True)
    if study:
        dt_c, n_c = study[0]
        st = rep.runs.get(n_c, {}).get("stats", {})
        rm_c = rep.metrics.get(n_c)
        stiff = (f"the barrier is stiff: with the paper's NNFT gains at dt = {_num(dt_c)} s the stage guard rejected "
                 f"{_num(st.get('n_rejected'))} stages"
                 + (f" and the run stopped ({rm_c.status})" if rm_c is not None and not rm_c.completed else "")
                 + " (step-size study below)")
    else:
        stiff = "the barrier is stiff (no step-size study in this report)"
    nc = nn_p.controller
    rows = [
        ("the paper's printed gains (kept)",
         f"MBFT: K1 = {_vec(mb.K1)}, K2 = {_vec(mb.K2)}, K3 = {_vec(mb.K3)}, K4 = {_vec(mb.K4)}; NNFT: K1 = "
         f"{_vec(nc.K1)}, K2 = {_vec(nc.K2)}, K3 = {_vec(nc.K3)}, K4 = {_vec(nc.K4)}, Γ = {_vec(nc.gamma)}",
         "as printed in the paper's section 4, not tuned"),
        ("NN leakage σ in the update law (eq. 30)", f"σ_W = {_vec(nc.sigma_w)}",
         "the paper's σ has three meanings (funnel, leakage, sliding); its printed σ = 0.5 is read as the "
         "leakage too"),
        ("external disturbance", "none (every run of the paper's examples)",
         "the abstract names disturbances, eq. (1) has none; the plant's model error is the uncertainty"),
        ("initial velocities dq0", _vec(base.dq0) + " rad/s (every run)",
         f"not given; rest is the natural reading, so e1_dot(0) = dq0 - q_d_dot(0) = "
         f"{_vec(np.asarray(base.dq0) - dqd0[0])} rad/s"),
        ("initial NN weights W(0)", f"all {len(z0)} entries = {_num(float(np.max(np.abs(z0))) if len(z0) else 0)}",
         "not given; zero is the usual choice"),
        ("model uncertainty", "plant vs nominal in the set-up table",
         f"not given; plant against nominal: {unc} (spec section 8)"),
        ("regularisation c of x/sqrt(x·x + c)", f"c_eta = {_num(mb.c_eta)}, c_e2 = {_num(mb.c_e2)}",
         "the paper leaves c open; c > 0 is required (c = 0 diverges)"),
        ("funnel order n in ξ(t)", _e(mb.funnel.to_dict()["order"]),
         f"ξ is C^(2n-1) at Ts: n = 1 makes the torque jump there; n = {order} makes ξ C^{2 * order - 1}"),
        ("RBF network", f"inputs {_e(net['inputs'])}, {net['n_nodes']} nodes, width b = {_e(net['width'])}, "
                        f"centre levels {_e(net['centres'])}", "\"b 2\" read as b²; centres on the diagonal"),
        ("MBFT dead-zone term -Δu", "exact dead-zone inverse of the plant's dead zone",
         "the paper's v = u - Δu(v) is an algebraic loop; its exact solution"),
        ("PD gains", f"kp = {_vec(pd.kp)}, kd = {_vec(pd.kd)}",
         f"ωn = {_ratio(wn, 1.0)} rad/s, ζ = {_ratio(zeta, 1.0)}, scaled by diag D(0) of the nominal model "
         f"({_vec(d0)} kg·m²)"),
        ("SMC gains", f"λ = {_vec(smc['lam'])}, ks = {_vec(smc['ks'])}, k_sw = {_vec(smc['k_sw'])}, "
                      f"switching = {_e(smc['switching'])}, boundary = {_num(smc['boundary'])}",
         f"λ = {_ratio(smc['lam'], 1.0)} rad/s (PD's ωn: {_ratio(wn, 1.0)} rad/s); k_sw = {_ratio(smc['k_sw'], dz)}"
         f" x the dead zone ({_vec(dz)} N·m)"),
        ("PNN gains", f"kd = {_vec(pnn['kd'])}, λ = {_vec(pnn['lam'])}, γ = {_num(pnn['gamma_h'])}, "
                      f"Γ = {_num(pnn['Gamma'])}", "style of the paper's ref. [46]"),
        ("stronger NNFT setting", f"K3 = {_vec(nn_s.K3)}, K4 = {_vec(nn_s.K4)} (paper: "
                                  f"{_vec(nn_p.controller.K3)}, {_vec(nn_p.controller.K4)})",
         f"the printed K3 {'<' if np.all(np.asarray(nn_p.controller.K3) < dz) else 'vs'} the dead zone "
         f"({_vec(dz)} N·m) cannot track; K3 x{_ratio(nn_s.K3, nn_p.controller.K3)}, "
         f"K4 x{_ratio(nn_s.K4, nn_p.controller.K4)} does (spec section 6)"),
        ("integrator and step", f"{_e(base.solver.method)}, dt = {_num(base.solver.dt)} s, stage guard "
                                f"down to {_num(base.solver.dt_min)} s", stiff),
        ("actuator limit (report parameter)", f"{rep.params.actuator_limit:g} N·m on every coordinate",
         "the paper says PD/PNN torques exceed 'the limit' without a number; not enforced in the simulation"),
    ]
    body = _table(["choice", "value used", "why"], [[_e(a), b, _e(c)] for a, b, c in rows])
    return (f'<section id="choices"><h2>Choices the paper left open</h2>{body}</section>')


def _metrics_table(rms: Sequence[tuple[str, RunMetrics]]) -> str:
    cols = [m for m in JOINT_METRICS]
    has_w = any(not np.isnan(rm.values("weight_norm_max")).all() for _, rm in rms)
    if has_w:
        cols += list(WEIGHT_METRICS)
    header = ["run", "joint", *[f"{c} [{UNITS[c]}]" if UNITS[c] else c for c in cols]]
    rows = []
    for label, rm in rms:
        for j, (name, jm) in enumerate(rm.joints.items()):
            first = f"{_e(label)}<br>{_status(rm)}" if j == 0 else ""
            rows.append([first, _e(name), *[_num(getattr(jm, c)) for c in cols]])
    return f'<div class="scroll">{_table(header, rows, "metrics")}</div>'



def _figure_html(f: dict[str, Any], caption: str) -> str:
    data = base64.b64encode(Path(f["png"]).read_bytes()).decode("ascii")
    return (f'<figure id="{_e(f["stem"])}"><img class="fig" alt="{_e(caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{_e(caption)} '
            f'<span class="file">({_e(f["stem"])}.png / .svg)</span></figcaption></figure>')


def _examples_section(rep: Reproduction) -> str:
    figs = {(f["number"], f["setting"]): f for f in rep.figures}
    parts = []
    for ex in EXAMPLES:
        tables = []
        uses_nnft = ex.uses_nnft
        for setting in ex.settings:
            lab = labels(setting, rep.scenarios)
            rl = roles(setting)
            rms = [(f"{lab[r]} [{rl[r]}]", rep.metrics[rl[r]]) for r in ex.roles]
            tables.append(f"<h4>{_e(SETTING_TITLES[setting]) if uses_nnft else 'Metrics'}</h4>{_metrics_table(rms)}")
        fig_html = []
        for n in ex.figures:
            spec = FIGURE_SPECS[n]
            cap = f"Figure {n} (paper: “{spec.caption}”)"
            if spec.uses_nnft:
                cells = "".join(f'<div class="col"><h5>{_e(SETTING_TITLES[s])}</h5>'
                                f"{_figure_html(figs[(n, s)], cap + ' – ' + SETTING_TITLES[s])}</div>"
                                for s in SETTINGS if (n, s) in figs)
                fig_html.append(f'<div class="pair">{cells}</div>')
            elif (n, SETTINGS[0]) in figs:
                fig_html.append(f'<div class="single">{_figure_html(figs[(n, SETTINGS[0])], cap)}</div>')
        parts.append(f'<section id="{_e(ex.id)}"><h2>{_e(ex.title)}</h2><p>{_e(ex.text)}</p>'
                     f"<h3>Metrics</h3>{''.join(tables)}<h3>Figures</h3>{''.join(fig_html)}</section>")
    return "".join(parts)


def render_report(data: ReportData) -> str:
    """The whole report as one HTML string."""
    rep = data.reproduction
    man = data.manifest
    banner = ""
    if rep.quick:
        banner = (f'<p class="banner">QUICK MODE: shortened runs (t_final = {QUICK_T_FINAL:g} s, funnel Ts = '
                  f"{QUICK_TS:g} s) for testing the pipeline. These numbers and verdicts are NOT the reproduction; "
                  "run <code>spacerobot reproduce</code> without <code>--quick</code>.</p>")
    timings = ", ".join(f"{k}: {v:.1f} s" for k, v in man.get("timings_s", {}).items())
    n_stopped = sum(1 for rm in rep.metrics.values() if not rm.completed)
    head = (f"<h1>Reproduction report: {_e(PAPER)}</h1>{banner}"
            f"<p>Generated {_e(man.get('generated'))} by spacerobot (commit {_e(man.get('spacerobot_commit'))}), "
            f"Python {_e(man.get('python'))}, {_e(man.get('machine'))}, {man.get('workers')} worker process(es). "
            f"{len(rep.metrics)} runs ({n_stopped} stopped early), {len(rep.figures)} figures. "
            f"Wall time {rep.wall_time:.1f} s ({_e(timings)}).</p>"
            '<nav><a href="#claims">claims</a>'
            + ('<a href="#robustness">robustness</a>' if getattr(rep, "robustness", None) else "")
            + '<a href="#runs">runs</a><a href="#setup">set-up</a>'
            '<a href="#choices">open choices</a>'
            + "".join(f'<a href="#{_e(ex.id)}">{_e(ex.title.split(" (")[0])}</a>' for ex in EXAMPLES)
            + ('<a href="#motion">robot motion</a>' if data.motion else "")
            + '<a href="#steps">step size</a><a href="#definitions">definitions</a></nav>')
    defs = (f'<section id="definitions"><h2>Metric definitions</h2><pre>{_e(plain_doc(metrics_mod.__doc__))}</pre>'
            "<p>Files next to this report: <code>metrics.csv</code>, <code>metrics.json</code>, "
            "<code>claims.json</code>, <code>robustness.json</code> (the section \u201cHow robust are the "
            "conclusions?\u201d: its numbers with their units, its sentences and its runs' inputs), "
            "<code>tuned.json</code>, <code>figures/*.png|svg</code>, <code>runs/*.npz</code> (every recorded "
            "array; <code>SimulationResult.load</code>), <code>scenarios/*.toml</code> (the exact inputs), "
            "<code>manifest.json</code>.</p></section>")
    foot = '<footer><p id="figure-check" data-loaded="0" data-total="0">figures loaded: (script not run)</p></footer>'
    rob_fig = ""
    if data.robustness_figure:
        rob_fig = _figure_html(data.robustness_figure, "Initial-error sweep: settling time (max over coordinates) "
                                                        "and peak |τ| against k")
    body = (head + _claims_section(rep) + data.tuned_html
            + robustness_section(getattr(rep, "robustness", {}) or {}, rob_fig)
            + _runs_section(rep) + _setup_section(rep, data) + _choices_section(rep)
            + _examples_section(rep) + motion_section(tuple(data.motion)) + _step_section(rep) + defs + foot)
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" '
            f'content="width=device-width, initial-scale=1"><title>spacerobot reproduction report</title>'
            f"<style>{CSS}</style></head><body>{body}{CHECK_SCRIPT}</body></html>\n")
