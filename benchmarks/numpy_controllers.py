"""A plain, per-call NumPy implementation of the MBFT and NNFT closed loops (the benchmark baseline and an
independent cross-check of the compiled laws).

Written the straightforward way, from the equations in docs/derivation.md, sharing no code with the
compiled package except the Robot's parameters:

* dynamics: D = A' G A, C = A' Cphi A from the barycentric matrix P and the inertias J, solved with
  ``np.linalg.solve``;
* funnel: xi evaluated for a complex argument with ``np.tan``/``np.exp`` (log-space cutoff on the real part),
  bounds with complex ``np.sin``; alpha_dot by a *generic* complex step of the whole alpha(t, e1) (no
  hand-coded first-order extensions, unlike the compiled kernels);
* classical RK4 with a fixed step, the paper's reference q_d = sin t, the dead zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

H_CS = 1e-30


@dataclass
class NumpyPlant:
    """The plant's constants: P = sum_i m_i N_ij N_ik and the inertias J."""

    P: np.ndarray
    J: np.ndarray

    @classmethod
    def from_robot(cls, robot) -> NumpyPlant:
        N = robot.barycentric
        return cls(P=(N * robot.masses[:, None]).T @ N, J=np.array(robot.inertias))

    def matrices(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = q.shape[0]
        A = np.tril(np.ones((m, m)))
        phi = A @ q
        dphi = A @ dq
        diff = phi[:, None] - phi[None, :]
        G = self.P * np.cos(diff) + np.diag(self.J)
        Cphi = self.P * np.sin(diff) * dphi[None, :]
        return A.T @ G @ A, A.T @ Cphi @ A

    def accel(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        D, C = self.matrices(q, dq)
        return np.linalg.solve(D, tau - C @ dq)


def dead_zone(v: np.ndarray, br: float = 5.0, bl: float = -5.0, hr: float = 1.0, hl: float = 1.0) -> np.ndarray:
    return np.where(v >= br, hr * (v - br), np.where(v <= bl, hl * (v - bl), 0.0))


def dead_zone_inverse(u: np.ndarray, br: float = 5.0, bl: float = -5.0, hr: float = 1.0,
                      hl: float = 1.0) -> np.ndarray:
    return np.where(u > 0, u / hr + br, np.where(u < 0, u / hl + bl, 0.0))


@dataclass
class NumpyFunnel:
    Ts: float = 15.0
    sigma: float = 0.5
    n: int = 3
    lo: tuple[float, float] = (0.1, 0.025)
    up: tuple[float, float] = (0.1, 0.02)
    w: float = 1.0

    def xi(self, t: complex) -> tuple[complex, complex]:
        tr = t.real
        if tr <= 0:
            return 0j, 0j
        if tr >= self.Ts:
            return 1 + 0j, 0j
        theta = np.pi * (self.Ts - t) / (2 * self.Ts)
        tt = np.tan(theta)
        if 2 * self.n * math.log(abs(tt.real)) - math.log(2) - 2 * self.n * math.log(self.sigma) > math.log(700):
            return 0j, 0j
        s2n = self.sigma ** (2 * self.n)
        xi = np.exp(-(tt ** (2 * self.n)) / (2 * s2n))
        xi_dot = xi * self.n * np.pi * tt ** (2 * self.n - 1) * (1 + tt**2) / (2 * self.Ts * s2n)
        return xi, xi_dot

    def bounds(self, t: complex) -> tuple[complex, complex, complex, complex]:
        s, c = np.sin(self.w * t), np.cos(self.w * t)
        return (self.lo[0] + self.lo[1] * s, self.up[0] + self.up[1] * s, self.lo[1] * self.w * c,
                self.up[1] * self.w * c)


def alpha_part(f: NumpyFunnel, t: complex, e1: np.ndarray, K1: np.ndarray, K2: np.ndarray,
               c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Funnel part of alpha (eq. 17 corrected) for complex (t, e1); returns (part, eta, rho, g)."""
    xi, dxi = f.xi(t)
    Yl, Yu, dYl, dYu = f.bounds(t)
    kappa = xi * e1
    g = (Yl + kappa) * (Yu - kappa)
    eta = Yl * Yu * e1 / g
    rho = Yl * Yu * (Yl * Yu + kappa**2) / g**2
    phi = Yl * Yu * e1**2 * (Yl - Yu + 2 * kappa) / g**2
    eps = Yl * kappa * e1 * (Yl + kappa) / g**2
    vs = Yu * kappa * e1 * (Yu - kappa) / g**2
    s = np.sum(eta * eta)
    part = (-K1 * eta / np.sqrt(s + c) - K2 * eta * s - phi * dxi + eps * dYu - vs * dYl) / rho
    return part, eta, rho, g


def virtual_control(f, t, e1, de1, dqd, ddqd, K1, K2, c):
    part, eta, rho, g = alpha_part(f, t + 1j * H_CS, e1 + 1j * H_CS * de1, K1, K2, c)
    if np.any(g.real <= 0):
        raise FloatingPointError("outside the funnel")
    return dqd + part.real, ddqd + part.imag / H_CS, eta.real, rho.real


@dataclass
class NumpyMBFT:
    nominal: NumpyPlant
    funnel: NumpyFunnel
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    c_eta: float = 1e-4
    c_e2: float = 1e-4
    nz: int = 0

    def law(self, t, q, dq, z, qd, dqd, ddqd):
        alpha, alpha_dot, eta, rho = virtual_control(self.funnel, t, q - qd, dq - dqd, dqd, ddqd, self.K1,
                                                     self.K2, self.c_eta)
        e2 = dq - alpha
        s2 = e2 @ e2
        D, C = self.nominal.matrices(q, dq)
        u = -rho * eta - self.K3 * e2 / np.sqrt(s2 + self.c_e2) - self.K4 * e2 * s2 + C @ alpha + D @ alpha_dot
        return dead_zone_inverse(u), np.zeros(0)


@dataclass
class NumpyNNFT:
    funnel: NumpyFunnel
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    gamma: np.ndarray
    sigma_w: np.ndarray
    centres: np.ndarray  # (N, 4 m)
    width: float = 5.0
    c_eta: float = 1e-4
    c_e2: float = 1e-4

    @property
    def nz(self) -> int:
        return self.centres.shape[0] * self.K1.shape[0]

    def law(self, t, q, dq, z, qd, dqd, ddqd):
        m = q.shape[0]
        alpha, _, eta, rho = virtual_control(self.funnel, t, q - qd, dq - dqd, dqd, ddqd, self.K1,
                                                     self.K2, self.c_eta)
        e2 = dq - alpha
        s2 = e2 @ e2
        Z = np.concatenate([q, dq, q - qd, dq - dqd])
        S = np.exp(-np.sum((Z[None, :] - self.centres) ** 2, axis=1) / self.width**2)
        W = z.reshape(-1, m)
        v = -rho * eta - 0.5 * e2 - self.K3 * e2 / np.sqrt(s2 + self.c_e2) - self.K4 * e2 * s2 + W.T @ S
        Wdot = -self.gamma[None, :] * (np.outer(S, e2) + W * np.sum(W * W, axis=0)[None, :]
                                       + self.sigma_w[None, :] * W)
        return v, Wdot.ravel()


def numpy_from_controller(ctl, paper_reference: bool = True):
    """Build the NumPy twin of a spacerobot MBFT or NNFT with scalar funnel parameters (the paper's kind)."""
    fn = ctl.funnel
    f = NumpyFunnel(Ts=fn.Ts, sigma=fn.sigma, n=fn.order, lo=(fn.lower_offset, fn.lower_amplitude),
                    up=(fn.upper_offset, fn.upper_amplitude), w=fn.frequency)
    m = 3
    K = [np.broadcast_to(getattr(ctl, k), m).astype(float) for k in ("K1", "K2", "K3", "K4")]
    if ctl.label == "MBFT":
        return NumpyMBFT(NumpyPlant.from_robot(ctl.nominal), f, *K, c_eta=ctl.c_eta, c_e2=ctl.c_e2)
    N = ctl.network.n_nodes
    levels = -1.0 + 2.0 * np.arange(N) / (N - 1)
    return NumpyNNFT(f, *K, gamma=np.broadcast_to(ctl.gamma, m).astype(float),
                     sigma_w=np.broadcast_to(ctl.sigma_w, m).astype(float),
                     centres=np.repeat(levels[:, None], 4 * m, axis=1), width=float(ctl.network.width[0]),
                     c_eta=ctl.c_eta, c_e2=ctl.c_e2)


def simulate_numpy(plant: NumpyPlant, law, q0, t_final: float, dt: float, record_every: int = 1):
    """RK4 of the closed loop with q_d = sin t and the paper's dead zone; returns (t, y) records."""
    m = len(q0)
    y = np.concatenate([np.asarray(q0, float), np.zeros(m), np.zeros(law.nz)])

    def rhs(t, y):
        q, dq, z = y[:m], y[m : 2 * m], y[2 * m :]
        qd, dqd, ddqd = np.full(m, math.sin(t)), np.full(m, math.cos(t)), np.full(m, -math.sin(t))
        v, dz = law.law(t, q, dq, z, qd, dqd, ddqd)
        return np.concatenate([dq, plant.accel(q, dq, dead_zone(v)), dz])

    n = round(t_final / dt)
    T = [0.0]
    Y = [y.copy()]
    for k in range(n):
        t = k * dt
        k1 = rhs(t, y)
        k2 = rhs(t + dt / 2, y + dt / 2 * k1)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2)
        k4 = rhs(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (k + 1) % record_every == 0:
            T.append((k + 1) * dt)
            Y.append(y.copy())
    return np.array(T), np.array(Y)
