"""Compiled (Numba) kernels of the free-floating chain's dynamics.

A robot is packed into one float64 array ``rp`` (see :func:`spacerobot.model.robot.Robot.packed`)::

    rp = [m, P (m*m, row-major), J (m)]

with ``m = n + 1`` bodies, ``J`` the inertias about each body's CoM [kg m^2] and ``P`` the constant matrix
``P_jk = sum_i m_i N_ij N_ik`` [kg m^2] built from the barycentric vectors ``N`` (docs/derivation.md). With
absolute angles ``phi = A q`` (``A`` lower-triangular ones) the kinetic energy is ``T = 1/2 phid' G phid``,
``G_jk = P_jk cos(phi_j - phi_k) + J_j delta_jk``; the Christoffel matrix in absolute angles is
``Cphi_jk = P_jk sin(phi_j - phi_k) phid_k``; and in relative coordinates ``D = A' G A``, ``C = A' Cphi A``.
``A' X A`` is a two-dimensional suffix sum, so nothing here allocates when given its scratch arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._jit import kernel

# Layout helpers -------------------------------------------------------------------------------------------


@kernel(inline="always")
def nbodies(rp: np.ndarray) -> int:
    """Number of bodies m = n + 1 stored in a packed robot."""
    return int(rp[0])


@kernel(inline="always")
def _p(rp: np.ndarray, m: int, j: int, k: int) -> float:
    return rp[1 + j * m + k]


@kernel(inline="always")
def _J(rp: np.ndarray, m: int, j: int) -> float:
    return rp[1 + m * m + j]


@kernel(inline="always")
def suffix_sum_2d(X: np.ndarray, out: np.ndarray) -> None:
    """out = A' X A for A lower-triangular ones: out_ij = sum_{a>=i, b>=j} X_ab (X may alias out)."""
    m = X.shape[0]
    for i in range(m):
        acc = 0.0
        for j in range(m - 1, -1, -1):
            acc += X[i, j]
            out[i, j] = acc
    for j in range(m):
        acc = 0.0
        for i in range(m - 1, -1, -1):
            acc += out[i, j]
            out[i, j] = acc


@kernel
def absolute_angles(q: np.ndarray, dq: np.ndarray, phi: np.ndarray, dphi: np.ndarray) -> None:
    """phi = A q and dphi = A dq (cumulative sums) [rad, rad/s]."""
    a = 0.0
    b = 0.0
    for i in range(q.shape[0]):
        a += q[i]
        b += dq[i]
        phi[i] = a
        dphi[i] = b


@kernel
def mass_matrix_into(rp: np.ndarray, q: np.ndarray, D: np.ndarray) -> None:
    """Write the generalised mass matrix D(q) [kg m^2] into ``D`` (m x m)."""
    m = nbodies(rp)
    phi0 = 0.0
    for j in range(m):
        phi0 += q[j]
        phik = 0.0
        for k in range(m):
            phik += q[k]
            if k < j:
                D[j, k] = D[k, j]
            elif k == j:
                D[j, j] = _p(rp, m, j, j) + _J(rp, m, j)
            else:
                D[j, k] = _p(rp, m, j, k) * np.cos(phi0 - phik)
    suffix_sum_2d(D, D)


@kernel
def coriolis_matrix_into(rp: np.ndarray, q: np.ndarray, dq: np.ndarray, C: np.ndarray) -> None:
    """Write the Christoffel Coriolis/centrifugal matrix C(q, dq) [kg m^2 / s] into ``C`` (m x m)."""
    m = nbodies(rp)
    phij = 0.0
    for j in range(m):
        phij += q[j]
        phik = 0.0
        dphik = 0.0
        for k in range(m):
            phik += q[k]
            dphik += dq[k]
            if k == j:
                C[j, k] = 0.0
            else:
                C[j, k] = _p(rp, m, j, k) * np.sin(phij - phik) * dphik
    suffix_sum_2d(C, C)


@kernel
def bias_into(rp: np.ndarray, q: np.ndarray, dq: np.ndarray, h: np.ndarray) -> None:
    """Write h = C(q, dq) dq [N m] into ``h`` without forming C (suffix sum of the centripetal terms)."""
    m = nbodies(rp)
    phij = 0.0
    for j in range(m):
        phij += q[j]
        phik = 0.0
        dphik = 0.0
        acc = 0.0
        for k in range(m):
            phik += q[k]
            dphik += dq[k]
            if k != j:
                acc += _p(rp, m, j, k) * np.sin(phij - phik) * dphik * dphik
        h[j] = acc
    s = 0.0
    for j in range(m - 1, -1, -1):
        s += h[j]
        h[j] = s


@kernel(inline="always")
def ldl_solve_inplace(D: np.ndarray, b: np.ndarray) -> bool:
    """Solve D x = b for symmetric positive-definite D by D = L diag(d) L' (no square roots), in place.

    Overwrites the strict lower triangle of D with the unit-lower factor L and its diagonal with d, and b with x.
    Returns False (leaving garbage) if D is not numerically positive definite (some d_j <= 0). About 20 ns
    cheaper than a Cholesky solve for the 3 x 3 case.
    """
    m = D.shape[0]
    for j in range(m):
        s = D[j, j]
        for k in range(j):
            s -= D[j, k] * D[j, k] * D[k, k]
        if not s > 0.0:
            return False
        D[j, j] = s
        inv = 1.0 / s
        for i in range(j + 1, m):
            t = D[i, j]
            for k in range(j):
                t -= D[i, k] * D[j, k] * D[k, k]
            D[i, j] = t * inv
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= D[i, k] * b[k]
        b[i] = s
    for i in range(m):
        b[i] /= D[i, i]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, m):
            s -= D[k, i] * b[k]
        b[i] = s
    return True


@kernel(refcounts=False)
def forward_dynamics_into(
    rp: np.ndarray, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, ddq: np.ndarray, Dwork: np.ndarray
) -> bool:
    """ddq = D(q)^-1 (tau - C(q, dq) dq) [rad/s^2]; ``Dwork`` is m x m scratch. False if D is singular.

    Fused for speed: each angle difference's sine and cosine is computed once and feeds both D and C dq.
    """
    m = nbodies(rp)
    for j in range(m):
        ddq[j] = 0.0
    phij = 0.0
    dphij = 0.0
    for j in range(m):
        phij += q[j]
        dphij += dq[j]
        Dwork[j, j] = _p(rp, m, j, j) + _J(rp, m, j)
        phik = phij
        dphik = dphij
        for k in range(j + 1, m):
            phik += q[k]
            dphik += dq[k]
            d = phij - phik
            pjk = _p(rp, m, j, k)
            c = pjk * np.cos(d)
            sn = pjk * np.sin(d)
            Dwork[j, k] = c
            Dwork[k, j] = c
            ddq[j] += sn * dphik * dphik
            ddq[k] -= sn * dphij * dphij
    suffix_sum_2d(Dwork, Dwork)
    acc = 0.0
    for j in range(m - 1, -1, -1):
        acc += ddq[j]
        ddq[j] = tau[j] - acc
    return ldl_solve_inplace(Dwork, ddq)


@kernel
def kinetic_energy(rp: np.ndarray, q: np.ndarray, dq: np.ndarray, Dwork: np.ndarray) -> float:
    """T = 1/2 dq' D(q) dq [J]."""
    mass_matrix_into(rp, q, Dwork)
    m = q.shape[0]
    acc = 0.0
    for i in range(m):
        for j in range(m):
            acc += dq[i] * Dwork[i, j] * dq[j]
    return 0.5 * acc


@kernel(inline="always")
def inertial_product(rp, o_rp, q, dq, ws, o_a, o_b, o_out, o_tmp) -> None:
    """ws[o_out:o_out+m] = D(q) b + C(q, dq) a [N m] with a = ws[o_a:], b = ws[o_b:], without forming D or C.

    ``rp[o_rp:]`` is a packed robot (model/kernels.py: ``[m, P (m*m), J (m)]``); ``ws[o_tmp:]`` gives 5 m
    scratch. With absolute angles phi = A q, ``D = A' G A`` and ``C = A' Cphi A``, so
    ``D b + C a = A' (G (A b) + Cphi (A a))`` with ``G_jk = P_jk cos(phi_j - phi_k) + J_j delta_jk`` and
    ``Cphi_jk = P_jk sin(phi_j - phi_k) dphi_k``; cos/sin of the differences come from one sin/cos per body.
    Checked against Robot.mass_matrix / coriolis_matrix in tests/test_mbft.py. Laws use it for their nominal
    robot: a computed-torque law needs only this kernel.
    """
    m = int(rp[o_rp])
    oc, osn, odp, oAa, oAb = o_tmp, o_tmp + m, o_tmp + 2 * m, o_tmp + 3 * m, o_tmp + 4 * m
    phi = 0.0
    w = 0.0
    sa = 0.0
    sb = 0.0
    for j in range(m):
        phi += q[j]
        w += dq[j]
        sa += ws[o_a + j]
        sb += ws[o_b + j]
        ws[oc + j] = np.cos(phi)
        ws[osn + j] = np.sin(phi)
        ws[odp + j] = w
        ws[oAa + j] = sa
        ws[oAb + j] = sb
    oP = o_rp + 1
    oJ = o_rp + 1 + m * m
    for j in range(m):
        cj = ws[oc + j]
        sj = ws[osn + j]
        y = rp[oJ + j] * ws[oAb + j]
        for k in range(m):
            ck = ws[oc + k]
            sk = ws[osn + k]
            y += rp[oP + j * m + k] * ((cj * ck + sj * sk) * ws[oAb + k] + (sj * ck - cj * sk) * ws[odp + k]
                                       * ws[oAa + k])
        ws[o_out + j] = y
    acc = 0.0
    for j in range(m - 1, -1, -1):
        acc += ws[o_out + j]
        ws[o_out + j] = acc


@kernel
def _inertial_product_py(rp, q, dq, a, b, out) -> None:
    m = q.shape[0]
    ws = np.zeros(8 * m)
    ws[0:m] = a
    ws[m : 2 * m] = b
    inertial_product(rp, 0, q, dq, ws, 0, m, 2 * m, 3 * m)
    out[:] = ws[2 * m : 3 * m]


def inertial_product_py(robot: Any, q: Any, dq: Any, a: Any, b: Any) -> np.ndarray:
    """D(q) b + C(q, dq) a via the compiled matrix-free kernel (for tests and analysis)."""
    out = np.empty(robot.n_dof)
    f = [np.ascontiguousarray(x, dtype=np.float64) for x in (q, dq, a, b)]
    _inertial_product_py(np.array(robot.packed), *f, out)
    return out
