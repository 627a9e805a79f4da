"""A tuning folder: ``manifest.json`` and two Parquet shards per evaluated batch (one generation).

Layout::

    DIR/manifest.json               format, spec (as parsed), spec hash, package version, the base scenario,
                                    the gains, the plants, one entry per session
    DIR/runs/batch-00000.parquet    one row per (candidate, plant) of batch 0: eval, plant, and every column of
                                    the campaign evaluation (status, integrator counts, every metric)
    DIR/evals/batch-00000.parquet   one row per candidate of batch 0: eval, batch, restart, generation, the unit
                                    coordinates ``u.<gain>`` (float64, exact), the gains, cost, violation,
                                    feasible, the value told to the optimiser ``f``, worst metrics

A batch's runs shard is written first and its evals shard last, each atomically, so the evals shard is the
checkpoint: resuming replays the batches whose evals shard exists (in order, from 0) and evaluates the rest.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import pandas as pd

from .._files import atomic_write, check_folder_writable
from .._manifest import check_resumable, check_user_code, is_skeleton, package_version, write_json
from .._manifest import read_manifest as read_folder_manifest
from .._user_code import scenario_code
from ..campaigns.store import damaged_shard
from ..errors import ConfigError
from .spec import TuneSpec

__all__ = ["FORMAT", "add_session", "finished_batches", "open_folder", "read_evals", "read_manifest", "read_runs",
           "write_batch"]

FORMAT = "spacerobot-tune-1"
MANIFEST = "manifest.json"


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a tuning folder (a one-line ConfigError if there is none or it is damaged)."""
    return read_folder_manifest(out, MANIFEST, FORMAT, "tuning")


def open_folder(out: str | os.PathLike[str], spec: TuneSpec) -> bool:
    """Create the folder for ``spec`` (False) or reopen it to resume (True). Another spec, another package
    version or a non-empty folder that is not a tuning folder are refused with a one-line ConfigError."""
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"--out {d}: exists and is not a folder")
    check_folder_writable(d)  # read-only: one line now, not an OSError at the first batch
    if (d / MANIFEST).exists():
        m = read_manifest(d)
        check_resumable(d, m, spec.hash, "tuning run")
        check_user_code(f"--out {d}", m, scenario_code(spec.base), "tuning run")
        for sub in ("runs", "evals"):
            (d / sub).mkdir(exist_ok=True)
            for tmp in (d / sub).glob(".tmp-*"):
                tmp.unlink(missing_ok=True)
        return True
    if d.is_dir() and any(d.iterdir()) and not is_skeleton(d, ("runs", "evals")):
        raise ConfigError(f"--out {d}: exists, is not empty and holds no tuning run; choose a new folder")
    d.mkdir(parents=True, exist_ok=True)  # the manifest first: a folder is a tuning run's from its first file on
    write_json(d / MANIFEST, {
        "format": FORMAT, "name": spec.name, "title": spec.title, "spec_hash": spec.hash,
        "package_version": package_version(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "spec": dict(spec.raw),
        "spec_source": spec.source, "base_scenario": dict(spec.base_raw),
        "user_code": scenario_code(spec.base),
        "gains": [{"name": g.name, "paths": list(g.paths), "low": g.low, "high": g.high, "scale": g.scale}
                  for g in spec.gains],
        "plants": [p.name for p in spec.plants], "sessions": []})
    (d / "runs").mkdir(exist_ok=True)
    (d / "evals").mkdir(exist_ok=True)
    return False


def add_session(out: Path, session: dict[str, Any]) -> None:
    m = read_manifest(out)
    m.setdefault("sessions", []).append(session)
    write_json(out / MANIFEST, m)


def _path(out: Path, kind: str, batch: int) -> Path:
    return out / kind / f"batch-{batch:05d}.parquet"


def finished_batches(out: str | os.PathLike[str]) -> int:
    """How many batches are stored, counting from batch 0: both shards of each (the runs shard is written first,
    so a batch without it was not written by a kill but lost later; it is run again). A gap ends the count:
    later shards are ignored, and replaced as the search reaches them again."""
    d = Path(out)
    k = 0
    while _path(d, "evals", k).is_file() and _path(d, "runs", k).is_file():
        _check_readable(_path(d, "runs", k))  # the search reads only the evals; a damaged runs shard is seen here
        k += 1
    return k


def _check_readable(path: Path) -> None:
    """A one-line ConfigError if the shard's Parquet footer cannot be read (truncated, not Parquet)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
    except (OSError, pa.ArrowException) as exc:
        raise damaged_shard(path, exc) from None


def write_batch(out: Path, batch: int, runs: pd.DataFrame, evals: pd.DataFrame) -> None:
    """Write one batch: its runs shard, then its evals shard (the checkpoint)."""
    for kind, table in (("runs", runs), ("evals", evals)):
        atomic_write(_path(out, kind, batch),
                     lambda fh, t=table: t.to_parquet(fh, index=False, engine="pyarrow", compression="zstd"))


def _read_shard(path: Path) -> pd.DataFrame:
    """One shard; damaged (truncated, not Parquet): a one-line ConfigError naming it and what to do."""
    import pyarrow as pa

    try:
        return pd.read_parquet(path, engine="pyarrow")
    except (OSError, pa.ArrowException) as exc:
        raise damaged_shard(path, exc) from None


def read_batch_evals(out: str | os.PathLike[str], batch: int) -> pd.DataFrame:
    return _read_shard(_path(Path(out), "evals", batch))


def _read(out: str | os.PathLike[str], kind: str) -> pd.DataFrame:
    n = finished_batches(out)
    if n == 0:
        return pd.DataFrame()
    return pd.concat([_read_shard(_path(Path(out), kind, k)) for k in range(n)], ignore_index=True)


def read_evals(out: str | os.PathLike[str]) -> pd.DataFrame:
    """Every stored candidate (one row each, in evaluation order)."""
    return _read(out, "evals")


def read_runs(out: str | os.PathLike[str]) -> pd.DataFrame:
    """Every stored run (one row per candidate and plant)."""
    return _read(out, "runs")
