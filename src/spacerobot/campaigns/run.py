"""Running a campaign on any :class:`concurrent.futures.Executor`: the built-in process pool, or a Dask cluster.

:func:`run_campaign`:

1. validates the spec and opens the campaign folder (a folder holding a different spec is refused);
2. lists the chunks whose shard is missing (all of them the first time; the rest after an interruption);
3. compiles the closed loop once, in this process, by running one step of the base scenario, so that the
   workers load Numba's cache instead of all compiling at once (and never write it concurrently);
4. submits one task per missing chunk: the task gets only plain data (the base scenario as a dict, the
   columns, the chunk's run ids and draws), builds and runs each variant through :func:`.evaluate.evaluate`,
   and returns the chunk's rows; this process writes each shard as its task finishes;
5. reads the table back and writes ``report.html``.

Executors:

- default: a :class:`~concurrent.futures.ProcessPoolExecutor` with the **spawn** start method (forking a
  process that has run Numba's OpenMP layer kills the children), ``workers`` processes (default: the usable
  cores), each with ``NUMBA_NUM_THREADS`` set so that processes x Numba threads = cores;
- ``scheduler="tcp://host:8786"`` (or ``DASK_SCHEDULER_ADDRESS`` set): that Dask cluster, through
  ``distributed.Client(address).get_executor()`` (the ``dask`` extra); start its workers with
  ``NUMBA_NUM_THREADS`` set (docs/campaigns.md);
- ``executor=...``: any executor the caller owns (it is not shut down here).

Each run's draw depends on the seed and the run id only (:mod:`.sampling`) and each run is simulated on its own,
so the table is the same, row for row, whatever the executor, the number of workers or the interruptions.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._compile_ahead import compile_ahead
from .._manifest import job_lock
from .._user_code import running_code
from .._validate import check_call_keywords
from ..errors import ConfigError, WorkersLostError, warm_up_run
from ..scenarios import Scenario, from_dict
from ..sim.simulate import compile_units
from . import store
from .engines import (
    collecting_warnings,
    engine,
    environ,
    failure_hint,
    first_line,
    reissue,
    set_numba_threads,
    workers_lost,
)
from .evaluation import RUN_FIELDS, evaluate, metric_columns
from .requirement import parse_requirement
from .spec import CampaignSpec, Column, resolve, variant_raw

__all__ = ["RUN_FIELDS", "STATUS_ERROR", "STATUS_INVALID", "CampaignResult", "ChunkTask", "WorkerSetupError",
           "evaluate_raws", "require_controller_types", "run_campaign", "run_chunk", "table_columns"]

#: statuses a campaign adds to the simulator's: the draws made an invalid scenario; the run raised
STATUS_INVALID = "invalid"
STATUS_ERROR = "error"
_INT_FIELDS = ("run_id", "variant", "n_steps", "n_rejected")
_STR_FIELDS = ("status", "message")


class WorkerSetupError(ConfigError):
    """A worker cannot run what this process validated: it cannot import a controller type that imports here
    (typically a user's module that a Dask cluster's workers do not have). Raised by the worker task, before any
    row, so that the chunk fails instead of filling the table with ``invalid`` rows that blame the draws (and
    that resuming would keep)."""


def require_controller_types(types: Sequence[str]) -> None:
    """In a worker: import every controller type in ``types`` (validated in the parent), or raise
    :class:`WorkerSetupError` naming the host and the fix."""
    from ..control import controller_class

    for name in dict.fromkeys(types):
        try:
            controller_class(name)
        except ConfigError as exc:
            import socket

            raise WorkerSetupError(f"a worker on {socket.gethostname()} (pid {os.getpid()}) cannot use what this "
                                   f"process validated: {exc}; the workers must be able to import it (install "
                                   "the module where they run, or put its folder on their PYTHONPATH)") from None


def require_same_code(expected: Mapping[str, str]) -> None:
    """In a worker: raise :class:`WorkerSetupError` if this process runs other code than the parent that validated
    the task (``expected``: its :func:`~spacerobot._user_code.running_code`): a Dask worker started before the
    package or the user's module changed, or from another install, would silently give another law's rows."""
    from .._user_code import code_differences

    differs = code_differences(expected)
    if differs:
        import socket

        raise WorkerSetupError(f"a worker on {socket.gethostname()} (pid {os.getpid()}) runs other code than this "
                               f"process: {'; '.join(differs)}; restart the workers with this process's code (your "
                               "own module: the same file on their PYTHONPATH, or Client.upload_file)")


def table_columns(spec_columns: Sequence[str], n_dof: int) -> list[str]:
    """The table's columns in order: run id, the draws, the run-level fields, success, the metrics."""
    return ["run_id", *spec_columns, "status", "status_time", "success", "message", "n_steps", "n_rejected",
            *metric_columns(n_dof)]


@dataclass(frozen=True)
class ChunkTask:
    """Everything a worker needs for one chunk (plain, picklable data; no compiled objects)."""

    chunk: int
    run_ids: tuple[int, ...]
    draws: np.ndarray  #: (len(run_ids), len(columns))
    columns: tuple[Column, ...]
    base_raw: dict[str, Any]
    campaign: str
    requirement: str
    coordinates: tuple[str, ...]
    numba_threads: int | None = None
    trajectories: tuple[str, ...] = ()  #: variables to return per run (every ``stride``-th record, float32)
    widths: tuple[int, ...] = ()  #: each variable's columns (default: the coordinates; z: the state size)
    stride: int = 1
    n_records: int = 0  #: stored records per run (``ceil(records / stride)``)
    code: Mapping[str, str] = field(default_factory=dict)  #: the parent's running_code (checked by the worker)


def evaluate_raws(raws: Sequence[dict[str, Any]], sources: Sequence[str] | None = None, **kw: Any
                  ) -> list[dict[str, Any]]:
    """Build and evaluate raw scenario dicts; one row per scenario, in order, and never an exception for a run.

    A dict that is not a valid scenario gives status ``invalid`` (``message``: why); a run that raises gives
    ``error``; every other row is :func:`.evaluation.evaluate`'s (``kw`` goes to it).
    """
    rows: list[dict[str, Any]] = [{} for _ in raws]
    valid: list[tuple[int, Scenario]] = []
    for k, raw in enumerate(raws):
        try:
            valid.append((k, from_dict(raw, source=sources[k] if sources is not None else f"variant {k}")))
        except ConfigError as exc:
            rows[k] = {"status": STATUS_INVALID, "status_time": 0.0, "message": str(exc)}
    if valid:
        try:
            results = evaluate([sc for _, sc in valid], **kw)
        except Exception:  # isolate the run that raised; the others keep their metrics
            results = []
            for _, sc in valid:
                try:
                    results.extend(evaluate([sc], **kw))
                except Exception as exc:
                    results.append({"status": STATUS_ERROR, "status_time": 0.0,
                                    "message": f"{type(exc).__name__}: {exc}"})
        for (k, _), res in zip(valid, results, strict=True):
            rows[k] = res
    return rows


def run_chunk(task: ChunkTask) -> tuple[pd.DataFrame, dict[str, np.ndarray] | None]:
    """Run one chunk; returns its rows (see :func:`table_columns`) and, if the task asks for them, its
    trajectories ({variable: float32 (runs, records, coordinates)}, NaN after a run stopped).

    A run that fails is a row, never an error: its status says what happened (the simulator's status,
    ``invalid`` for draws that make an invalid scenario, ``error`` if the run raised) and ``message`` says why.
    """
    set_numba_threads(task.numba_threads)
    require_controller_types([str(task.base_raw["controller"]["type"])])  # the draws change numbers only
    require_same_code(task.code)
    names = [c.name for c in task.columns]
    raws = [variant_raw(task.base_raw, task.columns, row, task.campaign, int(rid))
            for rid, row in zip(task.run_ids, task.draws, strict=True)]
    results = evaluate_raws(raws, [f"run {rid}" for rid in task.run_ids], trajectories=task.trajectories,
                            stride=task.stride)
    traj = None
    if task.trajectories:
        widths = task.widths or (len(task.coordinates),) * len(task.trajectories)
        traj = {v: np.full((len(raws), task.n_records, w), np.nan, dtype=np.float32)
                for v, w in zip(task.trajectories, widths, strict=True)}
        for k, res in enumerate(results):
            for v, arr in (res.pop("trajectory", None) or {}).items():
                if arr.ndim == 2 and arr.shape[1] == traj[v].shape[2]:  # a run whose state has another size: NaN
                    traj[v][k, : arr.shape[0]] = arr[: task.n_records]
            res.pop("trajectory_t", None)
    rows = [{"run_id": int(rid), **{n: float(x) for n, x in zip(names, row, strict=True)}, **res}
            for rid, row, res in zip(task.run_ids, task.draws, results, strict=True)]
    table = pd.DataFrame(rows).reindex(columns=table_columns(names, len(task.coordinates)))
    req = parse_requirement(task.requirement, task.coordinates)
    table["success"] = req.success(table)  # a stopped run is never a success, whatever the expression says
    return typed(table, [c.name for c in task.columns if c.is_integer]), traj


def typed(table: pd.DataFrame, integers: Sequence[str] = ()) -> pd.DataFrame:
    """Fix every column's type, so that all shards share one schema (-1 for a count that does not exist);
    ``integers``: more int64 columns (a campaign's seed columns and grids over integer fields)."""
    out = {}
    for col in table.columns:
        s = table[col]
        if col in _INT_FIELDS or col in integers:
            out[col] = s.fillna(-1).astype("int64")
        elif col in _STR_FIELDS:
            out[col] = s.fillna("").astype(str).astype(object)
        elif col == "success":
            out[col] = s.astype(bool)
        else:
            out[col] = s.astype("float64")
    return pd.DataFrame(out, columns=table.columns)


# -- the campaign ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CampaignResult:
    """What :func:`run_campaign` did: the folder, its table (one row per run) and this session's counts."""

    out: Path
    spec: CampaignSpec
    table: pd.DataFrame
    report: Path | None
    chunks_run: int
    chunks_skipped: int
    wall_s: float
    compile_s: float
    executor: str

    @property
    def n_success(self) -> int:
        return int(self.table["success"].sum())

    @property
    def success_probability(self) -> float:
        """The fraction of runs that met the requirement."""
        return self.n_success / len(self.table) if len(self.table) else math.nan

    def success_interval(self, confidence: float = 0.95, method: str = "wilson") -> tuple[float, float]:
        """Confidence interval of the success probability ("wilson" or "exact" = Clopper-Pearson)."""
        from .report import binomial_interval

        return binomial_interval(self.n_success, len(self.table), confidence, method)


def compile_once(base: Scenario) -> float:
    """Run one step of the base scenario here, recorded and in metric mode (the workers use either), so that Numba
    compiles (or loads) the loop and both record stores (sim/driver.py ``helpers``) before any worker starts."""
    t0 = time.perf_counter()
    dt = base.solver.dt
    sampled = base.solver.sample_period is not None
    # both modes' units at once: what a cold cache misses is shared with a helper process (_compile_ahead)
    compile_ahead([u for metric in (False, True) for u in compile_units(
        base.controller, base.reference, method=base.solver.method, metric=metric, sampled=sampled)])
    with warm_up_run():
        base.simulate(t_final=dt, record_dt=dt)
        base.simulate(t_final=dt, record_dt=dt, metrics=True)
    return time.perf_counter() - t0


@check_call_keywords
def run_campaign(
    spec: CampaignSpec | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    runs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    report: bool = True,
    connect_timeout: float = 10.0,
) -> CampaignResult:
    """Run (or resume) a campaign into the folder ``out``.

    Args:
        spec: a :class:`CampaignSpec`, a campaign TOML file or a shipped campaign name.
        out: the campaign folder (created; reopened to resume: a different spec there is refused).
        executor: any :class:`concurrent.futures.Executor` to run the chunks on (not shut down here).
        workers: processes of the built-in pool (default: the usable cores); ignored with an executor or a
            scheduler.
        scheduler: a Dask scheduler address (``tcp://host:8786``); default ``DASK_SCHEDULER_ADDRESS`` (if set
            and not blank), else the built-in pool. A malformed or empty one is a ConfigError.
        runs: replaces the spec's number of runs.
        progress: called as ``progress(runs_done, runs_total)`` at the start and after every chunk.
        report: write ``report.html`` at the end.
        connect_timeout: seconds to wait for the Dask scheduler.

    A script that calls this with the built-in pool or a local Dask cluster needs the
    ``if __name__ == "__main__":`` guard (the workers are started with spawn).
    """
    t_start = time.perf_counter()
    sp = resolve(spec, runs=runs)
    if sp.trajectories is not None:
        store.zarr_module()  # without the extra: one line before the folder is made
    out_dir = Path(out)
    with job_lock(out_dir, "campaign"):  # one campaign at a time in a folder
        done = store.done_chunks(out_dir, sp) if store.check_folder(out_dir, sp) else set()
        todo = [k for k in range(sp.n_chunks) if k not in done]
        description = "nothing to run"
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        eng = engine(executor, workers, scheduler, connect_timeout) if todo else None  # a bad address: before any file
        try:
            store.open_folder(out_dir, sp)
        except BaseException:
            if eng is not None and eng.close is not None:
                eng.close(True)
            raise
        if todo:  # the table is about to grow: an earlier report describes fewer runs, and a stop would leave it
            (out_dir / "report.html").unlink(missing_ok=True)
        runs_done = sum(len(sp.chunk_runs(k)) for k in done)
        written: list[int] = []  # the chunks this session wrote
        timing = {"compile_s": 0.0}
        if eng is not None:
            description = eng.description
        try:
            _run_chunks(sp, out_dir, eng, todo, runs_done, progress, written, timing)
        except BaseException as exc:  # the session is recorded, then the error goes on (Ctrl-C, a failed chunk)
            outcome = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"failed ({type(exc).__name__})"
            with contextlib.suppress(Exception):  # recording it must not hide the error
                store.add_session(out_dir, {"started": started, "chunks_run": len(written), "chunks_skipped": len(done),
                                            "wall_s": round(time.perf_counter() - t_start, 3),
                                            "compile_s": round(timing["compile_s"], 3), "executor": description,
                                            "outcome": outcome})
            raise
        compile_s = timing["compile_s"]
        table = store.read_table(out_dir)
        if len(table) != sp.runs or not np.array_equal(table["run_id"].to_numpy(), np.arange(sp.runs)):
            raise RuntimeError(f"{out_dir}: the shards hold {len(table)} rows, expected runs 0..{sp.runs - 1}")
        wall = time.perf_counter() - t_start
        session = {"started": started, "chunks_run": len(todo), "chunks_skipped": len(done), "wall_s": round(wall, 3),
                   "compile_s": round(compile_s, 3), "executor": description}
        report_path = None
        try:  # the session is "completed" once its report is written too, never before
            if report:
                from .report import write_report

                report_path = write_report(out_dir, sp, table)
            else:  # an earlier report would no longer describe the folder (more runs, another title): never leave it
                (out_dir / "report.html").unlink(missing_ok=True)
        except BaseException as exc:
            what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"failed ({type(exc).__name__})"
            with contextlib.suppress(Exception):
                store.add_session(out_dir, {**session, "outcome": f"{what} while writing the report"})
            raise
        store.add_session(out_dir, {**session, "outcome": "completed"})
        return CampaignResult(out=out_dir, spec=sp, table=table, report=report_path, chunks_run=len(todo),
                              chunks_skipped=len(done), wall_s=wall, compile_s=compile_s, executor=description)


def _run_chunks(sp: CampaignSpec, out_dir: Path, eng: Any, todo: Sequence[int], runs_done: int,
                progress: Callable[[int, int], None] | None, written: list[int], timing: dict[str, float]) -> None:
    """Run the chunks ``todo`` on the engine (None: nothing to run) and write each shard as it finishes
    (appending its id to ``written``); ``timing["compile_s"]``: the compile time [s]. The engine is released
    whatever happens (aborting its running work on an error or Ctrl-C)."""
    futures: dict[Future[Any], int] = {}
    aborting = True
    try:
        if progress is not None:
            progress(runs_done, sp.runs)
        if eng is None:
            aborting = False
            return
        traj_vars, stride = sp.trajectories or ((), 1)
        n_traj = store.trajectory_records(sp) if traj_vars else 0
        timing["compile_s"] = compile_once(sp.base)
        code = running_code(sp.base)
        with environ(**eng.env):  # inherited by the pool's processes, started as tasks are submitted
            for k in todo:
                ids = list(sp.chunk_runs(k))
                task = ChunkTask(chunk=k, run_ids=tuple(ids), draws=sp.draws(ids), columns=sp.columns,
                                 base_raw=dict(sp.base_raw), campaign=sp.name, requirement=sp.requirement.text,
                                 coordinates=sp.coordinates, numba_threads=eng.numba_threads,
                                 trajectories=traj_vars, stride=stride, n_records=n_traj,
                                 widths=tuple(len(store.trajectory_labels(sp, v)) for v in traj_vars), code=code)
                futures[eng.executor.submit(collecting_warnings, os.getpid(), run_chunk, task)] = k
        for fut in eng.completed(futures):
            k = futures[fut]
            try:
                (table, traj), said = fut.result()
            except WorkerSetupError as exc:  # the workers' environment, not the draws: one line, exit 2
                n_done = len(store.finished_chunks(out_dir, sp.n_chunks))
                raise ConfigError(f"chunk {k}: {exc}. The {n_done} finished shards are kept; run the same "
                                  "command again to resume") from None
            except Exception as exc:
                n_done = len(store.finished_chunks(out_dir, sp.n_chunks))
                lost = workers_lost(exc)  # the workers failed (a killed process), not the package
                raise (WorkersLostError if lost else RuntimeError)(
                    f"chunk {k} failed ({type(exc).__name__}: {first_line(exc)}); the {n_done} finished shards are "
                    "kept, run the same command again to resume." + failure_hint(exc)) from exc
            reissue(said)  # the worker's warnings, here
            if traj is not None:  # the trajectories first: the shard, written last, commits the chunk
                store.write_trajectories(out_dir, sp, sp.chunk_runs(k).start, traj)
            store.write_shard(out_dir, k, table)
            written.append(k)
            runs_done += len(table)
            if progress is not None:
                progress(runs_done, sp.runs)
        aborting = False
    finally:
        if eng is not None:
            eng.release(futures, aborting)

