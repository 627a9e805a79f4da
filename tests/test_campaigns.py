"""Monte Carlo campaigns: sampling, requirements, determinism (seed, workers, Dask), kill and resume, the spec hash
guard, replay to 1e-9, failed runs as rows, the report, and one-line errors with exit 2 for bad specs.

CI-sized: PD on the paper's robot for 1.5 s with dopri5 (tens of milliseconds per run), a few dozen runs.
Campaigns, Ctrl-C and the scheduler check go through the command line in subprocesses; bad specs, the hash guard
and list/show call its ``main`` in this process (tests/cli_in_process.py; test_cli.py checks it against the
console script).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from cli_in_process import cli as cli_here
from spacerobot import campaigns
from spacerobot.campaigns import run_campaign
from spacerobot.campaigns.report import binomial_interval
from spacerobot.campaigns.requirement import parse_requirement
from spacerobot.campaigns.sampling import Distribution, design, uniforms
from spacerobot.errors import ConfigError

ENV = {**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}
COORDS = ("base", "joint1", "joint2")

SPEC = """
schema_version = 1
name = "pd_test"
title = "PD, test campaign"
scenario = "pd"
runs = {runs}
seed = {seed}
chunk_size = {chunk}
requirement = "ok and max(peak_torque) < {limit}"

[solver]
t_final = 1.5
state_limit = 14.0

[[parameter]]
path = "plant.masses"
distribution = "uniform"
mode = "relative"
low = -0.2
high = 0.2

[[parameter]]
name = "dead_zone"
path = ["dead_zone.b_right", "-dead_zone.b_left"]
shared = true
distribution = "uniform"
mode = "absolute"
low = 2.0
high = 10.0

[[parameter]]
path = "initial.dq0[1]"
distribution = "normal"
mode = "absolute"
std = 15.0
"""
LIMIT = 1000.0  # between the runs' max(peak_torque) (900 to 2000 N m here): a mix of met and failed


def write_spec(tmp: Path, name: str = "spec.toml", *, runs: int = 24, seed: int = 7, chunk: int = 4,
               limit: float = LIMIT, extra: str = "") -> Path:
    p = tmp / name
    p.write_text(SPEC.format(runs=runs, seed=seed, chunk=chunk, limit=limit) + extra, encoding="utf-8")
    return p


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spacerobot.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV, check=False)


def one_error_line(p: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("spacerobot: error: "), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, Path, pd.DataFrame]:
    """An uninterrupted run on the built-in pool with 2 workers: (spec file, folder, table)."""
    tmp = tmp_path_factory.mktemp("camp")
    spec = write_spec(tmp)
    out = tmp / "ref"
    res = run_campaign(spec, out, workers=2)
    return spec, out, res.table


# -- sampling ------------------------------------------------------------------------------------------------------
def test_distributions_by_inverse_cdf_match_scipy_and_bounds():
    u = np.linspace(0.001, 0.999, 999)
    d = Distribution.make("uniform", {"low": 2.0, "high": 10.0}, "p")
    assert np.allclose(d.ppf(u), 2.0 + 8.0 * u)
    d = Distribution.make("normal", {"std": 0.5, "mean": 1.0}, "p")
    assert np.allclose(d.ppf(u), 1.0 + 0.5 * stats.norm.ppf(u))
    d = Distribution.make("lognormal", {"sigma": 0.2}, "p")
    assert np.allclose(np.log(d.ppf(u)), 0.2 * stats.norm.ppf(u))  # log of a log-normal is normal
    d = Distribution.make("truncnormal", {"std": 1.0, "low": -0.5, "high": 2.0}, "p")
    x = d.ppf(np.random.default_rng(0).random(20000))
    assert x.min() >= -0.5 and x.max() <= 2.0
    # an independent computation of the truncated mean: E[X] = (phi(a) - phi(b)) / (Phi(b) - Phi(a))
    a, b = -0.5, 2.0
    mean = (stats.norm.pdf(a) - stats.norm.pdf(b)) / (stats.norm.cdf(b) - stats.norm.cdf(a))
    assert abs(x.mean() - mean) < 0.02
    assert abs(x.mean()) > 0.1  # negative control: it is not the untruncated mean 0


def test_random_draws_depend_on_seed_and_run_id_only():
    u_all = uniforms("random", 5, range(100), 3, 100)
    assert np.array_equal(uniforms("random", 5, [17, 3], 3, 100), u_all[[17, 3]])
    assert np.array_equal(uniforms("random", 5, range(10), 3, 10), u_all[:10])  # more runs: the same first ones
    assert not np.array_equal(uniforms("random", 6, range(10), 3, 10), u_all[:10])


@pytest.mark.parametrize("sampling", ["lhs", "sobol"])
def test_designs_are_stratified_and_subset_independent(sampling):
    n = 64
    u = uniforms(sampling, 1, range(n), 2, n)
    assert np.array_equal(uniforms(sampling, 1, [5, 40], 2, n), u[[5, 40]])
    for k in range(2):  # every one of the n strata [i/n, (i+1)/n) holds exactly one point per dimension
        assert np.array_equal(np.sort(np.floor(u[:, k] * n)), np.arange(n))
    plain = uniforms("random", 1, range(n), 2, n)  # negative control: plain random draws are not stratified
    assert not all(np.array_equal(np.sort(np.floor(plain[:, k] * n)), np.arange(n)) for k in range(2))


def test_grid_design_is_the_full_product_first_axis_slowest():
    axes = [(1.0, 2.0), (10.0, 20.0, 30.0)]
    x = design("random", 0, range(6), 6, [], axes)
    assert x.tolist() == [[1, 10], [1, 20], [1, 30], [2, 10], [2, 20], [2, 30]]


# -- requirement -----------------------------------------------------------------------------------------------
def _table(**cols) -> dict:
    n = len(next(iter(cols.values())))
    t = {"status": cols.pop("status", ["ok"] * n), "status_time": cols.pop("status_time", [30.0] * n)}
    for name, per in cols.items():
        for j, c in enumerate(COORDS):
            t[f"{name}.{c}"] = [row[j] for row in per]
    return t


def test_requirement_semantics_every_coordinate_and_nan_fails():
    t = _table(peak_torque=[[50, 60, 70], [50, 160, 70], [50, math.nan, 70]],
               in_funnel_after_ts=[[1, 1, 1], [1, 1, 1], [1, 0, 1]],
               status=["ok", "ok", "diverged"])
    assert parse_requirement("peak_torque <= 100", COORDS).evaluate(t).tolist() == [True, False, False]
    assert parse_requirement("max(peak_torque) > 100", COORDS).evaluate(t).tolist() == [False, True, False]
    assert parse_requirement("peak_torque.joint2 < 100", COORDS).evaluate(t).tolist() == [True, True, True]
    req = parse_requirement("ok and in_funnel_after_ts and peak_torque <= 100", COORDS)
    assert req.evaluate(t).tolist() == [True, False, False]
    assert parse_requirement("not ok or true", COORDS).evaluate(t).tolist() == [True, True, True]


@pytest.mark.parametrize("text, key", [
    ("peak_tau <= 100", "unknown name 'peak_tau'"),
    ("peak_torque.joint5 < 1", "no coordinate 'joint5'"),
    ("peak_torque", "is a number, not true/false"),
    ("peak_torque ** 2 < 1", "only + - * /"),
    ("ok and (", "is not an expression"),
    ("__import__('os')", "the functions are max(x)"),
    ("ok and status[0] == 1", "not allowed"),
])
def test_requirement_errors_are_one_line(text, key):
    with pytest.raises(ConfigError, match=re.escape(key)) as exc:
        parse_requirement(text, COORDS)
    assert "\n" not in str(exc.value)


# -- the spec ----------------------------------------------------------------------------------------------------------
def test_columns_modes_and_signed_targets(tmp_path):
    sp = campaigns.load(write_spec(tmp_path))
    assert [c.name for c in sp.columns] == ["plant.masses[0]", "plant.masses[1]", "plant.masses[2]", "dead_zone",
                                            "initial.dq0[1]"]
    raw = sp.variant_raw(0, [0.1, -0.2, 0.0, 3.5, 2.0])
    base = sp.base_raw
    assert raw["robot"]["masses"] == [base["robot"]["masses"][0] * 1.1, base["robot"]["masses"][1] * 0.8,
                                      base["robot"]["masses"][2]]
    assert raw["actuator"]["dead_zone"]["b_right"] == [3.5] * 3
    assert raw["actuator"]["dead_zone"]["b_left"] == [-3.5] * 3
    assert raw["initial_state"]["dq0"] == [0.0, 2.0, 0.0]
    assert raw["controller"] == base["controller"]  # untouched
    assert sp.base.solver.method == "dopri5" and sp.base.solver.record_dt == 0.01  # the campaign defaults


# -- runs: determinism, resume, guard, Dask, replay ------------------------------------------------------------
def test_same_seed_gives_equal_tables_on_one_and_two_workers(reference, tmp_path):
    spec, _, ref = reference
    res = run_campaign(spec, tmp_path / "one", workers=1)
    pd.testing.assert_frame_equal(res.table, ref)
    assert len(ref) == 24 and ref["run_id"].tolist() == list(range(24))
    other = run_campaign(write_spec(tmp_path, "seed8.toml", seed=8), tmp_path / "seed8", workers=1, report=False)
    assert not np.array_equal(other.table["dead_zone"], ref["dead_zone"])  # negative control: the seed matters
    disk = pd.read_parquet(reference[1] / "runs")  # the way of reading the table
    pd.testing.assert_frame_equal(disk.sort_values("run_id").reset_index(drop=True), ref)


def test_failed_runs_are_rows_with_status_and_time(reference):
    _, out, ref = reference
    assert set(ref["status"]) <= {"ok", "diverged"}
    div = ref[ref["status"] == "diverged"]
    assert len(div) > 0 and (ref["status"] == "ok").sum() > 0  # the spec's big dq0 draws make some diverge
    assert (div["status_time"] < 1.5).all() and not div["success"].any()
    assert div["message"].str.contains("diverged at t =").all()
    ok = ref[ref["status"] == "ok"]
    assert (ok["status_time"] == 1.5).all()
    assert 0 < ref["success"].sum() < len(ref)
    # success re-derived from the stored metrics by hand (not by the requirement code)
    peak = ref[[f"peak_torque.{c}" for c in COORDS]].max(axis=1)
    assert ref["success"].tolist() == ((ref["status"] == "ok") & (peak < LIMIT)).tolist()
    m = json.loads((out / "manifest.json").read_text())
    assert m["runs"] == 24 and len(m["chunks"]) == 6 and m["spec_hash"] == campaigns.load(reference[0]).hash


def test_invalid_draws_are_rows(tmp_path):
    extra = ('\n[[parameter]]\npath = "plant.inertias[2]"\ndistribution = "uniform"\nmode = "offset"\n'
             'low = -3.0\nhigh = 1.0\n')
    res = run_campaign(write_spec(tmp_path, extra=extra, runs=8, chunk=8), tmp_path / "inv", workers=1,
                       report=False)
    bad = res.table[res.table["status"] == "invalid"]
    assert len(bad) > 0 and (res.table["plant.inertias[2]"] < -1.5).sum() == len(bad)  # inertia 1.5 + x <= 0
    assert bad["message"].str.contains("inertias").all() and bad["rmse.base"].isna().all()
    assert (bad["n_steps"] == -1).all() and not bad["success"].any()


def test_kill_mid_run_then_resume_equals_uninterrupted(reference, tmp_path):
    spec, _, ref = reference
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "spacerobot.cli", "campaign", str(spec), "--out", str(out),
                             "--workers", "1"], env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 300
    try:
        while time.time() < deadline and not list((out / "runs").glob("chunk-*.parquet")):
            assert proc.poll() is None, "the campaign ended before a shard was written"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    shards = sorted((out / "runs").glob("chunk-*.parquet"))
    assert 1 <= len(shards) < 6, "the kill came too late to test a resume"
    p = cli("campaign", str(spec), "--out", str(out), "--workers", "1", "--no-report")
    assert p.returncode == 0, p.stderr
    assert f"({len(shards)} already done)" in p.stdout
    table = campaigns.read_table(out)
    pd.testing.assert_frame_equal(table, ref)
    assert not list((out / "runs").glob(".tmp-*"))
    assert "no report (--no-report)" in p.stdout and not (out / "report.html").exists()
    p = cli_here("campaign", str(spec), "--out", str(out))  # nothing left to run: the report only
    assert p.returncode == 0 and (out / "report.html").stat().st_size > 10_000
    assert "nothing to run: all 6 chunks were already done" in p.stdout and "ran 0 chunks" not in p.stdout


def test_ctrl_c_keeps_finished_shards_and_a_larger_campaign_extends_a_smaller_one(reference, tmp_path):
    """SIGINT to the whole process group (as a terminal's Ctrl-C): exit 130, one line saying what is kept; the
    same command resumes. With random sampling, 48 runs start with the 24 runs of the reference campaign."""
    spec, _, ref = reference
    out = tmp_path / "int"
    args = ["campaign", str(spec), "--out", str(out), "--workers", "2", "--runs", "48"]
    proc = subprocess.Popen([sys.executable, "-m", "spacerobot.cli", *args], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and not list((out / "runs").glob("chunk-*.parquet")):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "chunks are finished and kept in" in err and "run the same command again to resume" in err
    assert [ln for ln in err.splitlines() if ln.startswith("spacerobot:")] == [  # that line only: not also
        next(ln for ln in err.splitlines() if "chunks are finished" in ln)]     # "the folder was left as it was"
    kept = len(list((out / "runs").glob("chunk-*.parquet")))
    assert 1 <= kept < 12
    p = cli(*args)
    assert p.returncode == 0 and f"({kept} already done)" in p.stdout, p.stderr
    table = campaigns.read_table(out)
    assert table["run_id"].tolist() == list(range(48))
    pd.testing.assert_frame_equal(table.iloc[:24], ref)


def _abort_rounds(release, rounds: int, stop_at_first: bool) -> tuple[int, list[str]]:
    """Start the built-in pool, keep it busy, abort it with ``release``; count the rounds in which a thread died."""
    import threading
    from concurrent.futures import as_completed

    from spacerobot.campaigns.engines import engine

    died: list[str] = []
    hook, threading.excepthook = threading.excepthook, lambda a: died.append(f"{a.exc_type.__name__}: {a.exc_value}")
    bad, not_done = 0, []
    try:
        for _ in range(rounds):
            before = len(died)
            eng = engine(None, 2, None, 10.0)
            futures = [eng.executor.submit(time.sleep, 0.02) for _ in range(200)]
            next(as_completed(futures))
            release(eng, futures)
            time.sleep(0.2)  # a thread that outlives release() has time to fail
            not_done += [f for f in futures if not f.done()]
            bad += len(died) > before
            if bad and stop_at_first:
                break
    finally:
        threading.excepthook = hook
    return bad, died + [f"{len(not_done)} futures not done"] * bool(not_done)


_NO_GUARD = """
import spacerobot as sr
from spacerobot import campaigns
sp = campaigns.from_dict({"schema_version": 1, "name": "x", "title": "x", "scenario": "pd", "runs": 2,
                          "chunk_size": 1, "solver": {"method": "rk4", "t_final": 0.1},
                          "parameter": [{"path": "plant.masses[1]", "distribution": "uniform", "low": -0.1,
                                         "high": 0.1, "mode": "relative"}]})
sr.run_campaign(sp, out="o", workers=1, report=False)
"""


def test_a_script_without_the_main_guard_is_told_why_its_pool_broke(tmp_path):
    """The commonest mistake with a spawned pool: the error names the guard (and an out-of-memory kill), not only
    "BrokenProcessPool"; other failures get no such sentence."""
    from concurrent.futures.process import BrokenProcessPool

    from spacerobot.campaigns.engines import failure_hint

    script = tmp_path / "no_guard.py"
    script.write_text(_NO_GUARD, encoding="utf-8")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       env=ENV, check=False)
    assert p.returncode != 0
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("spacerobot.errors.WorkersLostError: chunk ") and "BrokenProcessPool" in last, last
    assert 'if __name__ == "__main__":' in last and "out of memory" in last, last
    assert failure_hint(BrokenProcessPool("x")) and failure_hint(ValueError("x")) == ""  # the negative control


def test_aborting_the_pool_ends_every_future_and_no_thread_dies():
    """Ctrl-C's path (Engine.release when aborting): every future is done and the pool's thread does not die with
    CPython 3.11's InvalidStateError (cpython#107219), which printed a traceback after the one-line message.
    Negative control: cancelling the futures before closing, as before, makes the thread die (64 % of rounds)."""
    bad, died = _abort_rounds(lambda eng, futures: eng.release(futures, aborting=True), rounds=3,
                              stop_at_first=False)
    assert bad == 0 and not died, died

    def cancel_then_close(eng, futures):
        for fut in futures:
            fut.cancel()
        eng.close(True)

    if sys.version_info < (3, 12):  # fixed upstream: the control only fails where the bug exists
        bad, died = _abort_rounds(cancel_then_close, rounds=12, stop_at_first=True)
        assert bad == 1 and any("InvalidStateError" in d for d in died), died


def test_spec_hash_guard_refuses_a_different_spec(reference, tmp_path):
    _, out, _ = reference
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    other = write_spec(tmp_path, seed=8)
    with pytest.raises(ConfigError, match="different spec"):
        run_campaign(other, out)
    p = cli_here("campaign", str(other), "--out", str(out))
    assert p.returncode == 2 and "holds campaign 'pd_test' with a different spec" in one_error_line(p)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == before
    # the same spec resumes (nothing to do) and changing only the title is allowed (in a copy: report=False
    # removes the folder's report, which the module's other tests read)
    retitled = reference[0].read_text().replace('title = "PD, test campaign"', 'title = "renamed"')
    (tmp_path / "retitled.toml").write_text(retitled)
    shutil.copytree(out, tmp_path / "copy")
    res = run_campaign(tmp_path / "retitled.toml", tmp_path / "copy", report=False)
    assert res.chunks_run == 0 and res.chunks_skipped == 6


def test_dask_local_cluster_equals_the_pool(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec, _, ref = reference
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            res = run_campaign(spec, tmp_path / "dask-exec", executor=client.get_executor(pure=False), report=False)
        pd.testing.assert_frame_equal(res.table, ref)
        res2 = run_campaign(spec, tmp_path / "dask-addr", scheduler=cluster.scheduler_address, report=False)
        assert res2.executor.startswith("Dask cluster tcp://")
        pd.testing.assert_frame_equal(res2.table, ref)


def test_worst_case_replay_reproduces_its_metrics(reference, tmp_path):
    _, out, ref = reference
    worst = ref[~ref["success"] & (ref["status"] == "ok")].sort_values("peak_torque.base").iloc[-1]
    r = campaigns.replay(out, int(worst["run_id"]), tmp_path / "worst.toml")
    assert r.reproduces and r.max_rel_diff <= 1e-9
    for col in ("rmse.base", "peak_torque.joint1", "effort.joint2", "total_variation.base"):
        assert abs(r.metrics[col] - worst[col]) <= 1e-9 * max(1.0, abs(worst[col]))
    from spacerobot import scenarios

    sc = scenarios.load(tmp_path / "worst.toml")  # a scenario file `spacerobot run` accepts, with the run's plant
    base = campaigns.campaign_spec(out).base
    assert sc.robot.masses[1] == base.robot.masses[1] * (1 + worst["plant.masses[1]"])
    assert sc.actuator.dead_zone.b_right[0] == worst["dead_zone"]
    # a diverged run replays too, with its status and time
    div = ref[ref["status"] == "diverged"].iloc[0]
    p = cli("campaign", "replay", str(out), str(int(div["run_id"])), "--out", str(tmp_path / "div.toml"))
    assert p.returncode == 0 and "reproduces the table" in p.stdout and "diverged" in p.stdout, p.stdout
    # negative control: a table whose metric was changed does not reproduce
    shard = out / "runs" / f"chunk-{int(worst['run_id']) // 4:05d}.parquet"
    saved = shard.read_bytes()
    try:
        t = pd.read_parquet(shard)
        t.loc[t["run_id"] == worst["run_id"], "rmse.joint1"] += 1e-6
        t.to_parquet(shard, index=False)
        assert not campaigns.replay(out, int(worst["run_id"]), tmp_path / "w2.toml").reproduces
    finally:
        shard.write_bytes(saved)


def test_report_is_self_contained_and_states_the_computed_probability(reference):
    _, out, ref = reference
    html = (out / "report.html").read_text(encoding="utf-8")
    k, n = int(ref["success"].sum()), len(ref)
    assert f"{100 * k / n:.4g} %</span> of {n} runs" in html
    lo, hi = binomial_interval(k, n)
    z = stats.norm.ppf(0.975)  # Wilson's interval by its formula, independently of scipy's binomtest
    p = k / n
    centre, half = (p + z * z / (2 * n)) / (1 + z * z / n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (
        1 + z * z / n)
    assert lo == pytest.approx(centre - half, rel=1e-9) and hi == pytest.approx(centre + half, rel=1e-9)
    assert f"Wilson [{100 * lo:.4g} %" in html
    assert "<img" in html and "data:image/png;base64," in html and "http://" not in html.replace(
        "http://www.w3.org", "")
    assert html.count("spacerobot campaign replay") == 10
    assert "Spearman" in html and "Quantiles" in html


# -- bad specs: one line, exit 2 ----------------------------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    (("path = \"initial.dq0[1]\"", "path = \"plant.masess\""), "parameter[2].path: plant.masess: no key 'masess'"),
    (("std = 15.0", "std = -0.1"), "parameter[2].std: must be > 0"),
    (("runs = 24", "runs = 0"), "runs: must be >= 1, got 0"),
    (("mode = \"relative\"", "mode = \"relatve\""), "parameter[0].mode: must be one of"),
    (("low = 2.0", "lo = 2.0"), "parameter[1].lo: unknown key"),
    (("requirement = ", "requirement = \"peak <= 1\" #"), "requirement: unknown name 'peak'"),
])
def test_bad_specs_are_one_line_errors_with_exit_2(tmp_path, change, message):
    text = write_spec(tmp_path).read_text()
    assert change[0] in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(change[0], change[1], 1))
    with pytest.raises(ConfigError, match=re.escape(message)):
        campaigns.load(bad)
    p = cli_here("campaign", str(bad), "--out", str(tmp_path / "never"))
    assert p.returncode == 2
    assert message in one_error_line(p)
    assert not (tmp_path / "never").exists()


def test_unreachable_scheduler_is_a_one_line_error_with_exit_2(tmp_path):
    pytest.importorskip("distributed")
    spec = write_spec(tmp_path)
    p = cli("campaign", str(spec), "--out", str(tmp_path / "never"), "--scheduler", "tcp://127.0.0.1:9",
            "--connect-timeout", "2")
    assert p.returncode == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler" in one_error_line(p)
    assert not (tmp_path / "never").exists()  # a malformed address: the next test (in this process)


def test_an_unreachable_scheduler_from_the_environment_is_named_so(tmp_path, monkeypatch):
    """With DASK_SCHEDULER_ADDRESS and no option, the message said '--scheduler ...', which the user never gave."""
    pytest.importorskip("distributed")
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:9")
    p = cli_here("campaign", str(write_spec(tmp_path)), "--out", str(tmp_path / "never"), "--connect-timeout", "2")
    assert p.returncode == 2
    assert one_error_line(p).startswith("spacerobot: error: DASK_SCHEDULER_ADDRESS=tcp://127.0.0.1:9: cannot reach")


@pytest.mark.parametrize("address, expected", [("localhost", "'localhost' is not a Dask scheduler address"),
                                               ("  ", "'' is not a Dask scheduler address")])
def test_a_malformed_scheduler_address_fails_before_the_spec_is_read(tmp_path, address: str, expected: str):
    """In this process (a spec's checks simulate, which takes seconds): the address is checked first, so a spec
    that does not even exist is not what the error names; an empty --scheduler is refused, not taken for the pool."""
    p = cli_here("campaign", str(tmp_path / "no such spec.toml"), "--out", str(tmp_path / "never"),
                 "--scheduler", address)
    assert p.returncode == 2 and expected in one_error_line(p)
    p = cli_here("campaign", str(tmp_path / "no such spec.toml"), "--out", str(tmp_path / "never"))
    assert p.returncode == 2 and "no such spec.toml" in one_error_line(p)  # control: then the spec is the error
    assert not (tmp_path / "never").exists()


def test_a_blank_dask_scheduler_address_variable_means_the_built_in_pool(monkeypatch):
    from spacerobot.campaigns.engines import scheduler_address

    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", " ")
    assert scheduler_address(None) is None
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", " tcp://10.0.0.1:8786 ")
    assert scheduler_address(None) == "tcp://10.0.0.1:8786"
    assert scheduler_address("tcp://h:1") == "tcp://h:1"  # the option wins over the variable
    assert scheduler_address("10.0.0.2:8786") == "tcp://10.0.0.2:8786"  # host:port, as Dask reads it


def test_variant_pool_evaluates_lists_of_scenarios_in_order(reference):
    """The reusable core (for tuning): raw scenario dicts in, one row each, as the campaign's worker computes."""
    spec, _, ref = reference
    sp = campaigns.load(spec)
    cols = [c.name for c in sp.columns]
    raws = [sp.variant_raw(i, ref.loc[i, cols].to_numpy()) for i in (5, 2, 0)]
    broken = dict(raws[0], robot={**raws[0]["robot"], "masses": [-1.0, 4.0, 3.0]})
    with campaigns.VariantPool(workers=1, chunk_size=2) as pool:
        t = pool.evaluate([*raws, broken], requirement=f"ok and max(peak_torque) < {LIMIT}")
    assert t["variant"].tolist() == [0, 1, 2, 3]
    for k, i in enumerate((5, 2, 0)):
        for col in ("status", "success", "rmse.base", "peak_torque.joint2", "n_steps"):
            assert t.loc[k, col] == ref.loc[i, col], col
    assert t.loc[3, "status"] == "invalid" and "masses" in t.loc[3, "message"]


def test_scenario_file_grid_lhs_and_any_executor(tmp_path):
    """A scenario file beside the spec, a 1-D grid with LHS draws per point, on a thread pool (any executor);
    the folder replays after the scenario file is gone (the manifest holds the base scenario as run)."""
    from concurrent.futures import ThreadPoolExecutor

    from spacerobot import scenarios

    (tmp_path / "my_pd.toml").write_text(scenarios.shipped_text("pd"), encoding="utf-8")
    spec = tmp_path / "grid.toml"
    spec.write_text("""
schema_version = 1
name = "pd_grid"
title = "PD gain sweep"
scenario = "my_pd.toml"
runs = 6
sampling = "lhs"
chunk_size = 4
requirement = "ok"
[solver]
t_final = 1.0
[[grid]]
path = "controller.kp"
mode = "scale"
values = [0.5, 1.0, 2.0]
[[parameter]]
path = "initial.q0[0]"
mode = "offset"
distribution = "uniform"
low = -0.1
high = 0.1
""", encoding="utf-8")
    with ThreadPoolExecutor(2) as ex:
        res = run_campaign(spec, tmp_path / "out", executor=ex)
    t = res.table
    assert t["controller.kp"].tolist() == [0.5, 0.5, 1.0, 1.0, 2.0, 2.0]
    u = (t["initial.q0[0]"].to_numpy() + 0.1) / 0.2  # LHS: one draw in each sixth of [low, high]
    assert np.array_equal(np.sort(np.floor(u * 6)), np.arange(6))
    html = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "Success over the grid" in html and 'alt="success map"' in html
    (tmp_path / "my_pd.toml").unlink()
    r = campaigns.replay(tmp_path / "out", 5, tmp_path / "r5.toml")
    assert r.reproduces and r.scenario.controller.kp[0] == 2.0 * res.spec.base.controller.kp[0]


def test_trajectories_are_stored_at_a_stride_and_match_the_replay(tmp_path):
    pytest.importorskip("zarr")
    extra = '\n[trajectories]\nstride = 5\nvariables = ["e", "tau"]\n'
    spec = write_spec(tmp_path, extra=extra, runs=24, chunk=12)
    res = run_campaign(spec, tmp_path / "traj", workers=1, report=False)
    tr = campaigns.read_trajectories(tmp_path / "traj")
    assert set(tr) == {"t", "e", "tau"} and tr["e"].shape == (24, 31, 3) and tr["e"].dtype == np.float32
    assert np.allclose(tr["t"][:], np.arange(31) * 0.05)  # records every 10 ms, every 5th kept, to t_final 1.5
    for rid in (1, 4):
        r = campaigns.replay(tmp_path / "traj", rid, tmp_path / f"r{rid}.toml")
        sim = r.scenario.simulate()
        assert np.array_equal(tr["tau"][rid], sim.tau[::5].astype(np.float32))
        assert np.array_equal(tr["e"][rid], sim.e[::5].astype(np.float32))
    stopped = res.table.index[res.table["status"] != "ok"]
    assert len(stopped) > 0
    for rid in stopped:  # a run that stopped early: NaN after its last record
        assert np.isnan(tr["e"][rid][-1]).all()
    with pytest.raises(ConfigError, match=r"trajectories\.variables"):
        campaigns.load(write_spec(tmp_path, "bad.toml", extra='\n[trajectories]\nvariables = ["zz"]\n'))


def test_a_time_axis_a_kill_left_empty_is_written_again_and_a_temporary_one_is_not_read(tmp_path):
    """A kill between Zarr's metadata and data of ``t`` left it all zeros for good: it was written only when
    missing (found by a user probe). It is now written whole (temporary sibling, rename) and checked at every
    chunk. The damaged state is built here as the kill left it (metadata, no data), the negative control shows it
    reads as zeros, and a leftover temporary sibling is not taken for a stored variable."""
    zarr = pytest.importorskip("zarr")
    from spacerobot.campaigns import store

    extra = '\n[trajectories]\nstride = 5\nvariables = ["e"]\n'
    sp = campaigns.load(write_spec(tmp_path, extra=extra, runs=24, chunk=12))
    out = tmp_path / "traj"
    times = store.trajectory_times(sp)
    tpath = out / store.TRAJECTORIES / "t"
    zarr.open_array(str(tpath), mode="w", shape=times.shape, dtype="float64")  # metadata only: the kill
    (out / store.TRAJECTORIES / ".t.tmp-999").mkdir()
    assert not np.array_equal(zarr.open_array(str(tpath), mode="r")[:], times)  # damaged: zeros
    e = np.zeros((12, store.trajectory_records(sp), 3), dtype=np.float32)
    store.write_trajectories(out, sp, 12, {"e": e})
    tr = campaigns.read_trajectories(out)
    assert set(tr) == {"t", "e"} and np.array_equal(tr["t"][:], times)
    stamp = (tpath / "zarr.json").stat().st_mtime_ns
    store.write_trajectories(out, sp, 0, {"e": e})  # already right: left as it is
    assert (tpath / "zarr.json").stat().st_mtime_ns == stamp


def test_list_and_show_the_shipped_campaigns():
    names = campaigns.shipped_campaigns()
    assert {"mbft_uncertain", "nnft_strong_uncertain", "nnft_paper_uncertain", "mbft_deadzone_grid",
            "arm4_environment_realisations"} <= set(names)
    seeds = campaigns.load_shipped("arm4_environment_realisations")
    assert [c.name for c in seeds.columns if c.is_seed] == ["environment.disturbance.seed", "environment.noise.seed"]
    for name in names:
        sp = campaigns.load_shipped(name)
        assert sp.runs >= 1 and sp.columns
    grid = campaigns.load_shipped("mbft_deadzone_grid")
    assert len(grid.grid_columns) == 2 and grid.runs == 81
    p = cli_here("campaign", "list")
    assert p.returncode == 0 and "mbft_uncertain" in p.stdout and "grid 9 x 9" in p.stdout
    p = cli_here("campaign", "show", "nnft_strong_uncertain")
    assert p.returncode == 0 and p.stdout == campaigns.shipped_campaign_text("nnft_strong_uncertain")


_WARM_PROBE = """
import sys
from spacerobot.campaigns.run import compile_once
from spacerobot.scenarios import load_shipped
from spacerobot.sim import driver
if sys.argv[1] == "warm":
    compile_once(load_shipped("pd"))
print(sorted(k for k in driver._LOCKED if k in ("store", "store_metrics")))
"""


@pytest.mark.parametrize("mode, expected", [("warm", "['store', 'store_metrics']"), ("cold", "[]")])
def test_the_parent_compiles_both_record_stores_before_the_workers_start(mode: str, expected: str) -> None:
    """Workers record (trajectories) or run in metric mode; both stores are first-class helpers compiled on first
    use, so the parent must use both once, or every worker compiles one at the same time (and writes Numba's
    cache concurrently). "cold" is the negative control: a fresh process has compiled neither."""
    out = subprocess.run([sys.executable, "-c", _WARM_PROBE, mode], capture_output=True, text=True, timeout=300,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == expected
