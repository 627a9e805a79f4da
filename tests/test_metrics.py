"""Per-joint metrics: each definition checked on synthetic records with a known answer, plus negative controls."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from spacerobot.errors import ConfigError
from spacerobot.metrics import (
    JOINT_METRICS,
    compute_metrics,
    metrics_dataframe,
    read_metrics_json,
    weight_columns,
    write_metrics,
)
from spacerobot.result import SimulationResult
from spacerobot.scenarios.schema import control_class

Funnel = control_class("Funnel")
DT = 1e-3


def make_result(e, *, t_end=10.0, v=None, tau=None, z=None, labels=(), status="ok", status_time=None):
    """A SimulationResult whose error is e(t) (callable or array, shape (N, 3)) on a 1 ms grid."""
    t = np.arange(0.0, t_end + DT / 2, DT)
    E = np.asarray(e(t) if callable(e) else e, dtype=float)
    if E.ndim == 1:
        E = np.repeat(E[:, None], 3, axis=1)
    qd = np.sin(t)[:, None] * np.ones(3)
    zeros = np.zeros((t.size, 3))
    V = zeros if v is None else np.asarray(v(t) if callable(v) else v, dtype=float).reshape(t.size, -1) * np.ones(3)
    TAU = V if tau is None else np.asarray(tau(t) if callable(tau) else tau).reshape(t.size, -1) * np.ones(3)
    Z = np.zeros((t.size, 0)) if z is None else z
    return SimulationResult(t=t, q=qd + E, dq=zeros, z=Z, qd=qd, dqd=zeros, ddqd=zeros, v=V, tau=TAU, status=status,
                            status_time=t_end if status_time is None else status_time,
                            meta={"controller": {"type": "test"}, "settings": {"t_final": t_end}},
                            state_labels=tuple(labels))


def flat_funnel(Ts=5.0, bound=0.1):
    """Constant bounds -bound < e < bound after Ts (zero amplitude)."""
    return Funnel(Ts=Ts, lower_offset=bound, lower_amplitude=0.0, upper_offset=bound, upper_amplitude=0.0)


def test_rmse_and_variance_match_their_closed_forms_for_a_sinusoid():
    # e = A sin(w t) + c over whole periods: rmse^2 = A^2/2 + c^2, variance = A^2/2.
    A, c, w = 0.3, 0.05, 2 * np.pi  # period 1 s, 10 periods
    res = make_result(lambda t: A * np.sin(w * t) + c)
    rm = compute_metrics(res, run="sine", funnel=flat_funnel())
    # the 1 ms grid includes both end points: measured deviation ~1e-5 relative, tolerance 1e-3
    np.testing.assert_allclose(rm.values("rmse"), math.sqrt(A * A / 2 + c * c), rtol=1e-3)
    np.testing.assert_allclose(rm.values("variance"), A * A / 2, rtol=1e-3)
    # identity rmse^2 = variance + mean^2 holds to rounding
    mean = np.mean(res.e, axis=0)
    np.testing.assert_allclose(rm.values("rmse") ** 2, rm.values("variance") + mean**2, rtol=1e-12)


def test_after_ts_metrics_use_only_the_samples_after_ts():
    # e = 1 before Ts = 5 s, 0.01 after: the "after Ts" metrics see only 0.01
    res = make_result(lambda t: np.where(t < 5.0, 1.0, 0.01))
    rm = compute_metrics(res, run="step", funnel=flat_funnel(Ts=5.0))
    np.testing.assert_allclose(rm.values("rmse_after_ts"), 0.01, rtol=1e-12)
    np.testing.assert_allclose(rm.values("max_abs_error_after_ts"), 0.01, rtol=1e-12)
    assert rm.values("rmse").min() > 0.5  # negative control: the whole-run RMSE does see the 1 rad part


def test_settling_time_is_when_the_error_enters_the_funnel_for_good():
    # 0.5 exp(-t) enters |e| < 0.1 at ln 5 = 1.609 s; the metric is the first sample inside (1 ms grid)
    res = make_result(lambda t: 0.5 * np.exp(-t))
    rm = compute_metrics(res, run="decay", funnel=flat_funnel(bound=0.1))
    assert np.all(np.abs(rm.values("settling_time") - math.log(5.0)) <= DT)
    assert rm.values("in_funnel_after_ts").all()


def test_settling_time_ignores_an_early_visit_and_waits_for_the_last_entry():
    # inside at first, out at 3-4 s, back in: settles at 4 s, not 0
    res = make_result(lambda t: np.where((t >= 3.0) & (t < 4.0), 0.5, 0.0))
    rm = compute_metrics(res, run="visit", funnel=flat_funnel())
    np.testing.assert_allclose(rm.values("settling_time"), 4.0, atol=DT / 2)


def test_an_error_outside_the_funnel_at_the_end_never_settles_and_fails_the_funnel_check():
    res = make_result(lambda t: np.where(t > 9.0, 0.2, 0.0))
    rm = compute_metrics(res, run="late", funnel=flat_funnel(Ts=5.0))
    assert np.isnan(rm.values("settling_time")).all()
    assert not rm.values("in_funnel_after_ts").any()


def test_a_single_excursion_after_ts_fails_the_funnel_check_on_that_joint_only():
    def e(t):
        out = np.zeros((t.size, 3))
        out[np.argmin(np.abs(t - 7.0)), 1] = 0.11  # one sample just outside 0.1, on joint 1
        return out

    rm = compute_metrics(make_result(e), run="blip", funnel=flat_funnel())
    assert rm.values("in_funnel_after_ts").tolist() == [1.0, 0.0, 1.0]


def _inside_after_ts(funnel, e: float) -> bool:
    """in_funnel_after_ts of a constant error e on every joint over a 30 s run."""
    t = np.arange(0.0, 30.0 + DT / 2, DT)
    rm = compute_metrics(make_result(np.full(t.size, e), t_end=30.0), run="c", funnel=funnel)
    vals = rm.values("in_funnel_after_ts")
    assert len(set(vals.tolist())) == 1  # the same on every joint
    return bool(vals[0])


def test_the_funnel_bounds_are_asymmetric_and_time_varying_as_in_the_paper():
    # The paper's funnel after Ts: -Yl(t) < e < Yu(t), Yl = 0.1 + 0.025 sin t (min 0.075), Yu = 0.1 + 0.02 sin t
    # (min 0.08); sin t reaches -1 after Ts = 15 s (t = 17.3 s). So |e| = 0.078 is inside above zero (0.078 <
    # 0.08) but outside below (0.078 > 0.075): the same size of error, two answers, only if the lower and upper
    # bounds are each used on their own side.
    paper = Funnel.paper()
    assert (_inside_after_ts(paper, +0.078), _inside_after_ts(paper, -0.078)) == (True, False)
    # time-varying: 0.085 is inside the offsets alone (0.1) but outside where sin t = -1 (0.08)
    assert not _inside_after_ts(paper, 0.085)
    assert _inside_after_ts(paper, 0.07) and _inside_after_ts(paper, -0.07)
    # negative controls: funnels that a wrong reading of the bounds would produce fail the first check
    kw = dict(lower_offset=0.1, upper_offset=0.1, frequency=1.0)
    wrong = {
        "symmetric, lower amplitude on both sides": Funnel(lower_amplitude=0.025, upper_amplitude=0.025, **kw),
        "symmetric, upper amplitude on both sides": Funnel(lower_amplitude=0.02, upper_amplitude=0.02, **kw),
        "lower and upper swapped": Funnel(lower_amplitude=0.02, upper_amplitude=0.025, **kw),
        "constant (no sinusoid)": Funnel(lower_amplitude=0.0, upper_amplitude=0.0, **kw),
    }
    for label, f in wrong.items():
        assert (_inside_after_ts(f, +0.078), _inside_after_ts(f, -0.078)) != (True, False), label


def test_a_run_that_stopped_early_never_settles_and_is_not_in_the_funnel():
    res = make_result(lambda t: np.zeros(t.size), t_end=8.0, status="left the funnel", status_time=8.0)
    rm = compute_metrics(res, run="stopped", funnel=flat_funnel(), t_final=30.0)
    assert not rm.completed
    assert np.isnan(rm.values("settling_time")).all()
    assert not rm.values("in_funnel_after_ts").any()
    # negative control: the same records from a completed run pass
    ok = compute_metrics(make_result(lambda t: np.zeros(t.size), t_end=8.0), run="ok", funnel=flat_funnel())
    assert ok.values("in_funnel_after_ts").all()


def test_effort_peaks_and_total_variation_match_their_closed_forms():
    # tau = v = 3 sin t over [0, 2 pi]: effort = 9 pi, peak 3, total variation 4 * 3 = 12
    res = make_result(lambda t: np.zeros(t.size), t_end=2 * np.pi - 1e-9, v=lambda t: 3 * np.sin(t))
    rm = compute_metrics(res, run="sine", funnel=flat_funnel(Ts=1.0), initial_window=1.0)
    # trapezoid on a 1 ms grid (the grid ends 0.28 ms short of 2 pi): measured error ~1e-6, tolerance 1e-4
    np.testing.assert_allclose(rm.values("effort"), 9 * np.pi, rtol=1e-4)
    np.testing.assert_allclose(rm.values("peak_torque"), 3.0, rtol=1e-6)
    np.testing.assert_allclose(rm.values("peak_command"), 3.0, rtol=1e-6)
    np.testing.assert_allclose(rm.values("total_variation"), 12.0, rtol=1e-4)
    np.testing.assert_allclose(rm.values("peak_torque_initial"), 3 * np.sin(1.0), rtol=1e-5)


def test_peak_torque_is_of_the_applied_torque_and_peak_command_of_the_command():
    res = make_result(lambda t: np.zeros(t.size), v=lambda t: np.full(t.size, 7.0), tau=lambda t: np.full(t.size, 2.0))
    rm = compute_metrics(res, run="dz", funnel=flat_funnel())
    assert rm.values("peak_command").tolist() == [7.0] * 3
    assert rm.values("peak_torque").tolist() == [2.0] * 3


def _weights(t, f):
    n_nodes, m = 2, 3
    z = np.zeros((t.size, n_nodes * m))
    labels = []
    for a in range(n_nodes):
        for b in range(m):
            z[:, a * m + b] = f(t) * (a + 1)
            labels.append(f"W[{a},{b}]")
    return z, labels


def test_weight_metrics_tell_settled_from_growing_weights():
    t = np.arange(0.0, 30.0 + DT / 2, DT)
    z, labels = _weights(t, lambda t: 1.0 - np.exp(-t))
    settled = compute_metrics(make_result(np.zeros(t.size), t_end=30.0, z=z, labels=labels), run="w",
                              funnel=flat_funnel())
    # column norm = sqrt(1 + 4) (1 - e^-t)
    np.testing.assert_allclose(settled.values("weight_norm_max"), math.sqrt(5) * (1 - math.exp(-30)), rtol=1e-9)
    assert settled.values("weight_growth").max() < 1.001
    # closed form: e^-(30 - 2 pi) - e^-30 at the start of the last period ~ 2.8e-8
    assert settled.values("weight_period_change").max() < 1e-7
    z, labels = _weights(t, lambda t: t)  # negative control: growing linearly
    growing = compute_metrics(make_result(np.zeros(t.size), t_end=30.0, z=z, labels=labels), run="w",
                              funnel=flat_funnel())
    np.testing.assert_allclose(growing.values("weight_growth"), 30.0 / 20.0, rtol=1e-3)
    # |W| = sqrt(5) t: the change over one period 2 pi, relative to the max over two periods, is 2 pi / 30
    np.testing.assert_allclose(growing.values("weight_period_change"), 2 * np.pi / 30.0, rtol=1e-3)


def test_weights_in_a_periodic_steady_state_count_as_converged_and_a_drifting_oscillation_does_not():
    t = np.arange(0.0, 30.0 + DT / 2, DT)
    z, labels = _weights(t, lambda t: 1.0 + 0.5 * np.sin(t))  # periodic, large oscillation
    periodic = compute_metrics(make_result(np.zeros(t.size), t_end=30.0, z=z, labels=labels), run="w",
                               funnel=flat_funnel())
    # 1 ms grid against a 2 pi period: the shift is rounded to 6283 samples, measured change ~2e-4
    assert periodic.values("weight_period_change").max() < 1e-3
    z, labels = _weights(t, lambda t: (1.0 + 0.5 * np.sin(t)) * (1 + 0.05 * t))  # negative control: drifting
    drifting = compute_metrics(make_result(np.zeros(t.size), t_end=30.0, z=z, labels=labels), run="w",
                               funnel=flat_funnel())
    assert drifting.values("weight_period_change").min() > 0.1
    short = compute_metrics(make_result(lambda tt: np.zeros(tt.size), t_end=10.0, z=z[:10001], labels=labels), run="w",
                            funnel=flat_funnel())
    assert np.isnan(short.values("weight_period_change")).all()  # shorter than two periods


def test_weight_columns_reads_the_labelled_layout_and_ignores_other_states():
    t = np.arange(0.0, 1.0, DT)
    z, labels = _weights(t, np.cos)
    W = weight_columns(make_result(np.zeros(t.size), t_end=t[-1], z=z, labels=labels))
    assert W.shape == (t.size, 2, 3)
    np.testing.assert_array_equal(W[:, 1, 2], 2 * np.cos(t))
    assert weight_columns(make_result(np.zeros(t.size), t_end=t[-1], z=z, labels=[f"x{i}" for i in range(6)])) is None


def test_metrics_write_to_csv_and_json_and_read_back_unchanged(tmp_path):
    r1 = compute_metrics(make_result(lambda t: 0.5 * np.exp(-t)), run="a", funnel=flat_funnel())
    r2 = compute_metrics(make_result(lambda t: np.where(t > 9, 0.2, 0.0)), run="b", funnel=flat_funnel())
    csv_path, json_path = write_metrics([r1, r2], tmp_path)
    df = metrics_dataframe([r1, r2])
    assert len(df) == 6 and set(JOINT_METRICS) <= set(df.columns)
    text = csv_path.read_text()
    assert text.splitlines()[0].startswith("run,controller,joint,status")
    payload = json.loads(json_path.read_text())  # strict JSON: NaN written as null
    assert payload["runs"]["b"]["joints"]["base"]["settling_time"] is None
    back = {rm.run: rm for rm in read_metrics_json(json_path)}
    for orig in (r1, r2):
        for metric in JOINT_METRICS:
            np.testing.assert_array_equal(back[orig.run].values(metric), orig.values(metric))


def test_bad_metric_requests_are_config_errors(tmp_path):
    rm = compute_metrics(make_result(lambda t: np.zeros(t.size)), run="a", funnel=flat_funnel())
    with pytest.raises(ConfigError, match="unknown metric"):
        rm.values("rmsee")
    with pytest.raises(ConfigError, match="need 3 values"):
        rm.replace_metric("rmse", [1.0])
    (tmp_path / "x.json").write_text("{}")
    with pytest.raises(ConfigError, match="not a spacerobot metrics file"):
        read_metrics_json(tmp_path / "x.json")


def test_after_ts_metrics_are_not_applicable_when_the_run_ends_before_ts(tmp_path):
    # Ts = 40 s, t_final = 10 s: "in the funnel after Ts" has no meaning; it must read n/a, not False
    res = make_result(lambda t: np.zeros(t.size))
    rm = compute_metrics(res, run="short", funnel=flat_funnel(Ts=40.0))
    assert [jm.in_funnel_after_ts for jm in rm.joints.values()] == [None, None, None]
    assert np.isnan(rm.values("in_funnel_after_ts")).all()
    assert np.isnan(rm.values("rmse_after_ts")).all() and np.isnan(rm.values("max_abs_error_after_ts")).all()
    assert len(rm.notes) == 1 and "Ts = 40 s >= t_final = 10 s (every joint)" in rm.notes[0]
    assert "n/a" in rm.notes[0]
    # Ts == t_final is n/a too (a single sample is no "after Ts" window); a per-joint Ts names the joints
    per_joint = compute_metrics(res, run="pj", funnel=Funnel(Ts=[5.0, 10.0, 12.0], lower_offset=0.1,
                                                              lower_amplitude=0.0, upper_offset=0.1,
                                                              upper_amplitude=0.0))
    assert [jm.in_funnel_after_ts for jm in per_joint.joints.values()] == [True, None, None]
    assert "(joint1, joint2)" in per_joint.notes[0] and "Ts = (10, 12) s" in per_joint.notes[0]
    # n/a and the note survive the JSON file
    write_metrics([rm], tmp_path)
    payload = json.loads((tmp_path / "metrics.json").read_text())
    assert payload["runs"]["short"]["joints"]["base"]["in_funnel_after_ts"] is None
    back = read_metrics_json(tmp_path / "metrics.json")[0]
    assert back.notes == rm.notes and back.joints["base"].in_funnel_after_ts is None
    # negative controls: with Ts < t_final the same records are in the funnel, and there is no note
    ok = compute_metrics(res, run="ok", funnel=flat_funnel(Ts=5.0))
    assert ok.values("in_funnel_after_ts").tolist() == [1.0] * 3 and ok.notes == ()
    assert "notes" not in ok.to_dict()  # files of ordinary runs are unchanged
    # a run that stopped before Ts (planned t_final > Ts) did fail: False, not n/a
    stopped = make_result(lambda t: np.zeros(t.size), t_end=4.0, status="diverged", status_time=4.0)
    rs = compute_metrics(stopped, run="s", funnel=flat_funnel(Ts=5.0), t_final=30.0)
    assert rs.values("in_funnel_after_ts").tolist() == [0.0] * 3 and rs.notes == ()


def test_claims_do_not_count_an_n_a_funnel_check_as_holding():
    from spacerobot.report.claims import CLAIMS, NOT_EVALUABLE, ReportParameters

    claims = {c.id: c for c in CLAIMS}
    res = make_result(lambda t: np.zeros(t.size))
    na = compute_metrics(res, run="na", funnel=flat_funnel(Ts=40.0))  # every after-Ts metric n/a
    ok = compute_metrics(res, run="ok", funnel=flat_funnel(Ts=5.0))
    per_joint = compute_metrics(res, run="pj", funnel=Funnel(Ts=[5.0, 12.0, 5.0], lower_offset=0.1,
                                                              lower_amplitude=0.0, upper_offset=0.1,
                                                              upper_amplitude=0.0))
    p = ReportParameters()
    three = claims["nnft_three_initial_conditions"]
    checks = dict(three.evaluate({"case1": na, "case2": ok, "case3": ok}, p).checks)
    assert checks["case1: run completed and every joint in the funnel after Ts"] is False
    assert checks["case2: run completed and every joint in the funnel after Ts"] is True  # negative control
    fixed = claims["mbft_fixed_time"].evaluate({"mbft": na}, p)
    assert fixed.verdict == NOT_EVALUABLE and ("MBFT in funnel after Ts", "(n/a, n/a, n/a)") in fixed.numbers
    checks = dict(claims["mbft_fixed_time"].evaluate({"mbft": per_joint}, p).checks)
    assert checks["joint1: stays in the funnel after Ts"] is False
    assert checks["base: stays in the funnel after Ts"] is True
