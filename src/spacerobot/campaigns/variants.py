"""Evaluating lists of scenario variants on the campaign executors, without a campaign folder (e.g. for gain
tuning: one population of candidates x plants per call, on the same workers call after call).

>>> with VariantPool(workers=2) as pool:                                  # doctest: +SKIP
...     table = pool.evaluate([raw_a, raw_b, ...])                        # raw scenario dicts
...     table = pool.evaluate(more, requirement="ok and peak_torque <= 100")

Each call returns one row per variant, in order (``variant``, then the columns of
:func:`.evaluation.evaluate`, ``success`` when a requirement is given: the run completed and the requirement
is true); an invalid variant or a run that fails is
a row with its status, never an exception. The pool (processes, or the Dask client) is started on the first
call and kept until :meth:`VariantPool.close`; the closed loop is compiled once in this process first.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

import pandas as pd

from .._user_code import running_code
from ..errors import ConfigError
from ..result import coordinate_names
from ..scenarios import from_dict
from .engines import Engine, collecting_warnings, engine, environ, failure_hint, reissue, set_numba_threads
from .evaluation import metric_columns
from .requirement import parse_requirement
from .run import compile_once, evaluate_raws, require_controller_types, require_same_code, typed

__all__ = ["VariantPool", "evaluate_variant_chunk"]


def evaluate_variant_chunk(raws: list[dict[str, Any]], first: int, numba_threads: int | None,
                           controller_types: Sequence[str] = (), code: Mapping[str, str] | None = None
                           ) -> pd.DataFrame:
    """Worker task: evaluate ``raws`` (variants ``first``, ``first + 1``, ...); their rows.

    ``controller_types`` (the types that imported in the parent) must import here too, or the task raises
    :class:`~.run.WorkerSetupError` (a variant whose type imports nowhere is an ``invalid`` row, as before)."""
    set_numba_threads(numba_threads)
    require_controller_types(controller_types)
    require_same_code(code or {})
    rows = evaluate_raws(raws, [f"variant {first + k}" for k in range(len(raws))])
    return pd.DataFrame([{"variant": first + k, **r} for k, r in enumerate(rows)])


def _importable_types(items: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """The distinct controller types of ``items`` that import in this process (the workers must import them)."""
    from ..control import controller_class

    found = []
    for raw in items:
        table = raw.get("controller")
        name = table.get("type") if isinstance(table, Mapping) else None
        if isinstance(name, str) and name not in found:
            try:
                controller_class(name)
            except ConfigError:
                continue
            found.append(name)
    return tuple(found)


class VariantPool:
    """Evaluate lists of raw scenario dicts on the built-in process pool, a Dask cluster or a given executor.

    Args:
        executor, workers, scheduler, connect_timeout: as for :func:`spacerobot.campaigns.run_campaign`.
        chunk_size: variants per task (default: the list split evenly, about 4 tasks per worker).
    """

    def __init__(self, *, executor: Executor | None = None, workers: int | None = None,
                 scheduler: str | None = None, connect_timeout: float = 10.0, chunk_size: int | None = None) -> None:
        if chunk_size is not None and (isinstance(chunk_size, bool) or int(chunk_size) < 1):
            raise ConfigError(f"chunk_size: must be >= 1, got {chunk_size!r}")
        self._args = (executor, workers, scheduler, connect_timeout)
        self._workers = workers
        self.chunk_size = chunk_size
        self._engine: Engine | None = None
        self._compiled: set[tuple[str, int]] = set()

    def __enter__(self) -> VariantPool:
        return self

    def start(self) -> VariantPool:
        """Start the pool (connect to the Dask scheduler) now rather than at the first :meth:`evaluate`, so that an
        unreachable scheduler is an error before the caller writes anything."""
        if self._engine is None:
            self._engine = engine(*self._args)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close(aborting=exc[0] is not None)

    def close(self, aborting: bool = False) -> None:
        """Shut the pool (or the Dask client) down, if this object started it."""
        if self._engine is not None and self._engine.close is not None:
            self._engine.close(aborting)
        self._engine = None

    @property
    def description(self) -> str:
        return self._engine.description if self._engine is not None else "not started"

    def evaluate(self, raws: Sequence[Mapping[str, Any]], requirement: str | None = None) -> pd.DataFrame:
        """One row per variant, in order (see the module docstring)."""
        if isinstance(raws, Mapping) or not isinstance(raws, Sequence) or not raws:
            raise ConfigError("variants must be a non-empty list of raw scenario dicts")
        items = [dict(r) for r in raws]
        first = from_dict(items[0], source="variant 0")  # a structural problem: one error now, not N rows
        key = (first.controller_type, first.robot.n_dof)
        if key not in self._compiled:  # one step here: the workers load the cache instead of compiling at once
            compile_once(first)
            self._compiled.add(key)
        if self._engine is None:
            self._engine = engine(*self._args)
        eng = self._engine
        n = len(items)
        workers = self._workers or 2
        size = self.chunk_size or max(1, -(-n // (4 * workers)))
        t0 = time.perf_counter()
        types = _importable_types(items)
        code = running_code(first)
        with environ(**eng.env):
            futures = {eng.executor.submit(collecting_warnings, os.getpid(), evaluate_variant_chunk,
                                           items[i:i + size], i, eng.numba_threads, types, code): i
                       for i in range(0, n, size)}
        try:
            parts = []
            for f in eng.completed(futures):
                part, said = f.result()
                reissue(said)  # the worker's warnings, here
                parts.append(part)
        except Exception as exc:
            hint = failure_hint(exc)
            if not hint:
                raise
            raise RuntimeError(f"{type(exc).__name__}: {exc}{hint}") from exc
        table = pd.concat(parts, ignore_index=True).sort_values("variant").reset_index(drop=True)
        m = first.robot.n_dof
        cols = ["variant", "status", "status_time", "message", "n_steps", "n_rejected", *metric_columns(m)]
        table = table.reindex(columns=cols)
        if requirement is not None:
            req = parse_requirement(requirement, tuple(coordinate_names(m)))
            table.insert(3, "success", req.success(table))  # a completed run whose expression is true
        table = typed(table)
        table.attrs["wall_s"] = time.perf_counter() - t0
        return table
