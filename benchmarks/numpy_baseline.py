"""A plain NumPy implementation of the benchmark's closed loop, the baseline that bench_simulator.py times.

The loop is the paper's robot, the paper's dead zone (+-5 N m, unit slopes), PD with ``PD.from_inertia``
gains and the reference q_d = sin t on every coordinate. Everything is evaluated per call with ordinary
vectorised NumPy, written the way one would write it without a compiler in mind (but not deliberately slowed):

* kinematics constants (the barycentric matrix N and P = N' diag(m) N) are computed once, in ``__init__``;
* ``D(q) = A' (P * cos(phi_j - phi_k) + diag J) A`` and ``C(q, dq) dq = A' (P * sin(phi_j - phi_k)) dphi^2``
  with absolute angles ``phi = A q`` (A lower-triangular ones), the same maths as the compiled kernels;
* ``ddq = numpy.linalg.solve(D, tau - C dq)``.

Integrators: ``scipy.integrate.solve_ivp`` (RK45) and a fixed-step classical RK4 loop in Python.
Units: SI (kg, m, s, rad, N m).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


class NumpyClosedLoop:
    """y' = f(t, y) for y = [q, dq] of the PD + dead-zone loop tracking q_d = sin t."""

    def __init__(self, masses, inertias, lengths, com_offsets, kp, kd, b_right=5.0, b_left=-5.0,
                 h_right=1.0, h_left=1.0) -> None:
        m = np.asarray(masses, dtype=float)
        L = np.asarray(lengths, dtype=float)
        d = np.asarray(com_offsets, dtype=float)
        nb = m.size
        rel = np.zeros((nb, nb))  # body i's CoM relative to the base CoM, along each absolute direction
        for i in range(1, nb):
            rel[i, 0] = L[0] - d[0]
            rel[i, 1:i] = L[1:i]
            rel[i, i] = d[i]
        N = rel - (m @ rel) / m.sum()  # barycentric: the system CoM is the origin
        self.P = N.T @ np.diag(m) @ N
        self.J = np.diag(np.asarray(inertias, dtype=float))
        self.A = np.tril(np.ones((nb, nb)))
        self.m = nb
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.br, self.bl, self.hr, self.hl = b_right, b_left, h_right, h_left
        self.n_rhs = 0

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        phi = np.cumsum(q)
        G = self.P * np.cos(phi[:, None] - phi[None, :]) + self.J
        return self.A.T @ G @ self.A

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq [N m]."""
        phi = np.cumsum(q)
        dphi = np.cumsum(dq)
        return self.A.T @ ((self.P * np.sin(phi[:, None] - phi[None, :])) @ (dphi * dphi))

    def dead_zone(self, v: np.ndarray) -> np.ndarray:
        return np.where(v >= self.br, self.hr * (v - self.br), np.where(v <= self.bl, self.hl * (v - self.bl), 0.0))

    def command(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """PD on e = q - sin t, de = dq - cos t [N m]."""
        return -self.kp * (q - np.sin(t)) - self.kd * (dq - np.cos(t))

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n_rhs += 1
        q, dq = y[: self.m], y[self.m :]
        tau = self.dead_zone(self.command(t, q, dq))
        ddq = np.linalg.solve(self.mass_matrix(q), tau - self.bias(q, dq))
        return np.concatenate([dq, ddq])

    # -- integrators -----------------------------------------------------------------------------------
    def solve_ivp(self, y0, t_final: float, t_eval, rtol: float = 1e-8, atol: float = 1e-10):
        """scipy.integrate.solve_ivp, RK45, records at t_eval."""
        return solve_ivp(self.rhs, (0.0, t_final), np.asarray(y0, dtype=float), method="RK45", t_eval=t_eval,
                         rtol=rtol, atol=atol)

    def rk4(self, y0, t_final: float, dt: float, record_every: int) -> tuple[np.ndarray, np.ndarray]:
        """Classical fixed-step RK4; returns (t, y) every ``record_every`` steps."""
        n = round(t_final / dt)
        y = np.asarray(y0, dtype=float).copy()
        ts, ys = [0.0], [y.copy()]
        f = self.rhs
        for k in range(n):
            t = k * dt
            k1 = f(t, y)
            k2 = f(t + 0.5 * dt, y + 0.5 * dt * k1)
            k3 = f(t + 0.5 * dt, y + 0.5 * dt * k2)
            k4 = f(t + dt, y + dt * k3)
            y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if (k + 1) % record_every == 0:
                ts.append((k + 1) * dt)
                ys.append(y.copy())
        return np.array(ts), np.array(ys)
