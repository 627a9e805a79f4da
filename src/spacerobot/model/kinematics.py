"""End-effector kinematics of the planar free-floating chain: position, velocity, acceleration, Jacobians.

Conventions (docs/conventions.md, docs/kinematics-and-animation.md):

* positions are in the inertial frame with the fixed system centre of mass (CoM) at the origin [m] (zero linear
  momentum), as in :meth:`Robot.body_positions`;
* ``q = [q_0 (base attitude), q_1 .. q_n (joint angles relative to the previous body)]`` [rad], absolute angles
  ``phi_j = q_0 + ... + q_j``, ``e_j = (cos phi_j, sin phi_j)``, ``e_j' = (-sin phi_j, cos phi_j)``;
* the end effector (the distal end of link n) is ``p = sum_j c_j e_j`` with the constant *end-effector levers*
  ``c_j = N_0j + a_0 delta_j0 + l_j [j >= 1]`` [m] (``N`` the barycentric matrix, ``a_0 = l_0 - d_0`` the base
  CoM's distance from joint 1);
* the barycentric Jacobian ``J(q) = dp/dq`` [m/rad] is 2 x (n+1): column k is ``sum_{j>=k} c_j e_j'``; its time
  derivative is ``Jdot(q, dq)`` [m/(rad s)], column k ``-sum_{j>=k} c_j dphi_j e_j``; so ``v = J dq`` [m/s] and
  ``a = J ddq + Jdot dq`` [m/s^2];
* the generalised Jacobian of the free-floating robot (base attitude not actuated, angular momentum about the CoM
  ``L = D[0, :] dq`` conserved and zero): with ``H = D(q)`` partitioned into the base coordinate b = 0 and the
  joints m = 1..n, ``dq_0 = -H_bb^-1 H_bm dq_m`` and ``v = J* dq_m`` with ``J* = J_m - J_b H_bb^-1 H_bm``
  (2 x n, [m/rad]).

Every function takes one configuration (n+1,) or a trajectory (..., n+1) (e.g. K samples, (K, n+1)) and returns
arrays with the same leading axes; the loops over samples run in compiled kernels.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, float_array
from ..errors import ConfigError
from . import kernels
from .robot import Robot

__all__ = [
    "angular_momentum",
    "base_attitude_jacobian",
    "end_effector_acceleration",
    "end_effector_levers",
    "end_effector_position",
    "end_effector_velocity",
    "free_floating_base_attitude",
    "free_floating_base_rate",
    "generalized_jacobian",
    "jacobian",
    "jacobian_dot",
]


# -- compiled kernels (one sample; trajectory loops below) ----------------------------------------------------


@kernel(inline="always")
def _position(c: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """out = p_ee(q) = sum_j c_j e_j [m]."""
    phi = 0.0
    x = 0.0
    y = 0.0
    for j in range(c.shape[0]):
        phi += q[j]
        x += c[j] * np.cos(phi)
        y += c[j] * np.sin(phi)
    out[0] = x
    out[1] = y


@kernel(inline="always")
def _jacobian(c: np.ndarray, q: np.ndarray, J: np.ndarray) -> None:
    """J (2 x m) = dp/dq: column k = sum_{j >= k} c_j e_j' (suffix sums) [m/rad]."""
    m = c.shape[0]
    phi = 0.0
    for j in range(m):
        phi += q[j]
        J[0, j] = -c[j] * np.sin(phi)
        J[1, j] = c[j] * np.cos(phi)
    for j in range(m - 2, -1, -1):
        J[0, j] += J[0, j + 1]
        J[1, j] += J[1, j + 1]


@kernel(inline="always")
def _jacobian_dot(c: np.ndarray, q: np.ndarray, dq: np.ndarray, Jd: np.ndarray) -> None:
    """Jdot (2 x m): column k = -sum_{j >= k} c_j dphi_j e_j [m/(rad s)]."""
    m = c.shape[0]
    phi = 0.0
    dphi = 0.0
    for j in range(m):
        phi += q[j]
        dphi += dq[j]
        Jd[0, j] = -c[j] * dphi * np.cos(phi)
        Jd[1, j] = -c[j] * dphi * np.sin(phi)
    for j in range(m - 2, -1, -1):
        Jd[0, j] += Jd[0, j + 1]
        Jd[1, j] += Jd[1, j + 1]


@kernel
def _positions_traj(c: np.ndarray, Q: np.ndarray, P: np.ndarray) -> None:
    for k in range(Q.shape[0]):
        _position(c, Q[k], P[k])


@kernel
def _velocities_traj(c: np.ndarray, Q: np.ndarray, dQ: np.ndarray, V: np.ndarray) -> None:
    """V_k = J(q_k) dq_k [m/s], without forming J: v = sum_j c_j dphi_j e_j'."""
    m = c.shape[0]
    for k in range(Q.shape[0]):
        phi = 0.0
        dphi = 0.0
        x = 0.0
        y = 0.0
        for j in range(m):
            phi += Q[k, j]
            dphi += dQ[k, j]
            x -= c[j] * dphi * np.sin(phi)
            y += c[j] * dphi * np.cos(phi)
        V[k, 0] = x
        V[k, 1] = y


@kernel
def _accelerations_traj(c: np.ndarray, Q: np.ndarray, dQ: np.ndarray, ddQ: np.ndarray, A: np.ndarray) -> None:
    """A_k = J ddq_k + Jdot dq_k [m/s^2] = sum_j c_j (ddphi_j e_j' - dphi_j^2 e_j)."""
    m = c.shape[0]
    for k in range(Q.shape[0]):
        phi = 0.0
        dphi = 0.0
        ddphi = 0.0
        x = 0.0
        y = 0.0
        for j in range(m):
            phi += Q[k, j]
            dphi += dQ[k, j]
            ddphi += ddQ[k, j]
            cs = np.cos(phi)
            sn = np.sin(phi)
            x += c[j] * (-ddphi * sn - dphi * dphi * cs)
            y += c[j] * (ddphi * cs - dphi * dphi * sn)
        A[k, 0] = x
        A[k, 1] = y


@kernel
def _jacobians_traj(c: np.ndarray, Q: np.ndarray, Js: np.ndarray) -> None:
    for k in range(Q.shape[0]):
        _jacobian(c, Q[k], Js[k])


@kernel
def _jacobian_dots_traj(c: np.ndarray, Q: np.ndarray, dQ: np.ndarray, Jds: np.ndarray) -> None:
    for k in range(Q.shape[0]):
        _jacobian_dot(c, Q[k], dQ[k], Jds[k])


@kernel
def _generalized_traj(rp: np.ndarray, c: np.ndarray, Q: np.ndarray, Jstar: np.ndarray, Jb: np.ndarray,
                      Hbb: np.ndarray, J: np.ndarray, D: np.ndarray) -> None:
    """Jstar_k = J_m - J_b H_bb^-1 H_bm (2 x n), Jb_k = -H_bb^-1 H_bm (n,) and Hbb_k = D_00 for every sample.

    ``J`` (2 x m) and ``D`` (m x m) are scratch.
    """
    m = c.shape[0]
    for k in range(Q.shape[0]):
        _jacobian(c, Q[k], J)
        kernels.mass_matrix_into(rp, Q[k], D)
        Hbb[k] = D[0, 0]
        inv = 1.0 / D[0, 0]
        for i in range(1, m):
            g = -D[0, i] * inv
            Jb[k, i - 1] = g
            Jstar[k, 0, i - 1] = J[0, i] + J[0, 0] * g
            Jstar[k, 1, i - 1] = J[1, i] + J[1, 0] * g


# -- Python interface ------------------------------------------------------------------------------------------


@check_call_keywords
def end_effector_levers(robot: Robot) -> np.ndarray:
    """The constant levers ``c_j`` [m] (length n+1) such that the end effector is ``p = sum_j c_j e_j``."""
    _check_robot(robot)
    c = robot.barycentric[0].copy()
    c[0] += robot.lengths[0] - robot.com_offsets[0]
    c[1:] += robot.lengths[1:]
    return c


@check_call_keywords
def end_effector_position(robot: Robot, q: ArrayLike) -> np.ndarray:
    """End-effector position relative to the system CoM [m], shape (..., 2) for q of shape (..., n+1) [rad]."""
    c, (Q,), lead = _prepare(robot, q=q)
    P = np.empty((Q.shape[0], 2))
    _positions_traj(c, Q, P)
    return P.reshape(*lead, 2)


@check_call_keywords
def end_effector_velocity(robot: Robot, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
    """End-effector velocity ``v = J(q) dq`` [m/s], shape (..., 2); q [rad], dq [rad/s] of shape (..., n+1)."""
    c, (Q, dQ), lead = _prepare(robot, q=q, dq=dq)
    V = np.empty((Q.shape[0], 2))
    _velocities_traj(c, Q, dQ, V)
    return V.reshape(*lead, 2)


@check_call_keywords
def end_effector_acceleration(robot: Robot, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike) -> np.ndarray:
    """End-effector acceleration ``a = J ddq + Jdot dq`` [m/s^2], shape (..., 2); ddq [rad/s^2]."""
    c, (Q, dQ, ddQ), lead = _prepare(robot, q=q, dq=dq, ddq=ddq)
    A = np.empty((Q.shape[0], 2))
    _accelerations_traj(c, Q, dQ, ddQ, A)
    return A.reshape(*lead, 2)


@check_call_keywords
def jacobian(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Barycentric Jacobian ``J(q) = dp_ee/dq`` [m/rad], shape (..., 2, n+1); column 0 is the base attitude's."""
    c, (Q,), lead = _prepare(robot, q=q)
    Js = np.empty((Q.shape[0], 2, c.shape[0]))
    _jacobians_traj(c, Q, Js)
    return Js.reshape(*lead, 2, c.shape[0])


@check_call_keywords
def jacobian_dot(robot: Robot, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
    """Time derivative ``Jdot(q, dq)`` of the barycentric Jacobian [m/(rad s)], shape (..., 2, n+1)."""
    c, (Q, dQ), lead = _prepare(robot, q=q, dq=dq)
    Jds = np.empty((Q.shape[0], 2, c.shape[0]))
    _jacobian_dots_traj(c, Q, dQ, Jds)
    return Jds.reshape(*lead, 2, c.shape[0])


@check_call_keywords
def generalized_jacobian(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Generalised Jacobian ``J* = J_m - J_b H_bb^-1 H_bm`` of the free-floating robot [m/rad], shape (..., 2, n).

    It maps the joint rates ``dq_m = dq[1:]`` [rad/s] to the end-effector velocity [m/s] when the base attitude is
    not actuated and the angular momentum about the system CoM is zero (``D[0, :] dq = 0``), so that the base
    turns at ``dq_0 = base_attitude_jacobian(robot, q) @ dq_m``. ``H = D(q)``, b = base coordinate 0, m = joints.
    """
    return _generalized(robot, q)[0]


@check_call_keywords
def base_attitude_jacobian(robot: Robot, q: ArrayLike) -> np.ndarray:
    """``-H_bb^-1 H_bm`` [rad/rad], shape (..., n): the base's rate per joint rate at zero angular momentum."""
    return _generalized(robot, q)[1]


@check_call_keywords
def angular_momentum(robot: Robot, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
    """Total angular momentum about the system CoM ``L = D(q)[0, :] . dq`` [kg m^2/s], shape (...), for q [rad]
    and dq [rad/s] of shape (..., n+1): :meth:`Robot.angular_momentum` along a trajectory (``H_bb (dq_0 - Jb .
    dq_m)``, with ``Jb = -H_bb^-1 H_bm``)."""
    _, Jb, Hbb = _generalized(robot, q)
    dqa = float_array("dq", dq)
    if dqa.shape != (*Jb.shape[:-1], robot.n_dof):
        raise ConfigError(f"dq must have the shape of q, {(*Jb.shape[:-1], robot.n_dof)}, got {dqa.shape}")
    return Hbb * (dqa[..., 0] - np.einsum("...i,...i->...", Jb, dqa[..., 1:]))


@check_call_keywords
def free_floating_base_rate(robot: Robot, q: ArrayLike, dq_joints: ArrayLike,
                            angular_momentum: float = 0.0) -> np.ndarray:
    """Base attitude rate ``dq_0 = (L - H_bm dq_m) / H_bb`` [rad/s] of the free-floating robot, shape (...).

    ``dq_joints`` [rad/s] has shape (..., n); ``angular_momentum`` L [kg m^2/s] about the system CoM (default 0).
    """
    _, Jb, Hbb = _generalized(robot, q)
    lead = Jb.shape[:-1]
    n = robot.n_links
    dqm = float_array("dq_joints", dq_joints)
    if dqm.shape != (*lead, n):
        raise ConfigError(f"dq_joints must have shape {(*lead, n)} (n = {n} joint rates), got {dqm.shape}")
    L = float_array("angular_momentum", angular_momentum, "a number or an array of numbers (one per sample)")
    if L.shape not in ((), lead) or not np.all(np.isfinite(L)):
        raise ConfigError(f"angular_momentum must be a finite number (or one per sample, shape {lead}) [kg m^2/s], "
                          f"got shape {L.shape}")
    return L / Hbb + np.einsum("...i,...i->...", Jb, dqm)


@check_call_keywords
def free_floating_base_attitude(robot: Robot, q_joints: ArrayLike, base0: float = 0.0, *,
                                angular_momentum: float = 0.0, t: ArrayLike | None = None) -> np.ndarray:
    """Base attitude [rad] along a joint path of the free-floating robot, shape (K,).

    The base turns at ``dq_0 = L / H_bb(q_m) + Jb(q_m) . dq_m`` (:func:`free_floating_base_rate`; ``Jb =
    base_attitude_jacobian``; both depend on the joint angles only), so its attitude is
    ``q_0 = base0 + int Jb(q_m) . dq_m + int L / H_bb dt`` along the path ``q_joints`` (K, n) [rad]. With the
    default ``angular_momentum`` L = 0 [kg m^2/s] only the line integral remains: it depends on the path, not on
    how fast it is followed (a closed joint cycle leaves the base turned; the non-holonomic effect). With L != 0
    the sample times ``t`` (K,) [s] are needed too. Integrated with the trapezoidal rule between samples (error
    ~ the square of the step between samples).
    """
    qm = np.asarray(q_joints, dtype=np.float64)
    n = robot.n_links if isinstance(robot, Robot) else -1
    _check_robot(robot)
    if qm.ndim != 2 or qm.shape[1] != n or qm.shape[0] < 1:
        raise ConfigError(f"q_joints must have shape (K, {n}) (K samples of the {n} joint angles), got {qm.shape}")
    b0 = float(base0)
    if not np.isfinite(b0):
        raise ConfigError(f"base0 must be finite, got {base0!r}")
    L = float_array("angular_momentum", angular_momentum, "a number [kg m^2/s]")
    if L.shape != () or not np.isfinite(L):
        raise ConfigError(f"angular_momentum must be one finite number [kg m^2/s], got {angular_momentum!r}")
    _, Jb, Hbb = _generalized(robot, np.concatenate([np.zeros((qm.shape[0], 1)), qm], axis=1))
    steps = np.einsum("ki,ki->k", 0.5 * (Jb[1:] + Jb[:-1]), np.diff(qm, axis=0))
    if float(L) != 0.0:
        if t is None:
            raise ConfigError("a non-zero angular_momentum needs the sample times t [s] (the base then turns at "
                              "L / H_bb besides the joints' share, which depends on time, not only on the path)")
        ts = float_array("t", t)
        if ts.shape != (qm.shape[0],) or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0.0):
            raise ConfigError(f"t must be {qm.shape[0]} finite, increasing sample times [s] (one per row of "
                              f"q_joints), got shape {ts.shape}")
        rate = float(L) / Hbb
        steps = steps + 0.5 * (rate[1:] + rate[:-1]) * np.diff(ts)
    return b0 + np.concatenate([[0.0], np.cumsum(steps)])


# -- helpers ---------------------------------------------------------------------------------------------------


def _check_robot(robot: Robot) -> None:
    if not isinstance(robot, Robot):
        raise ConfigError(f"robot must be a spacerobot.Robot, got {type(robot).__name__}")


def _prepare(robot: Robot, **arrays: ArrayLike) -> tuple[np.ndarray, list[np.ndarray], tuple[int, ...]]:
    """Levers, the arrays as contiguous (K, n+1) float64 (all of one shape) and their leading shape."""
    c = end_effector_levers(robot)
    m = robot.n_dof
    out: list[np.ndarray] = []
    lead: tuple[int, ...] | None = None
    for name, x in arrays.items():
        a = float_array(name, x)  # a boolean or a string is not an angle
        if a.ndim == 0 or a.shape[-1] != m:
            raise ConfigError(f"{name} must have {m} entries (base + {m - 1} joints) in its last axis, "
                              f"got shape {a.shape}")
        if lead is None:
            lead = a.shape[:-1]
        elif a.shape[:-1] != lead:
            raise ConfigError(f"{name} has shape {a.shape}, but q has shape {(*lead, m)}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name} must be finite")
        out.append(np.ascontiguousarray(a.reshape(-1, m)))
    assert lead is not None
    return c, out, lead


def _generalized(robot: Robot, q: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J* (..., 2, n), -H_bb^-1 H_bm (..., n) and H_bb (...) [kg m^2]."""
    c, (Q,), lead = _prepare(robot, q=q)
    m = c.shape[0]
    K = Q.shape[0]
    Jstar = np.empty((K, 2, m - 1))
    Jb = np.empty((K, m - 1))
    Hbb = np.empty(K)
    _generalized_traj(np.asarray(robot.packed), c, Q, Jstar, Jb, Hbb, np.empty((2, m)), np.empty((m, m)))
    return Jstar.reshape(*lead, 2, m - 1), Jb.reshape(*lead, m - 1), Hbb.reshape(lead)
