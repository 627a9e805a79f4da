"""The paper's catalogue: every paper-specific fact the reproduction needs, in one place, and nothing that runs.

Ai, Jiang, Zhu, Fu, Aerospace 2025, 12, 593 (:data:`PAPER`). This module says *what* the reproduction is: the runs
of Examples 1-4, how they group into Figures 5-22, how each figure is drawn, the legend labels, the step-size
study, the quick mode and the report's thresholds. It does not run anything: :mod:`spacerobot.experiments` runs
it, :mod:`spacerobot.report` draws and writes it.

Roles. A *role* names a run inside an example: ``mbft``, ``nnft`` (NNFT at the first initial condition),
``case1``..``case3`` (NNFT at the three initial conditions), ``pd``, ``smc`` and ``pnn``. The NNFT roles exist in
two *settings*: ``paper`` (the paper's printed gains) and ``strong`` (``NNFT.strong()``: K3, K4 scaled x20); the
report shows both side by side. Runs that do not involve NNFT are shared by both settings.

Layers (each imports only those before it)::

    metrics, scenarios, result, plotting  ->  report.claims  ->  paper  ->  report.figures, report.html
        ->  experiments  ->  cli
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .control.funnel import Funnel
from .errors import ConfigError
from .metrics import RunMetrics
from .report.claims import ClaimResult, ReportParameters
from .scenarios import Scenario, load_shipped

PAPER = ("Ai, Jiang, Zhu, Fu: Adaptive Neural Network-Based Fixed-Time Trajectory Tracking Control of Space "
         "Robot with Uncertainties and Input Nonlinearities, Aerospace 2025, 12, 593")

# -- settings and roles ---------------------------------------------------------------------------------------------
SETTINGS = ("paper", "strong")
SETTING_TITLES = {"paper": "NNFT with the paper's printed gains",
                  "strong": "NNFT with the stronger gains (NNFT.strong(): K3, K4 x20)"}
SETTING_SHORT = {"paper": "NNFT paper gains", "strong": "NNFT strong gains"}
SETTING_LABEL = {"paper": "paper gains", "strong": "strong gains"}  #: appended to the NNFT legend label
SHARED_ROLES = {"mbft": "mbft", "pd": "pd", "smc": "smc", "pnn": "pnn"}  #: role -> scenario, in both settings
NNFT_ROLES = ("nnft", "case1", "case2", "case3")  #: roles whose run depends on the setting
CASES = ("case1", "case2", "case3")  #: Example 2's three initial conditions
ROLE_COLORS = {"mbft": "tab:blue", "nnft": "tab:orange", "pd": "tab:pink", "smc": "tab:red", "pnn": "tab:purple",
               "case1": "tab:orange", "case2": "tab:cyan", "case3": "tab:brown"}
ROLE_NAMES = {"mbft": "MBFT", "nnft": "NNFT", "pd": "PD", "smc": "SMC", "pnn": "PNN"}  #: default legend labels

#: quick mode (tests): shortened runs, with the funnel's Ts scaled so that every phase still happens
QUICK_T_FINAL = 3.0  #: [s]
QUICK_TS = 1.5  #: [s]
QUICK_WINDOWS = {"initial_window": 0.5, "period": 1.0}  #: report windows in quick mode [s]
#: "a small error": RMSE after Ts at most this fraction of the funnel's narrowest bound
SMALL_ERROR_FRACTION = 0.25


def roles(setting: str) -> dict[str, str]:
    """role -> scenario name for one NNFT setting."""
    if setting not in SETTINGS:
        raise ConfigError(f"setting must be one of {SETTINGS}, got {setting!r}")
    out = dict(SHARED_ROLES)
    out["nnft"] = f"nnft_{setting}_case1"
    for k, case in enumerate(CASES, start=1):
        out[case] = f"nnft_{setting}_case{k}"
    return out


def run_names() -> list[str]:
    """Every scenario the reproduction runs (each once), in a stable order, longest first."""
    names: list[str] = []
    for s in SETTINGS:
        for r in CASES:
            names.append(roles(s)[r])
    names += ["mbft", "pnn", "smc", "pd"]
    return names


def uses_nnft(role_list: tuple[str, ...]) -> bool:
    """True if any of the roles is an NNFT run (so it exists once per setting)."""
    return any(r in NNFT_ROLES for r in role_list)


# -- examples and figures -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Example:
    """One of the paper's numerical examples."""

    id: str
    title: str
    roles: tuple[str, ...]
    figures: tuple[int, ...]
    text: str

    @property
    def uses_nnft(self) -> bool:
        return uses_nnft(self.roles)

    @property
    def settings(self) -> tuple[str, ...]:
        """The settings this example is shown in (both if it involves NNFT)."""
        return SETTINGS if self.uses_nnft else (SETTINGS[0],)


EXAMPLES = (
    Example("example1", "Example 1 (section 4.1): MBFT and NNFT", ("mbft", "nnft"), (5, 6, 7, 8, 9, 10),
            "MBFT and NNFT from q0 = (1.5, 1, 1) rad; the paper claims fixed-time convergence for MBFT, smaller "
            "errors and faster convergence for NNFT, and bounded, converging NN weights."),
    Example("example2", "Example 2 (section 4.2): NNFT from three initial conditions", CASES,
            (11, 12), "NNFT from q0 = (1.5, 1, 1), (1.2, 0.8, 0.8) and (1, 0.5, 0.5) rad."),
    Example("example3", "Example 3 (section 4.3): NNFT against PD and SMC", ("nnft", "pd", "smc"),
            (13, 14, 15, 16, 17, 18, 19), "Tracking, errors, torques, error variance and RMSE of NNFT, PD and SMC."),
    Example("example4", "Example 4 (section 4.4): NNFT against PNN", ("nnft", "pnn"), (20, 21, 22),
            "NNFT against a passivity-based RBF controller in the style of the paper's reference [46]."),
)

View = Literal["tracking", "errors", "commands", "weights", "bars"]
VIEWS: tuple[str, ...] = ("tracking", "errors", "commands", "weights", "bars")


@dataclass(frozen=True)
class FigureSpec:
    """One paper figure and how to draw it.

    Attributes:
        number: the paper's figure number (5-22).
        slug: file name part (``figNN_<slug>[_<setting>].png``).
        caption: the paper's caption.
        roles: the runs it draws, in drawing order (the last is drawn on top).
        view: the generic view that draws it (:mod:`spacerobot.plotting`), or "bars" of a metric.
        title: the figure's title after "Fig. N: " (the NNFT setting is appended for NNFT figures).
        metric, ylabel: for "bars": the per-joint metric and its axis label (with its unit).
    """

    number: int
    slug: str
    caption: str
    roles: tuple[str, ...]
    view: View
    title: str
    metric: str | None = None
    ylabel: str | None = None

    def __post_init__(self) -> None:
        if self.view not in VIEWS:
            raise ConfigError(f"figure {self.number}: view must be one of {VIEWS}, got {self.view!r}")
        if (self.view == "bars") != (self.metric is not None):
            raise ConfigError(f"figure {self.number}: a metric is given exactly for bar figures")
        if self.view in ("commands", "weights") and len(self.roles) != 1:
            raise ConfigError(f"figure {self.number}: a {self.view} figure draws one run, got {self.roles}")

    @property
    def uses_metrics(self) -> bool:
        """True if the figure is drawn from the runs' metrics (bars), not from their results."""
        return self.view == "bars"

    @property
    def uses_nnft(self) -> bool:
        return uses_nnft(self.roles)

    def stem(self, setting: str) -> str:
        base = f"fig{self.number:02d}_{self.slug}"
        return f"{base}_{setting}" if self.uses_nnft else base

    def full_title(self, setting: str) -> str:
        """The figure's title, e.g. "Fig. 8: NNFT tracking errors (NNFT paper gains)"."""
        base = f"Fig. {self.number}: {self.title}"
        return f"{base} ({SETTING_SHORT[setting]})" if self.uses_nnft else base


FIGURES = (
    FigureSpec(5, "mbft_tracking", "MBFT control tracking performances.", ("mbft",), "tracking", "MBFT tracking"),
    FigureSpec(6, "mbft_errors", "MBFT control tracking errors.", ("mbft",), "errors", "MBFT tracking errors"),
    FigureSpec(7, "nnft_tracking", "NNFT control tracking performances.", ("nnft",), "tracking", "NNFT tracking"),
    FigureSpec(8, "nnft_errors", "NNFT control tracking errors.", ("nnft",), "errors", "NNFT tracking errors"),
    FigureSpec(9, "nnft_vs_mbft_errors", "NNFT control and MBFT control errors.", ("mbft", "nnft"), "errors",
               "NNFT and MBFT errors"),
    FigureSpec(10, "nnft_weights", "Neural network weights for the NNFT control.", ("nnft",), "weights",
               "NNFT network weights"),
    FigureSpec(11, "nnft_initial_conditions_tracking", "NNFT control tracking performances with different initial "
               "values.", CASES, "tracking", "NNFT tracking, three initial conditions"),
    FigureSpec(12, "nnft_initial_conditions_errors", "NNFT control tracking errors with different initial values.",
               CASES, "errors", "NNFT errors, three initial conditions"),
    FigureSpec(13, "tracking_pd_smc_nnft", "Tracking performance comparison of the NNFT control with PD and SMC.",
               ("pd", "smc", "nnft"), "tracking", "tracking, NNFT against PD and SMC"),
    FigureSpec(14, "errors_pd_smc_nnft", "Tracking error comparison of the NNFT control with PD and SMC.",
               ("pd", "smc", "nnft"), "errors", "errors, NNFT against PD and SMC"),
    FigureSpec(15, "pd_input", "Control input for the PD.", ("pd",), "commands", "PD control input"),
    FigureSpec(16, "smc_input", "Control input for the SMC.", ("smc",), "commands", "SMC control input"),
    FigureSpec(17, "nnft_input", "Control input for the NNFT control.", ("nnft",), "commands", "NNFT control input"),
    FigureSpec(18, "variance_pd_smc_nnft", "Variance comparison of NNFT, PD, and SMC.", ("nnft", "pd", "smc"),
               "bars", "error variance", metric="variance", ylabel="error variance over the run [rad²]"),
    FigureSpec(19, "rmse_pd_smc_nnft", "RMSE comparison of NNFT, PD, and SMC.", ("nnft", "pd", "smc"),
               "bars", "error RMSE", metric="rmse", ylabel="RMSE of the error over the run [rad]"),
    FigureSpec(20, "pnn_tracking", "PNN control tracking performances.", ("pnn",), "tracking", "PNN tracking"),
    FigureSpec(21, "nnft_vs_pnn_errors", "NNFT control and PNN control errors.", ("pnn", "nnft"), "errors",
               "NNFT and PNN errors"),
    FigureSpec(22, "pnn_input", "Control input for the PNN control.", ("pnn",), "commands", "PNN control input"),
)
FIGURE_SPECS = {f.number: f for f in FIGURES}  #: number -> spec


def figure_jobs() -> list[tuple[FigureSpec, str]]:
    """(figure, setting) pairs to draw: every figure once, and the NNFT figures once more for 'strong'."""
    jobs = [(f, SETTINGS[0]) for f in FIGURES]
    jobs += [(f, s) for s in SETTINGS[1:] for f in FIGURES if f.uses_nnft]
    return jobs


def labels(setting: str, scenarios: Mapping[str, Scenario]) -> dict[str, str]:
    """Legend label per role (the SMC label names its switching function; the cases name their q0)."""
    out = dict(ROLE_NAMES)
    out["nnft"] = f"NNFT ({SETTING_LABEL[setting]})"
    smc = scenarios.get(SHARED_ROLES["smc"])
    out["smc"] = f"SMC ({smc.raw['controller']['switching']})" if smc is not None else "SMC"
    rl = roles(setting)
    for k, case in enumerate(CASES, start=1):
        sc = scenarios.get(rl[case])
        q0 = "?" if sc is None else ", ".join(f"{x:g}" for x in sc.q0)
        out[case] = f"Case {k}: q0 = ({q0}) rad"
    return out


# -- scenarios ------------------------------------------------------------------------------------------------------
def quick_overrides(sc: Scenario) -> dict[str, Any]:
    """The overrides of quick mode for one scenario (shorter run, funnel Ts scaled)."""
    ch: dict[str, Any] = {"solver.t_final": QUICK_T_FINAL}
    if sc.has("controller.funnel.Ts"):
        ch["controller.funnel.Ts"] = QUICK_TS
    return ch


#: step-size check: the chaotic barrier phase of NNFT with the paper's gains, re-run at coarser steps
STEP_STUDY_SCENARIO = "nnft_paper_case1"
STEP_STUDY_DTS = (1e-3, 5e-4, 2e-4)  #: [s]
STEP_STUDY_FLOOR = 1024  #: the stage guard may halve a step down to dt / STEP_STUDY_FLOOR


def step_study_name(dt: float) -> str:
    return f"{STEP_STUDY_SCENARIO}_dt{dt:.0e}".replace("-", "m")


def load_step_study(base: Scenario) -> dict[str, Scenario]:
    """The step-size check runs: ``base`` at each of STEP_STUDY_DTS (stage-guard floor dt/STEP_STUDY_FLOOR)."""
    out = {}
    for dt in STEP_STUDY_DTS:
        sc = base.override({"solver.dt": dt, "solver.dt_min": dt / STEP_STUDY_FLOOR,
                            "name": step_study_name(dt).lower()})
        out[sc.name] = sc
    return out


def load_runs(quick: bool = False) -> dict[str, Scenario]:
    """Load (and in quick mode shorten) every scenario of :func:`run_names`."""
    out = {}
    for name in run_names():
        sc = load_shipped(name)
        if quick:
            sc = sc.override(quick_overrides(sc))
        out[name] = sc
    return out


def reference_funnel(quick: bool = False) -> Funnel:
    """The funnel every run is checked against when its controller has none: the paper's."""
    return Funnel(Ts=QUICK_TS) if quick else Funnel.paper()


def check_funnel(sc: Scenario, quick: bool = False) -> Funnel:
    """The scenario's own funnel, or the paper's for controllers without one."""
    return sc.funnel if sc.funnel is not None else reference_funnel(quick)


def report_parameters(quick: bool = False, actuator_limit: float | None = None) -> ReportParameters:
    """The report's thresholds (windows scaled down in quick mode)."""
    kw: dict[str, float] = dict(QUICK_WINDOWS) if quick else {}
    f = reference_funnel(quick)
    lo, hi = f.bounds(np.linspace(0.0, 100.0, 100_001), 1)
    kw["small_error"] = SMALL_ERROR_FRACTION * float(min(lo.min(), hi.min()))
    if actuator_limit is not None:
        if not (actuator_limit > 0 and np.isfinite(actuator_limit)):
            raise ConfigError(f"actuator limit must be a finite number > 0 N m, got {actuator_limit!r}")
        kw["actuator_limit"] = float(actuator_limit)
    return ReportParameters(**kw)


# -- how robust are the conclusions (report/robustness.py) ------------------------------------------------------
#: the integrator of the new runs whose numbers do not depend on the step (smooth phases, or statistics of the
#: chaotic one): dopri5 at a tight tolerance, far cheaper than RK4 at 1e-4 s
ROBUST_DOPRI5 = {"solver.method": "dopri5", "solver.rtol": 1e-8, "solver.atol": 1e-10}
#: ablation: NNFT's update gain Gamma in the frozen-network runs (Gamma > 0 is required; from W(0) = 0 the weights
#: then stay of order 1e-9, so the network's output is nil)
FROZEN_GAMMA = 1e-9
ABLATION_SCENARIOS = tuple(roles(s)["nnft"] for s in SETTINGS)  #: one NNFT run per setting, network on and frozen
#: "unchanged" in the ablation of a run that tracks: every compared metric changes by at most this (relative)
ABLATION_TOLERANCE = 0.05
#: initial-error sweep: q0 = k q0(paper) for these k, MBFT and NNFT (strong gains), short runs
SWEEP_SCENARIOS = (SHARED_ROLES["mbft"], roles(SETTINGS[1])["nnft"])
SWEEP_K = (0.25, 0.5, 1.0, 1.5, 2.0, 2.5)
SWEEP_T_FINAL = 6.0  #: [s]: the transient is over by then (the settling times are below 2.5 s)
#: chattering at the integration step: these runs again, recorded every integration step (record_dt = dt); each
#: costs as much as a main run, so NNFT only with the paper's gains (whose claim-9 check fails on the record grid)
TV_SCENARIOS = (SHARED_ROLES["smc"], roles(SETTINGS[0])["nnft"])


@dataclass(frozen=True)
class RobustRun:
    """One new run of the robustness section: ``base`` (a catalogue scenario) with ``changes`` (override paths)."""

    name: str
    kind: Literal["ablation", "sweep", "tv"]
    base: str
    changes: Mapping[str, Any]
    scenario: Scenario
    k: float | None = None  #: sweep: the initial-error factor
    frozen: bool | None = None  #: ablation: the network frozen


def _variant(sc: Scenario, changes: Mapping[str, Any], name: str) -> Scenario:
    from .scenarios import from_dict, set_path

    raw: Mapping[str, Any] = sc.raw
    for key, value in {**changes, "name": name}.items():
        raw = set_path(raw, key, value, create=True)
    return from_dict(raw, source=sc.source)


def robustness_runs(scenarios: Mapping[str, Scenario]) -> dict[str, RobustRun]:
    """The new runs of the robustness section, from the (quick-mode shortened, if so) catalogue scenarios.

    ablation: each of :data:`ABLATION_SCENARIOS` with dopri5, network on (Gamma as in the file) and frozen
    (Gamma = :data:`FROZEN_GAMMA`); sweep: :data:`SWEEP_SCENARIOS` from ``k q0`` for k in :data:`SWEEP_K`, dopri5,
    :data:`SWEEP_T_FINAL` s (or the scenario's length if shorter, as in quick mode); tv: :data:`TV_SCENARIOS`
    with their own integrator and step, recorded every step (metrics computed in the loop, no trajectory kept).
    """
    out: dict[str, RobustRun] = {}

    def add(name: str, kind: Any, base: str, changes: dict[str, Any], **kw: Any) -> None:
        out[name] = RobustRun(name, kind, base, changes, _variant(scenarios[base], changes, name), **kw)

    for base in ABLATION_SCENARIOS:
        add(f"{base}_dopri5", "ablation", base, dict(ROBUST_DOPRI5), frozen=False)
        m = scenarios[base].robot.n_dof
        add(f"{base}_frozen_dopri5", "ablation", base, {"controller.gamma": [FROZEN_GAMMA] * m, **ROBUST_DOPRI5},
            frozen=True)
    for base in SWEEP_SCENARIOS:
        sc = scenarios[base]
        t_final = min(SWEEP_T_FINAL, sc.solver.t_final)
        for k in SWEEP_K:
            q0 = [float(k * x) for x in sc.q0]
            add(f"{base}_q0x{k:g}".replace(".", "p"), "sweep", base,
                {"initial_state.q0": q0, "solver.t_final": t_final, **ROBUST_DOPRI5}, k=float(k))
    for base in TV_SCENARIOS:
        add(f"{base}_record_every_step", "tv", base, {"solver.record_dt": scenarios[base].solver.dt})
    return out


# -- what a reproduction made ---------------------------------------------------------------------------------------
@dataclass
class Reproduction:
    """What :func:`spacerobot.experiments.reproduce` made (paths are inside the final output folder).

    Attributes:
        out: the output folder.
        scenarios: name -> scenario of the paper's runs (:func:`run_names`); step_study: those of the step study.
        metrics: name -> metrics of every run (both).
        runs: name -> what the worker returned (status, message, integrator stats, wall times [s]).
        claims: setting -> the claims' verdicts.
        figures: one dict per drawn figure (stem, number, setting, png, svg, wall [s]).
        params: the report's thresholds; quick: quick mode.
        wall_time: [s]; timings: phase -> [s].
        robustness: what report/robustness.py computed from the new runs (written as ``robustness.json``).
    """

    out: Path
    scenarios: dict[str, Scenario]
    metrics: dict[str, RunMetrics]
    runs: dict[str, dict[str, Any]]
    claims: dict[str, list[ClaimResult]]
    figures: list[dict[str, Any]]
    params: ReportParameters
    quick: bool
    wall_time: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    step_study: dict[str, Scenario] = field(default_factory=dict)
    robustness: dict[str, Any] = field(default_factory=dict)  #: the robustness section's record (robustness.json)
