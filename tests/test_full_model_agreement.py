"""The reduced model (:class:`spacerobot.Robot`) against an independent full planar model with the base free.

The full model (tests/full_planar_model.py) has coordinates [x, y, th0..thn] and kinematics written from
scratch. With zero linear momentum, eliminating (x, y) must give exactly the reduced model
(reconstruction.md 2.4):

* the mass matrix is the Schur complement M_tt - M_tx M_xx^-1 M_xt (n = 1, 2, 3);
* accelerations, kinetic energy, angular momentum and CoM positions agree state by state;
* integrated trajectories under the same torques agree, while the system CoM stays put and the linear momentum
  stays zero.

Negative controls: the alternative base geometry (a0 = l0 instead of l0 - d0) and the paper's printed H(2,1).
"""

from __future__ import annotations

import numpy as np
import pytest

import appendix_a
from full_planar_model import FullPlanarModel, integrate_full, integrate_reduced, random_robot_parameters
from spacerobot import Robot


def _robots(n: int, rng: np.random.Generator) -> list[Robot]:
    robots = [Robot(**random_robot_parameters(rng, n)) for _ in range(3)]
    if n == 2:
        robots += [Robot.paper(), Robot.paper(base_com_to_joint1="l0")]
    return robots


def _paper_torque(t: float) -> np.ndarray:
    """The spec's test torque history (reconstruction.md 2.4) [N m]."""
    return np.array([3.0 * np.sin(t), -2.0 * np.cos(1.3 * t), np.sin(2.0 * t)])


# -- state-by-state agreement ---------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_mass_matrix_equals_schur_complement_of_full_planar_model(n: int) -> None:
    # measured max|D - Schur| / max|D| <= 4e-15 over 50 configurations x 3-5 robots; tolerance 1e-13
    rng = np.random.default_rng(10 + n)
    for robot in _robots(n, rng):
        full = FullPlanarModel.from_robot(robot)
        for q in rng.uniform(-np.pi, np.pi, (50, robot.n_dof)):
            D = robot.mass_matrix(q)
            np.testing.assert_allclose(D, full.schur_mass_matrix(q), rtol=0, atol=1e-13 * np.max(np.abs(D)))


def test_schur_complement_check_rejects_the_other_base_geometry() -> None:
    # negative control: base CoM to joint 1 = l0 (1 m) instead of l0 - d0 (0.5 m) changes D by O(1) kg m^2
    full = FullPlanarModel.from_robot(Robot.paper())
    other = Robot.paper(base_com_to_joint1="l0")
    q = np.array([0.4, -0.3, 0.9])
    assert np.max(np.abs(other.mass_matrix(q) - full.schur_mass_matrix(q))) > 1.0


def test_full_model_linear_block_is_total_mass_times_identity() -> None:
    robot = Robot(**random_robot_parameters(np.random.default_rng(3), 3))
    full = FullPlanarModel.from_robot(robot)
    M = full.mass_matrix(np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.8]))
    np.testing.assert_allclose(M[:2, :2], robot.total_mass * np.eye(2), rtol=1e-15)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_reduced_accelerations_energy_momentum_and_positions_equal_full_model_at_zero_momentum(n: int):
    # On the zero-momentum manifold the full model's angular accelerations, kinetic energy, angular momentum
    # about the system CoM and CoM positions (relative to the system CoM) must equal the reduced model's.
    # Measured relative differences over 30 states x 3-5 robots: ddq 3e-14, T 4e-15, L 8e-16, r 1.4e-15;
    # tolerances 1e-12 (ddq, cond(D) up to 1e3) and 1e-13 (r: 1e-13 * max length * m).
    rng = np.random.default_rng(20 + n)
    for robot in _robots(n, rng):
        full = FullPlanarModel.from_robot(robot)
        m = robot.n_dof
        for _ in range(30):
            q = rng.uniform(-np.pi, np.pi, m)
            dq = rng.uniform(-2.0, 2.0, m)
            tau = rng.uniform(-10.0, 10.0, m)
            xy = rng.uniform(-5.0, 5.0, 2)
            s, sd = full.zero_momentum_rates(q, dq, xy)
            np.testing.assert_allclose(full.linear_momentum(s, sd), 0.0, atol=1e-13)
            sdd = full.forward_dynamics(s, sd, np.concatenate([[0.0, 0.0], tau]))
            ddq = robot.forward_dynamics(q, dq, tau)
            np.testing.assert_allclose(ddq, sdd[2:], rtol=0, atol=1e-12 * np.max(np.abs(ddq)))
            T_full = 0.5 * sd @ full.mass_matrix(s) @ sd
            assert abs(robot.kinetic_energy(q, dq) - T_full) <= 1e-13 * T_full
            # angular momentum about the system CoM: sum m_i (r_i - c) x v_i + J_i phid_i
            Jv, Jw = full.jacobians(s)
            r = full.com_positions(s) - full.system_com(s)
            v = np.einsum("iak,k->ia", Jv, sd)
            L_full = (np.sum(robot.masses * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]))
                      + robot.inertias @ (Jw @ sd))
            scale = np.max(np.abs(robot.mass_matrix(q))) * np.max(np.abs(dq))
            assert abs(robot.angular_momentum(q, dq) - L_full) <= 1e-13 * scale
            np.testing.assert_allclose(robot.body_positions(q).com, r, rtol=0,
                                       atol=1e-13 * np.max(robot.lengths) * m)


def test_state_comparison_rejects_the_printed_h21() -> None:
    # negative control: the Appendix-A typo changes the acceleration at a generic state by O(0.1) rad/s^2
    robot = Robot.paper()
    full = FullPlanarModel.from_robot(robot)
    E = robot.energy_coefficients()
    q, dq, tau = np.array([0.2, 0.9, -0.4]), np.array([1.5, -0.5, 1.0]), np.array([1.0, -2.0, 0.5])
    s, sd = full.zero_momentum_rates(q, dq)
    sdd = full.forward_dynamics(s, sd, np.concatenate([[0.0, 0.0], tau]))
    np.testing.assert_allclose(appendix_a.forward_dynamics(E, q, dq, tau, typo=False), sdd[2:], atol=1e-12)
    assert np.max(np.abs(appendix_a.forward_dynamics(E, q, dq, tau, typo=True) - sdd[2:])) > 1e-2


# -- trajectories --------------------------------------------------------------------------------------------

Q0 = np.array([0.3, -0.5, 0.8])
DQ0 = np.array([0.1, 0.2, -0.3])
T_EVAL = np.linspace(0.0, 10.0, 201)


@pytest.fixture(scope="module")
def full_paper_trajectory():
    """The full model of the paper's robot under the spec's torques, 10 s, DOP853 rtol 1e-11."""
    full = FullPlanarModel.from_robot(Robot.paper())
    sol = integrate_full(full, Q0, DQ0, _paper_torque, T_EVAL)
    assert sol.success
    return full, sol


def test_reduced_trajectory_equals_full_model_trajectory_with_zero_momentum(full_paper_trajectory) -> None:
    # Both integrated by DOP853 at rtol 1e-11, atol 1e-12. Measured: max|dq difference| 4e-11, max|q
    # difference| 5e-11, system-CoM drift 3e-12 m, linear momentum 8e-11 kg m/s (the spec's 1.9e-8 was
    # limited by finite differences of dM/dq; we use complex step). Tolerances: 2e-9 (about 50x).
    full, sol = full_paper_trajectory
    robot = Robot.paper()
    red = integrate_reduced(robot.forward_dynamics, Q0, DQ0, _paper_torque, T_EVAL)
    ns = full.ns
    assert red.success
    assert np.max(np.abs(sol.y[ns + 2 :] - red.y[3:])) < 2e-9
    assert np.max(np.abs(sol.y[2:ns] - red.y[:3])) < 2e-9
    com = np.array([full.system_com(sol.y[:ns, k]) for k in range(T_EVAL.size)])
    assert np.max(np.abs(com)) < 2e-10
    p = np.array([full.linear_momentum(sol.y[:ns, k], sol.y[ns:, k]) for k in range(T_EVAL.size)])
    assert np.max(np.abs(p)) < 2e-9


@pytest.mark.parametrize("perturbation", ["printed_h21", "base_geometry_l0"])
def test_trajectory_comparison_fails_for_a_perturbed_reduced_model(full_paper_trajectory, perturbation):
    # negative controls: measured max|dq difference| 5.7e-2 rad/s with the printed H(2,1) and 0.23 rad/s
    # with a0 = l0, against 4e-11 for the correct model
    full, sol = full_paper_trajectory
    if perturbation == "printed_h21":
        E = Robot.paper().energy_coefficients()

        def fd(q, dq, tau):
            return appendix_a.forward_dynamics(E, q, dq, tau, typo=True)
    else:
        fd = Robot.paper(base_com_to_joint1="l0").forward_dynamics
    red = integrate_reduced(fd, Q0, DQ0, _paper_torque, T_EVAL)
    assert np.max(np.abs(sol.y[full.ns + 2 :] - red.y[3:])) > 1e-2


def test_reduced_trajectory_equals_full_model_for_three_links() -> None:
    # n = 3, random robot, 4 s; measured max|dq difference| ~1e-11, tolerance 2e-9
    rng = np.random.default_rng(33)
    robot = Robot(**random_robot_parameters(rng, 3))
    full = FullPlanarModel.from_robot(robot)
    q0, dq0 = rng.uniform(-1, 1, 4), rng.uniform(-0.5, 0.5, 4)

    def torque(t):
        return np.array([2.0 * np.sin(t), -np.cos(1.3 * t), 0.5 * np.sin(2.0 * t), 0.3 * np.cos(0.7 * t)])

    te = np.linspace(0.0, 4.0, 81)
    sol = integrate_full(full, q0, dq0, torque, te)
    red = integrate_reduced(robot.forward_dynamics, q0, dq0, torque, te)
    assert sol.success and red.success
    assert np.max(np.abs(sol.y[full.ns + 2 :] - red.y[4:])) < 2e-9
