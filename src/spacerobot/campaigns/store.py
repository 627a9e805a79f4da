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
chunks whose shard is missing, nothing else (and, after a larger run count extended the folder, a last chunk
that was shorter; :func:`done_chunks`). A shard that cannot be read is a one-line error naming it.
``pandas.read_parquet(DIR / "runs")`` reads the whole table (Parquet readers skip the ``.tmp-*`` files an
interrupted write can leave, and :func:`open_folder` removes them).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._files import atomic_write, check_folder_writable
from .._manifest import check_user_code, is_skeleton, package_version, write_json
from .._manifest import read_manifest as read_folder_manifest
from .._user_code import scenario_code
from ..errors import ConfigError
from .spec import _NOT_HASHED, CampaignSpec

__all__ = [
    "FORMAT",
    "check_folder",
    "done_chunks",
    "finished_chunks",
    "folder_state",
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
        "user_code": scenario_code(spec.base),
        "columns": [c.name for c in spec.columns],
        "chunks": [{"id": k, "first_run": r.start, "n_runs": len(r), "file": str(shard_path(Path(), k))}
                   for k in range(spec.n_chunks) for r in (spec.chunk_runs(k),)],
        "sessions": [],
    }


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a campaign folder (a one-line ConfigError if there is none or it is damaged)."""
    return read_folder_manifest(out, MANIFEST, FORMAT, "campaign")


def runs_free_hash(raw: Mapping[str, Any], base_raw: Mapping[str, Any]) -> str:
    """sha256 of a spec without its run count (nor title, description, report) and its base scenario: equal
    for two campaigns that differ at most in ``runs`` (``--runs``)."""
    core = {k: v for k, v in raw.items() if k not in _NOT_HASHED and k != "runs"}
    text = json.dumps({"spec": core, "base_scenario": base_raw}, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _differences(manifest: Mapping[str, Any], spec: CampaignSpec) -> str:
    """``"; it differs in requirement, chunk_size"``: the spec keys (and the base scenario's tables) whose values
    differ from those the folder was written with, or "" if the manifest does not hold them."""
    old, old_base = manifest.get("spec"), manifest.get("base_scenario")
    if not isinstance(old, dict):
        return ""
    keys = sorted(k for k in set(old) | set(spec.raw) if k not in _NOT_HASHED and old.get(k) != spec.raw.get(k))
    if isinstance(old_base, dict):
        keys += sorted(f"the base scenario's [{k}]" for k in set(old_base) | set(spec.base_raw)
                       if old_base.get(k) != spec.base_raw.get(k))
    return f"; it differs in {', '.join(keys)}" if keys else ""


def why_runs_matter(spec: CampaignSpec) -> str | None:
    """None when the first N runs of this campaign are the same whatever its run count (so a larger campaign
    extends a smaller one in its folder); else why they are not."""
    if spec.grid_columns:
        return ("with a [[grid]], run i sits at grid point i // (runs / points), so another run count moves the "
                "runs over the grid")
    if spec.sampling == "lhs" and spec.random_columns:
        return ("a Latin hypercube (sampling = \"lhs\") is drawn over all its runs at once, so another run count "
                "is another design, not more runs of this one")
    return None  # random: each run's draw depends on (seed, run id); a scrambled Sobol sequence: its prefix


def folder_state(out: str | os.PathLike[str], spec: CampaignSpec) -> str:
    """What ``out`` is for ``spec``: "new" (missing or empty), "resume" (it holds this campaign) or "extend" (it
    holds the same campaign with fewer runs, and the design makes its runs the first runs of this one).

    Anything else is refused with a one-line ConfigError and nothing in the folder is touched: a folder that holds
    another campaign, the same campaign with a different spec, another run count where that changes the runs
    (a grid, a Latin hypercube) or a smaller one, another package version, or anything that is not a campaign.
    """
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"out folder {d}: exists and is not a folder")
    if not (d / MANIFEST).exists():
        if d.is_dir() and any(d.iterdir()) and not is_skeleton(d, (RUNS,)):
            raise ConfigError(f"out folder {d}: exists, is not empty and holds no campaign; choose a new folder")
        return "new"
    m = read_manifest(d)
    state = "resume"
    if m.get("spec_hash") != spec.hash:
        old_runs = m.get("runs")
        same_but_runs = (isinstance(m.get("spec"), dict) and isinstance(m.get("base_scenario"), dict)
                         and runs_free_hash(m["spec"], m["base_scenario"]) == runs_free_hash(spec.raw, spec.base_raw))
        if not same_but_runs or not isinstance(old_runs, int):
            what = _differences(m, spec)
            raise ConfigError(f"out folder {d} holds campaign {m.get('name')!r} with a different spec (hash "
                              f"{str(m.get('spec_hash'))[:12]}, this one {spec.hash[:12]}{what}); use another "
                              "folder, or delete it to start over")
        said = (f"out folder {d} holds campaign {m.get('name')!r} with {old_runs} runs and this one has "
                f"{spec.runs} (the spec's runs or --runs); the run count is all that differs")
        reason = why_runs_matter(spec)
        if reason is not None:
            raise ConfigError(f"{said}, and {reason}: use another folder, or runs = {old_runs} to resume this one")
        if spec.runs < old_runs:
            raise ConfigError(f"{said}: a smaller count would drop finished runs; its first {spec.runs} runs are "
                              f"run_id 0..{spec.runs - 1} of the folder's table (or resume it with runs = "
                              f"{old_runs})")
        if spec.trajectories is not None:
            raise ConfigError(f"{said}, but its stored trajectories (trajectories.zarr) are sized for {old_runs} "
                              "runs: use another folder")
        state = "extend"
    check_user_code(f"out folder {d}", m, scenario_code(spec.base), "campaign")
    if m.get("package_version") != package_version():
        raise ConfigError(f"out folder {d}: was started by spacerobot {m.get('package_version')}, this is "
                          f"{package_version()}; finish it with that version or start a new folder")
    return state


def check_folder(out: str | os.PathLike[str], spec: CampaignSpec) -> bool:
    """Whether ``out`` already holds this campaign, or a smaller one it extends (True), or is free for it (False:
    missing or empty); anything else is a one-line ConfigError (:func:`folder_state`)."""
    return folder_state(out, spec) != "new"


def open_folder(out: str | os.PathLike[str], spec: CampaignSpec) -> dict[str, Any]:
    """Create the campaign folder for ``spec``, or reopen it to resume or extend (checked by
    :func:`folder_state`); returns the manifest. Leftover ``.tmp-*`` files of an interrupted write are removed.

    On reopening, the manifest takes this spec's title, description and [report] (they do not change the table,
    so they may change between sessions: the manifest and the report always show the latest); extending also
    records the new run count, spec, hash and chunk list (the finished shards stay: their runs are the same)."""
    d = Path(out)
    state = folder_state(d, spec)
    check_folder_writable(d)  # read-only: one line now, not an OSError at the first shard
    if state == "new":  # the manifest first: a folder is a campaign's from its first file on
        d.mkdir(parents=True, exist_ok=True)
        m = manifest_for(spec)
        write_json(d / MANIFEST, m)
        (d / RUNS).mkdir(exist_ok=True)
        return m
    (d / RUNS).mkdir(exist_ok=True)
    for tmp in (d / RUNS).glob(".tmp-*"):
        tmp.unlink(missing_ok=True)
    m = read_manifest(d)
    new = dict(m)
    if state == "extend":
        fresh = manifest_for(spec)
        new.update({k: fresh[k] for k in ("spec_hash", "runs", "spec", "chunks")})
        new.setdefault("extended", []).append({"from_runs": m.get("runs"), "to_runs": spec.runs,
                                               "at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    spec_now = dict(new.get("spec") or {})
    for key in _NOT_HASHED:
        if key in spec.raw:
            spec_now[key] = spec.raw[key]
        else:
            spec_now.pop(key, None)
    new["spec"] = spec_now
    new["title"] = spec.title
    if new != m:
        write_json(d / MANIFEST, new)
    return new


def add_session(out: Path, session: dict[str, Any]) -> None:
    """Append one session's record (start, chunks run, wall time, executor, outcome) to the manifest."""
    m = read_manifest(out)
    m.setdefault("sessions", []).append(session)
    write_json(out / MANIFEST, m)


def damaged_shard(path: Path, exc: BaseException) -> ConfigError:
    """The one-line error for a shard that cannot be read (truncated, overwritten, not Parquet)."""
    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    unit, _, number = path.stem.partition("-")  # chunk-00003 (a campaign's), batch-00002 (a tuning run's)
    k = number.lstrip("0") or "0"
    rerun = f"chunk {k}" if unit == "chunk" else f"batch {k} and the later ones (the search goes on from it)"
    return ConfigError(f"{path}: damaged shard, not readable as Parquet ({first}); delete it and run the same "
                       f"command again: the resume runs {rerun} again")


def done_chunks(out: str | os.PathLike[str], spec: CampaignSpec) -> set[int]:
    """The chunks of ``spec`` whose shard exists and holds the chunk's runs (a shard of a smaller campaign's
    last, shorter chunk is not done: it is run again, whole, and replaced). Every shard's run ids are read, so a
    damaged or overwritten one is a one-line ConfigError naming it, before anything runs."""
    d = Path(out)
    mine = {shard_path(d, k).name for k in range(spec.n_chunks)}
    # (a ".tmp-*" file is a shard a killed run was writing, atomic_write's temporary: the resume removes it)
    stray = sorted(p.name for p in (d / RUNS).glob("*.parquet") if p.name not in mine
                   and not p.name.startswith(".tmp-")) if (d / RUNS).is_dir() else []
    if stray:  # read_table would take them in: refuse before anything runs
        more = f" and {len(stray) - 3} more" if len(stray) > 3 else ""
        raise ConfigError(f"{d / RUNS} holds files that are not shards of this campaign ({', '.join(stray[:3])}"
                          f"{more}; its shards are chunk-00000 to chunk-{spec.n_chunks - 1:05d}): move them out")
    done = set()
    names = [c.name for c in spec.columns]
    drawn: np.ndarray | None = None  # every run's draws, made once (a Latin hypercube or Sobol design is whole)
    for k in range(spec.n_chunks):
        p = shard_path(d, k)
        if not p.is_file():
            continue
        runs = shard_run_ids(p)  # one read: the row count (a smaller campaign's shorter last chunk) and the ids
        want = spec.chunk_runs(k)
        if len(runs) == len(want):
            again = (f"delete it and run the same command again: the resume runs chunk {k} again")
            if runs.tolist() != list(want):
                raise ConfigError(f"{p}: holds runs {_span(runs)}, but chunk {k} is runs {want.start}..{want.stop - 1} "
                                  f"(the shard was overwritten or copied); {again}")
            # the same ids can come from another campaign with the same chunking (a copied shard): its draws tell
            if drawn is None:
                drawn = spec.draws(np.arange(spec.runs)).astype(float)
            if not np.array_equal(shard_values(p, names), drawn[want.start:want.stop]):
                raise ConfigError(f"{p}: holds runs {_span(runs)} with other draws than this campaign's (the shard "
                                  f"was copied from another campaign); {again}")
            done.add(k)
    return done


def _span(runs: np.ndarray) -> str:
    return f"{int(runs.min())}..{int(runs.max())}" if runs.size else "none"


def shard_run_ids(path: Path) -> np.ndarray:
    """The run ids a shard holds, in its order (its ``run_id`` column only); damaged: a one-line ConfigError."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return np.asarray(pq.read_table(path, columns=["run_id"]).column("run_id").to_numpy())
    except (OSError, KeyError, pa.ArrowException) as exc:
        raise damaged_shard(path, exc) from None


def shard_values(path: Path, columns: Sequence[str]) -> np.ndarray:
    """The given columns of a shard as float64, shape (rows, len(columns)); damaged or missing: a one-line
    ConfigError."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        t = pq.read_table(path, columns=list(columns))
        return np.column_stack([np.asarray(t.column(c).to_numpy(), dtype=np.float64) for c in columns]) \
            if columns else np.zeros((t.num_rows, 0))
    except (OSError, KeyError, pa.ArrowException) as exc:
        raise damaged_shard(path, exc) from None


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
    parts = [_read_shard(f) for f in files]
    table = pd.concat(parts, ignore_index=True)
    if "run_id" in table and table["run_id"].duplicated().any():  # a shard copied over another, say
        twice = sorted({f.name for f, t in zip(files, parts, strict=True)
                        if t["run_id"].isin(table.loc[table["run_id"].duplicated(), "run_id"]).any()})
        raise ConfigError(f"{d / RUNS}: the shards {', '.join(twice[:4])} hold the same runs (one was overwritten "
                          "or copied); delete the wrong one and run the campaign command again to rerun its chunk")
    return table.sort_values("run_id", kind="stable").reset_index(drop=True)


def _read_shard(path: Path) -> pd.DataFrame:
    import pyarrow as pa

    try:
        return pd.read_parquet(path, engine="pyarrow")
    except (OSError, pa.ArrowException) as exc:
        raise damaged_shard(path, exc) from None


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


def zarr_module() -> Any:
    """The zarr module, or a one-line ConfigError naming the extra to install."""
    try:
        import zarr
    except ImportError:
        raise ConfigError("trajectories: storing or reading a campaign's trajectories needs zarr: "
                          "pip install 'spacerobot[zarr]'") from None
    return zarr


def trajectory_labels(spec: CampaignSpec, name: str) -> tuple[str, ...]:
    """The columns of a stored trajectory: the coordinates, or for ``z`` the controller's state labels."""
    if name == "z":
        return tuple(spec.base.controller.state_labels(len(spec.coordinates)))
    return tuple(spec.coordinates)


def _traj_array(out: Path, spec: CampaignSpec, name: str) -> Any:
    zarr = zarr_module()
    n = trajectory_records(spec)
    labels = trajectory_labels(spec, name)
    m = len(labels)
    arr = zarr.open_array(str(out / TRAJECTORIES / name), mode="a", shape=(spec.runs, n, m),
                          chunks=(spec.chunk_size, n, m), dtype="float32", fill_value=np.nan)
    if "labels" not in arr.attrs:
        arr.attrs["labels"] = list(labels)
    return arr


def write_trajectories(out: Path, spec: CampaignSpec, first_run: int, arrays: dict[str, np.ndarray]) -> None:
    """Write one chunk's trajectories into their region of the campaign's Zarr arrays (and ``t`` once)."""
    _write_times(out / TRAJECTORIES / "t", trajectory_times(spec))
    for name, arr in arrays.items():
        _traj_array(out, spec, name)[first_run: first_run + arr.shape[0]] = arr


def _write_times(tpath: Path, t: np.ndarray) -> None:
    """The record times ``t``, unless already stored exactly: written into a temporary sibling and renamed, so
    that a kill leaves either no ``t`` or a whole one. (Written in place, a kill between Zarr's metadata and its
    data left ``t`` existing and all zeros, and it was never written again: found by a user probe.)"""
    zarr = zarr_module()
    if tpath.exists():
        try:
            if np.array_equal(zarr.open_array(str(tpath), mode="r")[:], t):
                return
        except Exception:  # damaged by a kill: written again below
            pass
        shutil.rmtree(tpath)
    tmp = tpath.with_name(f".{tpath.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    zarr.open_array(str(tmp), mode="w", shape=t.shape, dtype="float64")[:] = t
    os.replace(tmp, tpath)


def read_trajectories(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The stored trajectories as Zarr arrays (read lazily): ``{"t": ..., "e": (runs, records, m), ...}``."""
    d = Path(out) / TRAJECTORIES
    if not d.is_dir():
        raise ConfigError(f"{out}: no trajectories stored (add [trajectories] to the spec)")
    zarr = zarr_module()
    return {p.name: zarr.open_array(str(p), mode="r") for p in sorted(d.iterdir())
            if p.is_dir() and not p.name.startswith(".")}  # not a temporary sibling a kill left
