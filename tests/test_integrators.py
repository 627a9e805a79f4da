"""The compiled integrators: RK4's observed order, Dormand-Prince's error control, the zero-order hold.

Convergence is measured on the recorded states (q, dq) on a common 20 ms grid against a Dormand-Prince run at
rtol = 1e-13, which itself agrees with RK4 at dt = 1.5625e-4 to 1.3e-11 (checked below). The funnel stage
guard needs a barrier controller and is tested with the controllers (tests/test_funnel*).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import PD, Actuator, OpenLoop, Robot, Sinusoid, simulate

ROBOT = Robot.paper()
PD_GAINS = PD.from_inertia(ROBOT)
REFERENCE = Sinusoid(amplitude=[1.0, 0.5, -0.3], frequency=[1.0, 2.0, 1.5], phase=[0.0, 0.5, 1.0])
Q0 = [1.5, 1.0, 1.0]
T_FINAL = 3.0
REC = 0.02
OPEN_LOOP = OpenLoop(amplitude=[[3.0], [-2.0], [1.0]], frequency=[[1.0], [1.3], [2.0]],
                     phase=[[0.0], [np.pi / 2], [0.0]])
OL_Q0, OL_DQ0 = [0.2, 0.5, -0.4], [1.0, -2.0, 3.0]


def _state(res) -> np.ndarray:
    return np.hstack([res.q, res.dq])


def _closed_loop(**kw):
    return simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=T_FINAL, record_dt=REC, **kw)


def _open_loop(**kw):
    return simulate(ROBOT, OPEN_LOOP, q0=OL_Q0, dq0=OL_DQ0, t_final=T_FINAL, record_dt=REC, **kw)


@pytest.fixture(scope="module")
def closed_loop_reference() -> np.ndarray:
    res = _closed_loop(dt=1e-3, method="dopri5", rtol=1e-13, atol=1e-14)
    assert res.ok
    return _state(res)


def observed_orders(errors: list[float]) -> np.ndarray:
    """log2 of successive error ratios for step sizes that halve."""
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


# -- RK4 -----------------------------------------------------------------------------------------------------

def test_reference_solution_agrees_between_dopri5_and_fine_rk4(closed_loop_reference) -> None:
    # measured 1.3e-11 (RK4 at dt = 1.5625e-4 has error ~1.4e-11 by extrapolation from the order test);
    # tolerance 1e-9
    fine = _state(_closed_loop(dt=1.5625e-4))
    assert np.max(np.abs(fine - closed_loop_reference)) < 1e-9


def test_rk4_has_order_four_on_a_smooth_closed_loop(closed_loop_reference) -> None:
    # PD (from_inertia, wn = 5 rad/s) on sinusoids, no dead zone. Measured errors 3.2e-4, 1.7e-5, 9.4e-7,
    # 5.6e-8 at dt = 1e-2 .. 1.25e-3: orders 4.26, 4.13, 4.06.
    errors = [np.max(np.abs(_state(_closed_loop(dt=dt)) - closed_loop_reference))
              for dt in (1e-2, 5e-3, 2.5e-3, 1.25e-3)]
    orders = observed_orders(errors)
    assert np.all((orders > 3.7) & (orders < 4.6)), orders
    assert abs(orders[-1] - 4.0) < 0.2


def test_rk4_has_order_four_on_the_open_loop() -> None:
    # measured errors 6.4e-8, 4.0e-9, 2.5e-10, 1.6e-11 at dt = 2e-2 .. 2.5e-3: orders 3.98, 3.99, 3.99
    ref = _state(_open_loop(dt=1e-3, method="dopri5", rtol=1e-13, atol=1e-14))
    errors = [np.max(np.abs(_state(_open_loop(dt=dt)) - ref)) for dt in (2e-2, 1e-2, 5e-3, 2.5e-3)]
    orders = observed_orders(errors)
    assert np.all(np.abs(orders - 4.0) < 0.2), orders


def test_dead_zone_kinks_break_fourth_order_convergence() -> None:
    # negative control of the order test: through the paper's dead zone the RHS has kinks and the fitted
    # order over dt = 1e-2 .. 6.25e-4 drops to 1.9 (measured; individual ratios are erratic). Reference:
    # Dormand-Prince at rtol 1e-12, which rejects steps at the kinks (agrees with rtol 1e-13 to 1.4e-10).
    act = Actuator.paper()
    ref = _state(_closed_loop(dt=1e-3, method="dopri5", rtol=1e-12, atol=1e-13, actuator=act))
    dts = np.array([1e-2, 5e-3, 2.5e-3, 1.25e-3, 6.25e-4])
    errors = [np.max(np.abs(_state(_closed_loop(dt=dt, actuator=act)) - ref)) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert slope < 3.0


# -- Dormand-Prince ------------------------------------------------------------------------------------------

def test_dopri5_meets_its_tolerance_and_tightening_it_buys_accuracy(closed_loop_reference) -> None:
    # atol = rtol / 100. Measured global error / rtol: 0.85, 0.79, 0.71 at rtol = 1e-6, 1e-8, 1e-10 (states
    # up to ~10); tolerance: error <= 10 rtol. Work grows as the tolerance tightens.
    errors, work = [], []
    for rtol in (1e-6, 1e-8, 1e-10):
        res = _closed_loop(dt=1e-3, method="dopri5", rtol=rtol, atol=rtol * 1e-2)
        assert res.ok
        err = np.max(np.abs(_state(res) - closed_loop_reference))
        assert err <= 10.0 * rtol, (rtol, err)
        errors.append(err)
        work.append(res.stats["n_rhs"])
    assert errors[0] > errors[1] > errors[2]
    assert work[0] < work[1] < work[2]


def test_dopri5_records_land_exactly_on_the_record_grid() -> None:
    res = _closed_loop(dt=1e-3, method="dopri5", rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(res.t, np.arange(res.t.size) * REC, rtol=0, atol=1e-12)
    assert res.t[-1] == pytest.approx(T_FINAL, abs=1e-12)


def test_dopri5_loose_tolerance_is_measurably_worse(closed_loop_reference) -> None:
    # negative control: rtol = 1e-4 misses the 1e-8 accuracy by orders of magnitude (measured 2.9e-5)
    res = _closed_loop(dt=1e-3, method="dopri5", rtol=1e-4, atol=1e-6)
    assert np.max(np.abs(_state(res) - closed_loop_reference)) > 1e-6


# -- zero-order hold -----------------------------------------------------------------------------------------

def _pd_command(res) -> np.ndarray:
    """The PD law -Kp (q - q_d) - Kd (dq - dq_d) evaluated on recorded samples [N m]."""
    return -PD_GAINS.kp * (res.q - res.qd) - PD_GAINS.kd * (res.dq - res.dqd)


def test_zero_order_hold_keeps_the_command_constant_over_each_sample_period() -> None:
    period, dt = 0.01, 1e-3
    res = _closed_loop_zoh(period, dt)
    assert res.ok
    per = round(period / dt)
    blocks = res.v[: (res.t.size - 1) // per * per].reshape(-1, per, 3)
    # constant within each period, bit for bit
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], per, axis=1))
    # and at each sampling instant it is the PD law of the state sampled there
    samples = np.arange(0, res.t.size, per)
    np.testing.assert_allclose(res.v[samples], _pd_command(res)[samples], rtol=1e-13, atol=1e-10)
    # it changes from one period to the next (the check is not vacuous)
    assert np.min(np.max(np.abs(np.diff(blocks[:, 0], axis=0)), axis=1)) > 0.0


def _closed_loop_zoh(period: float, dt: float):
    return simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=1.0, dt=dt, record_dt=dt, sample_period=period)


def test_continuous_time_command_is_not_held() -> None:
    # negative control: without sample_period the recorded command follows the state at every record
    res = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=1.0, dt=1e-3, record_dt=1e-3)
    assert np.min(np.max(np.abs(np.diff(res.v[:100], axis=0)), axis=1)) > 0.0
    np.testing.assert_allclose(res.v, _pd_command(res), rtol=1e-13, atol=1e-10)


def test_zero_order_hold_converges_to_the_continuous_loop_as_the_period_shrinks() -> None:
    # holding a command over a period T_s perturbs the loop by O(T_s): measured max|q error| 1.6e-2,
    # 1.6e-3, 1.6e-4 for T_s = 10, 1, 0.1 ms against the continuous loop (ratio 10.1, 10.0 per decade)
    cont = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=1.0, dt=1e-4, record_dt=1e-2)
    errs = []
    for period in (1e-2, 1e-3, 1e-4):
        res = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=1.0, dt=1e-4, record_dt=1e-2,
                       sample_period=period)
        errs.append(np.max(np.abs(res.q - cont.q)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 5.0) & (ratios < 20.0)), errs


def test_dopri5_steps_are_not_capped_by_the_record_grid_and_dense_records_are_accurate() -> None:
    # 1 ms records (3001) from far fewer steps; the records between steps come from the 4th-order continuous
    # extension. Measured against RK4 at dt = 1.25e-4 on the same 1 ms grid: 8.6e-9 from 519 steps at
    # rtol = 1e-8; tolerance 10 rtol on states up to ~10.
    fine = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=T_FINAL, record_dt=1e-3, dt=1.25e-4)
    res = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=T_FINAL, record_dt=1e-3, dt=1e-3,
                   method="dopri5", rtol=1e-8, atol=1e-10)
    assert res.ok and res.t.size == 3001
    assert res.stats["n_steps"] < res.t.size / 3
    err = np.max(np.abs(_state(res) - _state(fine)))
    assert err <= 10 * 1e-8, err


def test_dense_output_is_better_than_linear_interpolation_between_steps() -> None:
    # negative control for the continuous extension: linear interpolation over the average step length (what a
    # naive recorder would do between steps) misses by far more than the dense output does (measured 1.3e-2
    # against 8.6e-9).
    fine = _state(simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=T_FINAL, record_dt=1e-3, dt=1.25e-4))
    coarse = simulate(ROBOT, PD_GAINS, REFERENCE, q0=Q0, t_final=T_FINAL, record_dt=1e-3, dt=1e-3,
                      method="dopri5", rtol=1e-8, atol=1e-10)
    every = max(1, round(coarse.t.size / coarse.stats["n_steps"]))  # about one record per step
    idx = np.append(np.arange(0, coarse.t.size - 1, every), coarse.t.size - 1)
    linear = np.empty_like(fine)
    for j in range(fine.shape[1]):
        linear[:, j] = np.interp(coarse.t, coarse.t[idx], _state(coarse)[idx, j])
    dense_err = np.max(np.abs(_state(coarse) - fine))
    linear_err = np.max(np.abs(linear - fine))
    assert linear_err > 100 * dense_err, (linear_err, dense_err)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_a_torque_beyond_float64_is_reported_as_such_not_as_a_singular_mass_matrix(method) -> None:
    """A 1e200 N m torque sends a stage's state to inf, whose NaN angles then make D NaN: it was reported as "the
    mass matrix lost positive definiteness" while D(q0) had eigenvalues 0.78, 5.1 and 39.7."""
    from spacerobot.sim import driver

    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.OpenLoop.zero(), q0=[0.1] * 3, t_final=0.01, method=method,
                      environment=sr.Environment(disturbance=sr.Disturbance.constant(1e200)))
    assert res.status == "diverged" and "a stage of the step reached a non-finite state" in res.message
    # a law given that non-finite state returns a non-finite command: the state, not the law, is to blame
    pd = sr.simulate(robot, sr.PD.default(robot), q0=[0.1] * 3, t_final=0.01, method=method,
                     environment=sr.Environment(disturbance=sr.Disturbance.constant(1e200)))
    assert pd.status == "diverged" and "a stage of the step reached a non-finite state" in pd.message, pd.message
    # the negative control: with a finite stage the same failed solve still means a singular mass matrix
    finite, bad = np.zeros(3), np.array([0.0, np.inf, 0.0])
    assert driver._finite_state(finite, finite, 3) and not driver._finite_state(finite, bad, 3)
    assert driver._fail_from_rhs(driver._R_SINGULAR) == (driver.ST_DIVERGED, driver.CAUSE_SINGULAR_MASS)
    assert driver._fail_from_rhs(driver._R_NONFINITE_STAGE) == (driver.ST_DIVERGED, driver.CAUSE_NONFINITE_STAGE)


def test_a_law_that_returns_a_non_finite_command_at_a_finite_state_is_blamed() -> None:
    """The negative control of the test above: the law's own NaN is "the controller's command became
    non-finite"."""
    from numba import njit

    @njit(cache=False)
    def nan_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
        for i in range(q.shape[0]):
            v[i] = np.nan if t > 0.005 else 0.0
        return 0

    @dataclasses.dataclass(frozen=True, eq=False)
    class NaNLaw(sr.Controller):
        law = staticmethod(nan_law)

        def pack(self, m):
            return np.zeros(1)

    res = sr.simulate(sr.Robot.paper(), NaNLaw(), q0=[0.1] * 3, t_final=0.01)
    assert res.status == "diverged" and "the controller's command became non-finite" in res.message, res.message
