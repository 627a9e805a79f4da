"""Conservation laws of the simulated plant (reconstruction.md 2.4 and 11, CI tests 3), through ``simulate``.

* tau = 0: the kinetic energy T = 1/2 dq' D dq is conserved (RK4 at small dt; Dormand-Prince at tight tol);
* tau_0 = 0 (joint torques on): the angular momentum about the system CoM, p_th0 = (D dq)_0, is conserved,
  because th0 is cyclic; with a base torque it changes by exactly the torque's integral;
* power balance: T(t) - T(0) = int_0^t dq . tau dt.

Negative controls: energy measured with a wrong model, the Appendix-A printed H(2,1), RK4 at a coarse step, a
base torque, and the power balance computed with the command v instead of the dead zone's output tau.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, solve_ivp

import appendix_a
from full_planar_model import random_robot_parameters
from spacerobot import Actuator, OpenLoop, Robot, SimulationResult, simulate


def _robot(n: int) -> Robot:
    if n == 2:
        return Robot.paper()
    return Robot(**random_robot_parameters(np.random.default_rng(40 + n), n))


def _initial_state(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(50 + n)
    return rng.uniform(-1.0, 1.0, n + 1), rng.uniform(-3.0, 3.0, n + 1)


def kinetic_energy(robot: Robot, res: SimulationResult) -> np.ndarray:
    return np.array([robot.kinetic_energy(q, dq) for q, dq in zip(res.q, res.dq, strict=True)])


def angular_momentum(robot: Robot, res: SimulationResult) -> np.ndarray:
    return np.array([robot.angular_momentum(q, dq) for q, dq in zip(res.q, res.dq, strict=True)])


def relative_drift(x: np.ndarray) -> float:
    return float(np.max(np.abs(x - x[0])) / abs(x[0]))


def _joint_torques(m: int, base_amplitude: float = 0.0, joint_scale: float = 1.0) -> OpenLoop:
    """tau_0 = base_amplitude sin t and smooth joint torques tau_j = a_j sin(w_j t + p_j) [N m]."""
    amp = np.array([base_amplitude] + [joint_scale * a for a in (-2.0, 1.0, 0.5, -0.7)])[:m]
    freq = np.array([1.0, 1.3, 2.0, 0.7, 1.7][:m])
    phase = np.array([0.0, np.pi / 2, 0.0, 0.3, -0.4][:m])
    return OpenLoop(amplitude=amp[:, None], frequency=freq[:, None], phase=phase[:, None])


# -- kinetic energy -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_kinetic_energy_is_conserved_without_torque_rk4(n: int) -> None:
    # RK4, dt = 1e-3, 10 s, |dq0| up to 3 rad/s. Measured relative drift 1.3e-13, 2.7e-13, 3.2e-13
    # (n = 1, 2, 3); tolerance 1e-11.
    robot = _robot(n)
    q0, dq0 = _initial_state(n)
    res = simulate(robot, OpenLoop.zero(), q0=q0, dq0=dq0, t_final=10.0, dt=1e-3, record_dt=0.01)
    assert res.ok
    assert np.all(res.tau == 0.0)
    assert relative_drift(kinetic_energy(robot, res)) < 1e-11


def test_kinetic_energy_drift_of_coarse_rk4_is_detected_and_shrinks_fourth_order() -> None:
    # negative control of the energy check: at dt = 0.005 the drift (measured 1.9e-10) is above the 1e-11
    # tolerance, and it falls as dt^4 (measured 9.9e-8, 4.0e-9, 1.9e-10, 1.0e-11 at dt = 0.02 .. 0.0025:
    # observed orders 4.6, 4.4, 4.2 approaching 4)
    robot = Robot.paper()
    q0, dq0 = _initial_state(2)
    drifts = []
    for dt in (0.005, 0.0025):
        res = simulate(robot, OpenLoop.zero(), q0=q0, dq0=dq0, t_final=20.0, dt=dt, record_dt=0.04)
        drifts.append(relative_drift(kinetic_energy(robot, res)))
    assert drifts[0] > 1e-11
    assert 3.5 < np.log2(drifts[0] / drifts[1]) < 4.7


def test_kinetic_energy_is_conserved_without_torque_dopri5() -> None:
    # Dormand-Prince at rtol = atol = 1e-12, 20 s: measured relative drift 3.0e-12 (2.1e-9 at rtol 1e-9,
    # 7.1e-6 at rtol 1e-5). Tolerance 1e-10 (the spec asks < 1e-9).
    robot = Robot.paper()
    q0, dq0 = _initial_state(2)
    res = simulate(robot, OpenLoop.zero(), q0=q0, dq0=dq0, t_final=20.0, method="dopri5", rtol=1e-12,
                   atol=1e-12, record_dt=0.5)
    assert res.ok
    assert relative_drift(kinetic_energy(robot, res)) < 1e-10
    loose = simulate(robot, OpenLoop.zero(), q0=q0, dq0=dq0, t_final=20.0, method="dopri5", rtol=1e-5,
                     atol=1e-5, record_dt=0.5)
    assert relative_drift(kinetic_energy(robot, loose)) > 1e-7  # the tolerance is what buys the accuracy


def test_kinetic_energy_of_a_wrong_model_is_not_conserved_along_the_true_motion() -> None:
    # negative control: the same trajectory, energy evaluated with the other base geometry (a0 = l0),
    # drifts by 6% (measured) - the energy check is specific to the model that generated the motion
    robot = Robot.paper()
    q0, dq0 = _initial_state(2)
    res = simulate(robot, OpenLoop.zero(), q0=q0, dq0=dq0, t_final=10.0, dt=1e-3, record_dt=0.05)
    assert relative_drift(kinetic_energy(Robot.paper(base_com_to_joint1="l0"), res)) > 1e-2


@pytest.mark.parametrize("typo", [False, True])
def test_appendix_a_conserves_energy_only_without_the_printed_h21(typo: bool) -> None:
    # Appendix A integrated by DOP853 (rtol 1e-12), tau = 0, 20 s. Measured relative drift 7e-13 without the
    # typo and 5.6% with it (spec: 5e-12 and 36% from another initial state). Tolerance 1e-9.
    robot = Robot.paper()
    E = robot.energy_coefficients()
    q0, dq0 = _initial_state(2)

    def rhs(t, y):
        return np.concatenate([y[3:], appendix_a.forward_dynamics(E, y[:3], y[3:], np.zeros(3), typo=typo)])

    sol = solve_ivp(rhs, (0.0, 20.0), np.concatenate([q0, dq0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, 20.0, 101))
    T = np.array([appendix_a.kinetic_energy(E, sol.y[:3, k], sol.y[3:, k]) for k in range(sol.t.size)])
    if typo:
        assert relative_drift(T) > 1e-2
    else:
        assert relative_drift(T) < 1e-9


# -- angular momentum ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_angular_momentum_is_conserved_with_joint_torques_and_no_base_torque(n: int) -> None:
    # RK4 dt = 1e-3, 10 s, joint torques on, tau_0 = 0 (also through the paper's dead zone, DZ(0) = 0).
    # Measured max|p - p(0)| / max|p|: smooth torques <= 4.4e-13 (tolerance 1e-11); through the dead zone,
    # whose kinks cost RK4 its order at each crossing, <= 1.5e-11 (n = 3; tolerance 1e-9).
    robot = _robot(n)
    q0, dq0 = _initial_state(n)
    for actuator, scale, tol in ((None, 1.0, 1e-11), (Actuator.paper(), 8.0, 1e-9)):
        res = simulate(robot, _joint_torques(robot.n_dof, 0.0, scale), q0=q0, dq0=dq0, t_final=10.0, dt=1e-3,
                       record_dt=0.01, actuator=actuator)
        assert res.ok
        assert np.all(res.tau[:, 0] == 0.0) and np.max(np.abs(res.tau[:, 1:])) > 0.4
        p = angular_momentum(robot, res)
        assert np.max(np.abs(p - p[0])) < tol * np.max(np.abs(p))


def test_base_torque_changes_angular_momentum_by_its_integral() -> None:
    # negative control with a prediction: tau_0 = 3 sin t gives p(t) - p(0) = 3 (1 - cos t), up to 6 N m s;
    # measured error of the prediction 1.3e-11 (tolerance 1e-9), so the conservation check above fails by
    # 11 orders of magnitude
    robot = Robot.paper()
    q0, dq0 = _initial_state(2)
    res = simulate(robot, _joint_torques(3, 3.0), q0=q0, dq0=dq0, t_final=10.0, dt=1e-3, record_dt=0.01)
    p = angular_momentum(robot, res)
    predicted = 3.0 * (1.0 - np.cos(res.t))
    assert np.max(np.abs(p - p[0] - predicted)) < 1e-9
    assert np.max(np.abs(p - p[0])) > 5.0


# -- power balance ------------------------------------------------------------------------------------------

def _work(res: SimulationResult, torque: np.ndarray) -> np.ndarray:
    """int_0^t dq . torque dt by cumulative Simpson over the recorded samples [J]."""
    return cumulative_simpson(np.sum(res.dq * torque, axis=1), x=res.t, initial=0.0)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_power_balance_kinetic_energy_change_equals_work_of_the_applied_torque(n: int) -> None:
    # smooth torques (base included), no dead zone, records every 1 ms; measured max|dT - W| 9e-12, 4.1e-11,
    # 4.4e-11 J for changes of 14, 17, 12 J (n = 1, 2, 3); tolerance 1e-10 * max(1 J, max|dT|)
    robot = _robot(n)
    q0, dq0 = _initial_state(n)
    res = simulate(robot, _joint_torques(robot.n_dof, 3.0), q0=q0, dq0=dq0, t_final=10.0, dt=1e-3,
                   record_dt=1e-3)
    T = kinetic_energy(robot, res)
    dT = T - T[0]
    assert np.max(np.abs(dT)) > 1.0
    assert np.max(np.abs(dT - _work(res, res.tau))) < 1e-10 * max(1.0, np.max(np.abs(dT)))


def test_power_balance_through_the_dead_zone_uses_tau_not_the_command() -> None:
    # with the paper's dead zone the integrand has kinks, so Simpson is less accurate: measured 1.1e-5 J
    # for the applied torque tau (tolerance 5e-4 J), while the work of the command v misses by 43 J
    # (negative control: the balance distinguishes what the actuator delivers from what was asked)
    robot = Robot.paper()
    q0, dq0 = _initial_state(2)
    ol = OpenLoop(amplitude=[[8.0], [-7.0], [6.0]], frequency=[[1.0], [1.3], [2.0]],
                  phase=[[0.0], [np.pi / 2], [0.0]])
    res = simulate(robot, ol, q0=q0, dq0=dq0, t_final=10.0, dt=1e-3, record_dt=1e-3,
                   actuator=Actuator.paper())
    dT = kinetic_energy(robot, res)
    dT -= dT[0]
    assert np.max(np.abs(dT - _work(res, res.tau))) < 5e-4
    assert np.max(np.abs(dT - _work(res, res.v))) > 1.0
