"""The campaign folder across sessions: another run count (extend where the design allows it, a one-line refusal
that says the run count differs where it does not), a damaged shard (one line naming it), the manifest's
sessions (an interrupted one too) and title, and messages worded for both the CLI and Python.

Tiny campaigns (PD, rk4, 0.1 s) on a thread pool in this process."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

from cli_in_process import cli as cli_here
from spacerobot import campaigns
from spacerobot.campaigns import run_campaign
from spacerobot.errors import ConfigError

BASE = {
    "schema_version": 1, "name": "folder", "title": "folder test", "scenario": "pd", "runs": 4, "seed": 5,
    "chunk_size": 2, "requirement": "ok and max(peak_torque) < 2000",
    "solver": {"method": "rk4", "t_final": 0.1},
    "parameter": [{"path": "plant.masses[1]", "distribution": "uniform", "low": -0.2, "high": 0.2,
                   "mode": "relative"},
                  {"path": "initial.dq0[1]", "distribution": "normal", "std": 1.0, "mode": "absolute"}],
}


def _run(out: Path, runs: int | None = None, **changes) -> campaigns.CampaignResult:
    sp = campaigns.from_dict({**BASE, **changes})
    with ThreadPoolExecutor(2) as ex:
        return run_campaign(sp, out, executor=ex, runs=runs, report=False)


@pytest.mark.parametrize("sampling", ["random", "sobol"])
def test_a_larger_run_count_extends_the_folder_where_the_first_runs_are_the_same(tmp_path: Path,
                                                                                 sampling: str) -> None:
    small = _run(tmp_path / "c", runs=5, sampling=sampling)  # chunks of 2: the last chunk holds one run
    assert small.chunks_run == 3
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "c" / "runs").iterdir()}
    big = _run(tmp_path / "c", runs=8, sampling=sampling)
    assert big.chunks_skipped == 2 and big.chunks_run == 2  # chunk 2 (1 row of 2) is run again, chunk 3 is new
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "c" / "runs").iterdir()}
    assert {k: after[k] for k in ("chunk-00000.parquet", "chunk-00001.parquet")} == \
        {k: before[k] for k in ("chunk-00000.parquet", "chunk-00001.parquet")}
    fresh = _run(tmp_path / "fresh", runs=8, sampling=sampling)
    pd.testing.assert_frame_equal(big.table, fresh.table)
    pd.testing.assert_frame_equal(big.table.iloc[:5], small.table)
    m = campaigns.read_manifest(tmp_path / "c")
    assert m["runs"] == 8 and m["spec"]["runs"] == 8 and len(m["chunks"]) == 4 and m["spec_hash"] == fresh.spec.hash
    assert m["extended"][0]["from_runs"] == 5 and m["extended"][0]["to_runs"] == 8
    # and the CLI resumes it with nothing to do at the new count
    again = _run(tmp_path / "c", runs=8, sampling=sampling)
    assert again.chunks_run == 0 and again.chunks_skipped == 4


def test_a_smaller_run_count_is_refused_saying_so(tmp_path: Path) -> None:
    _run(tmp_path / "c")
    with pytest.raises(ConfigError) as exc:
        _run(tmp_path / "c", runs=2)
    msg = str(exc.value)
    assert "\n" not in msg and "with 4 runs and this one has 2" in msg and "run count is all that differs" in msg
    assert "drop finished runs" in msg and "different spec" not in msg


@pytest.mark.parametrize("changes, why", [
    ({"sampling": "lhs"}, "a Latin hypercube"),
    ({"grid": [{"path": "controller.kp[1]", "mode": "scale", "values": [0.5, 1.0]}]}, "grid point i // (runs"),
])
def test_another_run_count_is_refused_where_it_changes_the_runs(tmp_path: Path, changes: dict, why: str) -> None:
    _run(tmp_path / "c", **changes)
    with pytest.raises(ConfigError) as exc:
        _run(tmp_path / "c", runs=8, **changes)
    msg = str(exc.value)
    assert "\n" not in msg and "the run count is all that differs" in msg and why in msg, msg
    assert "use another folder, or runs = 4" in msg
    p = cli_here("campaign", *_spec_file(tmp_path, **changes), "--out", str(tmp_path / "c"), "--runs", "8")
    assert p.returncode == 2 and why in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def _spec_file(tmp: Path, **changes) -> list[str]:
    """BASE with ``changes`` as a TOML file (for the command line); returns [its path]."""
    d = {**BASE, **changes}

    def val(v: object) -> str:
        return json.dumps(v)  # numbers, strings and lists of them are the same in TOML

    lines = [f"{k} = {val(v)}" for k, v in d.items() if not isinstance(v, dict | list) or k == "overrides"]
    lines += ["[solver]", *(f"{k} = {val(v)}" for k, v in d["solver"].items())]
    for kind in ("parameter", "grid"):
        for item in d.get(kind, []):
            lines += [f"[[{kind}]]", *(f"{k} = {val(v)}" for k, v in item.items())]
    p = tmp / "spec.toml"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [str(p)]


def test_a_damaged_shard_is_one_line_naming_it_and_deleting_it_recovers(tmp_path: Path) -> None:
    ref = _run(tmp_path / "c")
    shard = tmp_path / "c" / "runs" / "chunk-00001.parquet"
    shard.write_bytes(shard.read_bytes()[:300])
    for attempt in (lambda: _run(tmp_path / "c"), lambda: campaigns.read_table(tmp_path / "c")):
        with pytest.raises(ConfigError) as exc:
            attempt()
        msg = str(exc.value)
        assert "\n" not in msg and str(shard) in msg and "damaged shard" in msg and "runs chunk 1 again" in msg, msg
    shard.unlink()
    res = _run(tmp_path / "c")
    assert res.chunks_run == 1
    pd.testing.assert_frame_equal(res.table, ref.table)


def test_an_interrupted_session_is_in_the_manifest(tmp_path: Path) -> None:
    calls = []

    def progress(done: int, total: int) -> None:
        calls.append(done)
        if len(calls) == 2:  # after the first finished chunk
            raise KeyboardInterrupt

    sp = campaigns.from_dict(BASE)
    with ThreadPoolExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        run_campaign(sp, tmp_path / "c", executor=ex, report=False, progress=progress)
    sessions = campaigns.read_manifest(tmp_path / "c")["sessions"]
    assert len(sessions) == 1 and sessions[0]["outcome"] == "interrupted" and sessions[0]["chunks_run"] >= 1
    _run(tmp_path / "c")
    sessions = campaigns.read_manifest(tmp_path / "c")["sessions"]
    assert [s["outcome"] for s in sessions] == ["interrupted", "completed"]
    assert sum(s["chunks_run"] for s in sessions) == 2


def test_a_retitled_resume_updates_the_manifest_title_and_python_errors_name_the_out_folder(tmp_path: Path) -> None:
    _run(tmp_path / "c")
    _run(tmp_path / "c", title="renamed", description="now with a description")
    m = campaigns.read_manifest(tmp_path / "c")
    assert m["title"] == "renamed" and m["spec"]["title"] == "renamed"
    assert m["spec"]["description"] == "now with a description"
    assert campaigns.campaign_spec(tmp_path / "c").title == "renamed"  # replay's view agrees, hash unchanged
    with pytest.raises(ConfigError) as exc:
        _run(tmp_path / "c", seed=6)
    msg = str(exc.value)
    assert msg.startswith(f"out folder {tmp_path / 'c'} holds campaign 'folder' with a different spec"), msg
    assert "; it differs in seed)" in msg  # what differs, not only two hashes
    assert "--out" not in msg
    with pytest.raises(ConfigError, match=r"it differs in chunk_size, requirement\)"):
        _run(tmp_path / "c", chunk_size=1, requirement="ok")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x").write_text("x")
    with pytest.raises(ConfigError, match=r"^out folder .*junk: exists, is not empty and holds no campaign"):
        _run(tmp_path / "junk")
    json.loads((tmp_path / "c" / "manifest.json").read_text())  # still valid JSON


def test_a_resume_with_nothing_to_run_says_so_and_the_rk4_report_shows_no_tolerances(tmp_path: Path) -> None:
    spec = _spec_file(tmp_path)
    _run(tmp_path / "c")
    p = cli_here("campaign", *spec, "--out", str(tmp_path / "c"))  # nothing to run: no pool is started
    assert p.returncode == 0, p.stderr
    assert "nothing to run: all 2 chunks were already done" in p.stdout and "ran 0 chunks" not in p.stdout
    page = (tmp_path / "c" / "report.html").read_text(encoding="utf-8")
    line = page.split("<td>integrator</td><td>", 1)[1].split("</td>", 1)[0]
    assert line.startswith("rk4, dt ") and "rtol" not in line and "None" not in line, line
    res = _run(tmp_path / "d", solver={"method": "dopri5", "t_final": 0.1})
    from spacerobot.campaigns.report import write_report

    page = write_report(tmp_path / "d", res.spec, res.table).read_text(encoding="utf-8")
    line = page.split("<td>integrator</td><td>", 1)[1].split("</td>", 1)[0]
    assert line.startswith("dopri5, rtol 1e-06, atol 1e-08, t_final 0.1 s"), line


def test_a_shard_copied_over_another_or_a_stray_file_is_refused_before_anything_runs(tmp_path: Path) -> None:
    """A valid shard copied over another ran every missing chunk, then 'internal error (RuntimeError)', and replay
    was an IndexError; a stray .parquet in runs/ was read into the table. Both are now one line naming the file,
    before any chunk runs; deleting it recovers (the negative control)."""
    from spacerobot.campaigns.replayer import replay

    ref = _run(tmp_path / "ref")
    out = tmp_path / "c"
    _run(out)
    runs = out / "runs"
    (runs / "chunk-00001.parquet").write_bytes((runs / "chunk-00000.parquet").read_bytes())
    with pytest.raises(ConfigError, match=r"chunk-00001.parquet: holds runs 0..1, but chunk 1 is runs 2..3"):
        _run(out)
    with pytest.raises(ConfigError, match=r"run 2: its shard .*chunk-00001.parquet does not hold it"):
        replay(out, 2)
    (runs / "chunk-00001.parquet").unlink()
    pd.testing.assert_frame_equal(_run(out).table, ref.table)
    (runs / ".tmp-k1ll3d.parquet").write_bytes(b"half a shard")  # a killed run's temporary: not a stray file
    assert _run(out).chunks_run == 0
    (runs / "notes.parquet").write_bytes((runs / "chunk-00000.parquet").read_bytes())
    with pytest.raises(ConfigError, match=r"holds files that are not shards of this campaign \(notes.parquet"):
        _run(out)


def test_no_report_removes_an_earlier_report_that_no_longer_describes_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "c"
    _run(out, runs=4)
    (out / "report.html").write_text("<html>4 runs</html>")  # as an earlier session without --no-report left it
    _run(out, runs=6)  # extended, --no-report: the 4-run report would contradict the 6-run table
    assert not (out / "report.html").exists()


def test_an_extension_that_stops_leaves_no_report_of_the_smaller_campaign(tmp_path: Path) -> None:
    """A --runs extension stopped by Ctrl-C left the smaller campaign's report.html beside a table that had grown,
    reading as the finished result (found by a user probe). A session with chunks to run removes it first; the
    negative control: a session with nothing to run, stopped the same way, keeps it."""
    sp = campaigns.from_dict(BASE)
    report = tmp_path / "c" / "report.html"

    class StopError(Exception):
        pass

    def stop_at_once(done: int, total: int) -> None:  # the first progress call, before any new chunk
        raise StopError

    def run(runs: int, progress=None) -> None:
        with ThreadPoolExecutor(2) as ex:
            run_campaign(sp, tmp_path / "c", executor=ex, runs=runs, report=True, progress=progress)

    run(5)
    assert report.is_file()
    with pytest.raises(StopError):
        run(8, stop_at_once)
    assert not report.exists()
    run(8)
    assert report.is_file()
    with pytest.raises(StopError):
        run(8, stop_at_once)  # nothing to run: the report still describes the folder
    assert report.is_file()


def test_a_shard_copied_from_another_campaign_with_the_same_chunking_is_refused(tmp_path: Path) -> None:
    """Only the run ids were checked: a shard of another campaign (another seed, the same chunks) copied into a
    finished folder was taken in, the rerun said "nothing to run" and the table mixed two campaigns (found by a
    user probe). Its draws now tell. Negative control: the folder's own shard put back resumes with nothing to
    run and the same table."""
    import shutil

    mine = _run(tmp_path / "mine")
    _run(tmp_path / "other", seed=6)
    shard = tmp_path / "mine" / "runs" / "chunk-00001.parquet"
    kept = tmp_path / "kept.parquet"
    shutil.copy(shard, kept)
    shutil.copy(tmp_path / "other" / "runs" / "chunk-00001.parquet", shard)
    with pytest.raises(ConfigError, match=r"chunk-00001\.parquet: holds runs 2\.\.3 with other draws than this "
                                          r"campaign's \(the shard was copied from another campaign\); delete it"):
        _run(tmp_path / "mine")
    shutil.copy(kept, shard)
    again = _run(tmp_path / "mine")
    assert again.chunks_run == 0
    pd.testing.assert_frame_equal(again.table, mine.table)
