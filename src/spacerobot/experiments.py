"""The reproduction pipeline: run the paper's catalogue (:mod:`spacerobot.paper`) and write its report.

:func:`reproduce` runs every scenario of the catalogue in a process pool (one worker per core), computes the
metrics, draws the figures (also in the pool), evaluates the claims and writes the self-contained
``report.html``. Everything is written into a temporary sibling of the output folder, which replaces the output
folder only at the very end (an existing folder is replaced whole, or left untouched on failure or interruption;
see :mod:`spacerobot._files`).

The catalogue's names (``EXAMPLES``, ``FIGURES``, ``roles``, ...) and the folder helpers are re-exported here for
code written against earlier versions; new code imports them from :mod:`spacerobot.paper` and
:mod:`spacerobot._files`.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

from ._compile_ahead import compile_ahead
from ._files import OUTPUT_MARKERS, check_replaceable, commit_folder, tmp_sibling
from ._manifest import package_version
from ._workers import exit_with_parent
from .control.funnel import Funnel
from .errors import warm_up_run
from .metrics import RunMetrics, compute_metrics, write_metrics
from .paper import (
    EXAMPLES,
    FIGURE_SPECS,
    FIGURES,
    QUICK_T_FINAL,
    QUICK_TS,
    SETTING_SHORT,
    SETTING_TITLES,
    SETTINGS,
    SHARED_ROLES,
    SMALL_ERROR_FRACTION,
    STEP_STUDY_DTS,
    STEP_STUDY_SCENARIO,
    Example,
    FigureSpec,
    Reproduction,
    RobustRun,
    check_funnel,
    figure_jobs,
    labels,
    load_runs,
    load_step_study,
    quick_overrides,
    reference_funnel,
    report_parameters,
    robustness_runs,
    roles,
    run_names,
    step_study_name,
)
from .report.claims import evaluate
from .scenarios import Scenario, loads
from .sim.simulate import compile_units

__all__ = [
    "EXAMPLES",
    "FIGURES",
    "OUTPUT_MARKERS",
    "QUICK_TS",
    "QUICK_T_FINAL",
    "SETTINGS",
    "SETTING_SHORT",
    "SETTING_TITLES",
    "SHARED_ROLES",
    "SMALL_ERROR_FRACTION",
    "STEP_STUDY_DTS",
    "STEP_STUDY_SCENARIO",
    "Example",
    "FigureSpec",
    "Reproduction",
    "check_funnel",
    "check_replaceable",
    "commit_folder",
    "figure_jobs",
    "figure_task",
    "labels",
    "load_runs",
    "load_step_study",
    "quick_overrides",
    "reference_funnel",
    "report_parameters",
    "reproduce",
    "robust_task",
    "roles",
    "run_names",
    "run_task",
    "step_study_name",
    "tmp_sibling",
]


# -- worker tasks (top level: they run in the process pool) ------------------------------------------------------
def _funnel_from(d: Mapping[str, Any]) -> Funnel:
    return Funnel.from_dict(dict(d))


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


def robust_task(name: str, kind: str, toml_text: str, funnel: Mapping[str, Any], initial_window: float,
                period: float) -> dict[str, Any]:
    """Simulate one run of the robustness section (:func:`spacerobot.paper.robustness_runs`); nothing is saved.

    "ablation": a recorded run; returns its metrics, the largest network output ``max_t |W_i^T S(Z)|`` per joint
    [N m] and the largest |W| on the record grid. "sweep", "tv": metric mode (the metrics computed in the loop, on
    the scenario's record grid; for "tv" that grid is the integration step).
    """
    from .control.rbf import features_along
    from .sim.streaming import MetricsRequest

    t0 = time.perf_counter()
    sc = loads(toml_text, source=f"{name}.toml")
    f = _funnel_from(funnel)
    out: dict[str, Any] = {"name": name, "kind": kind}
    if kind == "ablation":
        res = sc.simulate()
        rm = compute_metrics(res, run=name, funnel=f, t_final=sc.solver.t_final, initial_window=initial_window,
                             period=period)
        ctrl = sc.controller
        m = res.q.shape[1]
        S = features_along(ctrl.network, res.q, res.dq, res.qd, res.dqd, res.ddqd)
        W = ctrl.weights(res.z, m)
        out["nn_output_max"] = np.abs(np.einsum("kjm,kj->km", W, S)).max(axis=0).tolist()
        out["weight_abs_max"] = float(np.abs(W).max())
        out["status"], out["stats"] = res.status, res.stats
    else:
        rm = sc.simulate(metrics=MetricsRequest(funnel=f, initial_window=initial_window, period=period, run=name))
        out["status"], out["stats"] = rm.status, dict(rm.stats)
    out["metrics"] = rm.to_dict()
    out["wall"] = time.perf_counter() - t0
    return out


def robust_figure_task(sweep: Mapping[str, Any], fig_dir: str) -> dict[str, Any]:
    """Draw the initial-error sweep's figure (report/robustness.py) and write PNG + SVG."""
    from .plotting import save_figure
    from .report.robustness import FIGURE_STEM, draw_sweep_figure

    t0 = time.perf_counter()
    paths = save_figure(draw_sweep_figure(sweep), fig_dir, FIGURE_STEM)
    return {"stem": FIGURE_STEM, "png": str(paths["png"]), "svg": str(paths["svg"]), "wall": time.perf_counter() - t0}


def figure_task(number: int, setting: str, stem: str, result_paths: Mapping[str, str],
                metrics: Mapping[str, Mapping[str, Any]], funnel: Mapping[str, Any], actuator_limit: float,
                labels_: Mapping[str, str], fig_dir: str) -> dict[str, Any]:
    """Draw one paper figure from saved results (or, for bar figures, metrics) and write PNG + SVG."""
    from .plotting import save_figure
    from .report.figures import FigureOptions, draw_figure
    from .result import SimulationResult

    t0 = time.perf_counter()
    spec = FIGURE_SPECS[number]
    opts = FigureOptions(funnel=_funnel_from(funnel), actuator_limit=actuator_limit, setting=setting,
                         labels=dict(labels_))
    if spec.uses_metrics:
        inputs: dict[str, Any] = {r: RunMetrics.from_dict(metrics[r]) for r in spec.roles}
    else:
        inputs = {r: SimulationResult.load(result_paths[r]) for r in spec.roles}
    paths = save_figure(draw_figure(spec, inputs, opts), fig_dir, stem)
    return {"stem": stem, "number": number, "setting": setting, "png": str(paths["png"]),
            "svg": str(paths["svg"]), "wall": time.perf_counter() - t0}


# -- the pipeline -----------------------------------------------------------------------------------------------
ProgressCallback = Callable[[str, str, int, int], None]  # (phase, item, done, total)


def _pool(jobs: int) -> ProcessPoolExecutor:
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    # the workers end with this process, also after a kill -9 of it (_workers.py)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method), initializer=exit_with_parent,
                               initargs=(os.getpid(),))


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (a compiled simulation cannot be interrupted from inside).

    ``ProcessPoolExecutor`` has no public way to do this before Python 3.14 (``terminate_workers``), so this
    reads its private process table, and does nothing if that is absent.
    """
    stop = getattr(pool, "terminate_workers", None)
    if callable(stop):  # pragma: no cover - Python >= 3.14
        stop()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError):  # already gone
            proc.terminate()


def _warm_up(scenarios: Sequence[Scenario], quick: bool, robust: Sequence[RobustRun] = ()) -> None:
    """Compile (or load from Numba's cache) every compiled function the runs need, in this process (what is
    missing from the cache shared with one helper process: :mod:`spacerobot._compile_ahead`).

    Doing this before the pool starts means each function is compiled once, not once per worker: the forked
    workers inherit the compiled code. One short run per controller type (and per integrator and mode of the
    robustness runs) then loads what the helper compiled and checks that each combination runs.
    """
    # everything the runs below compile, shared with a helper process first (a cold cache on two cores)
    compile_ahead([u for sc in scenarios for u in compile_units(
        sc.controller, sc.reference, method=sc.solver.method, sampled=sc.solver.sample_period is not None)]
        + [u for r in robust for u in compile_units(
            r.scenario.controller, r.scenario.reference, method=r.scenario.solver.method,
            metric=r.kind != "ablation", sampled=r.scenario.solver.sample_period is not None)])
    seen = set()
    for sc in scenarios:
        if sc.controller_type in seen:
            continue
        seen.add(sc.controller_type)
        with warm_up_run():
            sc.simulate(t_final=4 * sc.solver.dt, record_dt=sc.solver.dt)
    from .sim.streaming import MetricsRequest

    for r in robust:  # the robustness runs' integrators and metric mode: one short run per combination
        sc = r.scenario
        key = (sc.controller_type, sc.solver.method, r.kind != "ablation")
        if key in seen:
            continue
        seen.add(key)
        kw: dict[str, Any] = {"t_final": 4 * sc.solver.dt, "record_dt": sc.solver.dt}
        if key[2]:
            kw["metrics"] = MetricsRequest(funnel=check_funnel(sc, quick))
        with warm_up_run():
            sc.simulate(**kw)
    f = reference_funnel(quick)
    f.xi(np.linspace(0.0, 1.0, 3), 3)
    from ._yuv import rgba_to_yuv420p  # the motion clips' colour conversion, drawn in two workers at once

    rgba_to_yuv420p(np.zeros((2, 2, 4), dtype=np.uint8))


def _git_commit(here: Path | None = None) -> str:
    """The commit of the spacerobot checkout this runs from ("+local changes" if it has some), or "unknown" for
    an installed package: only a git work tree whose top holds this package as src/spacerobot counts (an install
    inside the user's own repository, e.g. its .venv, is not spacerobot's checkout)."""
    try:
        here = Path(__file__).resolve().parent if here is None else here.resolve()
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=here, capture_output=True, text=True,
                             timeout=5, check=False)
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() / "src" / "spacerobot" != here:
            return "unknown"
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5, check=False)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5, check=False)
        if out.returncode == 0:
            return out.stdout.strip() + ("+local changes" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def reproduce(out: str | os.PathLike[str], *, quick: bool = False, jobs: int | None = None,
              actuator_limit: float | None = None, progress: ProgressCallback | None = None) -> Reproduction:
    """Run the paper's Examples 1-4 (both NNFT settings), write metrics, figures, claims and report.html.

    Args:
        out: output folder (replaced whole at the end; untouched if anything fails or the run is interrupted;
            a temporary sibling left by a killed run into the same folder is removed first).
        quick: shortened runs (t_final = 3 s, Ts = 1.5 s) for tests; the report says so.
        jobs: worker processes (default: the number of cores, at most 2 x the run count).
        actuator_limit: the report's actuator limit [N m] (default 100).
        progress: called as ``progress(phase, item, done, total)`` with phase in
            {"simulate", "figures", "report"}.
    """
    from .report.html import ReportData, render_report, steady_tracking_torque
    from .report.tuned import tuned_section

    t_start = time.perf_counter()
    out = Path(out).resolve()
    cb = progress or (lambda *a: None)
    check_replaceable(out)  # fail before any work, not after it
    params = report_parameters(quick, actuator_limit)
    scenarios = load_runs(quick)
    study = load_step_study(scenarios[STEP_STUDY_SCENARIO])
    names = list(scenarios) + list(study)
    all_runs = {**scenarios, **study}
    robust = robustness_runs(scenarios)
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
        _warm_up(list(scenarios.values()), quick, list(robust.values()))
        timings["compile_or_cache_load"] = time.perf_counter() - t0
        runs: dict[str, dict[str, Any]] = {}
        metrics: dict[str, RunMetrics] = {}
        figures: list[dict[str, Any]] = []
        # One queue for everything the workers do: the runs first, then each figure and each motion clip as soon
        # as the runs it draws are saved, so the drawing fills the workers the last runs leave idle.
        from .report.motion import motion_media  # MBFT and NNFT moving: a stroboscope and a short clip

        motion_runs = {"MBFT": SHARED_ROLES["mbft"], f"NNFT ({SETTINGS[0]} gains)": roles(SETTINGS[0])["nnft"]}
        jobs_ = figure_jobs()
        waiting: list[tuple[str, Any, set[str]]] = [
            ("figure", (spec, setting), {roles(setting)[r] for r in spec.roles}) for spec, setting in jobs_]
        waiting += [("motion", (label, name), {name}) for label, name in motion_runs.items()]
        motion_done: dict[str, Any] = {}
        robust_done: dict[str, dict[str, Any]] = {}
        robust_figure: dict[str, Any] = {}
        funnel_dict = reference_funnel(quick).to_dict()
        cb("simulate", "", 0, len(names))
        cb("figures", "", 0, len(jobs_))
        t0 = time.perf_counter()
        pool = _pool(n_jobs)
        try:
            futs: dict[Future, tuple[str, Any]] = {}
            for name in names:
                sc = all_runs[name]
                fdict = check_funnel(sc, quick).to_dict()
                futs[pool.submit(run_task, name, sc.to_toml(), fdict, str(runs_dir), params.initial_window,
                                 params.period)] = ("run", name)
            # the robustness section's runs (report/robustness.py), longest (the record-every-step ones) first
            for r in sorted(robust.values(), key=lambda r: r.kind != "tv"):
                fdict = check_funnel(r.scenario, quick).to_dict()
                futs[pool.submit(robust_task, r.name, r.kind, r.scenario.to_toml(), fdict, params.initial_window,
                                 params.period)] = ("robust", r.name)
            n_sweep = sum(1 for r in robust.values() if r.kind == "sweep")

            def submit_ready() -> set[Future]:
                """Queue every waiting figure and clip whose runs are all saved; returns their futures."""
                new: set[Future] = set()
                for item in [w for w in waiting if w[2] <= runs.keys()]:
                    waiting.remove(item)
                    kind, what, _ = item
                    if kind == "motion":
                        f = pool.submit(motion_media, str(runs_dir), str(fig_dir / "motion"), *what, quick=quick)
                        futs[f] = ("motion", what[0])
                    else:
                        spec, setting = what
                        rl = roles(setting)
                        paths = {r: str(runs_dir / f"{rl[r]}.npz") for r in spec.roles}
                        mets = {r: metrics[rl[r]].to_dict() for r in spec.roles}
                        f = pool.submit(figure_task, spec.number, setting, spec.stem(setting), paths, mets,
                                        funnel_dict, params.actuator_limit, labels(setting, scenarios), str(fig_dir))
                        futs[f] = ("figure", spec.stem(setting))
                    new.add(f)
                return new

            pending = set(futs)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    kind, _ = futs[f]
                    if kind == "run":
                        r = f.result()
                        runs[r["name"]] = r
                        metrics[r["name"]] = RunMetrics.from_dict(r["metrics"])
                        cb("simulate", r["name"], len(runs), len(names))
                        if len(runs) == len(names):
                            timings["simulate"] = time.perf_counter() - t0
                        pending |= submit_ready()
                    elif kind == "robust":
                        r = f.result()
                        robust_done[r["name"]] = r
                        sweep_done = [robust[n] for n in robust_done if robust[n].kind == "sweep"]
                        if n_sweep and len(sweep_done) == n_sweep:  # all in: draw the sweep's figure
                            from .report.robustness import sweep_controllers

                            g = pool.submit(robust_figure_task,
                                            {"controllers": sweep_controllers(sweep_done, robust_done)},
                                            str(fig_dir / "robustness"))
                            futs[g] = ("robust_figure", "")
                            pending.add(g)
                    elif kind == "robust_figure":
                        robust_figure.update(f.result())
                    elif kind == "figure":
                        figures.append(f.result())
                        cb("figures", figures[-1]["stem"], len(figures), len(jobs_))
                    else:
                        m_ = f.result()
                        motion_done[m_.label] = m_
            if waiting:  # a figure or clip whose runs are not among the runs: never a report without it
                raise RuntimeError("internal error: nothing runs what these draw: "
                                   + ", ".join(f"{kind} {sorted(need - runs.keys())}" for kind, _, need in waiting))
            # the figures and clips overlap the last runs: these spans are measured from the first run's start
            timings["runs_figures_and_motion"] = time.perf_counter() - t0
            timings["motion_media_cpu"] = sum(m_.seconds for m_ in motion_done.values())
        except BaseException:
            _stop_workers(pool)  # Ctrl-C or a failure: the output is discarded, so do not wait for running tasks
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        motion = [motion_done[label] for label in motion_runs]
        t0 = time.perf_counter()
        cb("report", "", 0, 1)
        claims = {s: evaluate({role: metrics[name] for role, name in roles(s).items()}, params, setting=s)
                  for s in SETTINGS}
        write_metrics([metrics[n] for n in names], tmp)
        t1 = time.perf_counter()  # the same-limit comparison of the shipped tuned scenarios (report/tuned.py)
        tuned_html, tuned_record = tuned_section({r: metrics[n] for r, n in roles(SETTINGS[0]).items()},
                                                 claims[SETTINGS[0]], params, quick)
        (tmp / "tuned.json").write_text(json.dumps(tuned_record, indent=1, default=str), encoding="utf-8")
        timings["tuned_comparison"] = time.perf_counter() - t1
        t1 = time.perf_counter()  # the robustness section's record (report/robustness.py)
        from .report.robustness import robustness_record

        robustness = robustness_record(robust, robust_done, metrics, scenarios, study, quick)
        robustness["runs"] = {n: {"kind": r.kind, "base": r.base, "changes": dict(r.changes),
                                  "status": robust_done[n]["status"], "stats": robust_done[n]["stats"],
                                  "wall_s": robust_done[n]["wall"]} for n, r in robust.items()}
        if robust_figure:
            robustness["figure"] = {k: str(Path(robust_figure[k]).relative_to(tmp)) for k in ("png", "svg")}
        (tmp / "robustness.json").write_text(json.dumps(robustness, indent=1, allow_nan=False), encoding="utf-8")
        timings["robustness_record"] = time.perf_counter() - t1
        (tmp / "claims.json").write_text(json.dumps(
            {"parameters": params.to_dict(), "claims": [c.to_dict() for s in SETTINGS for c in claims[s]]},
            indent=1, allow_nan=False), encoding="utf-8")
        figures.sort(key=lambda f: (f["number"], f["setting"]))
        rep = Reproduction(out=out, scenarios=scenarios, metrics=metrics, runs=runs, claims=claims,
                           figures=figures, params=params, quick=quick, timings=timings, step_study=study,
                           robustness=robustness)
        rep.wall_time = time.perf_counter() - t_start
        manifest = {
            "generated": time.strftime("%Y-%m-%d %H:%M:%S %z"),
            "spacerobot_version": package_version(),
            "spacerobot_commit": _git_commit(),
            "python": platform.python_version(),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "workers": n_jobs,
            "quick": quick,
            "timings_s": timings,
            "runs": {n: {k: v for k, v in r.items() if k != "metrics"} for n, r in runs.items()},
            "robustness_runs": robustness["runs"],
        }
        data = ReportData(reproduction=rep, manifest=manifest,
                          steady_torque=steady_tracking_torque(scenarios[SHARED_ROLES["mbft"]]),
                          fig_dir=fig_dir, motion=motion, tuned_html=tuned_html,
                          robustness_figure=dict(robust_figure))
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
