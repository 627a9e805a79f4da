"""What `spacerobot tune` says and returns: the exit status of a search with no feasible candidate, a budget
smaller than the folder's history, a worst RMSE after Ts that does not apply, and a spec whose [solver]
defaults break an rk4 scenario. The searches run in this process (a one-thread executor) on the one-link
problem of tests/test_tuning.py."""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

from spacerobot.cli import main
from spacerobot.errors import ConfigError
from spacerobot.tuning import loads, tune
from spacerobot.tuning import run as run_module
from test_tuning import KD_GAIN, KP_GAIN, LINK, SPEC, _spec

COLS = ["eval", "batch", "u.kp", "u.kd", "f", "cost", "feasible"]


@pytest.fixture()
def executor():
    with ThreadPoolExecutor(1) as ex:
        yield ex


@pytest.fixture()
def cli(monkeypatch, executor, capsys):
    """``spacerobot ARGS`` in this process, its searches on ``executor``; returns (exit status, stdout, stderr)."""
    monkeypatch.setattr(run_module, "tune", functools.partial(run_module.tune, executor=executor))

    def call(*args: str) -> tuple[int, str, str]:
        with pytest.raises(SystemExit) as exc:
            main(list(args))
        out, err = capsys.readouterr()
        return exc.value.code, out, err
    return call


def test_no_feasible_candidate_exits_1_and_still_writes_its_results(tmp_path: Path, cli) -> None:
    cons = "[constraints]\npeak_torque = 0.01\n"  # below kp e0 for every kp in the bounds
    p = _spec(tmp_path, budget=6, gains=KP_GAIN + KD_GAIN, constraints=cons)
    code, out, err = cli("tune", str(p), "--out", str(tmp_path / "out"), "--no-report")
    assert code == 1, (out, err)
    assert "NO feasible candidate among 6" in out
    assert err.strip().splitlines()[-1] == f"spacerobot: error: pd_link: no feasible candidate among 6 (results " \
                                           f"written to {tmp_path / 'out'})"
    for f in ("least_violating.toml", "top.csv", "convergence.png", "tradeoff.png"):
        assert (tmp_path / "out" / f).is_file(), f
    # negative control: a feasible search exits 0
    code, out, _ = cli("tune", str(_spec(tmp_path, budget=6, name="ok.toml")), "--out", str(tmp_path / "ok"),
                       "--no-report")
    assert code == 0 and "best feasible" in out


def test_a_budget_smaller_than_the_history_reports_that_search(tmp_path: Path, executor, cli) -> None:
    p = _spec(tmp_path, budget=12, gains=KP_GAIN + KD_GAIN)  # cma, 2 gains: popsize 6, two batches
    full = tune(p, tmp_path / "out", executor=executor, report=False)
    assert len(full.evals) == 12 and full.n_stored == 12
    small = tune(p, tmp_path / "out", executor=executor, report=False, budget=6)
    assert (small.batches_run, small.batches_replayed, small.n_stored) == (0, 1, 12)
    pd.testing.assert_frame_equal(small.evals[COLS], full.evals[COLS].head(6))
    fresh = tune(p, tmp_path / "fresh", executor=executor, report=False, budget=6)  # the same search from scratch
    pd.testing.assert_frame_equal(small.evals[COLS], fresh.evals[COLS])
    assert small.best_gains == fresh.best_gains
    code, out, _ = cli("tune", str(p), "--out", str(tmp_path / "out"), "--budget", "6", "--no-report")
    assert code == 0
    assert "pd_link: 6 candidates x 1 plants evaluated with cma (0 batches run, 1 replayed; the folder holds 12 " \
           "candidates, the 6 beyond this budget are kept for a larger one)" in out
    assert "of 6 feasible" in out
    assert len(pd.read_csv(tmp_path / "out" / "top.csv")) <= 6
    again = tune(p, tmp_path / "out", executor=executor, report=False)  # the full budget replays all of it
    pd.testing.assert_frame_equal(again.evals[COLS], full.evals[COLS])


def test_the_summary_says_n_a_when_ts_is_past_the_end_of_the_run(tmp_path: Path, cli) -> None:
    # PD has no funnel: the paper's, Ts = 15 s, and the link's runs last 8 s
    code, out, _ = cli("tune", str(_spec(tmp_path, budget=6)), "--out", str(tmp_path / "out"), "--no-report")
    assert code == 0
    assert "worst RMSE after Ts n/a (Ts = 15 s >= t_final = 8 s: the runs end before the funnel's fixed time)" in out
    assert "nan" not in out
    # negative control: with the runs past Ts the number is printed
    p = tmp_path / "long.toml"
    (tmp_path / "link.toml").write_text(LINK.replace("t_final = 8.0", "t_final = 16.0"), encoding="utf-8")
    p.write_text(SPEC.format(budget=6, method="cma", gains=KD_GAIN, constraints="").replace(
        "t_final = 8.0", "t_final = 16.0"), encoding="utf-8")
    code, out, _ = cli("tune", str(p), "--out", str(tmp_path / "long"), "--no-report")
    assert code == 0 and "worst RMSE after Ts n/a" not in out and " rad; kd = " in out


RK4_LINK = LINK.replace('method = "dopri5"', 'method = "rk4"').replace("rtol = 1e-9\natol = 1e-11\n", "") \
    .replace("record_dt = 0.002", "record_dt = 0.002\nsample_period = 0.002")
NO_SOLVER = """
schema_version = 1
name = "pd_link"
title = "PD link"
scenario = "link.toml"
budget = 4
{overrides}
[[gain]]
path = "controller.kd[1]"
low = 0.1
high = 100.0
[cost]
weights = {{ rmse = 1.0 }}
{solver}
"""


def test_a_spec_whose_solver_defaults_break_an_rk4_scenario_says_so(tmp_path: Path) -> None:
    (tmp_path / "link.toml").write_text(RK4_LINK, encoding="utf-8")
    with pytest.raises(ConfigError, match=r'the zero-order hold needs method = "rk4" \(the spec has no \[solver\] '
                                          r'table, so the tuning defaults replaced the scenario\'s method = "rk4", '
                                          r'record_dt = 0.002 with method = "dopri5", record_dt = 0.01; to keep the '
                                          r'scenario\'s, write them in the spec\'s \[solver\] table: method = "rk4", '
                                          r'record_dt = 0.002\)$'):
        loads(NO_SOLVER.format(overrides="", solver=""), base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"\(the spec does not set method, record_dt, so the tuning defaults"):
        loads(NO_SOLVER.format(overrides="", solver="[solver]\nt_final = 8.0"), base_dir=tmp_path)
    # what the hint says works
    sp = loads(NO_SOLVER.format(overrides="", solver='[solver]\nmethod = "rk4"\nrecord_dt = 0.002'),
               base_dir=tmp_path)
    assert sp.base.solver.method == "rk4" and sp.base.solver.sample_period == 0.002
    # negative control: an error the defaults did not cause gets no hint
    with pytest.raises(ConfigError) as info:
        loads(NO_SOLVER.format(overrides='overrides = ["solver.sample_period=0.0015"]', solver=""),
              base_dir=tmp_path)
    assert "tuning defaults" not in str(info.value)


@pytest.mark.parametrize(("change", "names"), [
    ("weights = { rmse_after_ts = 1.0 }", "cost.weights.rmse_after_ts"),
    ("weights = { rmse = 1.0 }\n[constraints]\nin_funnel_after_ts = true", "constraints.in_funnel_after_ts"),
])
def test_a_cost_on_a_metric_after_ts_of_runs_that_end_before_ts_is_refused_at_load(tmp_path: Path, change: str,
                                                                                    names: str) -> None:
    """Every candidate's cost would be NaN (nothing feasible, after the whole budget): one line at load instead.
    Negative control: the same spec on runs that last past Ts loads."""
    (tmp_path / "link.toml").write_text(LINK, encoding="utf-8")
    text = SPEC.format(budget=4, method="cma", gains=KD_GAIN, constraints="").replace(
        "weights = { rmse = 1.0 }", change)
    with pytest.raises(ConfigError, match=rf"{names}: n/a for every candidate: the runs end at solver.t_final = 8 s, "
                                          r"before the funnel's Ts = 15 s"):
        loads(text, source="spec.toml", base_dir=tmp_path)
    (tmp_path / "link.toml").write_text(LINK.replace("t_final = 8.0", "t_final = 16.0"), encoding="utf-8")
    assert loads(text.replace("t_final = 8.0", "t_final = 16.0"), source="spec.toml", base_dir=tmp_path).budget == 4


def test_no_report_removes_an_earlier_report(tmp_path: Path, cli) -> None:
    out = tmp_path / "out"
    code, _, _ = cli("tune", str(_spec(tmp_path, budget=4)), "--out", str(out), "--no-report")
    assert code == 0
    (out / "report.html").write_text("<html>another search</html>")
    code, _, _ = cli("tune", str(_spec(tmp_path, budget=4)), "--out", str(out), "--no-report")
    assert code == 0 and not (out / "report.html").exists()
