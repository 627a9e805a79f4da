"""File safety found by the interruption probe (session 15): nothing a user or a campaign saved is replaced.

1. ``campaign replay DIR RUN --out PATH`` replaced whatever PATH was, the campaign's own manifest.json included
   (every later command then said "manifest.json: damaged"), or the user's notes. A chosen PATH must now end in
   .toml, lie outside the campaign folder's own files (its replay/ is fine), and be new or a scenario an earlier
   replay wrote. The negative controls: a new name, and a second replay onto the first one's file, work.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from spacerobot import campaigns
from spacerobot.errors import ConfigError

SPEC = '''schema_version = 1
name = "tiny"
title = "tiny"
scenario = "pd"
runs = 2
seed = 1
overrides = ["solver.t_final=0.5"]
[[parameter]]
path = "plant.masses[1]"
distribution = "uniform"
low = -0.1
high = 0.1
mode = "relative"
'''


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    home = tmp_path_factory.mktemp("replay")
    (home / "tiny.toml").write_text(SPEC, encoding="utf-8")
    with ThreadPoolExecutor(1) as ex:
        campaigns.run_campaign(home / "tiny.toml", home / "c", executor=ex, report=False)
    return home


def test_replay_refuses_to_replace_what_it_did_not_write(folder: Path) -> None:
    out = folder / "c"
    manifest = (out / "manifest.json").read_bytes()
    notes = folder / "notes.toml"
    notes.write_text("# my notes\n", encoding="utf-8")
    for dest, said in [(out / "manifest.json", "a .toml file"), (folder / "notes.txt", "a .toml file"),
                       (out / "runs" / "x.toml", "inside the campaign folder"),
                       (notes, "is not a scenario that spacerobot campaign replay wrote"),
                       (folder, "a .toml file")]:
        with pytest.raises(ConfigError, match=said):
            campaigns.replay(out, 1, dest)
    assert (out / "manifest.json").read_bytes() == manifest and notes.read_text(encoding="utf-8") == "# my notes\n"
    # negative controls: a new file, the same file again (a replay's own), and the folder's replay/
    first = campaigns.replay(out, 1, folder / "r1.toml")
    assert first.reproduces and first.path.read_text(encoding="utf-8").startswith("# Run 1 of campaign tiny")
    assert campaigns.replay(out, 0, folder / "r1.toml").reproduces
    assert campaigns.replay(out, 0, out / "replay" / "mine.toml").reproduces
    assert campaigns.replay(out, 0, out / "replay" / "sub" / "deeper.toml").reproduces  # under replay/: fine
    assert campaigns.replay(out, 0).path == out / "replay" / "run-000000.toml"


def test_a_folder_left_by_a_creation_that_stopped_before_its_manifest_is_free_again(folder: Path) -> None:
    """2. A full disk (or a kill) between creating ``runs/`` and writing the manifest left a folder that the same
    command then refused for ever ("exists, is not empty and holds no campaign"). The manifest is now written
    first, and such a skeleton (empty ``runs/``, ``evals/``, leftover ``.tmp-*``) counts as free."""
    from spacerobot import tuning
    from spacerobot.campaigns.store import folder_state
    from spacerobot.tuning.store import open_folder as open_tuning

    spec = campaigns.load(folder / "tiny.toml")
    skel = folder / "skel"
    (skel / "runs").mkdir(parents=True)
    (skel / "runs" / ".tmp-abc.parquet").write_bytes(b"half")
    assert folder_state(skel, spec) == "new"
    with ThreadPoolExecutor(1) as ex:
        res = campaigns.run_campaign(spec, skel, executor=ex, report=False)
    assert len(res.table) == 2
    tspec = tuning.load_shipped("pd_uncertain_100nm", budget=4)
    tskel = folder / "tskel"
    (tskel / "runs").mkdir(parents=True)
    (tskel / "evals").mkdir()
    assert open_tuning(tskel, tspec) is False and (tskel / "manifest.json").is_file()
    # negative controls: anything else in the folder is the user's, and refused as before
    for name, mine in [("user1", "runs/data.csv"), ("user2", "notes.txt"), ("user3", "evals/x.parquet")]:
        (folder / name / mine).parent.mkdir(parents=True, exist_ok=True)
        (folder / name / mine).write_text("mine", encoding="utf-8")
        with pytest.raises(ConfigError, match="holds no campaign"):
            folder_state(folder / name, spec)
    with pytest.raises(ConfigError, match="holds no tuning run"):
        open_tuning(folder / "user2", tspec)


def test_a_killed_writes_temporary_file_does_not_block_the_next_run(tmp_path: Path) -> None:
    """3. A SIGKILLed ``spacerobot animate`` left ``.tmp-txa_29ln.mp4`` in the run folder, and the next ``run``
    into it refused, blaming the user ("holds files spacerobot did not write there"). Such a leftover of
    spacerobot's own atomic writes is replaced with the folder; a user's file, even one named like a temporary,
    is still refused (negative controls)."""
    from spacerobot._files import commit_folder, tmp_sibling

    out = tmp_path / "o"
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text("{}")
    commit_folder(tmp, out)
    (out / ".tmp-txa_29ln.mp4").write_bytes(b"half an mp4")
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text('{"new": 1}')
    commit_folder(tmp, out)
    assert sorted(p.name for p in out.iterdir()) == [".spacerobot-files", "run.json"]
    for mine in (".tmp-my-notes.txt", "tmp-abcdefgh.mp4"):
        (out / mine).write_text("mine")
        tmp = tmp_sibling(out)
        (tmp / "run.json").write_text("{}")
        with pytest.raises(ConfigError, match="holds files spacerobot did not write there"):
            commit_folder(tmp, out)
        (out / mine).unlink()


def _full_disk_after(n_ok: int):
    """A writer that works ``n_ok`` times, then fails as a full disk does (ENOSPC, naming its file)."""
    import errno

    calls = {"n": 0}

    def wrap(original):
        def write(out, k, *args):
            calls["n"] += 1
            if calls["n"] > n_ok:
                raise OSError(errno.ENOSPC, "No space left on device", str(out / f"part-{k}.parquet"))
            return original(out, k, *args)
        return write
    return wrap


def test_a_full_disk_stops_a_campaign_and_a_tuning_run_with_one_line_that_says_what_is_kept(
        folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """4. A full disk during a campaign was "spacerobot: error: No space left on device", exit 3: no file named,
    nothing said about the finished chunks or the resume (which works). Now: one line naming the file, what is
    kept and how to go on, exit 2; the same command then resumes (the negative control: with room it completes).
    A read-only folder is refused before any work (it was exit 3 at the first shard)."""
    from cli_in_process import cli
    from spacerobot.campaigns import store as cstore
    from spacerobot.tuning import store as tstore

    (folder / "four.toml").write_text(SPEC.replace("runs = 2", "runs = 4\nchunk_size = 1"), encoding="utf-8")
    monkeypatch.setattr(cstore, "write_shard", _full_disk_after(2)(cstore.write_shard))
    p = cli("campaign", str(folder / "four.toml"), "--out", str(folder / "full"), "--workers", "1", "--no-report")
    assert p.returncode == 2, p.stderr
    line = p.stderr.strip()
    assert "\n" not in line and "No space left on device" in line and "part-" in line, line
    assert "2 of 4 chunks are finished and kept in" in line and "run the same command again to resume" in line
    monkeypatch.undo()
    p = cli("campaign", str(folder / "four.toml"), "--out", str(folder / "full"), "--workers", "1", "--no-report")
    assert p.returncode == 0 and "2 already done" in p.stdout, p.stdout + p.stderr

    monkeypatch.setattr(tstore, "write_batch", _full_disk_after(0)(tstore.write_batch))
    p = cli("tune", "pd_uncertain_100nm", "--out", str(folder / "tfull"), "--budget", "2", "--workers", "1",
            "--no-report")
    assert p.returncode == 2 and "No space left on device" in p.stderr and "0 batches are kept in" in p.stderr, \
        p.stderr

    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    for cmd in (("campaign", str(folder / "four.toml")), ("tune", "pd_uncertain_100nm", "--budget", "2")):
        p = cli(*cmd, "--out", str(folder / "full"))
        assert p.returncode == 2 and "cannot write" in p.stderr and "Permission denied" in p.stderr, p.stderr


def test_the_reproductions_commit_is_spacerobots_not_the_users_repository(tmp_path: Path) -> None:
    """5. An install inside the user's own git repository (its .venv) recorded the user's commit as
    ``spacerobot_commit`` (install probe). Only a work tree that holds the package as src/spacerobot counts."""
    import shutil
    import subprocess

    from spacerobot.experiments import _git_commit

    if shutil.which("git") is None:
        pytest.skip("git is not installed")

    def repo(root: Path, package: Path) -> str:
        package.mkdir(parents=True)
        (package / "__init__.py").write_text("")
        env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
               "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"}
        for cmd in (["init", "-q"], ["add", "-A"], ["commit", "-qm", "x"]):
            subprocess.run(["git", *cmd], cwd=root, check=True, env=env, capture_output=True)
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True, capture_output=True,
                              check=True).stdout.strip()

    user = tmp_path / "userproj"
    repo(user, user / ".venv" / "lib" / "python3.11" / "site-packages" / "spacerobot")
    assert _git_commit(user / ".venv" / "lib" / "python3.11" / "site-packages" / "spacerobot") == "unknown"
    checkout = tmp_path / "spacerobot-checkout"
    head = repo(checkout, checkout / "src" / "spacerobot")
    assert _git_commit(checkout / "src" / "spacerobot") == head  # negative control: spacerobot's own checkout


def test_two_jobs_in_one_folder_the_second_is_refused_while_the_first_runs(folder: Path, tmp_path: Path) -> None:
    """6. Two `spacerobot campaign` processes with one --out both ran every chunk, and the check-then-create of
    the manifest raced between them. A job now holds an advisory lock (``.NAME.lock`` beside the folder) for its
    whole run; a second one is refused in one line naming the holder. The lock ends with its process, also
    after a kill -9 (negative control: the folder is then free)."""
    import os
    import signal
    import subprocess
    import sys

    from spacerobot._manifest import job_lock

    out = tmp_path / "busy"
    with job_lock(out, "campaign"):
        with pytest.raises(ConfigError, match=rf"another campaign is running in it \(process {os.getpid()}\)"):
            campaigns.run_campaign(folder / "tiny.toml", out, report=False)
        with pytest.raises(ConfigError, match="another tuning run is running in it"), job_lock(out, "tuning run"):
            pass
    assert not (tmp_path / ".busy.lock").exists() and not out.exists()  # released, removed, nothing made
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from spacerobot._manifest import job_lock\n"
        f"with job_lock(Path({str(out)!r}), 'campaign'):\n    print('held', flush=True); time.sleep(120)")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"  # type: ignore[union-attr]
        with pytest.raises(ConfigError, match=rf"process {holder.pid}"), job_lock(out, "campaign"):
            pass
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
    with job_lock(out, "campaign"):  # the kill -9 released it
        pass


def test_sessions_say_when_a_report_or_a_search_was_interrupted(folder: Path, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """7. A campaign Ctrl-C'd while writing its report had already recorded its session as "completed", and an
    interrupted tuning run recorded no session at all."""
    from spacerobot import tuning
    from spacerobot.campaigns import report as creport
    from spacerobot.campaigns.store import read_manifest
    from spacerobot.tuning import run as trun
    from spacerobot.tuning.store import read_manifest as read_tuning_manifest

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(creport, "write_report", interrupt)
    with ThreadPoolExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        campaigns.run_campaign(folder / "tiny.toml", tmp_path / "c", executor=ex)
    assert read_manifest(tmp_path / "c")["sessions"][-1]["outcome"] == "interrupted while writing the report"
    monkeypatch.setattr(trun, "run_de", interrupt)
    monkeypatch.setattr(trun, "run_cma", interrupt)
    with ThreadPoolExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        tuning.tune(tuning.load_shipped("pd_uncertain_100nm", budget=2), tmp_path / "t", executor=ex)
    assert read_tuning_manifest(tmp_path / "t")["sessions"][-1]["outcome"] == "interrupted"
    monkeypatch.undo()  # negative control: uninterrupted, the sessions say completed
    with ThreadPoolExecutor(1) as ex:
        campaigns.run_campaign(folder / "tiny.toml", tmp_path / "c", executor=ex, report=False)
    assert read_manifest(tmp_path / "c")["sessions"][-1]["outcome"] == "completed"


def test_the_job_lock_is_the_real_folders_whatever_the_path_says(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Re-probe: ``--out .`` put the lock inside the folder (so it was 'not empty' and refused), and a symlinked
    alias or a folder whose parent did not exist yet slipped past the lock: two campaigns ran every chunk."""
    import os

    from spacerobot._manifest import job_lock

    (tmp_path / "dot").mkdir()
    monkeypatch.chdir(tmp_path / "dot")
    with job_lock(Path("."), "campaign"):
        assert list((tmp_path / "dot").iterdir()) == [] and (tmp_path / ".dot.lock").is_file()
        with pytest.raises(ConfigError, match="is running in it"), job_lock(tmp_path / "dot", "x"):
            pass
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "alias")
    with job_lock(tmp_path / "real", "campaign"), pytest.raises(ConfigError, match="is running in it"), \
            job_lock(tmp_path / "alias", "x"):
        pass
    deep = tmp_path / "not" / "yet" / "c"
    with job_lock(deep, "campaign"), pytest.raises(ConfigError, match="is running in it"), job_lock(deep, "x"):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alias", "dot", "not", "real"]  # no lock left


def test_the_start_up_handler_is_only_the_commands_and_only_while_it_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """Re-probe: spawned pool workers inherit the command's sys.argv and set the start-up handler too (a Ctrl-C
    then printed 'interrupted while starting' from a worker), and cli.main's restore at its end brought the
    handler back (a Ctrl-C after the command said 'interrupted while starting', exit 130)."""
    import multiprocessing
    import signal
    import sys

    from spacerobot import _start_guard

    monkeypatch.setattr(sys, "argv", ["/venv/bin/spacerobot", "run", "pd"])
    assert _start_guard.running_as_cli()
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())  # as in a pool's worker
    assert not _start_guard.running_as_cli()
    previous = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, _start_guard._interrupted)
        _start_guard.uninstall()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        mine = lambda signum, frame: None  # noqa: E731
        signal.signal(signal.SIGINT, mine)
        _start_guard.uninstall()  # negative control: another handler is left alone
        assert signal.getsignal(signal.SIGINT) is mine
    finally:
        signal.signal(signal.SIGINT, previous)
