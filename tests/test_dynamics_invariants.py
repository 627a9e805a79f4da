"""Invariants of the reduced free-floating dynamics D(q) ddq + C(q, dq) dq = tau (reconstruction.md 2).

* D is symmetric positive definite for every configuration (n = 1, 2, 3);
* Ddot - 2C is skew-symmetric (the Christoffel form); the paper's printed H(2,1) breaks it (negative control);
* for n = 2, D equals Appendix A built from E1..E6 with the spec's parentheses, and E1..E6 and N take the
  spec's nominal values; the literal "1/2 J0 + sum" reading of E1 does not (negative control);
* the compiled kernels agree with a plain NumPy evaluation of the same maths to machine precision.

Tolerances are set 10-100x above floors measured on this machine (quoted in the comments).
"""

from __future__ import annotations

import numpy as np
import pytest

import appendix_a
from full_planar_model import random_robot_parameters
from spacerobot import Robot
from spacerobot.model import kernels

CSTEP = 1e-30
N_STATES = 200


def _robots(n: int, rng: np.random.Generator) -> list[Robot]:
    robots = [Robot(**random_robot_parameters(rng, n)) for _ in range(3)]
    if n == 2:
        robots += [Robot.paper(), Robot.paper(base_com_to_joint1="l0")]
    return robots


def _states(rng: np.random.Generator, m: int, count: int = N_STATES) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-np.pi, np.pi, (count, m)), rng.uniform(-2.0, 2.0, (count, m))


# -- a plain NumPy evaluation of the same maths (complex-capable, so complex step through it is exact) ----

def numpy_mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    """D = A' (P cos(phi_j - phi_k) + diag J) A with P = N' diag(m) N (docs: kernels module)."""
    N = robot.barycentric
    P = N.T @ np.diag(robot.masses) @ N
    phi = np.cumsum(q)
    G = P * np.cos(phi[:, None] - phi[None, :]) + np.diag(robot.inertias)
    A = np.tril(np.ones((robot.n_dof, robot.n_dof)))
    return A.T @ G @ A


def numpy_mass_matrix_gradient(robot: Robot, q: np.ndarray) -> np.ndarray:
    """dD/dq_i by complex step, index i first."""
    m = robot.n_dof
    out = np.empty((m, m, m))
    for i in range(m):
        qc = q.astype(complex)
        qc[i] += 1j * CSTEP
        out[i] = numpy_mass_matrix(robot, qc).imag / CSTEP
    return out


def numpy_christoffel(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C_kj = sum_i 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k) dq_i from complex-step partials of D."""
    dD = numpy_mass_matrix_gradient(robot, q)  # dD[i, a, b] = dD_ab / dq_i
    return 0.5 * (np.einsum("ikj,i->kj", dD, dq) + np.einsum("jki,i->kj", dD, dq)
                  - np.einsum("kij,i->kj", dD, dq))


def skew_defect(Ddot: np.ndarray, C: np.ndarray) -> float:
    """max |N + N'| for N = Ddot - 2C (0 for a Christoffel C)."""
    Nm = Ddot - 2.0 * C
    return float(np.max(np.abs(Nm + Nm.T)))


def kernel_ddot_central(robot: Robot, q: np.ndarray, dq: np.ndarray, h: float = 1e-3) -> np.ndarray:
    """dD/dt along dq from the compiled mass matrix, 4th-order central differences (h = 1e-3 is near the
    measured optimum: truncation ~h^4, rounding ~1e-16/h)."""
    D = robot.mass_matrix
    return (-D(q + 2 * h * dq) + 8 * D(q + h * dq) - 8 * D(q - h * dq) + D(q - 2 * h * dq)) / (12 * h)


# -- D symmetric positive definite ------------------------------------------------------------------------

def assert_symmetric_positive_definite(D: np.ndarray, rel_tol: float = 1e-14) -> float:
    """Raise AssertionError unless D is symmetric (to rel_tol) and positive definite; return lambda_min."""
    scale = np.max(np.abs(D))
    assert np.max(np.abs(D - D.T)) <= rel_tol * scale, "not symmetric"
    lam = np.linalg.eigvalsh(0.5 * (D + D.T))
    assert lam[0] > 0.0, f"not positive definite: lambda_min = {lam[0]}"
    return float(lam[0])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_mass_matrix_is_symmetric_positive_definite_over_random_configurations(n: int) -> None:
    # measured: |D - D'| / max|D| <= 3e-16 (the kernel's suffix sums add in different orders above and below
    # the diagonal, so D is symmetric to rounding, not bit for bit); tolerance 1e-14.
    rng = np.random.default_rng(100 + n)
    for robot in _robots(n, rng):
        qs, _ = _states(rng, robot.n_dof)
        lam_min = [assert_symmetric_positive_definite(robot.mass_matrix(q)) for q in qs]
        assert min(lam_min) > 0.0


def test_symmetric_positive_definite_check_rejects_indefinite_and_asymmetric_matrices() -> None:
    # negative control of the check above: it must be able to fail
    D = Robot.paper().mass_matrix([0.1, 0.2, 0.3])
    lam0 = np.linalg.eigvalsh(D)[0]
    with pytest.raises(AssertionError, match="positive definite"):
        assert_symmetric_positive_definite(D - 1.01 * lam0 * np.eye(3))
    A = D.copy()
    A[0, 1] += 1e-9 * np.max(np.abs(D))
    with pytest.raises(AssertionError, match="symmetric"):
        assert_symmetric_positive_definite(A)


def test_paper_mass_matrix_at_zero_has_the_spec_values_and_eigenvalues() -> None:
    # reconstruction.md 2.2 quotes D(0) to 3 decimals and its eigenvalues to 2; max_q lambda_max(D) = 39.74
    robot = Robot.paper()
    D0 = robot.mass_matrix(np.zeros(3))
    spec = np.array([[33.542, 12.617, 4.181], [12.617, 9.851, 3.543], [4.181, 3.543, 2.202]])
    np.testing.assert_allclose(D0, spec, atol=6e-4)
    np.testing.assert_allclose(np.linalg.eigvalsh(D0), [0.78, 5.08, 39.74], atol=6e-3)
    rng = np.random.default_rng(7)
    qs, _ = _states(rng, 3, 500)
    lam_max = max(np.linalg.eigvalsh(robot.mass_matrix(q))[-1] for q in qs)
    assert lam_max <= 39.74 + 5e-3


# -- skew symmetry of Ddot - 2C -----------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_ddot_minus_2c_is_skew_symmetric_with_ddot_by_central_differences(n: int) -> None:
    # Ddot from the compiled D by 4th-order central differences. Measured floor of
    # max|N + N'| / (max|D| max|dq|) at h = 1e-3: 2e-12 (n=1), 7e-12 (n=2), 1.6e-11 (n=3) (truncation at
    # h = 1e-2 gives 3e-7, rounding at h = 3e-4 5e-12); tolerance 1e-9. The typo'd Appendix-A H gives ~1e-1
    # on the same scale.
    rng = np.random.default_rng(200 + n)
    for robot in _robots(n, rng):
        qs, dqs = _states(rng, robot.n_dof, 60)
        worst = 0.0
        for q, dq in zip(qs, dqs, strict=True):
            defect = skew_defect(kernel_ddot_central(robot, q, dq), robot.coriolis_matrix(q, dq))
            worst = max(worst, defect / (np.max(np.abs(robot.mass_matrix(q))) * np.max(np.abs(dq))))
        assert worst < 1e-9


@pytest.mark.parametrize("n", [1, 2, 3])
def test_ddot_minus_2c_is_skew_symmetric_with_ddot_by_complex_step(n: int) -> None:
    # Ddot exact (complex step through the NumPy D, which equals the kernel's D to 4e-16, tested below);
    # measured floor max|N + N'| / (max|D| max|dq|) <= 1e-15 over 200 states x 3-5 robots (absolute: 9e-14);
    # tolerance 1e-13.
    rng = np.random.default_rng(300 + n)
    for robot in _robots(n, rng):
        qs, dqs = _states(rng, robot.n_dof)
        worst = 0.0
        for q, dq in zip(qs, dqs, strict=True):
            Ddot = numpy_mass_matrix(robot, q + 1j * CSTEP * dq).imag / CSTEP
            scale = np.max(np.abs(robot.mass_matrix(q))) * np.max(np.abs(dq))
            worst = max(worst, skew_defect(Ddot, robot.coriolis_matrix(q, dq)) / scale)
        assert worst < 1e-13


@pytest.mark.parametrize("typo", [False, True])
def test_appendix_a_h_is_skew_only_without_the_printed_h21_typo(typo: bool) -> None:
    # Appendix A with Ddot by complex step: measured max|N + N'| = 5e-15 without the typo, 4.7 with it over
    # 500 random states (spec: 1.1e-14 and 7.0). The typo case is the negative control of the skew test.
    robot = Robot.paper()
    E = appendix_a.energy_coefficients(robot.masses, robot.inertias, robot.lengths, robot.com_offsets)
    rng = np.random.default_rng(400)
    qs, dqs = _states(rng, 3, 500)
    worst = 0.0
    for q, dq in zip(qs, dqs, strict=True):
        Ddot = appendix_a.mass_matrix(E, q + 1j * CSTEP * dq).imag / CSTEP
        worst = max(worst, skew_defect(Ddot, appendix_a.coriolis_matrix(E, q, dq, typo=typo)))
    if typo:
        assert worst > 1.0
    else:
        assert worst < 1e-12


def test_printed_h21_differs_from_christoffel_by_e5_thd2_minus_thd0_s12() -> None:
    # reconstruction.md 2.3: (H_paper - C)(2,1) = E5 (thd2 - thd0) sin(th1 + th2), all other entries equal
    robot = Robot.paper()
    E = robot.energy_coefficients()
    rng = np.random.default_rng(401)
    qs, dqs = _states(rng, 3, 50)
    for q, dq in zip(qs, dqs, strict=True):
        diff = appendix_a.coriolis_matrix(E, q, dq, typo=True) - robot.coriolis_matrix(q, dq)
        expected = np.zeros((3, 3))
        expected[1, 0] = E[4] * (dq[2] - dq[0]) * np.sin(q[1] + q[2])
        np.testing.assert_allclose(diff, expected, rtol=0, atol=1e-13)


# -- n = 2 against Appendix A -------------------------------------------------------------------------------

def test_energy_coefficients_and_barycentric_vectors_equal_the_spec_nominal_values() -> None:
    # the spec prints 6 decimals, so agreement is to 5e-7
    robot = Robot.paper()
    E_spec = [9.079681, 2.484043, 1.101064, 2.127660, 0.638298, 1.340426]
    N_spec = [[-0.074468, -0.106383, -0.031915], [0.425532, 0.393617, -0.031915],
              [0.425532, 0.893617, 0.468085]]
    np.testing.assert_allclose(robot.energy_coefficients(), E_spec, rtol=0, atol=5e-7)
    np.testing.assert_allclose(robot.barycentric, N_spec, rtol=0, atol=5e-7)
    # the independent Appendix-A formulas give the same numbers to rounding
    E_app = appendix_a.energy_coefficients(robot.masses, robot.inertias, robot.lengths, robot.com_offsets)
    np.testing.assert_allclose(robot.energy_coefficients(), E_app, rtol=1e-14, atol=0)
    np.testing.assert_allclose(
        robot.barycentric, appendix_a.barycentric_n2(robot.masses, robot.lengths, robot.com_offsets),
        rtol=0, atol=1e-15)


def test_mass_matrix_equals_appendix_a_built_from_e1_to_e6() -> None:
    # measured max|D - D_appA| / max|D| <= 4e-16 over 200 states and 5 robots; tolerance 1e-13
    rng = np.random.default_rng(500)
    for robot in _robots(2, rng):
        E = appendix_a.energy_coefficients(robot.masses, robot.inertias, robot.lengths, robot.com_offsets)
        qs, dqs = _states(rng, 3)
        for q, dq in zip(qs, dqs, strict=True):
            D = robot.mass_matrix(q)
            np.testing.assert_allclose(D, appendix_a.mass_matrix(E, q), rtol=0,
                                       atol=1e-13 * np.max(np.abs(D)))
            C = robot.coriolis_matrix(q, dq)
            np.testing.assert_allclose(C, appendix_a.coriolis_matrix(E, q, dq, typo=False), rtol=0,
                                       atol=1e-13 * np.max(np.abs(D)) * np.max(np.abs(dq)))


def test_literal_half_j0_plus_sum_reading_of_e1_gives_a_different_mass_matrix() -> None:
    # negative control: "E1 = 1/2 J0 + sum m_i N_i0^2" adds S0 = a0^2 m0 (m1+m2)/M to 2E1 - so
    # D11 - D22 (= 2E1 + 2E4 c1 + 2E5 c12) grows by exactly S0 (reconstruction.md 2.2)
    robot = Robot.paper()
    m, a0 = robot.masses, robot.lengths[0] - robot.com_offsets[0]
    S0 = a0**2 * m[0] * (m[1] + m[2]) / m.sum()
    E_wrong = appendix_a.energy_coefficients(robot.masses, robot.inertias, robot.lengths, robot.com_offsets,
                                             reading="half_inertia_only")
    q = np.array([0.3, -0.7, 1.1])
    D, Dw = robot.mass_matrix(q), appendix_a.mass_matrix(E_wrong, q)
    assert np.max(np.abs(Dw - D)) > 0.5  # far outside the 1e-13 tolerance of the equality test above
    np.testing.assert_allclose((Dw - D)[0, 0] - (Dw - D)[1, 1], S0, rtol=1e-12)
    assert not np.allclose(robot.energy_coefficients(), E_wrong, rtol=1e-3)


# -- compiled kernels against plain NumPy -------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_compiled_kernels_agree_with_numpy_to_machine_precision(n: int) -> None:
    # measured relative differences (to the largest entry) over 200 states x 3-5 robots: D 4e-16, C 4e-16,
    # h = C dq 6e-16, T 6e-15, angular momentum 8e-16: tolerance 1e-13. ddq is limited by cond(D) (random
    # robots reach 1e3): measured 6e-14, tolerance 1e-11. The NumPy C is the Christoffel sum over complex-step
    # partials of D, so this also checks the kernel's closed-form C against the definition.
    rng = np.random.default_rng(600 + n)
    for robot in _robots(n, rng):
        m = robot.n_dof
        h = np.empty(m)
        qs, dqs = _states(rng, m)
        taus = rng.uniform(-10, 10, (N_STATES, m))
        for q, dq, tau in zip(qs, dqs, taus, strict=True):
            D_np = numpy_mass_matrix(robot, q)
            C_np = numpy_christoffel(robot, q, dq)
            sD = np.max(np.abs(D_np))
            sC = sD * np.max(np.abs(dq))
            np.testing.assert_allclose(robot.mass_matrix(q), D_np, rtol=0, atol=1e-13 * sD)
            np.testing.assert_allclose(robot.coriolis_matrix(q, dq), C_np, rtol=0, atol=1e-13 * sC)
            kernels.bias_into(robot.packed, q, dq, h)
            np.testing.assert_allclose(h, C_np @ dq, rtol=0, atol=1e-13 * sC * np.max(np.abs(dq)))
            ddq_np = np.linalg.solve(D_np, tau - C_np @ dq)
            np.testing.assert_allclose(robot.forward_dynamics(q, dq, tau), ddq_np, rtol=0,
                                       atol=1e-11 * np.max(np.abs(ddq_np)))
            T_np = 0.5 * dq @ D_np @ dq
            assert abs(robot.kinetic_energy(q, dq) - T_np) <= 1e-13 * abs(T_np)
            assert abs(robot.angular_momentum(q, dq) - (D_np @ dq)[0]) <= 1e-13 * sD * np.max(np.abs(dq))


def test_kernel_comparison_detects_a_perturbed_parameter() -> None:
    # negative control: a 1e-9 relative change of one inertia is visible far above the 1e-13 tolerance
    robot = Robot.paper()
    other = robot.replace(inertias=robot.inertias * np.array([1.0, 1.0 + 1e-9, 1.0]))
    q = np.array([0.2, 0.4, -0.6])
    D_np = numpy_mass_matrix(other, q)
    diff = np.max(np.abs(robot.mass_matrix(q) - D_np)) / np.max(np.abs(D_np))
    assert diff > 1e-11
