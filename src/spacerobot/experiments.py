"""The runs behind the paper's Examples 1-4, how they group into Figures 5-22, and the reproduction pipeline.

Each run is a shipped scenario (``spacerobot list``). A *role* names a run inside an example: ``mbft``,
``nnft`` (NNFT at the first initial condition), ``case1``..``case3`` (NNFT at the three initial conditions),
``pd``, ``smc`` and ``pnn``. The NNFT roles exist in two *settings*: ``paper`` (the paper's printed gains) and
``strong`` (``NNFT.strong()``: K3, K4 scaled x20), and the report shows both side by side; runs that do not
involve NNFT are shared.

:func:`reproduce` runs every scenario in a process pool (one worker per core), computes the metrics, draws the
figures (also in the pool), evaluates the claims and writes the self-contained ``report.html``. Everything is
written into a temporary sibling of the output folder, which replaces the output folder only at the very end
(an existing folder is replaced whole, or left untouched on failure).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._files import current_umask
from .errors import ConfigError
from .metrics import RunMetrics, compute_metrics, write_metrics
from .report.claims import ClaimResult, ReportParameters, evaluate
from .scenarios import Scenario, load_shipped, loads
from .scenarios.schema import control_class

SETTINGS = ("paper", "strong")
SETTING_TITLES = {"paper": "NNFT with the paper's printed gains",
                  "strong": "NNFT with the stronger gains (NNFT.strong(): K3, K4 x20)"}
SETTING_SHORT = {"paper": "NNFT paper gains", "strong": "NNFT strong gains"}
SHARED_ROLES = {"mbft": "mbft", "pd": "pd", "smc": "smc", "pnn": "pnn"}
#: quick mode (tests): shortened runs, with the funnel's Ts scaled so that every phase still happens
QUICK_T_FINAL = 3.0
QUICK_TS = 1.5
#: "a small error": RMSE after Ts at most this fraction of the funnel's narrowest bound
SMALL_ERROR_FRACTION = 0.25


def roles(setting: str) -> dict[str, str]:
    """role -> scenario name for one NNFT setting."""
    if setting not in SETTINGS:
        raise ConfigError(f"setting must be one of {SETTINGS}, got {setting!r}")
    out = dict(SHARED_ROLES)
    out["nnft"] = f"nnft_{setting}_case1"
    for k in (1, 2, 3):
        out[f"case{k}"] = f"nnft_{setting}_case{k}"
    return out


def run_names() -> list[str]:
    """Every scenario the reproduction runs (each once), in a stable order, longest first."""
    names: list[str] = []
    for s in SETTINGS:
        for r in ("case1", "case2", "case3"):
            names.append(roles(s)[r])
    names += ["mbft", "pnn", "smc", "pd"]
    return names


@dataclass(frozen=True)
class Example:
    """One of the paper's numerical examples."""

    id: str
    title: str
    roles: tuple[str, ...]
    figures: tuple[int, ...]
    text: str


EXAMPLES = (
    Example("example1", "Example 1 (section 4.1): MBFT and NNFT", ("mbft", "nnft"), (5, 6, 7, 8, 9, 10),
            "MBFT and NNFT from q0 = (1.5, 1, 1) rad; the paper claims fixed-time convergence for MBFT, smaller "
            "errors and faster convergence for NNFT, and bounded, converging NN weights."),
    Example("example2", "Example 2 (section 4.2): NNFT from three initial conditions", ("case1", "case2", "case3"),
            (11, 12), "NNFT from q0 = (1.5, 1, 1), (1.2, 0.8, 0.8) and (1, 0.5, 0.5) rad."),
    Example("example3", "Example 3 (section 4.3): NNFT against PD and SMC", ("nnft", "pd", "smc"),
            (13, 14, 15, 16, 17, 18, 19), "Tracking, errors, torques, error variance and RMSE of NNFT, PD and SMC."),
    Example("example4", "Example 4 (section 4.4): NNFT against PNN", ("nnft", "pnn"), (20, 21, 22),
            "NNFT against a passivity-based RBF controller in the style of the paper's reference [46]."),
)


@dataclass(frozen=True)
class FigureSpec:
    """One paper figure: its number, file slug, the paper's caption, the roles it draws and its input kind."""

    number: int
    slug: str
    caption: str
    roles: tuple[str, ...]
    uses_metrics: bool = False

    @property
    def uses_nnft(self) -> bool:
        return any(r in ("nnft", "case1", "case2", "case3") for r in self.roles)

    def stem(self, setting: str) -> str:
        base = f"fig{self.number:02d}_{self.slug}"
        return f"{base}_{setting}" if self.uses_nnft else base


FIGURES = (
    FigureSpec(5, "mbft_tracking", "MBFT control tracking performances.", ("mbft",)),
    FigureSpec(6, "mbft_errors", "MBFT control tracking errors.", ("mbft",)),
    FigureSpec(7, "nnft_tracking", "NNFT control tracking performances.", ("nnft",)),
    FigureSpec(8, "nnft_errors", "NNFT control tracking errors.", ("nnft",)),
    FigureSpec(9, "nnft_vs_mbft_errors", "NNFT control and MBFT control errors.", ("nnft", "mbft")),
    FigureSpec(10, "nnft_weights", "Neural network weights for the NNFT control.", ("nnft",)),
    FigureSpec(11, "nnft_initial_conditions_tracking", "NNFT control tracking performances with different initial "
               "values.", ("case1", "case2", "case3")),
    FigureSpec(12, "nnft_initial_conditions_errors", "NNFT control tracking errors with different initial values.",
               ("case1", "case2", "case3")),
    FigureSpec(13, "tracking_pd_smc_nnft", "Tracking performance comparison of the NNFT control with PD and SMC.",
               ("nnft", "pd", "smc")),
    FigureSpec(14, "errors_pd_smc_nnft", "Tracking error comparison of the NNFT control with PD and SMC.",
               ("nnft", "pd", "smc")),
    FigureSpec(15, "pd_input", "Control input for the PD.", ("pd",)),
    FigureSpec(16, "smc_input", "Control input for the SMC.", ("smc",)),
    FigureSpec(17, "nnft_input", "Control input for the NNFT control.", ("nnft",)),
    FigureSpec(18, "variance_pd_smc_nnft", "Variance comparison of NNFT, PD, and SMC.", ("nnft", "pd", "smc"),
               uses_metrics=True),
    FigureSpec(19, "rmse_pd_smc_nnft", "RMSE comparison of NNFT, PD, and SMC.", ("nnft", "pd", "smc"),
               uses_metrics=True),
    FigureSpec(20, "pnn_tracking", "PNN control tracking performances.", ("pnn",)),
    FigureSpec(21, "nnft_vs_pnn_errors", "NNFT control and PNN control errors.", ("nnft", "pnn")),
    FigureSpec(22, "pnn_input", "Control input for the PNN control.", ("pnn",)),
)


def figure_jobs() -> list[tuple[FigureSpec, str]]:
    """(figure, setting) pairs to draw: every figure once, and the NNFT figures once more for 'strong'."""
    jobs = [(f, "paper") for f in FIGURES]
    jobs += [(f, "strong") for f in FIGURES if f.uses_nnft]
    return jobs


def labels(setting: str, scenarios: Mapping[str, Scenario]) -> dict[str, str]:
    """Legend label per role."""
    short = {"paper": "paper gains", "strong": "strong gains"}[setting]
    out = {"mbft": "MBFT", "pd": "PD", "pnn": "PNN", "nnft": f"NNFT ({short})"}
    smc = scenarios.get("smc")
    out["smc"] = f"SMC ({smc.raw['controller']['switching']})" if smc is not None else "SMC"
    for k in (1, 2, 3):
        sc = scenarios.get(roles(setting)[f"case{k}"])
        q0 = "?" if sc is None else ", ".join(f"{x:g}" for x in sc.q0)
        out[f"case{k}"] = f"Case {k}: q0 = ({q0}) rad"
    return out


# -- scenarios ----------------------------------------------------------------------------------------------------
def quick_overrides(sc: Scenario) -> dict[str, Any]:
    """The overrides of quick mode for one scenario (shorter run, funnel Ts scaled)."""
    ch: dict[str, Any] = {"solver.t_final": QUICK_T_FINAL}
    if sc.has("controller.funnel.Ts"):
        ch["controller.funnel.Ts"] = QUICK_TS
    return ch


#: step-size check: the chaotic barrier phase of NNFT with the paper's gains, re-run at coarser steps
STEP_STUDY_SCENARIO = "nnft_paper_case1"
STEP_STUDY_DTS = (1e-3, 5e-4, 2e-4)


def step_study_name(dt: float) -> str:
    return f"{STEP_STUDY_SCENARIO}_dt{dt:.0e}".replace("-", "m")


def load_step_study(base: Scenario) -> dict[str, Scenario]:
    """The step-size check runs: ``base`` at each of STEP_STUDY_DTS (stage-guard floor dt/1024)."""
    out = {}
    for dt in STEP_STUDY_DTS:
        sc = base.override({"solver.dt": dt, "solver.dt_min": dt / 1024, "name": step_study_name(dt).lower()})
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


def reference_funnel(quick: bool = False) -> Any:
    """The funnel every run is checked against when its controller has none: the paper's."""
    Funnel = control_class("Funnel")
    return Funnel(Ts=QUICK_TS) if quick else Funnel.paper()


def check_funnel(sc: Scenario, quick: bool = False) -> Any:
    """The scenario's own funnel, or the paper's for controllers without one."""
    return sc.funnel if sc.funnel is not None else reference_funnel(quick)


def report_parameters(quick: bool = False, actuator_limit: float | None = None) -> ReportParameters:
    """The report's thresholds (windows scaled down in quick mode)."""
    kw: dict[str, float] = {"initial_window": 0.5, "period": 1.0} if quick else {}
    f = reference_funnel(quick)
    lo, hi = f.bounds(np.linspace(0.0, 100.0, 100_001), 1)
    kw["small_error"] = SMALL_ERROR_FRACTION * float(min(lo.min(), hi.min()))
    if actuator_limit is not None:
        if not (actuator_limit > 0 and np.isfinite(actuator_limit)):
            raise ConfigError(f"actuator limit must be a finite number > 0 N m, got {actuator_limit!r}")
        kw["actuator_limit"] = float(actuator_limit)
    return ReportParameters(**kw)


# -- worker tasks (top level: they run in the process pool) ------------------------------------------------------
def _funnel_from(d: Mapping[str, Any]) -> Any:
    return control_class("Funnel")(**d)


def run_task(name: str, toml_text: str, funnel: Mapping[str, Any], runs_dir: str, initial_window: float,
             period: float) -> dict[str, Any]:
    """Simulate one scenario, save its result and return its metrics (as a dict) and timings."""
    t0 = time.perf_counter()
    sc = loads(toml_text, source=f"{name}.toml")
    res = sc.simulate()
    t_sim = time.perf_counter() - t0
    res.save(Path(runs_dir) / f"{name}.npz")
    rm = compute_metrics(res, run=name, funnel=_funnel_from(funnel), t_final=sc.solver.t_final,
                         initial_window=initial_window, period=period)
    return {"name": name, "metrics": rm.to_dict(), "status": res.status, "message": res.message,
            "stats": res.stats, "wall_simulate": t_sim, "wall_total": time.perf_counter() - t0}


def figure_task(number: int, setting: str, stem: str, result_paths: Mapping[str, str],
                metrics: Mapping[str, Mapping[str, Any]], funnel: Mapping[str, Any], actuator_limit: float,
                labels_: Mapping[str, str], fig_dir: str) -> dict[str, Any]:
    """Draw one paper figure from saved results and write PNG + SVG."""
    from .report.figures import FIGURE_FUNCTIONS, FigureOptions, save_figure
    from .result import SimulationResult

    t0 = time.perf_counter()
    spec = next(f for f in FIGURES if f.number == number)
    opts = FigureOptions(funnel=_funnel_from(funnel), actuator_limit=actuator_limit,
                         setting=SETTING_SHORT[setting] if spec.uses_nnft else "", labels=dict(labels_))
    func = FIGURE_FUNCTIONS[number]
    if spec.uses_metrics:
        args = [RunMetrics.from_dict(metrics[r]) for r in spec.roles]
    else:
        args = [SimulationResult.load(result_paths[r]) for r in spec.roles]
    fig = func(*args, opts=opts)
    paths = save_figure(fig, fig_dir, stem)
    return {"stem": stem, "number": number, "setting": setting, "png": str(paths["png"]),
            "svg": str(paths["svg"]), "wall": time.perf_counter() - t0}


# -- the pipeline -----------------------------------------------------------------------------------------------
ProgressCallback = Callable[[str, str, int, int], None]  # (phase, item, done, total)


@dataclass
class Reproduction:
    """What :func:`reproduce` made (paths are inside the final output folder)."""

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


def _pool(jobs: int) -> ProcessPoolExecutor:
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    return ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method))


def _warm_up(scenarios: Sequence[Scenario], quick: bool) -> None:
    """Compile (or load from Numba's cache) every compiled function the runs need, in this process, in turn.

    The driver is specialised per controller type. Doing this serially before the pool forks means each
    specialisation is compiled once, and never by two processes at once: Numba's cache index is not safe
    against two processes adding different specialisations of one function at the same moment. The forked
    workers inherit the compiled code.
    """
    seen = set()
    for sc in scenarios:
        if sc.controller_type in seen:
            continue
        seen.add(sc.controller_type)
        sc.simulate(t_final=4 * sc.solver.dt, record_dt=sc.solver.dt)
    f = reference_funnel(quick)
    f.xi(np.linspace(0.0, 1.0, 3), 3)


def _git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5, check=False)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5, check=False)
        if out.returncode == 0:
            return out.stdout.strip() + ("+local changes" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def tmp_sibling(out: Path) -> Path:
    """A new empty folder next to ``out`` (same file system, so the final rename is atomic), mode 0777 & ~umask."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    tmp.chmod(0o777 & ~current_umask())
    return tmp


OUTPUT_MARKERS = ("manifest.json", "run.json")  #: files that identify a folder this package wrote


def check_replaceable(out: Path) -> None:
    """Refuse to replace anything but a missing or empty folder, or one that spacerobot wrote.

    Replacing ``--out .`` or a home directory whole would destroy unrelated files, so a non-empty folder must
    hold one of :data:`OUTPUT_MARKERS`.
    """
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError(f"{out} exists and is not a folder")
    if any(out.iterdir()) and not any((out / m).is_file() for m in OUTPUT_MARKERS):
        raise ConfigError(f"refusing to replace {out}: it is not empty and not a spacerobot output folder (it has "
                          f"no {' or '.join(OUTPUT_MARKERS)}); choose another --out or remove it yourself")


def commit_folder(tmp: Path, out: Path) -> None:
    """Move the finished ``tmp`` folder to ``out``, replacing an existing ``out`` whole (see
    :func:`check_replaceable`)."""
    check_replaceable(out)
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        old.rmdir()
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def reproduce(out: str | os.PathLike[str], *, quick: bool = False, jobs: int | None = None,
              actuator_limit: float | None = None, progress: ProgressCallback | None = None) -> Reproduction:
    """Run the paper's Examples 1-4 (both NNFT settings), write metrics, figures, claims and report.html.

    Args:
        out: output folder (replaced whole at the end; untouched if anything fails).
        quick: shortened runs (t_final = 3 s, Ts = 1.5 s) for tests; the report says so.
        jobs: worker processes (default: the number of cores, at most 2 x the run count).
        actuator_limit: the report's actuator limit [N m] (default 100).
        progress: called as ``progress(phase, item, done, total)`` with phase in
            {"simulate", "figures", "report"}.
    """
    from .report.html import ReportData, render_report, steady_tracking_torque

    t_start = time.perf_counter()
    out = Path(out).resolve()
    cb = progress or (lambda *a: None)
    check_replaceable(out)  # fail before any work, not after it
    params = report_parameters(quick, actuator_limit)
    scenarios = load_runs(quick)
    study = load_step_study(scenarios[STEP_STUDY_SCENARIO])
    names = list(scenarios) + list(study)
    all_runs = {**scenarios, **study}
    n_jobs = max(1, min(jobs or (os.cpu_count() or 1), len(names)))
    tmp = tmp_sibling(out)
    timings: dict[str, float] = {}
    try:
        runs_dir = tmp / "runs"
        fig_dir = tmp / "figures"
        sc_dir = tmp / "scenarios"
        for d in (runs_dir, fig_dir, sc_dir):
            d.mkdir()
        for name, sc in all_runs.items():
            (sc_dir / f"{name}.toml").write_text(sc.to_toml(), encoding="utf-8")
        t0 = time.perf_counter()
        _warm_up(list(scenarios.values()), quick)
        timings["compile_or_cache_load"] = time.perf_counter() - t0
        runs: dict[str, dict[str, Any]] = {}
        metrics: dict[str, RunMetrics] = {}
        figures: list[dict[str, Any]] = []
        cb("simulate", "", 0, len(names))
        t0 = time.perf_counter()
        pool = _pool(n_jobs)
        try:
            futs: dict[Future, str] = {}
            for name in names:
                sc = all_runs[name]
                fdict = check_funnel(sc, quick).to_dict()
                futs[pool.submit(run_task, name, sc.to_toml(), fdict, str(runs_dir), params.initial_window,
                                 params.period)] = name
            pending = set(futs)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    r = f.result()
                    runs[r["name"]] = r
                    metrics[r["name"]] = RunMetrics.from_dict(r["metrics"])
                    cb("simulate", r["name"], len(runs), len(names))
            timings["simulate"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            jobs_ = figure_jobs()
            cb("figures", "", 0, len(jobs_))
            ffuts = []
            for spec, setting in jobs_:
                rl = roles(setting)
                paths = {r: str(runs_dir / f"{rl[r]}.npz") for r in spec.roles}
                mets = {r: metrics[rl[r]].to_dict() for r in spec.roles}
                ffuts.append(pool.submit(figure_task, spec.number, setting, spec.stem(setting), paths, mets,
                                         reference_funnel(quick).to_dict(), params.actuator_limit,
                                         labels(setting, scenarios), str(fig_dir)))
            pending = set(ffuts)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    figures.append(f.result())
                    cb("figures", figures[-1]["stem"], len(figures), len(jobs_))
            timings["figures"] = time.perf_counter() - t0
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        t0 = time.perf_counter()
        cb("report", "", 0, 1)
        claims = {s: evaluate({role: metrics[name] for role, name in roles(s).items()}, params, setting=s)
                  for s in SETTINGS}
        write_metrics([metrics[n] for n in names], tmp)
        (tmp / "claims.json").write_text(json.dumps(
            {"parameters": params.to_dict(), "claims": [c.to_dict() for s in SETTINGS for c in claims[s]]},
            indent=1, allow_nan=False), encoding="utf-8")
        figures.sort(key=lambda f: (f["number"], f["setting"]))
        rep = Reproduction(out=out, scenarios=scenarios, metrics=metrics, runs=runs, claims=claims,
                           figures=figures, params=params, quick=quick, timings=timings, step_study=study)
        rep.wall_time = time.perf_counter() - t_start
        manifest = {
            "generated": time.strftime("%Y-%m-%d %H:%M:%S %z"),
            "spacerobot_commit": _git_commit(),
            "python": platform.python_version(),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "workers": n_jobs,
            "quick": quick,
            "timings_s": timings,
            "runs": {n: {k: v for k, v in r.items() if k != "metrics"} for n, r in runs.items()},
        }
        data = ReportData(reproduction=rep, manifest=manifest,
                          steady_torque=steady_tracking_torque(scenarios["mbft"]),
                          fig_dir=fig_dir)
        html_text = render_report(data)
        (tmp / "report.html").write_text(html_text, encoding="utf-8")
        timings["report"] = time.perf_counter() - t0
        rep.wall_time = time.perf_counter() - t_start
        manifest["wall_time_s"] = rep.wall_time
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1, default=str), encoding="utf-8")
        cb("report", "report.html", 1, 1)
        for f in figures:
            for k in ("png", "svg"):
                f[k] = str(out / Path(f[k]).relative_to(tmp))
        commit_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rep
