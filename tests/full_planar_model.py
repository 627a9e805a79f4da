"""An independent full planar model of the free-floating chain, with the base position free.

Generalised coordinates ``s = [x, y, th0, th1, ..., thn]`` (n + 3 of them): (x, y) [m] is the base CoM in an
inertial frame, th0 the base attitude and th1..thn the relative joint angles [rad]. The kinematics are written
from scratch from the masses, lengths and CoM offsets (no barycentric vectors, nothing from the package):

* absolute angles ``phi_j = th0 + ... + thj``, ``e_j = (cos phi_j, sin phi_j)``;
* joint 1 lies ``a0 = lengths[0] - com_offsets[0]`` from the base CoM along e_0;
* link i's CoM lies ``com_offsets[i]`` from joint i along e_i, and joint i+1 ``lengths[i]`` from joint i.

The mass matrix is ``M(s) = sum_i m_i Jv_i' Jv_i + J_i Jw_i' Jw_i`` from the CoM Jacobians; the Coriolis and
centrifugal forces come from dM/ds by complex step (exact to rounding, since every function here accepts
complex input). Eliminating (x, y) with zero linear momentum gives the reduced model that
:class:`spacerobot.Robot` implements: its mass matrix is the Schur complement ``M_tt - M_tx M_xx^-1 M_xt``.

Units: kg, kg m^2, m, rad, s; generalised forces [N, N, N m, ...].
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

_CSTEP = 1e-30  # complex-step size; any tiny value is exact to rounding


class FullPlanarModel:
    """The (n + 3)-coordinate planar model of a base and n links, zero gravity."""

    def __init__(self, masses, inertias, lengths, com_offsets) -> None:
        self.m = np.asarray(masses, dtype=float)
        self.J = np.asarray(inertias, dtype=float)
        self.L = np.asarray(lengths, dtype=float)
        self.d = np.asarray(com_offsets, dtype=float)
        self.nb = self.m.shape[0]  # bodies: base + n links
        self.ns = self.nb + 2  # coordinates: x, y, th0..thn
        # r_i = (x, y) + sum_j C[i, j] e_j: the lever arms of each body's CoM along each absolute direction
        C = np.zeros((self.nb, self.nb))
        for i in range(1, self.nb):
            C[i, 0] = self.L[0] - self.d[0]
            C[i, 1:i] = self.L[1:i]
            C[i, i] = self.d[i]
        self.C = C

    @classmethod
    def from_robot(cls, robot) -> FullPlanarModel:
        """Same parameters as a :class:`spacerobot.Robot` (only its public parameter arrays are read)."""
        return cls(robot.masses, robot.inertias, robot.lengths, robot.com_offsets)

    # -- kinematics -----------------------------------------------------------------------------------
    def com_positions(self, s) -> np.ndarray:
        """(nb, 2) CoM of every body in the inertial frame [m]."""
        s = np.asarray(s)
        phi = np.cumsum(s[2:])
        e = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        return s[:2][None, :] + self.C @ e

    def system_com(self, s) -> np.ndarray:
        """Position of the system's centre of mass [m]."""
        return self.m @ self.com_positions(s) / self.m.sum()

    def jacobians(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Linear CoM Jacobians Jv (nb, 2, ns) and angular Jacobians Jw (nb, ns)."""
        s = np.asarray(s)
        phi = np.cumsum(s[2:])
        eperp = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)  # de_j/dphi_j
        Jv = np.zeros((self.nb, 2, self.ns), dtype=np.result_type(s, float))
        Jw = np.zeros((self.nb, self.ns))
        for i in range(self.nb):
            Jv[i, 0, 0] = 1.0
            Jv[i, 1, 1] = 1.0
            for k in range(self.nb):  # d r_i / d th_k = sum_{j >= k} C_ij eperp_j
                col = np.zeros(2, dtype=Jv.dtype)
                for j in range(k, self.nb):
                    col = col + self.C[i, j] * eperp[j]
                Jv[i, :, 2 + k] = col
            Jw[i, 2 : 2 + i + 1] = 1.0
        return Jv, Jw

    # -- dynamics -------------------------------------------------------------------------------------
    def mass_matrix(self, s) -> np.ndarray:
        """M(s) (ns x ns) [kg, kg m, kg m^2 blocks]."""
        Jv, Jw = self.jacobians(s)
        M = np.einsum("i,iak,ial->kl", self.m, Jv, Jv) + np.einsum("i,ik,il->kl", self.J, Jw, Jw)
        return M

    def mass_matrix_gradient(self, s) -> np.ndarray:
        """dM/ds_k for every k, shape (ns, ns, ns) with the derivative index first (complex step)."""
        s = np.asarray(s, dtype=float)
        out = np.empty((self.ns, self.ns, self.ns))
        for k in range(self.ns):
            sc = s.astype(complex)
            sc[k] += 1j * _CSTEP
            out[k] = self.mass_matrix(sc).imag / _CSTEP
        return out

    def bias(self, s, sd) -> np.ndarray:
        """Coriolis/centrifugal forces c_i = sum_jk (dM_ij/ds_k - 1/2 dM_jk/ds_i) sd_j sd_k."""
        dM = self.mass_matrix_gradient(s)
        sd = np.asarray(sd, dtype=float)
        Mdot = np.einsum("kij,k->ij", dM, sd)
        return Mdot @ sd - 0.5 * np.einsum("ijk,j,k->i", dM, sd, sd)

    def forward_dynamics(self, s, sd, Q) -> np.ndarray:
        """sdd solving M(s) sdd + c(s, sd) = Q."""
        return np.linalg.solve(self.mass_matrix(s), np.asarray(Q, dtype=float) - self.bias(s, sd))

    def linear_momentum(self, s, sd) -> np.ndarray:
        """Total linear momentum [kg m/s] (the first two generalised momenta)."""
        return (self.mass_matrix(s) @ np.asarray(sd, dtype=float))[:2]

    # -- reduction to the zero-momentum model ---------------------------------------------------------
    def schur_mass_matrix(self, theta) -> np.ndarray:
        """M_tt - M_tx M_xx^-1 M_xt at angles theta (x, y do not enter M) [kg m^2]."""
        M = self.mass_matrix(np.concatenate([[0.0, 0.0], np.asarray(theta, dtype=float)]))
        Mxx, Mxt, Mtt = M[:2, :2], M[:2, 2:], M[2:, 2:]
        return Mtt - Mxt.T @ np.linalg.solve(Mxx, Mxt)

    def zero_momentum_rates(self, theta, thd, xy=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """(s, sd) with the given angles and rates and the base velocity that makes the linear momentum 0."""
        s = np.concatenate([np.asarray(xy, dtype=float), np.asarray(theta, dtype=float)])
        M = self.mass_matrix(s)
        vxy = -np.linalg.solve(M[:2, :2], M[:2, 2:] @ np.asarray(thd, dtype=float))
        return s, np.concatenate([vxy, np.asarray(thd, dtype=float)])


def integrate_full(model: FullPlanarModel, theta0, thd0, torque: Callable[[float], np.ndarray], t_eval,
                   *, rtol: float = 1e-11, atol: float = 1e-12, xy0=None):
    """Integrate the full model from rest-momentum initial conditions under joint/base torques ``torque(t)``.

    The base starts at ``xy0`` (default: where the system CoM is at the origin) with the zero-momentum
    velocity. Returns the ``solve_ivp`` solution; the state is ``[s (ns), sd (ns)]``.
    """
    ns = model.ns
    if xy0 is None:
        s_tmp = np.concatenate([[0.0, 0.0], np.asarray(theta0, dtype=float)])
        xy0 = -model.system_com(s_tmp)
    s0, sd0 = model.zero_momentum_rates(theta0, thd0, xy0)

    def rhs(t, y):
        Q = np.concatenate([[0.0, 0.0], torque(t)])
        return np.concatenate([y[ns:], model.forward_dynamics(y[:ns], y[ns:], Q)])

    return solve_ivp(rhs, (float(t_eval[0]), float(t_eval[-1])), np.concatenate([s0, sd0]), method="DOP853",
                     t_eval=t_eval, rtol=rtol, atol=atol)


def integrate_reduced(forward_dynamics: Callable, theta0, thd0, torque: Callable[[float], np.ndarray], t_eval,
                      *, rtol: float = 1e-11, atol: float = 1e-12):
    """Integrate a reduced model ``ddq = forward_dynamics(q, dq, tau)`` with the same integrator settings."""
    m = len(theta0)

    def rhs(t, y):
        return np.concatenate([y[m:], forward_dynamics(y[:m], y[m:], torque(t))])

    y0 = np.concatenate([np.asarray(theta0, dtype=float), np.asarray(thd0, dtype=float)])
    return solve_ivp(rhs, (float(t_eval[0]), float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval,
                     rtol=rtol, atol=atol)


def random_robot_parameters(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Random but well-conditioned parameters of a base and n links (for property tests over robots).

    Masses 1..20 kg, inertias 0.2..5 kg m^2, lengths 0.5..2 m, CoM offsets anywhere on their body.
    """
    lengths = rng.uniform(0.5, 2.0, n + 1)
    return {
        "masses": rng.uniform(1.0, 20.0, n + 1),
        "inertias": rng.uniform(0.2, 5.0, n + 1),
        "lengths": lengths,
        "com_offsets": lengths * rng.uniform(0.0, 1.0, n + 1),
    }
