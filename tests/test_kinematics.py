"""End-effector kinematics (spacerobot.model.kinematics) against independent computations.

* forward kinematics: the compiled ``end_effector_position`` against ``Robot.body_positions`` and against a
  from-scratch chain written here (positions from the base CoM, then the mass-weighted mean subtracted; no
  barycentric matrix);
* J against the complex-step derivative of that independent chain (exact to rounding) and central differences of
  ``body_positions``; Jdot against central differences of J along a smooth path;
* velocity and acceleration against 4th-order finite differences of a simulated, fully actuated trajectory;
* the generalised Jacobian J* against a simulated free-floating motion (no base torque, joint torques on, from
  rest): the angular momentum it assumes stays zero, and J* dq_m matches the simulated end-effector velocity;
* the base attitude predicted from the joint path alone (line integral of -H_bb^-1 H_bm) against the same run.

Negative controls: a perturbed J fails the complex-step check, Jdot = 0 fails its check, the fixed-base J_m dq_m
misses the free-floating velocity, and J* and the attitude prediction fail once a base torque breaks the momentum
assumption.
"""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from full_planar_model import random_robot_parameters
from spacerobot import ConfigError, OpenLoop, Robot, SimulationResult, simulate
from spacerobot.model import kinematics as kin


def _robot(n: int) -> Robot:
    if n == 2:
        return Robot.paper()
    return Robot(**random_robot_parameters(np.random.default_rng(70 + n), n))


def independent_end_effector(robot: Robot, q: np.ndarray) -> np.ndarray:
    """End effector relative to the system CoM, built link by link (works for complex q: complex step)."""
    m, L, d = robot.masses, robot.lengths, robot.com_offsets
    phi = np.cumsum(q)
    e = np.array([np.cos(phi), np.sin(phi)])  # (2, m)
    joint = (L[0] - d[0]) * e[:, 0]  # joint 1, measured from the base CoM
    coms = [np.zeros(2, dtype=q.dtype)]
    for i in range(1, robot.n_dof):
        coms.append(joint + d[i] * e[:, i])
        joint = joint + L[i] * e[:, i]
    centre = sum(mi * ci for mi, ci in zip(m, coms, strict=True)) / m.sum()
    return joint - centre


def complex_step_jacobian(robot: Robot, q: np.ndarray, h: float = 1e-30) -> np.ndarray:
    J = np.empty((2, robot.n_dof))
    for k in range(robot.n_dof):
        qc = q.astype(complex)
        qc[k] += 1j * h
        J[:, k] = independent_end_effector(robot, qc).imag / h
    return J


def fd4(x: np.ndarray, h: float) -> np.ndarray:
    """4th-order central first derivative along axis 0 (drops two samples at each end)."""
    return (-x[4:] + 8 * x[3:-1] - 8 * x[1:-3] + x[:-4]) / (12 * h)


def fd4_second(x: np.ndarray, h: float) -> np.ndarray:
    """4th-order central second derivative along axis 0 (drops two samples at each end)."""
    return (-x[4:] + 16 * x[3:-1] - 30 * x[2:-2] + 16 * x[1:-3] - x[:-4]) / (12 * h * h)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# -- forward kinematics and Jacobians -------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 4])
def test_position_agrees_with_body_positions_and_an_independent_chain(n: int) -> None:
    robot = _robot(n)
    Q = np.random.default_rng(n).uniform(-np.pi, np.pi, (50, n + 1))
    p = kin.end_effector_position(robot, Q)
    assert p.shape == (50, 2)
    np.testing.assert_allclose(p, robot.body_positions(Q).end_effector, rtol=0, atol=1e-13)
    ind = np.array([independent_end_effector(robot, q) for q in Q])
    np.testing.assert_allclose(p, ind, rtol=0, atol=1e-13)
    # one configuration gives one point; leading axes are kept
    np.testing.assert_array_equal(kin.end_effector_position(robot, Q[3]), p[3])
    assert kin.end_effector_position(robot, Q.reshape(5, 10, n + 1)).shape == (5, 10, 2)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_jacobian_equals_complex_step_and_central_differences(n: int) -> None:
    robot = _robot(n)
    Q = np.random.default_rng(10 + n).uniform(-np.pi, np.pi, (20, n + 1))
    Js = kin.jacobian(robot, Q)
    assert Js.shape == (20, 2, n + 1)
    h = 1e-6
    worst_cs = worst_fd = 0.0
    for q, J in zip(Q, Js, strict=True):
        Jcs = complex_step_jacobian(robot, q)
        worst_cs = max(worst_cs, float(np.max(np.abs(J - Jcs))))
        Jfd = np.empty_like(J)
        for k in range(n + 1):
            dq = np.zeros(n + 1)
            dq[k] = h
            Jfd[:, k] = (robot.body_positions(q + dq).end_effector - robot.body_positions(q - dq).end_effector) / (
                2 * h)
        worst_fd = max(worst_fd, float(np.max(np.abs(J - Jfd))))
    assert worst_cs < 1e-13
    assert worst_fd < 1e-8
    # negative control: a one-part-per-million error in one entry is caught by the complex-step check
    J_bad = Js[0].copy()
    J_bad[0, -1] *= 1 + 1e-6
    assert np.max(np.abs(J_bad - complex_step_jacobian(robot, Q[0]))) > 1e2 * 1e-13


@pytest.mark.parametrize("n", [1, 2, 4])
def test_jacobian_dot_equals_central_differences_of_j_along_a_path(n: int) -> None:
    robot = _robot(n)
    rng = np.random.default_rng(20 + n)
    a, b, w = rng.uniform(-1, 1, (3, n + 1))

    def q_of(t: np.ndarray) -> np.ndarray:
        return a + b * t[..., None] + 0.5 * np.sin(2 * t[..., None] + w)

    def dq_of(t: np.ndarray) -> np.ndarray:
        return b + np.cos(2 * t[..., None] + w)

    t = np.linspace(0.0, 3.0, 31)
    h = 1e-5
    fd = (kin.jacobian(robot, q_of(t + h)) - kin.jacobian(robot, q_of(t - h))) / (2 * h)
    Jd = kin.jacobian_dot(robot, q_of(t), dq_of(t))
    assert Jd.shape == (31, 2, n + 1)
    err = float(np.max(np.abs(Jd - fd)))
    assert err < 1e-8
    # acceleration identity a = J ddq + Jdot dq against the compiled acceleration
    ddq = -2 * np.sin(2 * t[:, None] + w)
    J = kin.jacobian(robot, q_of(t))
    acc = np.einsum("kij,kj->ki", J, ddq) + np.einsum("kij,kj->ki", Jd, dq_of(t))
    np.testing.assert_allclose(kin.end_effector_acceleration(robot, q_of(t), dq_of(t), ddq), acc, atol=1e-12)
    # negative control: ignoring Jdot (a common shortcut) is far off
    assert float(np.max(np.abs(fd))) > 1e4 * 1e-8


# -- against simulated motions -------------------------------------------------------------------------------

def _torques(m: int, base_amplitude: float) -> OpenLoop:
    amp = np.array([base_amplitude] + [a for a in (-2.0, 1.0, 0.5, -0.7)])[:m]
    freq = np.array([1.0, 1.3, 2.0, 0.7, 1.7][:m])
    phase = np.array([0.0, np.pi / 2, 0.0, 0.3, -0.4][:m])
    return OpenLoop(amplitude=amp[:, None], frequency=freq[:, None], phase=phase[:, None])


_RUNS: dict[tuple[int, float], SimulationResult] = {}


def _run(n: int, base_amplitude: float) -> SimulationResult:
    """RK4, dt = record_dt = 1 ms, 3 s from rest at a random pose; cached per (n, base torque)."""
    key = (n, base_amplitude)
    if key not in _RUNS:
        q0 = np.random.default_rng(30 + n).uniform(-1.0, 1.0, n + 1)
        res = simulate(_robot(n), _torques(n + 1, base_amplitude), q0=q0, t_final=3.0, dt=1e-3, record_dt=1e-3)
        assert res.ok
        _RUNS[key] = res
    return _RUNS[key]


@pytest.mark.parametrize("n", [1, 2, 4])
def test_velocity_and_acceleration_equal_finite_differences_of_a_simulated_motion(n: int) -> None:
    robot = _robot(n)
    res = _run(n, base_amplitude=3.0)  # base torque on: a fully actuated motion
    h = 1e-3
    P = robot.body_positions(res.q).end_effector
    v = kin.end_effector_velocity(robot, res.q, res.dq)
    ddq = np.array([robot.forward_dynamics(q, dq, tau) for q, dq, tau in zip(res.q, res.dq, res.tau, strict=True)])
    a = kin.end_effector_acceleration(robot, res.q, res.dq, ddq)
    # measured (n = 1, 2, 4): velocity 1.3e-10, 2.3e-12, 6.2e-12; acceleration 4.5e-10, 1.8e-9, 1.7e-8 relative
    # (the finite differences' truncation and rounding, not the kinematics)
    assert _rel(v[2:-2], fd4(P, h)) < 1e-9
    assert _rel(a[2:-2], fd4_second(P, h)) < 1e-6
    # the velocity kernel (no J formed) agrees with J dq
    np.testing.assert_allclose(v, np.einsum("kij,kj->ki", kin.jacobian(robot, res.q), res.dq), atol=1e-13)
    # negative control: leaving out the base rotation's contribution is visible
    v_m = np.einsum("kij,kj->ki", kin.jacobian(robot, res.q)[:, :, 1:], res.dq[:, 1:])
    assert _rel(v_m[2:-2], fd4(P, h)) > 1e-3


@pytest.mark.parametrize("n", [1, 2, 4])
def test_generalized_jacobian_predicts_the_free_floating_end_effector_velocity(n: int) -> None:
    robot = _robot(n)
    res = _run(n, base_amplitude=0.0)  # no base torque: the base attitude floats
    assert np.all(res.tau[:, 0] == 0.0)
    # the assumption J* rests on: angular momentum about the CoM stays zero, D[0, :] dq = 0
    D0 = np.array([robot.mass_matrix(q)[0] for q in res.q])
    L = np.einsum("kj,kj->k", D0, res.dq)
    scale = float(np.max(np.abs(D0[:, 1:] * res.dq[:, 1:])))
    assert scale > 0.1  # the joints really moved the base
    assert float(np.max(np.abs(L))) < 1e-12 * max(scale, 1.0)
    # predicted from joint rates alone
    Jstar = kin.generalized_jacobian(robot, res.q)
    assert Jstar.shape == (res.t.shape[0], 2, n)
    v_pred = np.einsum("kij,kj->ki", Jstar, res.dq[:, 1:])
    P = robot.body_positions(res.q).end_effector
    v_fd = fd4(P, 1e-3)
    v_sim = kin.end_effector_velocity(robot, res.q, res.dq)
    # measured (n = 1, 2, 4): 2.3e-14, 2.2e-15, 1.7e-14 against J dq with the simulated base rate;
    # 6.9e-12, 2.4e-12, 7.4e-12 against finite differences of the simulated positions
    assert _rel(v_pred, v_sim) < 1e-12
    assert _rel(v_pred[2:-2], v_fd) < 1e-9
    # the base's rate follows from the joints' rates
    dq0 = kin.free_floating_base_rate(robot, res.q, res.dq[:, 1:])
    assert float(np.max(np.abs(dq0 - res.dq[:, 0]))) < 1e-10 * float(np.max(np.abs(res.dq[:, 0])))
    np.testing.assert_allclose(kin.base_attitude_jacobian(robot, res.q)[:, None, :] @ res.dq[:, 1:, None],
                               dq0[:, None, None], atol=1e-14)
    # negative control: the fixed-base Jacobian J_m (the arm as if the base did not turn) is wrong here
    # (measured 0.26, 0.44, 2.7 relative)
    v_fixed = np.einsum("kij,kj->ki", kin.jacobian(robot, res.q)[:, :, 1:], res.dq[:, 1:])
    assert _rel(v_fixed[2:-2], v_fd) > 1e-2


def test_generalized_jacobian_fails_when_a_base_torque_breaks_momentum_conservation() -> None:
    robot = _robot(2)
    res = _run(2, base_amplitude=3.0)
    v_pred = np.einsum("kij,kj->ki", kin.generalized_jacobian(robot, res.q), res.dq[:, 1:])
    v_fd = fd4(robot.body_positions(res.q).end_effector, 1e-3)
    assert _rel(v_pred[2:-2], v_fd) > 1e-2  # measured 0.46


def test_free_floating_base_rate_with_nonzero_momentum_conserves_it() -> None:
    robot = _robot(2)
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, (10, 3))
    dqm = rng.uniform(-1, 1, (10, 2))
    dq0 = kin.free_floating_base_rate(robot, q, dqm, angular_momentum=2.5)
    dq = np.concatenate([dq0[:, None], dqm], axis=1)
    L = np.array([robot.angular_momentum(qk, dk) for qk, dk in zip(q, dq, strict=True)])
    np.testing.assert_allclose(L, 2.5, rtol=1e-13)


# -- validation --------------------------------------------------------------------------------------------------

def test_bad_inputs_raise_one_line_config_errors() -> None:
    robot = Robot.paper()
    with pytest.raises(ConfigError, match="q must have 3 entries"):
        kin.jacobian(robot, [0.0, 0.0])
    with pytest.raises(ConfigError, match="dq has shape"):
        kin.end_effector_velocity(robot, np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ConfigError, match="q must be finite"):
        kin.end_effector_position(robot, [0.0, np.nan, 0.0])
    with pytest.raises(ConfigError, match="dq_joints must have shape"):
        kin.free_floating_base_rate(robot, np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match=r"robot must be a spacerobot\.Robot"):
        kin.jacobian("paper", np.zeros(3))  # type: ignore[arg-type]


# -- base attitude along a joint path (free-floating) -----------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 4])
def test_free_floating_base_attitude_from_the_joint_path_matches_the_simulation(n: int) -> None:
    robot = _robot(n)
    res = _run(n, base_amplitude=0.0)
    pred = kin.free_floating_base_attitude(robot, res.q[:, 1:], base0=res.q[0, 0])
    drift = float(np.max(np.abs(res.q[:, 0] - res.q[0, 0])))
    err = float(np.max(np.abs(pred - res.q[:, 0])))
    assert drift > 1e-2  # the joint motion really turned the base
    # trapezoid along the path, 1 ms samples; measured (n = 1, 2, 4): drift 0.72, 0.20, 0.27 rad,
    # error 9.2e-8, 3.1e-9, 6.1e-10 rad
    assert err < 1e-6 * max(drift, 1.0)
    # negative control: with a base torque the joint path no longer predicts the attitude
    res_t = _run(n, base_amplitude=3.0)
    pred_t = kin.free_floating_base_attitude(robot, res_t.q[:, 1:], base0=res_t.q[0, 0])
    assert float(np.max(np.abs(pred_t - res_t.q[:, 0]))) > 1e-2  # measured 2.6, 0.32, 0.031 rad


def test_a_closed_joint_cycle_turns_the_base_and_reversing_it_turns_it_back() -> None:
    robot = Robot.paper()
    s = np.linspace(0.0, 2 * np.pi, 4001)
    loop = np.column_stack([0.8 + 0.5 * np.cos(s), 0.8 + 0.5 * np.sin(s)])  # a circle in joint space
    net = kin.free_floating_base_attitude(robot, loop)[-1]
    back = kin.free_floating_base_attitude(robot, loop[::-1])[-1]
    assert abs(net) > 1e-3  # measured -0.0327 rad; non-holonomic: the base ends turned although the joints returned
    assert back == pytest.approx(-net, rel=1e-9)
    # a path that goes out and comes back along the same line leaves no net rotation
    line = np.column_stack([np.linspace(0, 1, 2001), np.linspace(0, -0.5, 2001)])
    there_and_back = np.concatenate([line, line[::-1]])
    assert abs(kin.free_floating_base_attitude(robot, there_and_back)[-1]) < 1e-12


@pytest.mark.parametrize(("call", "words"), [
    (lambda r: kin.jacobian(r, ["0", "1", "2"]), "q must be an array of numbers, got ['0', '1', '2'] (a string entry)"),
    (lambda r: kin.end_effector_position(r, [True, False, True]), "(a boolean entry)"),
    (lambda r: r.body_positions([0.0, np.nan, 0.0]), "q must be finite"),
    (lambda r: sr.TaskSpaceReference.line(r, ["1.2", "0.3"], [1.2, 0.8], 1.0), "path.start must be a point"),
    (lambda r: kin.free_floating_base_rate(r, np.zeros(3), np.zeros(2), angular_momentum="x"),
     "angular_momentum must be a number or an array of numbers (one per sample), got 'x' (a string)"),
    (lambda r: kin.free_floating_base_rate(r, np.zeros(3), ["a", "b"]), "dq_joints must be an array of numbers"),
], ids=["jacobian", "end_effector", "body_positions", "path point", "angular momentum", "dq_joints"])
def test_the_kinematics_api_refuses_what_the_rest_of_the_package_refuses(call, words) -> None:
    with pytest.raises(sr.ConfigError) as info:
        call(sr.Robot.paper())
    assert words in str(info.value) and "\n" not in str(info.value)


def test_one_angular_momentum_per_sample_and_an_overflowing_robot() -> None:
    robot = sr.Robot.paper()
    q, dqm = np.zeros((4, 3)), np.zeros((4, 2))
    rate = kin.free_floating_base_rate(robot, q, dqm, angular_momentum=np.arange(4.0))
    assert np.allclose(rate, np.arange(4.0) / robot.mass_matrix(np.zeros(3))[0, 0])  # L / H_bb at rest
    with pytest.raises(sr.ConfigError, match=r"^the robot's mass-matrix constants overflow float64"):
        sr.Robot(masses=[40.0, 4.0, 3.0], inertias=[1.0, 1.0, 1.0], lengths=[1e200, 1.0, 1.0],
                 com_offsets=[0.5, 0.5, 0.5])
    big = sr.Robot(masses=[40.0, 4.0, 3.0], inertias=[1e9, 1.0, 1.0], lengths=[1e3, 1.0, 1.0],
                   com_offsets=[0.5, 0.5, 0.5])  # the negative control: large but representable
    assert np.all(np.isfinite(big.mass_matrix(np.zeros(3))))
