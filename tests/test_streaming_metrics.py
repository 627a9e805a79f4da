"""Metrics computed inside the compiled loop (metric mode, sim/streaming.py) against the record-based definitions.

The independent computation is :func:`spacerobot.metrics.compute_metrics` on the *recorded* run (NumPy over the
stored trajectory, pairwise sums, two-pass variance); metric mode never stores the trajectory and folds each record
into accumulators instead. They must agree to 1e-12 relative (1e-14 absolute) on every metric of every coordinate,
with the same n/a and NaN pattern, the same status, times and notes: for rk4 and dopri5, PD (paper funnel), MBFT
(its own funnel), NNFT (weight metrics), runs that diverge or leave the funnel, and a run whose Ts is past t_final.
The negative controls show the comparison can fail: a shifted record grid or a slightly different gain differs
far above the tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.campaigns.evaluation import evaluate
from spacerobot.errors import ConfigError
from spacerobot.metrics import JointMetrics, RunMetrics, compute_metrics
from spacerobot.sim.streaming import METRIC_NAMES, MetricsRequest, paper_funnel

RTOL, ATOL = 1e-12, 1e-14
DOPRI = ["solver.method=\"dopri5\"", "solver.rtol=1e-6", "solver.atol=1e-8", "solver.record_dt=0.01"]


def _scenario(name: str, *overrides: str) -> scenarios.Scenario:
    return scenarios.load_shipped(name, overrides=list(overrides))


def _kwargs(sc: scenarios.Scenario, **changes) -> dict:
    kw = {"q0": sc.q0, "dq0": sc.dq0, "actuator": sc.actuator, **sc.solver.simulate_kwargs()}
    kw.update(changes)
    return kw


def _both(sc: scenarios.Scenario, funnel=None, **changes) -> tuple[RunMetrics, RunMetrics]:
    """(compute_metrics on the recorded run, metric mode) for the scenario's closed loop."""
    f = funnel if funnel is not None else (sc.funnel if sc.funnel is not None else paper_funnel())
    kw = _kwargs(sc, **changes)
    res = sr.simulate(sc.robot, sc.controller, sc.reference, **kw)
    rec = compute_metrics(res, run="r", funnel=f)
    streamed = sr.simulate_metrics(sc.robot, sc.controller, sc.reference, funnel=f, run="r", **kw)
    return rec, streamed


def max_difference(a: RunMetrics, b: RunMetrics) -> float:
    """max over metrics and coordinates of |a - b| / (ATOL + RTOL |a|) (<= 1 means within the tolerance); inf if
    the NaN/n-a patterns differ."""
    worst = 0.0
    for metric in METRIC_NAMES:
        x, y = a.values(metric), b.values(metric)
        if not np.array_equal(np.isnan(x), np.isnan(y)):
            return math.inf
        ok = ~np.isnan(x)
        if ok.any():
            worst = max(worst, float(np.max(np.abs(x[ok] - y[ok]) / (ATOL + RTOL * np.abs(x[ok])))))
    return worst


def assert_same(rec: RunMetrics, streamed: RunMetrics) -> None:
    assert streamed.status == rec.status
    assert streamed.status_time == rec.status_time and streamed.t_end == rec.t_end
    assert (streamed.t_final, streamed.Ts, streamed.notes, streamed.controller) == (rec.t_final, rec.Ts, rec.notes,
                                                                                     rec.controller)
    for name in rec.joints:
        assert streamed.joints[name].in_funnel_after_ts == rec.joints[name].in_funnel_after_ts
    assert max_difference(rec, streamed) <= 1.0


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_pd_with_the_paper_funnel_equals_the_recorded_metrics(method):
    sc = _scenario("pd", "solver.t_final=3.0", *(DOPRI if method == "dopri5" else ["solver.record_dt=0.01"]))
    rec, streamed = _both(sc, funnel=sr.Funnel(Ts=1.0))  # Ts < t_final: every "after Ts" metric applies
    assert_same(rec, streamed)
    assert all(jm.in_funnel_after_ts is not None for jm in streamed.joints.values())
    assert np.isfinite(streamed.values("settling_time")).any() or not any(
        jm.in_funnel_after_ts for jm in streamed.joints.values())
    assert isinstance(streamed, RunMetrics) and streamed.stats["n_steps"] > 0 and streamed.message == ""


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_mbft_with_its_own_funnel_equals_the_recorded_metrics(method):
    extra = DOPRI if method == "dopri5" else ["solver.dt=0.0005", "solver.record_dt=0.01"]
    sc = _scenario("mbft", "solver.t_final=2.0", "controller.funnel.Ts=1.0", *extra)
    rec, streamed = _both(sc)
    assert_same(rec, streamed)
    assert all(jm.in_funnel_after_ts for jm in streamed.joints.values())  # MBFT keeps its funnel
    assert all(0.0 <= jm.settling_time <= 2.0 for jm in streamed.joints.values())


def test_nnft_weight_metrics_equal_the_recorded_ones():
    # two periods of the reference (2 x 2 pi) and a bit: weight_period_change is defined
    sc = _scenario("nnft_strong_case1", "solver.t_final=13.0", *DOPRI)
    rec, streamed = _both(sc)
    assert_same(rec, streamed)
    for metric in ("weight_norm_max", "weight_growth", "weight_period_change"):
        assert np.all(np.isfinite(streamed.values(metric))), metric
    assert np.all(np.isnan(_both(_scenario("pd", "solver.t_final=1.0"))[1].values("weight_norm_max")))


def test_a_run_that_diverges_equals_the_recorded_metrics():
    sc = _scenario("pd", "solver.t_final=2.0", *DOPRI)
    rec, streamed = _both(sc, state_limit=1.6)  # |dq| passes 1.6 rad/s early in the transient
    assert streamed.status == "diverged" and 0.0 < streamed.status_time < 2.0
    assert_same(rec, streamed)
    assert np.all(np.isnan(streamed.values("settling_time")))  # never settles: it stopped
    assert "state_limit" in streamed.message


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_a_run_that_leaves_the_funnel_equals_the_recorded_metrics(method):
    extra = DOPRI if method == "dopri5" else ["solver.dt=0.0005", "solver.record_dt=0.01"]
    sc = _scenario("mbft", "solver.t_final=3.0", "controller.funnel.Ts=1.0", *extra)
    weak = sr.Actuator(dead_zone=sc.actuator.dead_zone, saturation=sr.Saturation(8.0))  # too weak to follow
    rec, streamed = _both(sc, actuator=weak)
    assert streamed.status == "left the funnel" and 0.0 < streamed.status_time < 3.0
    assert_same(rec, streamed)
    assert all(jm.in_funnel_after_ts is False for jm in streamed.joints.values())


def test_ts_past_t_final_makes_the_after_ts_metrics_not_applicable():
    sc = _scenario("mbft", "solver.t_final=1.0", *DOPRI)  # Ts = 15 s
    rec, streamed = _both(sc)
    assert_same(rec, streamed)
    assert streamed.notes and "n/a" in streamed.notes[0]
    for jm in streamed.joints.values():
        assert jm.in_funnel_after_ts is None
        assert math.isnan(jm.rmse_after_ts) and math.isnan(jm.max_abs_error_after_ts)


def test_negative_controls_a_shifted_grid_or_another_gain_differ_far_above_the_tolerance():
    sc = _scenario("pd", "solver.t_final=3.0", *DOPRI)
    f = sr.Funnel(Ts=1.0)
    rec = compute_metrics(sc.simulate(), run="r", funnel=f)
    kw = _kwargs(sc)
    shifted = sr.simulate_metrics(sc.robot, sc.controller, sc.reference, funnel=f, run="r",
                                  **{**kw, "record_dt": 0.011})
    assert max_difference(rec, shifted) > 1e6
    other = sc.override({"controller.kd": [g * (1 + 1e-6) for g in sc.raw["controller"]["kd"]]})
    perturbed = sr.simulate_metrics(other.robot, other.controller, other.reference, funnel=f, run="r", **kw)
    assert max_difference(rec, perturbed) > 1e3
    assert max_difference(rec, sr.simulate_metrics(sc.robot, sc.controller, sc.reference, funnel=f, run="r",
                                                   **kw)) <= 1.0  # and the unperturbed one passes


def test_evaluate_rows_equal_the_record_based_rows():
    """campaigns.evaluate (metric mode) against the rows it made from records before (compute_metrics)."""
    scs = [_scenario("pd", "solver.t_final=2.0", *DOPRI),
           _scenario("mbft", "solver.t_final=2.0", "controller.funnel.Ts=1.0", *DOPRI)]
    rows = evaluate(scs)
    for sc, row in zip(scs, rows, strict=True):
        res = sc.simulate()
        rm = compute_metrics(res, run=sc.name, funnel=sc.funnel if sc.funnel is not None else paper_funnel(),
                             t_final=sc.solver.t_final)
        assert row["status"] == str(res.status) and row["status_time"] == res.status_time
        assert row["message"] == res.message and row["n_steps"] == res.stats["n_steps"]
        for coord, jm in rm.joints.items():
            for metric in JointMetrics.__dataclass_fields__:
                v = getattr(jm, metric)
                a, b = (math.nan if v is None else float(v)), row[f"{metric}.{coord}"]
                assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= ATOL + RTOL * abs(a), (metric, coord)
    # with trajectories, evaluate records: the trajectory rows are there, the metrics the same
    traj = evaluate(scs[:1], trajectories=("e",), stride=10)[0]
    assert traj["trajectory"]["e"].shape[1] == 3
    assert all(abs(traj[c] - rows[0][c]) <= ATOL + RTOL * abs(rows[0][c]) for c in rows[0]
               if c.startswith("rmse.") or c.startswith("peak_torque."))


def test_requests_are_validated_with_one_line_errors():
    sc = _scenario("pd", "solver.t_final=0.5")
    with pytest.raises(ConfigError, match="initial_window"):
        MetricsRequest(initial_window=0.0)
    with pytest.raises(ConfigError, match="period"):
        MetricsRequest(period=-1.0)
    with pytest.raises(ConfigError, match="funnel"):
        MetricsRequest(funnel="paper")
    with pytest.raises(ConfigError, match="metrics must be"):
        sr.simulate(sc.robot, sc.controller, sc.reference, metrics="yes", **_kwargs(sc))
    m = sr.simulate(sc.robot, sc.controller, sc.reference, metrics=True, **_kwargs(sc))
    assert m.joints["base"].peak_torque > 0 and m.run == "run"
