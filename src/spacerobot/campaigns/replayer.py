"""Replaying one run of a campaign: write its scenario TOML, simulate it, compare with the campaign's table.

The scenario is rebuilt from the folder alone (the manifest holds the spec and the base scenario as run; the
table holds the run's draws), written as a scenario file that ``spacerobot run`` accepts, read back from that
file and evaluated exactly as the campaign's worker did. Its metrics must equal the table's.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_write
from ..errors import ConfigError
from ..scenarios import Scenario, dumps_toml, loads
from . import store
from .evaluation import evaluate, metric_columns
from .spec import CampaignSpec, from_dict

__all__ = ["ReplayResult", "campaign_spec", "replay"]

#: a replayed metric "reproduces" the table's when |a - b| <= TOLERANCE max(1, |b|)
TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """A replayed run: the scenario file written, its metrics, the table's, and how far apart they are."""

    run_id: int
    path: Path
    scenario: Scenario
    metrics: dict[str, Any]
    stored: dict[str, Any]
    max_abs_diff: float
    max_rel_diff: float
    same_status: bool

    @property
    def reproduces(self) -> bool:
        """Same status and every metric within :data:`TOLERANCE` (NaN matching NaN)."""
        return self.same_status and self.max_rel_diff <= TOLERANCE


def campaign_spec(out: str | os.PathLike[str]) -> CampaignSpec:
    """The spec of a campaign folder, rebuilt from its manifest (and checked against its hash)."""
    m = store.read_manifest(out)
    spec = from_dict(m["spec"], source=m.get("spec_source", "manifest"), base_raw=m["base_scenario"])
    if spec.hash != m.get("spec_hash"):
        raise ConfigError(f"{out}: the manifest's spec does not match its hash (edited by hand, or another "
                          "spacerobot version)")
    return spec


_MARK = "written by `spacerobot campaign replay`"


def _user_dest(path: Path, folder: Path) -> Path:
    """A destination the user chose for a replayed scenario, checked: a ``.toml`` file, not inside the campaign
    folder's own files (its ``replay/`` and folders under it are fine), and either new or a scenario an earlier
    replay wrote (its first line says so: such a file is replaced, edits included). Anything else would be
    replaced by the scenario: a one-line ConfigError instead."""
    if path.suffix != ".toml":
        raise ConfigError(f"--out {path}: a replayed scenario is a .toml file; give a name ending in .toml")
    with contextlib.suppress(OSError):
        inside = path.resolve().parent.is_relative_to(folder.resolve())
        if inside and not path.resolve().parent.is_relative_to((folder / "replay").resolve()):
            raise ConfigError(f"--out {path}: inside the campaign folder {folder}, where only replay/ is for "
                              "replayed scenarios; choose a path outside it or under its replay/")
    if path.is_dir():
        raise ConfigError(f"--out {path}: is a folder; give the scenario file's name")
    if path.exists():
        try:
            first = path.read_text(encoding="utf-8").split("\n", 1)[0]
        except (OSError, UnicodeDecodeError):
            first = ""
        if _MARK not in first:
            raise ConfigError(f"--out {path}: exists and is not a scenario that spacerobot campaign replay wrote; "
                              "it is left as it is: choose another name")
    return path


def replay(out: str | os.PathLike[str], run_id: int, dest: str | os.PathLike[str] | None = None) -> ReplayResult:
    """Replay run ``run_id`` of the campaign in ``out``; the scenario goes to ``dest`` (default
    ``out/replay/run-<id>.toml``)."""
    d = Path(out)
    spec = campaign_spec(d)
    if isinstance(run_id, bool) or not isinstance(run_id, int | np.integer) or not 0 <= run_id < spec.runs:
        raise ConfigError(f"RUN_ID: must be a run of this campaign, 0..{spec.runs - 1}, got {run_id!r}")
    chunk = int(run_id) // spec.chunk_size
    if chunk not in store.finished_chunks(d, spec.n_chunks):
        raise ConfigError(f"run {run_id}: not run yet (chunk {chunk} has no shard); resume the campaign first")
    table = store.read_table(d, [chunk])
    found = table.loc[table["run_id"] == run_id] if "run_id" in table else table.iloc[0:0]
    if found.empty:
        shard = store.shard_path(d, chunk)
        raise ConfigError(f"run {run_id}: its shard {shard} does not hold it (the shard was overwritten or copied); "
                          f"delete the shard and resume the campaign: chunk {chunk} runs again")
    row = found.iloc[0].to_dict()
    draws = [float(row[c.name]) for c in spec.columns]
    expected = spec.draws([int(run_id)])[0]
    if not np.array_equal(np.asarray(draws), expected):
        raise ConfigError(f"run {run_id}: the table's draws differ from the spec's (the folder was changed)")
    raw = spec.variant_raw(int(run_id), draws)
    path = d / "replay" / f"run-{int(run_id):06d}.toml" if dest is None else _user_dest(Path(dest), d)
    said = ", ".join(f"{c.name} = {int(x) if c.is_integer else x!r}" for c, x in zip(spec.columns, draws, strict=True))
    text = (f"# Run {run_id} of campaign {spec.name} ({d}), {_MARK}.\n"
            f"# Draws: {said}\n" + dumps_toml(raw))
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    try:
        sc = loads(text, source=path.name)
    except ConfigError as exc:
        raise ConfigError(f"run {run_id} has status {row['status']!r}: its draws make an invalid scenario "
                          f"({exc}); written to {path}") from None
    metrics = evaluate([sc])[0]
    abs_d = rel_d = 0.0
    for col in ["status_time", *metric_columns(sc.robot.n_dof)]:
        a, b = float(metrics[col]), float(row[col])
        if math.isnan(a) and math.isnan(b):
            continue
        if math.isnan(a) != math.isnan(b):
            abs_d = rel_d = math.inf
            continue
        diff = abs(a - b)
        abs_d = max(abs_d, diff)
        rel_d = max(rel_d, diff / max(1.0, abs(b)))
    return ReplayResult(run_id=int(run_id), path=path, scenario=sc, metrics=metrics, stored=row,
                        max_abs_diff=abs_d, max_rel_diff=rel_d, same_status=metrics["status"] == row["status"])
