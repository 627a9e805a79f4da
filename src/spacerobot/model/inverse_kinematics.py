"""Inverse kinematics of the end effector with the base attitude prescribed: compiled node solver.

Notation as in :mod:`.kinematics`: ``p(q)`` the end effector relative to the system CoM [m], ``J = [J_b | J_m]``
its Jacobian split into the base column (b = 0) and the joints (m = 1..n), ``Jdot`` its time derivative.

Given a hand path ``p_d(t)`` (with ``v_d``, ``a_d``) and a base-attitude profile ``q_0(t)`` (with its two
derivatives), the joint angles solve ``p(q_0(t), q_m) = p_d(t)``. With n = 2 joints the solution is locally
unique; with n > 2 the arm is redundant and we choose the **minimum-norm joint rates**

    dq_m = J_m^+ w,   w = v_d - J_b dq_0,   J_m^+ = J_m' (J_m J_m')^-1,

integrated consistently (RK4 from one node to the next), each node then polished by Newton steps
``dq_m = J_m^+ (p_d - p(q))`` (also minimum-norm) to the position tolerance. The accelerations are the exact time
derivative of that rate law, from J and Jdot (no finite differences): with ``G = J_m J_m'`` and ``y = G^-1 w``,

    ddq_m = Jdot_m' y + J_m' G^-1 (dw - Jdot_m dq_m - J_m Jdot_m' y),   dw = a_d - Jdot_b dq_0 - J_b ddq_0,

which for n = 2 reduces to ``J_m^-1 (a_d - Jdot dq - J_b ddq_0)``. The smallest singular value of J_m
[m/rad], ``sigma_min = sqrt(lambda_min(G))``, is returned at every node so that the caller can refuse a path
that passes near a singularity (there the rates grow like 1/sigma_min).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from .kinematics import _jacobian, _jacobian_dot, _position

__all__ = ["FAIL_NEWTON", "FAIL_SINGULAR", "OK", "newton_into", "solve_nodes"]

OK, FAIL_NEWTON, FAIL_SINGULAR = 0, 1, 2


@kernel(inline="always")
def _gram(J: np.ndarray, G: np.ndarray) -> float:
    """G = J_m J_m' (2 x 2, joint columns 1..) and returns sigma_min(J_m) [m/rad]."""
    a = 0.0
    b = 0.0
    d = 0.0
    for j in range(1, J.shape[1]):
        a += J[0, j] * J[0, j]
        b += J[0, j] * J[1, j]
        d += J[1, j] * J[1, j]
    G[0, 0] = a
    G[0, 1] = b
    G[1, 0] = b
    G[1, 1] = d
    tr = a + d
    det = a * d - b * b
    disc = max(0.0, 0.25 * tr * tr - det)
    lam = 0.5 * tr - np.sqrt(disc)
    return np.sqrt(max(lam, 0.0))


@kernel(inline="always")
def _min_norm(J: np.ndarray, G: np.ndarray, r0: float, r1: float, dq: np.ndarray, y: np.ndarray) -> None:
    """dq[1:] = J_m' G^-1 r (minimum-norm solution of J_m dq_m = r); y = G^-1 r. dq[0] untouched."""
    det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    y[0] = (G[1, 1] * r0 - G[0, 1] * r1) / det
    y[1] = (G[0, 0] * r1 - G[1, 0] * r0) / det
    for j in range(1, J.shape[1]):
        dq[j] = J[0, j] * y[0] + J[1, j] * y[1]


@kernel
def newton_into(c: np.ndarray, q: np.ndarray, target: np.ndarray, tol: float, max_iter: int, max_step: float,
                J: np.ndarray, G: np.ndarray, p: np.ndarray, step: np.ndarray, y: np.ndarray) -> int:
    """Move the joints of ``q`` (q[0] fixed) until |p(q) - target| <= tol [m]: minimum-norm Newton steps, each
    limited to ``max_step`` [rad] (norm). Returns the number of iterations, or -1 if it did not converge.
    ``J`` (2 x m), ``G`` (2 x 2), ``p`` (2), ``step`` (m), ``y`` (2) are scratch."""
    m = c.shape[0]
    for it in range(max_iter + 1):
        _position(c, q, p)
        r0 = target[0] - p[0]
        r1 = target[1] - p[1]
        if np.sqrt(r0 * r0 + r1 * r1) <= tol:
            return it
        if it == max_iter:
            break
        _jacobian(c, q, J)
        sig = _gram(J, G)
        if not sig > 0.0:
            return -1
        _min_norm(J, G, r0, r1, step, y)
        norm = 0.0
        for j in range(1, m):
            norm += step[j] * step[j]
        norm = np.sqrt(norm)
        scale = 1.0 if norm <= max_step else max_step / norm
        for j in range(1, m):
            q[j] += scale * step[j]
    return -1


@kernel
def _rate(c: np.ndarray, q: np.ndarray, v0: float, v1: float, db: float, out: np.ndarray, J: np.ndarray,
          G: np.ndarray, y: np.ndarray) -> float:
    """out = dq (m) of the minimum-norm rate law at q; returns sigma_min(J_m)."""
    _jacobian(c, q, J)
    sig = _gram(J, G)
    out[0] = db
    _min_norm(J, G, v0 - J[0, 0] * db, v1 - J[1, 0] * db, out, y)
    return sig


@kernel
def _jacobian_dot_call(c: np.ndarray, q: np.ndarray, dq: np.ndarray, Jd: np.ndarray) -> None:
    """``_jacobian_dot`` as a called (not inlined) kernel: ``solve_nodes`` compiles in half the time."""
    _jacobian_dot(c, q, dq, Jd)


@kernel
def solve_nodes(c: np.ndarray, q_start: np.ndarray, dt: float, P: np.ndarray, V: np.ndarray, A: np.ndarray,
                B: np.ndarray, tol: float, sigma_floor: float, Q: np.ndarray, dQ: np.ndarray, ddQ: np.ndarray,
                sigma: np.ndarray, status: np.ndarray) -> None:
    """Joint-space nodes of a hand path with a prescribed base attitude.

    Inputs on the half-step grid ``tau_i = t_0 + i dt / 2`` (i = 0..2K-2; node k is i = 2k): ``P``, ``V``, ``A``
    (2K-1, 2) the hand's desired position [m], velocity [m/s], acceleration [m/s^2]; ``B`` (2K-1, 3) the base
    attitude, its rate and acceleration [rad, rad/s, rad/s^2]. ``q_start`` (m): the configuration at node 0
    (already solved); ``dt`` [s] the node spacing; ``tol`` [m] Newton's position tolerance. Outputs ``Q``,
    ``dQ``, ``ddQ`` (K, m), ``sigma`` (K) the smallest singular value of J_m at each node;
    ``status = [code, node]``: OK, or FAIL_NEWTON / FAIL_SINGULAR at the node where it stopped
    (sigma below ``sigma_floor`` [m/rad]; the nodes after it are not computed).
    """
    m = c.shape[0]
    K = Q.shape[0]
    J = np.empty((2, m))
    Jd = np.empty((2, m))
    G = np.empty((2, 2))
    y = np.empty(2)
    p = np.empty(2)
    step = np.empty(m)
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    qs = np.empty(m)
    target = np.empty(2)
    status[0] = OK
    status[1] = 0
    for j in range(m):
        Q[0, j] = q_start[j]
    for k in range(K):
        q = Q[k]
        if k > 0:
            # RK4 of dq = rate(q, t) from node k-1 (grid i) over the midpoint (i+1) to node k (i+2)
            i = 2 * k - 2
            prev = Q[k - 1]
            _rate(c, prev, V[i, 0], V[i, 1], B[i, 1], k1, J, G, y)
            for j in range(m):
                qs[j] = prev[j] + 0.5 * dt * k1[j]
            _rate(c, qs, V[i + 1, 0], V[i + 1, 1], B[i + 1, 1], k2, J, G, y)
            for j in range(m):
                qs[j] = prev[j] + 0.5 * dt * k2[j]
            _rate(c, qs, V[i + 1, 0], V[i + 1, 1], B[i + 1, 1], k3, J, G, y)
            for j in range(m):
                qs[j] = prev[j] + dt * k3[j]
            _rate(c, qs, V[i + 2, 0], V[i + 2, 1], B[i + 2, 1], k4, J, G, y)
            for j in range(m):
                q[j] = prev[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            q[0] = B[i + 2, 0]  # the base attitude is prescribed, not integrated
            target[0] = P[i + 2, 0]
            target[1] = P[i + 2, 1]
            # np.int64: a bare 20 types as Literal[int](20) and compiles newton_into a second time (1.3 s cold)
            if newton_into(c, q, target, tol, np.int64(20), 0.25, J, G, p, step, y) < 0:
                status[0] = FAIL_NEWTON
                status[1] = k
                return
        n = 2 * k
        sig = _rate(c, q, V[n, 0], V[n, 1], B[n, 1], dQ[k], J, G, y)
        sigma[k] = sig
        if not sig >= sigma_floor:
            status[0] = FAIL_SINGULAR
            status[1] = k
            return
        # exact acceleration of the rate law from J and Jdot (module docstring); y = G^-1 w from _rate
        _jacobian_dot_call(c, q, dQ[k], Jd)
        db = B[n, 1]
        ddb = B[n, 2]
        jm0 = 0.0
        jm1 = 0.0
        for j in range(1, m):
            jm0 += Jd[0, j] * dQ[k, j]
            jm1 += Jd[1, j] * dQ[k, j]
        # J_m Jdot_m' y
        u0 = 0.0
        u1 = 0.0
        for j in range(1, m):
            g = Jd[0, j] * y[0] + Jd[1, j] * y[1]
            u0 += J[0, j] * g
            u1 += J[1, j] * g
        r0 = A[n, 0] - Jd[0, 0] * db - J[0, 0] * ddb - jm0 - u0
        r1 = A[n, 1] - Jd[1, 0] * db - J[1, 0] * ddb - jm1 - u1
        yy0 = y[0]
        yy1 = y[1]
        _min_norm(J, G, r0, r1, ddQ[k], y)
        ddQ[k, 0] = ddb
        for j in range(1, m):
            ddQ[k, j] += Jd[0, j] * yy0 + Jd[1, j] * yy1
