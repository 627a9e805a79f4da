"""Free-floating mode: the base attitude is not actuated; it turns by reaction to the arm, and its drift equals
the generalised Jacobian's prediction (the line integral of -H_bb^-1 H_bm along the joint path)."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.model.kinematics import free_floating_base_attitude

ROBOT = sr.Robot.paper()
# the joints swing (q_d = 0.8 sin t, 0.6 sin 1.3 t); the base's row of the reference is never tracked
REF = sr.SumOfSines([[0.0], [0.8], [0.6]], [[1.0], [1.0], [1.3]])
PD = sr.PD.default(ROBOT)


def test_free_floating_base_torque_is_zero_and_the_drift_matches_the_generalised_jacobian() -> None:
    res = sr.simulate(ROBOT, PD, REF, q0=[0.0, 0.0, 0.0], t_final=6.0, dt=1e-3, record_dt=1e-3,
                      actuator=sr.Actuator.free_floating())
    assert res.ok
    assert np.all(res.tau[:, 0] == 0.0) and np.max(np.abs(res.v[:, 0])) > 1.0  # commanded, but not applied
    L = np.array([ROBOT.mass_matrix(q)[0] @ dq for q, dq in zip(res.q, res.dq, strict=True)])
    assert np.max(np.abs(L)) < 1e-9  # angular momentum stays 0 (it started at 0)
    predicted = free_floating_base_attitude(ROBOT, res.q[:, 1:], base0=0.0)
    drift = np.max(np.abs(res.q[:, 0]))
    assert drift > 0.05  # the arm motion really turns the base
    assert np.max(np.abs(res.q[:, 0] - predicted)) < 1e-5 * max(1.0, drift)  # trapezoid over 1 ms records
    # negative control: with the base actuated the same law holds the base near q_d,0 = 0, far from the drift
    held = sr.simulate(ROBOT, PD, REF, q0=[0.0, 0.0, 0.0], t_final=6.0, dt=1e-3, record_dt=1e-3)
    assert np.max(np.abs(held.q[:, 0] - free_floating_base_attitude(ROBOT, held.q[:, 1:]))) > 0.01


def test_controllers_that_need_the_base_refuse_a_free_floating_base() -> None:
    assert sr.Actuator.free_floating().free_base
    for ctl in (sr.MBFT.paper(), sr.NNFT.strong(), sr.SMC.default(ROBOT), sr.PNN.default(ROBOT)):
        with pytest.raises(sr.ConfigError, match="needs the base attitude actuated"):
            sr.simulate(ROBOT, ctl, q0=[0.0, 0.0, 0.0], t_final=0.1, actuator=sr.Actuator.free_floating())
    with pytest.raises(sr.ConfigError, match="free_base"):
        sr.Actuator(free_base=1)  # type: ignore[arg-type]


def test_the_drift_summary_says_when_an_external_torque_broke_the_predictions_premise() -> None:
    """The generalised Jacobian's prediction assumes the angular momentum conserved: with a base torque the
    summary reported a 0.82 rad "prediction error" and nothing said why. angular_momentum_change does, and equals
    the impulse of the base torque (the independent check)."""
    from spacerobot import scenarios
    from spacerobot.motion_figures import base_drift_figure, motion_summary

    free = scenarios.load_shipped("free_floating_pd_drift", overrides=["solver.t_final=2.0"])
    quiet = motion_summary(free, free.simulate())
    assert abs(quiet["angular_momentum_change"]) < 1e-9  # conserved: the negative control
    pushed = scenarios.load_shipped("free_floating_pd_drift", overrides=[
        "solver.t_final=2.0", 'environment.disturbance.kind="constant"',
        "environment.disturbance.torque=[2.0, 0.0, 0.0]"])
    res = pushed.simulate()
    summary = motion_summary(pushed, res)
    assert summary["angular_momentum_change"] == pytest.approx(2.0 * 2.0, rel=1e-6)  # 2 N m for 2 s
    title = base_drift_figure(res, pushed.robot).axes[0].get_title()
    assert "the prediction assumes the angular momentum conserved; an external torque changed it by up to +4" in title
    assert "external torque" not in base_drift_figure(free.simulate(), free.robot).axes[0].get_title()


def test_a_base_torque_that_averages_to_zero_is_reported_by_its_largest_change() -> None:
    """A sinusoidal base torque over whole periods returns L to L(0): L(end) - L(0) ~ 0 while the prediction is off
    by 0.6 rad, and the figure said nothing (found by a user probe). The largest change is the torque's impulse
    up to t = pi / w, 2 A / w (the independent check); the end-to-end change is the negative control."""
    from spacerobot import scenarios
    from spacerobot.motion_figures import base_drift_figure, motion_summary

    w = 2.0 * np.pi / 5.0  # one period in the scenario's 5 s
    sc = scenarios.load_shipped("free_floating_pd_drift", overrides=[
        'environment.disturbance.kind="sinusoid"', "environment.disturbance.amplitude=[5.0, 0.0, 0.0]",
        f"environment.disturbance.frequency={w!r}"])
    res = sc.simulate()
    summary = motion_summary(sc, res)
    assert abs(summary["angular_momentum_change"]) < 1e-6  # back to L(0): the old check saw nothing
    assert summary["angular_momentum_largest_change"] == pytest.approx(2.0 * 5.0 / w, rel=1e-4)
    assert summary["base_drift_max_prediction_error_rad"] > 0.1
    title = base_drift_figure(res, sc.robot).axes[0].get_title()
    assert "an external torque changed it by up to +7.96 kg m^2/s" in title, title


def test_the_initial_angular_momentum_keeps_its_sign() -> None:
    """run.json's initial_angular_momentum was |L0|: a run spinning clockwise read as counter-clockwise."""
    from spacerobot import scenarios
    from spacerobot.motion_figures import motion_summary

    for w0 in (-0.3, 0.3):
        sc = scenarios.load_shipped("free_floating_pd_drift", overrides=["solver.t_final=0.5",
                                                                         f"initial_state.dq0=[{w0}, 0.0, 0.0]"])
        got = motion_summary(sc, sc.simulate())["initial_angular_momentum"]
        expected = float((sc.robot.mass_matrix(sc.q0) @ np.array([w0, 0.0, 0.0]))[0])  # D[0, :] dq0
        assert got == pytest.approx(expected, rel=1e-12)
        assert np.sign(got) == np.sign(w0)


def test_the_angular_momentum_along_a_trajectory_is_d_row_0_times_dq_at_every_sample() -> None:
    """kinematics.angular_momentum against D(q)[0, :] dq from the mass matrix, sample by sample; the negative
    control pairs each q with another sample's dq."""
    from spacerobot.model import kinematics

    robot = sr.Robot.paper()
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (50, 3))
    dQ = rng.normal(0.0, 1.0, (50, 3))
    L = kinematics.angular_momentum(robot, Q, dQ)
    ref = np.array([(robot.mass_matrix(q) @ dq)[0] for q, dq in zip(Q, dQ, strict=True)])
    np.testing.assert_allclose(L, ref, rtol=1e-12, atol=1e-12)
    assert kinematics.angular_momentum(robot, Q[0], dQ[0]).shape == ()
    assert np.abs(kinematics.angular_momentum(robot, Q, np.roll(dQ, 1, axis=0)) - ref).max() > 1e-2
    with pytest.raises(sr.ConfigError, match="dq must have the shape of q"):
        kinematics.angular_momentum(robot, Q, dQ[:, :2])


def test_a_momentum_change_without_a_disturbance_is_called_integration_error() -> None:
    """dopri5 at rtol = atol = 1e-4 changes L by integration error alone: the figure blamed an external torque."""
    from spacerobot import scenarios
    from spacerobot.motion_figures import angular_momentum_change, base_drift_figure

    sc = scenarios.load_shipped("free_floating_pd_drift", overrides=[
        'solver.method="dopri5"', "solver.rtol=1e-4", "solver.atol=1e-4", "solver.record_dt=0.01",
        "solver.t_final=5.0"])
    res = sc.simulate()
    assert abs(angular_momentum_change(res, sc.robot)) > 1e-6  # the case: not conserved to the threshold
    title = base_drift_figure(res, sc.robot).axes[0].get_title()
    assert "the integration error (no external torque acts) changed it by" in title, title


def test_a_run_that_starts_spinning_is_predicted_with_its_angular_momentum() -> None:
    """A free-floating run with dq0 != 0 carries L0 = D[0, :] dq0 != 0 for ever: the base turns by L0 / H_bb on
    top of the joints' share. The summary used the L = 0 line integral and reported a 1.2-1.9 rad "prediction
    error" with the momentum conserved to 1e-12. Independent check: free_floating_base_rate at L0 integrated
    along the recorded path; negative control: the L = 0 prediction, which misses by far."""
    from scipy.integrate import cumulative_trapezoid

    from spacerobot.model.kinematics import free_floating_base_rate
    from spacerobot.motion_figures import base_drift, base_drift_figure

    dq0 = [0.3, 0.5, -0.3]
    res = sr.simulate(ROBOT, PD, REF, q0=[0.0, 0.0, 0.0], dq0=dq0, t_final=4.0, dt=1e-3, record_dt=1e-3,
                      actuator=sr.Actuator.free_floating())
    assert res.ok
    L0 = float(ROBOT.mass_matrix(res.q[0])[0] @ res.dq[0])
    L = np.array([ROBOT.mass_matrix(q)[0] @ dq for q, dq in zip(res.q, res.dq, strict=True)])
    assert abs(L0) > 1.0 and np.max(np.abs(L - L0)) < 1e-9  # spinning, and conserved
    independent = cumulative_trapezoid(free_floating_base_rate(ROBOT, res.q, res.dq[:, 1:], angular_momentum=L0),
                                       res.t, initial=0.0)
    pred, L_abs = base_drift(res, ROBOT)
    assert L_abs == pytest.approx(abs(L0), rel=1e-12)
    drift = float(np.max(np.abs(res.q[:, 0])))
    assert drift > 0.5
    assert np.max(np.abs(pred - res.q[:, 0])) < 1e-5 * drift  # trapezoid over 1 ms records
    assert np.max(np.abs(pred - independent)) < 1e-5 * drift
    at_rest = free_floating_base_attitude(ROBOT, res.q[:, 1:], base0=0.0)  # L = 0: the old prediction
    assert np.max(np.abs(at_rest - res.q[:, 0])) > 0.1 * drift
    assert "int L(0) / H_bb dt" in base_drift_figure(res, ROBOT).axes[0].get_legend_handles_labels()[1][1]
    with pytest.raises(sr.ConfigError, match="needs the sample times t"):
        free_floating_base_attitude(ROBOT, res.q[:, 1:], angular_momentum=L0)
    with pytest.raises(sr.ConfigError, match="t must be 4001 finite, increasing"):
        free_floating_base_attitude(ROBOT, res.q[:, 1:], angular_momentum=L0, t=res.t[::-1])
