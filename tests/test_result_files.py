"""A result is immutable (read-only arrays); its file is lossless and compressed, old uncompressed files still load;
a temporary output folder left by a killed run is removed by the next run into the same destination."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from spacerobot._files import FILE_LIST, OUTPUT_MARKERS, _host_tag, commit_folder, remove_stale_tmp, tmp_sibling
from spacerobot.errors import ConfigError
from spacerobot.result import _ARRAYS, FILE_FORMAT, SimulationResult

ROOT = Path(__file__).resolve().parents[1]


def fake(n: int = 2001, m: int = 3, nz: int = 6) -> SimulationResult:
    t = np.linspace(0.0, 2.0, n)
    q = np.sin(t)[:, None] * np.arange(1, m + 1) + 1e-3 * np.cos(7 * t)[:, None]
    z = np.cumsum(np.full((n, nz), 1e-4), axis=0)
    return SimulationResult(t=t, q=q, dq=np.cos(t)[:, None] * np.ones(m), z=z, qd=np.sin(t)[:, None] * np.ones(m),
                            dqd=np.cos(t)[:, None] * np.ones(m), ddqd=-np.sin(t)[:, None] * np.ones(m),
                            v=50 * np.cos(3 * t)[:, None] * np.ones(m), tau=45 * np.cos(3 * t)[:, None] * np.ones(m),
                            status="ok", status_time=2.0, stats={"n_steps": n}, meta={"controller": {"type": "x"}},
                            state_labels=tuple(f"z{i}" for i in range(nz)))


def _same(a: SimulationResult, b: SimulationResult) -> None:
    for k in _ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert x.tobytes() == y.tobytes(), k  # bit for bit (NaN payloads and -0.0 included)
    assert (a.status, a.status_time, a.message, a.stats, a.meta, a.state_labels) == \
        (b.status, b.status_time, b.message, b.stats, b.meta, b.state_labels)


# -- read-only ------------------------------------------------------------------------------------------------------
def test_every_array_of_a_result_is_read_only_and_the_callers_arrays_keep_their_flags():
    q = np.zeros((5, 3))
    res = SimulationResult(t=np.arange(5.0), q=q, dq=q, z=np.zeros((5, 0)), qd=q, dqd=q, ddqd=q, v=q, tau=q)
    for k in (*_ARRAYS, "e", "de"):
        arr = getattr(res, k)
        assert not arr.flags.writeable, k
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 1.0
    assert q.flags.writeable  # a view was made read-only, not the caller's array
    q[0, 0] = 7.0  # ... which the caller still owns
    assert res.q[0, 0] == 7.0  # (the result shares it: no copy is made)


def test_a_loaded_result_is_read_only_too(tmp_path):
    res = SimulationResult.load(fake().save(tmp_path / "r.npz"))
    assert not any(getattr(res, k).flags.writeable for k in _ARRAYS)


def test_weights_reads_the_nn_state_by_its_labels():
    n, m, nodes = 11, 3, 4
    z = np.arange(n * nodes * m, dtype=float).reshape(n, nodes * m)
    q = np.zeros((n, m))
    labels = tuple(f"W[{a},{b}]" for a in range(nodes) for b in range(m))
    res = SimulationResult(t=np.arange(n, dtype=float), q=q, dq=q, z=z, qd=q, dqd=q, ddqd=q, v=q, tau=q,
                           state_labels=labels)
    W = res.weights()
    assert W.shape == (n, nodes, m) and not W.flags.writeable
    np.testing.assert_array_equal(W[:, 2, 1], z[:, 2 * m + 1])
    # negative controls: other labels, or a missing weight, are not weights
    assert fake(nz=6, m=3).weights() is None
    assert SimulationResult(t=np.arange(n, dtype=float), q=q, dq=q, z=z, qd=q, dqd=q, ddqd=q, v=q, tau=q,
                            state_labels=(*labels[:-1], "W[0,0]")).weights() is None


# -- files ----------------------------------------------------------------------------------------------------------
def test_result_files_are_compressed_and_lossless(tmp_path):
    res = fake()
    q = np.array(res.q)
    q[5, 1], q[6, 1], q[7, 1] = np.nan, -0.0, np.inf
    res = SimulationResult(**{k: getattr(res, k) for k in _ARRAYS if k != "q"}, q=q, status=res.status,
                           status_time=res.status_time, stats=res.stats, meta=res.meta, state_labels=res.state_labels)
    path = res.save(tmp_path / "r.npz")
    with zipfile.ZipFile(path) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    _same(res, SimulationResult.load(path))
    # it is smaller than the same data written uncompressed
    raw = tmp_path / "raw.npz"
    _write_uncompressed(res, raw)
    assert path.stat().st_size < 0.8 * raw.stat().st_size


def _write_uncompressed(res: SimulationResult, path: Path) -> None:
    """A file as spacerobot wrote it before compression (np.savez, same header)."""
    header = {"format": FILE_FORMAT, "status": res.status, "status_time": res.status_time, "message": res.message,
              "stats": res.stats, "meta": res.meta, "state_labels": list(res.state_labels)}
    np.savez(path, header=np.array(json.dumps(header)), **{k: getattr(res, k) for k in _ARRAYS})


def test_old_uncompressed_files_still_load(tmp_path):
    res = fake()
    old = tmp_path / "old.npz"
    _write_uncompressed(res, old)
    with zipfile.ZipFile(old) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}  # really the old layout
    _same(res, SimulationResult.load(old))


# -- stale temporary folders ------------------------------------------------------------------------------------
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _plant(parent: Path, name: str) -> Path:
    d = parent / name
    d.mkdir()
    (d / "runs").mkdir()
    (d / "runs" / "half-written.npz").write_bytes(b"x" * 100)
    return d


def test_a_tmp_folder_of_a_killed_run_is_removed_and_others_are_kept(tmp_path):
    out = tmp_path / "results"
    host = _host_tag()
    stale = _plant(tmp_path, f".results.tmp-{_dead_pid()}-{host}-abc123")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = _plant(tmp_path, f".results.tmp-{sleeper.pid}-{host}-def456")  # a run writing right now
        other_host = _plant(tmp_path, f".results.tmp-{_dead_pid()}-elsewhere{host}-ghi789")
        other_dest = _plant(tmp_path, f".results2.tmp-{_dead_pid()}-{host}-jkl012")  # another destination
        legacy = _plant(tmp_path, ".results.tmp-mno345")  # no owner in the name: cannot tell, so kept
        tmp = tmp_sibling(out)
        assert not stale.exists()
        assert live.exists() and other_host.exists() and other_dest.exists() and legacy.exists()
        assert tmp.exists() and tmp.name.startswith(f".results.tmp-{os.getpid()}-{host}-")
        assert remove_stale_tmp(out) == []  # our own folder is never stale
    finally:
        sleeper.kill()
        sleeper.wait()
    # once its owner is gone, the formerly live folder is stale as well
    assert remove_stale_tmp(out) == [live]


def test_the_next_run_into_the_same_destination_removes_a_killed_runs_tmp_folder(tmp_path):
    """End to end through the CLI: plant what a SIGKILLed run leaves behind, run again, nothing is left."""
    from spacerobot.scenarios import load_shipped

    scenario = tmp_path / "pd_short.toml"
    scenario.write_text(load_shipped("pd").override({"solver.t_final": 0.5}).to_toml(), encoding="utf-8")
    out = tmp_path / "res"
    stale = _plant(tmp_path, f".res.tmp-{_dead_pid()}-{_host_tag()}-zz9")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.run([sys.executable, "-m", "spacerobot.cli", "run", str(scenario), "--no-figures", "--out",
                        str(out)],
                       capture_output=True, text=True, timeout=600, env=env, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    assert not stale.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["pd_short.toml", "res"]
    assert any((out / mk).is_file() for mk in OUTPUT_MARKERS)
    with zipfile.ZipFile(out / "result.npz") as zf:  # the CLI's result file is compressed too
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}


def test_commit_folder_still_replaces_a_spacerobot_folder_whole(tmp_path):
    out = tmp_path / "o"
    prev = tmp_sibling(out)  # a previous run's folder, as commit_folder writes it (with its list of files)
    (prev / "run.json").write_text("{}")
    (prev / "old.txt").write_text("old")
    commit_folder(prev, out)
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text('{"new": 1}')
    commit_folder(tmp, out)
    assert sorted(x.name for x in out.iterdir()) == [FILE_LIST, "run.json"]
    assert sorted(x.name for x in tmp_path.iterdir()) == ["o"]
    assert (out / FILE_LIST).read_text() == "run.json\n"


# -- save and load take the same names; a file that is not a result says what to pass --------------------------
@pytest.mark.parametrize(("given", "written"), [("noext_result", "noext_result.npz"), ("run.dat", "run.dat.npz"),
                                                ("r.npz", "r.npz")])
def test_load_accepts_the_name_save_accepted(tmp_path: Path, given: str, written: str) -> None:
    res = fake(n=11)
    out = res.save(tmp_path / given)
    assert out == tmp_path / written and out.is_file()
    _same(SimulationResult.load(tmp_path / given), res)
    _same(SimulationResult.load(str(tmp_path / given)), res)


def test_a_missing_result_names_both_names_tried(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^no result file at .*nothing \(nor .*nothing\.npz\)$"):
        SimulationResult.load(tmp_path / "nothing")
    with pytest.raises(ConfigError, match=r"^no result file at .*gone\.npz$"):
        SimulationResult.load(tmp_path / "gone.npz")
    fake(n=5).save(tmp_path / "run" / "result.npz")
    with pytest.raises(ConfigError, match=r"run is a folder, not a result file; pass .*run/result\.npz$"):
        SimulationResult.load(tmp_path / "run")
    for nameless in (".", "", "/"):  # a bare ValueError ("PosixPath('.') has an empty name") before
        with pytest.raises(ConfigError, match=r"is a folder, not a result file"):
            SimulationResult.load(nameless)
    fake(n=5).save(tmp_path / "both.npz")
    (tmp_path / "both").mkdir()
    assert SimulationResult.load(tmp_path / "both").t.shape == (5,)  # a folder beside the file save wrote: the file


SCENARIO_TEXT = 'schema_version = 1\nname = "pd_env"\n[solver]\nmethod = "rk4"\n'


@pytest.mark.parametrize(("name", "content", "says"), [
    ("pd_env.toml", SCENARIO_TEXT, r"is a TOML file \(a scenario\?\), not a spacerobot result: run it first with "
                                   r"`spacerobot run .*pd_env\.toml --out DIR`, then pass DIR \(or DIR/result\.npz\)"),
    ("scenario.txt", SCENARIO_TEXT, r"is a TOML file"),
    ("notes.npz", "just some words\n", r"is not a spacerobot result file \(not a \.npz archive\); a result is the "
                                       r"result\.npz that `spacerobot run` writes"),
    ("empty.npz", "", r"is empty"),
])
def test_a_file_that_is_not_a_result_says_what_it_is_not_and_never_suggests_unpickling(
        tmp_path: Path, name: str, content: str, says: str) -> None:
    f = tmp_path / name
    f.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError, match=says) as info:
        SimulationResult.load(f)
    assert "pickle" not in str(info.value) and "\n" not in str(info.value)


def test_foreign_archives_are_refused_without_unpickling(tmp_path: Path) -> None:
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(ConfigError, match=r"a\.npy is a single NumPy array \(\.npy\)"):
        SimulationResult.load(tmp_path / "a.npy")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ConfigError, match=r"is a NumPy \.npz archive but not a spacerobot result file"):
        SimulationResult.load(tmp_path / "other.npz")
    arrays = {k: np.zeros((2, 1)) for k in _ARRAYS}
    np.savez(tmp_path / "objects.npz", header=np.array([{"format": FILE_FORMAT}], dtype=object), **arrays)
    with pytest.raises(ConfigError) as info:
        SimulationResult.load(tmp_path / "objects.npz")
    msg = str(info.value)
    assert "holds pickled Python objects, which are never loaded" in msg and "allow_pickle" not in msg


def test_the_animate_command_on_a_scenario_file_says_to_run_it_first(tmp_path: Path) -> None:
    from cli_in_process import cli

    f = tmp_path / "pd_env.toml"
    f.write_text(SCENARIO_TEXT, encoding="utf-8")
    r = cli("animate", str(f), "-o", str(tmp_path / "x.mp4"))
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and "run it first with `spacerobot run" in r.stderr
    assert "pickle" not in r.stderr and not (tmp_path / "x.mp4").exists()


def test_save_replaces_a_result_but_never_a_file_it_did_not_write(tmp_path):
    from spacerobot.scenarios import load_shipped

    res = load_shipped("pd").override({"solver.t_final": 0.05}).simulate()
    target = tmp_path / "r.npz"
    res.save(target)
    res.save(target)  # a result over a result: replaced (the negative control)
    assert SimulationResult.load(target).t.shape == res.t.shape
    mine = tmp_path / "mine.npz"
    mine.write_text("my data")
    with pytest.raises(ConfigError, match=r"refusing to overwrite .*mine\.npz: it is not a spacerobot result"):
        res.save(mine)
    assert mine.read_text() == "my data"
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(ConfigError, match="it is a folder"):
        res.save(tmp_path / "d.npz")


def test_a_loaded_status_is_the_status_enum_as_before_saving(tmp_path):
    import spacerobot as sr

    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.PD.default(robot), q0=[0.1, 0.2, 0.3], t_final=0.05)
    back = SimulationResult.load(res.save(tmp_path / "r"))
    assert res.status is sr.Status.OK and back.status is sr.Status.OK  # `is` held before saving only


@pytest.mark.parametrize(("meta", "words"), [({"gains": np.arange(3.0)}, "meta must hold JSON data"),
                                             ({"n": {1, 2}}, "meta must hold JSON data"),
                                             (["a", "b"], "meta must be a dict (of JSON data), got list")])
def test_meta_that_cannot_be_saved_is_refused_before_the_run(meta, words):
    import spacerobot as sr

    robot = sr.Robot.paper()
    with pytest.raises(ConfigError) as info:
        sr.simulate(robot, sr.PD.default(robot), q0=[0.1, 0.2, 0.3], t_final=0.05, meta=meta)
    assert words in str(info.value) and "\n" not in str(info.value)
    ok = sr.simulate(robot, sr.PD.default(robot), q0=[0.1, 0.2, 0.3], t_final=0.05, meta={"gains": [1.0, 2.0]})
    assert ok.meta["gains"] == [1.0, 2.0]  # the negative control: JSON data is kept


def test_a_folder_a_kill_moved_aside_mid_commit_is_put_back_by_the_next_run(tmp_path):
    """commit_folder moves the old folder aside, then the new one in: a kill between the two renames made the
    folder vanish, its results hidden in .NAME.old-* for good (found by a user probe). The next run into the same
    destination puts it back first (then replaces it whole, as ever). Only that case leaves the dead process's
    new folder (.NAME.tmp-PID-*) beside the aside one. Negative controls: an aside folder without it (a kill
    during the removal of the old folder, after the new one was in place; then the user deleted the folder) is
    removed, not brought back; a live process's aside folder is left alone."""
    import os

    out = tmp_path / "o"
    prev = tmp_sibling(out)
    (prev / "run.json").write_text('{"earlier": true}')
    commit_folder(prev, out)
    dead = _dead_pid()
    aside = tmp_path / f".o.old-{dead}-{_host_tag()}-k1ll"
    os.replace(out, aside)  # what the kill left: no folder, the old one aside, the new one not yet renamed
    _plant(tmp_path, f".o.tmp-{dead}-{_host_tag()}-new1")
    live = _plant(tmp_path, f".o.old-{os.getppid()}-{_host_tag()}-live")
    tmp = tmp_sibling(out)  # the next run starts
    assert (out / "run.json").read_text() == '{"earlier": true}' and not aside.exists()
    assert live.exists()  # a live process's: maybe mid-commit right now
    (tmp / "run.json").write_text('{"new": true}')
    commit_folder(tmp, out)
    assert (out / "run.json").read_text() == '{"new": true}'
    # a cut removal: the aside folder alone, and the user has deleted the folder since
    cut = tmp_path / f".o.old-{dead}-{_host_tag()}-cut1"
    cut.mkdir()
    (cut / ".spacerobot-files").write_text("run.json\n")
    (cut / "run.json").write_text('{"two runs back": true}')
    import shutil

    shutil.rmtree(out)
    tmp_sibling(out).rmdir()
    assert not out.exists() and not cut.exists()  # not brought back; the garbage is gone


def test_a_damaged_result_file_is_refused_without_leaving_the_file_open(tmp_path):
    """Loading a damaged archive left NumPy's file handle open (a ResourceWarning; found by a user probe). The
    file is now opened by SimulationResult.load itself. Negative control: NumPy's own np.load on the same file
    leaks, so the check can see a leak."""
    import contextlib
    import gc
    import warnings

    import numpy as np

    from spacerobot import ConfigError, SimulationResult

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04garbage")

    def leaks(fn) -> bool:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with contextlib.suppress(Exception):  # the refusal itself is checked below
                fn()
            gc.collect()
        return any(issubclass(w.category, ResourceWarning) for w in seen)

    with pytest.raises(ConfigError, match="is not a spacerobot result file"):
        SimulationResult.load(bad)
    assert not leaks(lambda: SimulationResult.load(bad))
    assert leaks(lambda: np.load(bad, allow_pickle=False))
