"""The paper's Appendix-A model (n = 2), written out term by term from E1..E6, independently of the package.

This is the independent n = 2 check of :class:`spacerobot.Robot` and, with ``typo=True``, the negative
control of the skew-symmetry, energy and full-model tests. Nothing here imports the package's kinematics or
kernels: the barycentric vectors follow reconstruction.md section 2.1, E1..E6 section 2.2, D and H Appendix A
with every lost operator restored as "-" (reconstruction.md section 10, defect 3).

Units: masses [kg], inertias [kg m^2], lengths [m], angles [rad], rates [rad/s].

Every function accepts complex arguments (no ``abs`` or comparisons on the differentiated path), so
complex-step derivatives through them are exact.
"""

from __future__ import annotations

import numpy as np

#: E1..E3 readings: the spec's parenthesised form, and the literal "1/2 J0 + sum" of the extracted text.
E_READINGS = ("parenthesised", "half_inertia_only")


def barycentric_n2(masses, lengths, com_offsets) -> np.ndarray:
    """N_ij of reconstruction.md 2.1 for a base and two links: r_i = sum_j N_ij e_j [m].

    ``a0 = lengths[0] - com_offsets[0]`` is the distance from the base CoM to joint 1.
    """
    m0, m1, m2 = (float(x) for x in masses)
    a0 = float(lengths[0]) - float(com_offsets[0])
    l1 = float(lengths[1])
    d1, d2 = float(com_offsets[1]), float(com_offsets[2])
    M = m0 + m1 + m2
    N00 = -(m1 + m2) * a0 / M
    N01 = -(m1 * d1 + m2 * l1) / M
    N02 = -m2 * d2 / M
    N10 = N00 + a0
    N11 = N01 + d1
    N12 = N02
    N20 = N10
    N21 = N01 + l1
    N22 = N02 + d2
    return np.array([[N00, N01, N02], [N10, N11, N12], [N20, N21, N22]])


def energy_coefficients(masses, inertias, lengths, com_offsets, reading: str = "parenthesised") -> np.ndarray:
    """E1..E6 of Appendix A [kg m^2].

    ``reading="parenthesised"`` is E1 = (J0 + sum_i m_i N_i0^2)/2 (the spec); ``"half_inertia_only"`` is the
    literal text E1 = J0/2 + sum_i m_i N_i0^2 (wrong; used as a negative control).
    """
    if reading not in E_READINGS:
        raise ValueError(f"reading must be one of {E_READINGS}, got {reading!r}")
    N = barycentric_n2(masses, lengths, com_offsets)
    m = np.asarray(masses, dtype=float)
    J = np.asarray(inertias, dtype=float)
    E = np.empty(6)
    for k in range(3):
        s = m[0] * N[0, k] ** 2 + m[1] * N[1, k] ** 2 + m[2] * N[2, k] ** 2
        E[k] = 0.5 * (J[k] + s) if reading == "parenthesised" else 0.5 * J[k] + s
    E[3] = m[0] * N[0, 0] * N[0, 1] + m[1] * N[1, 0] * N[1, 1] + m[2] * N[2, 0] * N[2, 1]
    E[4] = m[0] * N[0, 0] * N[0, 2] + m[1] * N[1, 0] * N[1, 2] + m[2] * N[2, 0] * N[2, 2]
    E[5] = m[0] * N[0, 1] * N[0, 2] + m[1] * N[1, 1] * N[1, 2] + m[2] * N[2, 1] * N[2, 2]
    return E


def mass_matrix(E: np.ndarray, q) -> np.ndarray:
    """D(q) of Appendix A [kg m^2] (q = [th0, th1, th2]; th0 does not appear)."""
    E1, E2, E3, E4, E5, E6 = E
    _, th1, th2 = q
    c1, c2, c12 = np.cos(th1), np.cos(th2), np.cos(th1 + th2)
    D11 = 2 * E1 + 2 * E2 + 2 * E3 + 2 * E4 * c1 + 2 * E5 * c12 + 2 * E6 * c2
    D12 = 2 * E2 + 2 * E3 + E4 * c1 + E5 * c12 + 2 * E6 * c2
    D13 = 2 * E3 + E5 * c12 + E6 * c2
    D22 = 2 * E2 + 2 * E3 + 2 * E6 * c2
    D23 = 2 * E3 + E6 * c2
    D33 = 2 * E3 + 0 * c2
    return np.array([[D11, D12, D13], [D12, D22, D23], [D13, D23, D33]])


def coriolis_matrix(E: np.ndarray, q, dq, *, typo: bool) -> np.ndarray:
    """H(q, dq) of Appendix A [kg m^2/s].

    ``typo=True`` is the paper's printed H(2,1) = E4 thd0 s1 + E5 **thd2** s12 - E6 thd2 s2;
    ``typo=False`` the Christoffel entry with E5 **thd0** s12.
    """
    E4, E5, E6 = E[3], E[4], E[5]
    _, th1, th2 = q
    thd0, thd1, thd2 = dq
    s1, s2, s12 = np.sin(th1), np.sin(th2), np.sin(th1 + th2)
    W = thd0 + thd1 + thd2
    H11 = -(E4 * thd1 * s1 + E5 * (thd1 + thd2) * s12 + E6 * thd2 * s2)
    H12 = -(E4 * (thd0 + thd1) * s1 + E5 * W * s12 + E6 * thd2 * s2)
    H13 = -(E5 * s12 + E6 * s2) * W
    H21 = E4 * thd0 * s1 + E5 * (thd2 if typo else thd0) * s12 - E6 * thd2 * s2
    H22 = -E6 * thd2 * s2
    H23 = -E6 * W * s2
    H31 = E5 * thd0 * s12 + E6 * (thd0 + thd1) * s2
    H32 = E6 * (thd0 + thd1) * s2
    H33 = 0 * s2
    return np.array([[H11, H12, H13], [H21, H22, H23], [H31, H32, H33]])


def forward_dynamics(E: np.ndarray, q, dq, tau, *, typo: bool) -> np.ndarray:
    """ddq solving D(q) ddq + H(q, dq) dq = tau [rad/s^2]."""
    D = mass_matrix(E, q)
    H = coriolis_matrix(E, q, dq, typo=typo)
    return np.linalg.solve(D, np.asarray(tau, dtype=float) - H @ np.asarray(dq))


def kinetic_energy(E: np.ndarray, q, dq) -> float:
    """T = 1/2 dq' D dq [J]."""
    dq = np.asarray(dq, dtype=float)
    return float(0.5 * dq @ mass_matrix(E, q) @ dq)
