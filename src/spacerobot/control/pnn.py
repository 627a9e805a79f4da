"""Passivity-based RBF neural-network control, PNN (a baseline in the style of the paper's ref. [46];
spec section 7, control/gains.py).

::

    s       = e1_dot + Lam e1
    v       = W^T S(Z) - (Kd + I/(2 gamma^2)) s
    W_dot   = -Gamma S(Z) s^T          (pure gradient law, per joint column: W_i_dot = -Gamma_i S s_i)

Lyapunov function ``V = s' D s/2 + tr(W~' Gamma^-1 W~)/2`` with ``F = D qr_ddot + C qr_dot - Delta_u = W^T S
+ eps`` gives ``V_dot = -s' (Kd + I/(2 gamma^2)) s - s' eps``: the H-infinity part of [46] reduced to the
extra damping ``1/(2 gamma^2)``. The nominal robot only scales the default Kd (``5 diag D^(0)``). The weights
(N x m, ``z[j m + i] = W[j, i]``) start at 0 and are integrated by the simulator.

Packed layout: :data:`LAYOUT` (Lam, Kd + 1/(2 gamma^2), Gamma (m each), the network).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_keywords, positive
from ..errors import ConfigError
from ..model import Robot
from . import gains
from .base import Controller, Layout, NetworkWeights, per_joint, validate_gain
from .rbf import RBFNetwork, features_along, rbf_features

LAYOUT = Layout("lam", "kd", "Gamma", "network")  #: packed parameters (kd holds Kd + 1/(2 gamma^2))
_S_LAM, _S_KD, _S_G, _S_NET = (LAYOUT.slot(n) for n in LAYOUT.names)


@check_keywords
@dataclass(frozen=True, eq=False)
class PNN(NetworkWeights, Controller):
    """Passivity-based NN controller.

    Args:
        nominal: robot used only to scale the default Kd.
        network: the RBF network (default: the paper's, shared with NNFT).
        kd: damping gain [N m s/rad], diagonal positive definite; default ``5 diag D^(0)``.
        lam: sliding-surface slope Lam [1/s], > 0.
        gamma_h: H-infinity attenuation level gamma [-], > 0; adds ``1/(2 gamma^2)`` to the damping.
        Gamma: gradient update gain per joint column [-], > 0.
    """

    type_name: ClassVar[str] = "pnn"
    derivable: ClassVar[tuple[str, ...]] = ("kd",)  #: left at None: derived from the nominal robot
    label: ClassVar[str] = "PNN"
    needs_base_actuation: ClassVar[bool] = True  #: designed for an actuated base (refuses Actuator(free_base=True))
    nominal: Robot
    network: RBFNetwork
    kd: np.ndarray
    lam: np.ndarray
    gamma_h: float
    Gamma: np.ndarray

    def __init__(self, nominal: Robot, network: RBFNetwork | None = None, kd: Any = None,
                 lam: ArrayLike = gains.PNN_LAMBDA, gamma_h: float = gains.PNN_GAMMA_H,
                 Gamma: ArrayLike = gains.PNN_GAMMA) -> None:
        if not isinstance(nominal, Robot):
            raise ConfigError(f"nominal must be a spacerobot.Robot, got {type(nominal).__name__}")
        network = RBFNetwork() if network is None else network
        if not isinstance(network, RBFNetwork):
            raise ConfigError(f"network must be an RBFNetwork, got {type(network).__name__}")
        object.__setattr__(self, "nominal", nominal)
        object.__setattr__(self, "network", network)
        object.__setattr__(self, "kd", validate_gain("kd", gains.pnn_kd(nominal) if kd is None else kd))
        object.__setattr__(self, "_derived", frozenset({"kd"}) if kd is None else frozenset())
        object.__setattr__(self, "lam", positive("lam", lam))
        gh = positive("gamma_h", gamma_h)
        if gh.shape[0] != 1:
            raise ConfigError(f"gamma_h must be a single number, got {gh.tolist()}")
        object.__setattr__(self, "gamma_h", float(gh[0]))
        object.__setattr__(self, "Gamma", positive("Gamma", Gamma))
        self.check_compatible(nominal.n_dof)

    @classmethod
    def default(cls, nominal: Robot, **changes: Any) -> PNN:
        """Our baseline (control/gains.py): Kd = 5 diag D^(0), gamma = 1, Lam = 5, Gamma = 10, paper's RBF."""
        return cls(nominal, **changes)

    def check_compatible(self, m: int) -> None:
        if self.nominal.n_dof != m:
            raise ConfigError(f"the PNN's nominal robot has {self.nominal.n_dof} coordinates, the plant has {m}")
        for name in ("kd", "lam", "Gamma"):
            per_joint(name, getattr(self, name), m)
        self.network.check_compatible(m)

    def pack(self, m: int) -> np.ndarray:
        self.check_compatible(m)
        kd_eff = per_joint("kd", self.kd, m) + 1.0 / (2.0 * self.gamma_h**2)
        return LAYOUT.pack(lam=per_joint("lam", self.lam, m), kd=kd_eff, Gamma=per_joint("Gamma", self.Gamma, m),
                           network=self.network.pack(m))

    def workspace_size(self, m: int) -> int:
        return self.network.n_inputs(m) + self.network.n_nodes

    def to_dict(self) -> dict[str, Any]:
        return {"type": "pnn", "nominal": self.nominal.to_dict(), "network": self.network.to_dict(),
                "kd": self.kd.tolist(), "lam": self.lam.tolist(), "gamma_h": self.gamma_h,
                "Gamma": float(self.Gamma[0]) if self.Gamma.shape[0] == 1 else self.Gamma.tolist(),
                **self._derived_entry()}


    def internal_signals(self, res: Any) -> dict[str, np.ndarray]:
        """From a SimulationResult: s (K, m), features S (K, N), weights W (K, N, m), output W^T S (K, m)."""
        m = res.q.shape[1]
        lam = per_joint("lam", self.lam, m)
        S = features_along(self.network, res.q, res.dq, res.qd, res.dqd, res.ddqd)
        W = self.weights(res.z, m)
        return {"s": res.de + lam * res.e, "S": S, "W": W, "nn_output": np.einsum("kjm,kj->km", W, S)}


@kernel(refcounts=False)
def pnn_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled PNN law (signature of control/base.py). Scratch: Z then S."""
    m = q.shape[0]
    o_l, o_kd, o_g = int(cp[_S_LAM]), int(cp[_S_KD]), int(cp[_S_G])
    o_n = int(cp[_S_NET])
    N = int(cp[o_n])
    oz = 0
    os_ = int(cp[o_n + 1]) * m
    rbf_features(cp, o_n, q, dq, qd, dqd, ddqd, ws, oz, os_)
    for i in range(m):
        s = (dq[i] - dqd[i]) + cp[o_l + i] * (q[i] - qd[i])
        nn = 0.0
        for j in range(N):
            nn += z[j * m + i] * ws[os_ + j]
        v[i] = nn - cp[o_kd + i] * s
        G = cp[o_g + i]
        for j in range(N):
            dz[j * m + i] = -G * ws[os_ + j] * s
    return 0


PNN.law = staticmethod(pnn_law)
