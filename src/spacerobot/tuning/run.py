"""Running (or resuming) a tuning search: :func:`tune`.

1. validate the spec and open the folder (a folder holding another spec is refused);
2. run the optimiser (:mod:`.optimisers`); each generation's candidates x plants are **one**
   :meth:`~spacerobot.campaigns.VariantPool.evaluate` call on the process pool or the Dask cluster, scored
   (:mod:`.objective`) and written as the batch's two shards before the values go back to the optimiser;
3. after an interruption, the same call replays the stored batches through the optimiser (the stored values
   are told instead of evaluating again; the asked points are checked against the stored ones bit for bit),
   then goes on: the history is the one an uninterrupted run with the same seed makes;
4. picks the best **feasible** candidate (never an infeasible one) and writes the outputs (:mod:`.outputs`)
   and ``report.html`` (:mod:`.report`).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._manifest import job_lock
from .._validate import check_call_keywords
from ..campaigns.engines import scheduler_address
from ..campaigns.variants import VariantPool
from ..errors import ConfigError
from . import store
from .objective import score
from .optimisers import have_cma, run_cma, run_de
from .spec import TuneSpec, resolve

__all__ = ["TuneResult", "best_row", "tune"]

Progress = Callable[[int, int, dict[str, Any]], None]  #: (evaluations done, budget, info)


@dataclass(frozen=True, eq=False)
class TuneResult:
    """What :func:`tune` did.

    Attributes:
        out: the folder; spec: the spec; evals: one row per evaluated candidate (store.py's columns).
        best: the best feasible candidate's row, or (``feasible`` false) the least-violating one.
        feasible: whether any evaluated candidate met every constraint on every plant.
        n_feasible: how many did.
        method: the optimiser actually used; note: why it differs from the spec's (cma missing), or "".
        scenario: the written scenario TOML (``tuned.toml``, or ``least_violating.toml`` if none is feasible).
        report: ``report.html`` (None if not written).
        batches_run, batches_replayed: this session's; wall_s, cpu_s: this session's wall and CPU time of this
            process [s] (the workers' CPU time is not included).
        n_stored: the candidates stored in the folder; more than ``len(evals)`` when the folder was searched
            further before with a larger budget (those later batches stay on disk for a larger budget again, but
            are not part of this budget's search: ``evals`` and every output are the first ``budget``'s).

    ``evals`` is exactly the history of an uninterrupted search with this spec and budget (the last generation
    completed), whatever the folder held before.
    """

    out: Path
    spec: TuneSpec
    evals: pd.DataFrame
    best: pd.Series
    feasible: bool
    n_feasible: int
    method: str
    note: str
    scenario: Path | None
    report: Path | None
    batches_run: int
    batches_replayed: int
    wall_s: float
    cpu_s: float
    n_stored: int = 0

    @property
    def best_gains(self) -> dict[str, float]:
        return {g.name: float(self.best[g.name]) for g in self.spec.gains}


def best_row(evals: pd.DataFrame) -> tuple[pd.Series, bool]:
    """The best feasible candidate (lowest cost, the first of equals), or the least-violating one (False)."""
    ok = evals["feasible"].to_numpy(dtype=bool) & np.isfinite(evals["cost"].to_numpy(dtype=float))
    if ok.any():
        sub = evals[ok]
        return sub.loc[sub["cost"].astype(float).idxmin()], True
    return evals.loc[evals["violation"].astype(float).idxmin()], False


def effective_method(spec: TuneSpec) -> tuple[str, str]:
    if spec.method == "cma" and not have_cma():
        return "de", ("the cma package is not installed (pip install 'spacerobot[tune]'), so scipy's differential "
                      "evolution ran instead of CMA-ES")
    return spec.method, ""


class _Evaluator:
    """The optimiser's batch function: replays stored batches, evaluates and stores new ones."""

    def __init__(self, spec: TuneSpec, out: Path, pool: VariantPool, progress: Progress | None) -> None:
        self.spec, self.out, self.pool, self.progress = spec, out, pool, progress
        self.n_stored = store.finished_batches(out)
        self.batch = 0
        self.evals = 0
        self.replayed = 0
        self.run = 0

    def __call__(self, X: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        sp = self.spec
        ucols = [f"u.{g.name}" for g in sp.gains]
        if self.batch < self.n_stored:
            ev = store.read_batch_evals(self.out, self.batch)
            stored = ev[ucols].to_numpy(dtype=float)
            if stored.shape != X.shape or not np.array_equal(stored, X):
                raise RuntimeError(f"{self.out}: batch {self.batch} on disk holds other candidates than the optimiser "
                                   "asks for now (a changed optimiser or library version?); start a new folder")
            f = ev["f"].to_numpy(dtype=float)
            self.replayed += 1
        else:
            first = self.evals
            raws = [r for k in range(X.shape[0]) for r in sp.candidate_raws(X[k], f"e{first + k}")]
            table = self.pool.evaluate(raws)
            n_p = len(sp.plants)
            sc = score(sp, table, X.shape[0])
            ev = pd.DataFrame({"eval": np.arange(first, first + X.shape[0], dtype=np.int64),
                               "batch": self.batch, "restart": int(info["restart"]),
                               "generation": int(info["generation"]), "regime": str(info["regime"])})
            for j, g in enumerate(sp.gains):
                ev[f"u.{g.name}"] = X[:, j]
            for j, g in enumerate(sp.gains):
                ev[g.name] = [g.value(x) for x in X[:, j]]
            ev = pd.concat([ev, sc], axis=1)
            runs = table.drop(columns=["variant"])
            runs.insert(0, "plant", [p.name for _ in range(X.shape[0]) for p in sp.plants])
            runs.insert(0, "eval", np.repeat(ev["eval"].to_numpy(), n_p))
            store.write_batch(self.out, self.batch, runs, ev)
            f = ev["f"].to_numpy(dtype=float)
            self.run += 1
        self.batch += 1
        self.evals += X.shape[0]
        if self.progress is not None:
            ok = ev["feasible"].to_numpy(dtype=bool) & np.isfinite(ev["cost"].to_numpy(dtype=float))
            self.progress(self.evals, sp.budget, {"replayed": self.batch <= self.n_stored,
                                                  "best": float(ev.loc[ok, "cost"].min()) if ok.any() else math.nan,
                                                  "n_feasible": int(ok.sum())})
        return f


def _record_stop(out_dir: Path, exc: BaseException, where: str, started: str, sp: TuneSpec, ev: Any, t0: float,
                 executor: str, method: str) -> None:
    """Record a session that an error or a Ctrl-C stopped (never hiding that error)."""
    what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"failed ({type(exc).__name__})"
    with contextlib.suppress(Exception):
        store.add_session(out_dir, {"started": started, "budget": sp.budget, "batches_run": ev.run,
                                    "batches_replayed": ev.replayed, "wall_s": round(time.perf_counter() - t0, 3),
                                    "executor": executor, "method": method, "outcome": what + where})


@check_call_keywords
def tune(spec: TuneSpec | str | os.PathLike[str], out: str | os.PathLike[str], *, budget: int | None = None,
         workers: int | None = None, scheduler: str | None = None, executor: Executor | None = None,
         progress: Progress | None = None, report: bool = True, connect_timeout: float = 10.0) -> TuneResult:
    """Run (or resume) a gain-tuning search into the folder ``out``.

    Args:
        spec: a :class:`~spacerobot.tuning.spec.TuneSpec`, a tuning TOML file or a shipped spec name.
        out: the folder (created; reopened to resume: another spec there is refused).
        budget: replaces the spec's budget (candidate evaluations; a larger one continues a finished search, a
            smaller one than the folder holds replays the first batches and reports that shorter search).
        workers, scheduler, executor, connect_timeout: where the runs go (as for campaigns): the built-in process
            pool (default: the usable cores), a Dask scheduler address, or an executor the caller owns.
        progress: called as ``progress(evaluations_done, budget, info)`` after every batch.
        report: write ``report.html`` (it simulates the tuned and the reference settings once more).

    A script calling this with the built-in pool needs the ``if __name__ == "__main__":`` guard (spawn).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    sp = resolve(spec, budget=budget)
    method, note = effective_method(sp)
    out_dir = Path(out)
    with job_lock(out_dir, "tuning run"), VariantPool(executor=executor, workers=workers, scheduler=scheduler,
                                                      connect_timeout=connect_timeout) as pool:
        if executor is None and scheduler_address(scheduler) is not None:
            pool.start()  # an unreachable scheduler is one line before the folder is written, as for a campaign
        resumed = store.open_folder(out_dir, sp)
        m = store.read_manifest(out_dir)
        if resumed and m.get("method", method) != method:
            raise ConfigError(f"--out {out_dir}: was searched with {m.get('method')}, but {method} would run now "
                              f"({note or 'a different optimiser'}); resume it where that optimiser is available")
        if not resumed:
            m["method"] = method
            store.write_json(out_dir / store.MANIFEST, m)
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        x0 = np.array([g.initial for g in sp.gains], dtype=float)
        ev = _Evaluator(sp, out_dir, pool, progress)
        try:
            if method == "cma":
                run_cma(x0, ev, sp.budget, seed=sp.seed, sigma0=sp.sigma0, popsize=sp.popsize,
                        restarts=sp.restarts, tolx=sp.tolx, tolfun=sp.tolfun)
            else:
                run_de(x0, ev, sp.budget, seed=sp.seed, popsize=sp.popsize)
        except BaseException as exc:  # the session is recorded, then the error goes on (Ctrl-C, a failed batch)
            _record_stop(out_dir, exc, "", started, sp, ev, t0, pool.description, method)
            raise
        description = pool.description
        # the search this budget makes: the batches the optimiser asked for (a folder searched further with a
        # larger budget keeps its later batches on disk, for a later larger budget, but they are not this search's)
        stored = store.read_evals(out_dir)
        evals = stored[stored["batch"] < ev.batch].reset_index(drop=True)
        best, feasible = best_row(evals)
        n_feasible = int((evals["feasible"].to_numpy(dtype=bool) & np.isfinite(evals["cost"].to_numpy(float))).sum())
        from .outputs import write_outputs

        report_path = None
        try:  # the session is "completed" once its outputs and report are written too, never before
            scenario_path = write_outputs(out_dir, sp, evals, best, feasible)
            if report:
                from .report import write_report

                report_path = write_report(out_dir, sp, evals, best, feasible, pool, method=method, note=note)
            else:  # an earlier report would describe another search (a larger budget, say): never leave it
                (out_dir / "report.html").unlink(missing_ok=True)
        except BaseException as exc:
            _record_stop(out_dir, exc, " while writing the outputs", started, sp, ev, t0, description, method)
            raise
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    store.add_session(out_dir, {"started": started, "budget": sp.budget, "batches_run": ev.run,
                                "batches_replayed": ev.replayed, "evaluations": len(evals),
                                "evaluations_stored": len(stored), "wall_s": round(wall, 3),
                                "cpu_s_driver": round(cpu, 3), "executor": description, "method": method,
                                "outcome": "completed"})
    return TuneResult(out=out_dir, spec=sp, evals=evals, best=best, feasible=feasible, n_feasible=n_feasible,
                      method=method, note=note, scenario=scenario_path, report=report_path, batches_run=ev.run,
                      batches_replayed=ev.replayed, wall_s=wall, cpu_s=cpu, n_stored=len(stored))
