"""A campaign folder: ``manifest.json`` and one Parquet shard per chunk of runs.

Layout::

    DIR/manifest.json              format, spec (as parsed), spec hash, seed, runs, chunk size, package version,
                                   the base scenario as run, the chunk list, and one entry per session
    DIR/runs/chunk-00000.parquet   one row per run of chunk 0: run_id, every column's draw, status, status_time,
                                   message, success, integrator counts and every metric (see evaluation.py)
    DIR/trajectories.zarr/         optional ([trajectories] in the spec; the zarr extra): ``t`` (records,) [s]
                                   and one float32 array (runs, records, coordinates) per variable, one Zarr
                                   chunk per campaign chunk, NaN after a run stopped and for runs not yet done
    DIR/report.html                the campaign report (report.py)

Every file is written beside its destination and renamed into place, so a shard exists whole or not at all
and *is* the checkpoint of its chunk (a chunk's trajectories are written before its shard): resuming runs the
chunks whose shard is missing, nothing else.
``pandas.read_parquet(DIR / "runs")`` reads the whole table (Parquet readers skip the ``.tmp-*`` files an
interrupted write can leave, and :func:`open_folder` removes them).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._files import atomic_write
from .._manifest import check_resumable, package_version, write_json
from .._manifest import read_manifest as read_folder_manifest
from ..errors import ConfigError
from .spec import CampaignSpec

__all__ = [
    "FORMAT",
    "check_folder",
    "finished_chunks",
    "open_folder",
    "read_manifest",
    "read_table",
    "read_trajectories",
    "shard_path",
    "write_shard",
    "write_trajectories",
]

FORMAT = "spacerobot-campaign-1"
MANIFEST = "manifest.json"
RUNS = "runs"


def shard_path(out: Path, chunk: int) -> Path:
    return out / RUNS / f"chunk-{chunk:05d}.parquet"


def manifest_for(spec: CampaignSpec) -> dict[str, Any]:
    """The manifest of a new campaign folder for ``spec``."""
    return {
        "format": FORMAT,
        "name": spec.name,
        "title": spec.title,
        "spec_hash": spec.hash,
        "seed": spec.seed,
        "runs": spec.runs,
        "chunk_size": spec.chunk_size,
        "sampling": spec.sampling,
        "package_version": package_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "spec": dict(spec.raw),
        "spec_source": spec.source,
        "base_scenario": dict(spec.base_raw),
        "columns": [c.name for c in spec.columns],
        "chunks": [{"id": k, "first_run": r.start, "n_runs": len(r), "file": str(shard_path(Path(), k))}
                   for k in range(spec.n_chunks) for r in (spec.chunk_runs(k),)],
        "sessions": [],
    }


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a campaign folder (a one-line ConfigError if there is none or it is damaged)."""
    return read_folder_manifest(out, MANIFEST, FORMAT, "campaign")


def check_folder(out: str | os.PathLike[str], spec: CampaignSpec) -> bool:
    """Whether ``out`` already holds this campaign (True: resume), or is free for it (False: missing or empty).

    A folder that holds another campaign, the same campaign with a different spec or another package version,
    or anything that is not a campaign is refused with a one-line ConfigError (nothing in it is touched).
    """
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"--out {d}: exists and is not a folder")
    if (d / MANIFEST).exists():
        check_resumable(d, read_manifest(d), spec.hash, "campaign")
        return True
    if d.is_dir() and any(d.iterdir()):
        raise ConfigError(f"--out {d}: exists, is not empty and holds no campaign; choose a new folder")
    return False


def open_folder(out: str | os.PathLike[str], spec: CampaignSpec) -> dict[str, Any]:
    """Create the campaign folder for ``spec``, or reopen it to resume (checked by :func:`check_folder`);
    returns the manifest. Leftover ``.tmp-*`` files of an interrupted write are removed."""
    d = Path(out)
    if check_folder(d, spec):
        for tmp in (d / RUNS).glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
        return read_manifest(d)
    (d / RUNS).mkdir(parents=True, exist_ok=True)
    m = manifest_for(spec)
    write_json(d / MANIFEST, m)
    return m


def add_session(out: Path, session: dict[str, Any]) -> None:
    """Append one session's record (start, end, chunks run, wall time, executor) to the manifest."""
    m = read_manifest(out)
    m.setdefault("sessions", []).append(session)
    write_json(out / MANIFEST, m)


def finished_chunks(out: str | os.PathLike[str], n_chunks: int) -> set[int]:
    """The chunks whose shard exists."""
    return {k for k in range(n_chunks) if shard_path(Path(out), k).is_file()}


def write_shard(out: Path, chunk: int, table: pd.DataFrame) -> Path:
    """Write one chunk's rows as its shard, atomically."""
    p = shard_path(out, chunk)
    atomic_write(p, lambda fh: table.to_parquet(fh, index=False, engine="pyarrow", compression="zstd"))
    return p


def read_table(out: str | os.PathLike[str], chunks: Iterable[int] | None = None) -> pd.DataFrame:
    """The campaign table (every finished shard, or the given chunks), sorted by run id."""
    d = Path(out)
    files = sorted((d / RUNS).glob("chunk-*.parquet")) if chunks is None else \
        [shard_path(d, k) for k in sorted(chunks)]
    if not files:
        return pd.DataFrame()
    table = pd.concat([pd.read_parquet(f, engine="pyarrow") for f in files], ignore_index=True)
    return table.sort_values("run_id", kind="stable").reset_index(drop=True)


# -- trajectories (Zarr) ---------------------------------------------------------------------------------------
TRAJECTORIES = "trajectories.zarr"


def trajectory_records(spec: CampaignSpec) -> int:
    """Records stored per run: every stride-th record of the run's grid."""
    from ..sim.options import SolverOptions

    _, stride = spec.trajectories or ((), 1)
    n = SolverOptions.from_keywords(**spec.base.solver.simulate_kwargs()).n_records
    return -(-n // stride)


def trajectory_times(spec: CampaignSpec) -> np.ndarray:
    """The stored record times [s] (every stride-th of ``k record_dt``, the last one at t_final)."""
    from ..sim.options import SolverOptions

    _, stride = spec.trajectories or ((), 1)
    o = SolverOptions.from_keywords(**spec.base.solver.simulate_kwargs())
    t = np.minimum(np.arange(o.n_records) * float(o.record_dt), o.t_final)  # type: ignore[arg-type]
    return t[::stride]


def _traj_array(out: Path, spec: CampaignSpec, name: str) -> Any:
    import zarr

    n = trajectory_records(spec)
    m = len(spec.coordinates)
    return zarr.open_array(str(out / TRAJECTORIES / name), mode="a", shape=(spec.runs, n, m),
                           chunks=(spec.chunk_size, n, m), dtype="float32", fill_value=np.nan)


def write_trajectories(out: Path, spec: CampaignSpec, first_run: int, arrays: dict[str, np.ndarray]) -> None:
    """Write one chunk's trajectories into their region of the campaign's Zarr arrays (and ``t`` once)."""
    import zarr

    tpath = out / TRAJECTORIES / "t"
    if not tpath.exists():
        t = trajectory_times(spec)
        zarr.open_array(str(tpath), mode="w", shape=t.shape, dtype="float64")[:] = t
    for name, arr in arrays.items():
        _traj_array(out, spec, name)[first_run: first_run + arr.shape[0]] = arr


def read_trajectories(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The stored trajectories as Zarr arrays (read lazily): ``{"t": ..., "e": (runs, records, m), ...}``."""
    import zarr

    d = Path(out) / TRAJECTORIES
    if not d.is_dir():
        raise ConfigError(f"{out}: no trajectories stored (add [trajectories] to the spec)")
    return {p.name: zarr.open_array(str(p), mode="r") for p in sorted(d.iterdir()) if p.is_dir()}
