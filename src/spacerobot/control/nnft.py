"""Neural-network fixed-time funnel control, NNFT (paper section 3.2, eq. 29-30; spec section 6).

::

    v        = -rho eta - e2/2 - K3 u_c(e2) - K4 e2 (e2.e2) + W^T S(Z)                      (29)
    W_i_dot  = -Gamma_i (S(Z) e2_i + (W_i . W_i) W_i + sigma_i W_i)    for each joint column i  (30)

with alpha, eta, rho exactly as in MBFT (control/funnel.py) and the RBF network S(Z) of control/rbf.py. There
is no dead-zone inverse: the network is meant to learn -Delta_u. The weights W (N nodes x m joints) are
controller state integrated by the simulator (``z[j m + i] = W[j, i]``), starting at W(0) = 0.

The cubic leakage caps every column: ``d/dt |W_i|^2/2 = -Gamma_i (W_i.S e2_i + |W_i|^4 + sigma_i |W_i|^2) < 0``
whenever ``|W_i|^3 > |S| |e2_i|``, so on the attracting set ``|W_i| <= (|S||e2_i|)^(1/3)`` whatever Gamma is
and the network output is at most ``|S|^(4/3) |e2_i|^(1/3)`` (a few N m, below the 5 N m dead zone).

Packed layout::

    cp = [m, funnel (10 m), K1, K2, K3, K4 (m each), c_eta, c_e2, Gamma (m), sigma_w (m), network]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, positive
from ..errors import ConfigError
from ..model import Robot
from . import gains
from .base import Controller, Layout, NetworkWeights, per_joint
from .bounds import FixedTimeBound, nnft_bound
from .funnel import (
    FUNNEL_LAW,
    Funnel,
    funnel_law_offsets,
    funnel_law_parts,
    funnel_signals,
    validate_gain,
    validate_regularisation,
    virtual_control,
)
from .mbft import _with_lyapunov
from .rbf import RBFNetwork, features_along, rbf_features

#: packed parameters: the funnel-law prefix, then Gamma (m), sigma_w (m) and the RBF network (control/rbf.py)
LAYOUT = Layout(*FUNNEL_LAW.names, "gamma", "sigma_w", "network")
_S_GAMMA, _S_SIGMA, _S_NET = LAYOUT.slot("gamma"), LAYOUT.slot("sigma_w"), LAYOUT.slot("network")


def nnft_workspace(m: int, net: RBFNetwork) -> int:
    """float64 scratch used by :func:`nnft_law`."""
    return 9 * m + net.n_inputs(m) + net.n_nodes


@dataclass(frozen=True, eq=False)
class NNFT(NetworkWeights, Controller):
    """NN-based fixed-time funnel controller (paper eq. 29-30).

    Args:
        funnel: the error funnel (default: the paper's).
        K1, K2: virtual-control gains [rad/s], [1/(rad^2 s)]; K3 [N m], K4 [N m s^3/rad^3]; all diagonal
            positive definite (scalar, per-joint vector or diagonal matrix).
        gamma: update gain Gamma_i per joint column [-], > 0 (the paper's Gamma = diag[1 1 1]).
        sigma_w: sigma-leakage per joint column [-], > 0 (0.5).
        network: the RBF network (default: the paper's, control/rbf.py).
        c_eta, c_e2: regularisation constants of the unit vectors, > 0.
    """

    type_name: ClassVar[str] = "nnft"
    label: ClassVar[str] = "NNFT"
    needs_base_actuation: ClassVar[bool] = True  #: designed for an actuated base (refuses Actuator(free_base=True))
    funnel: Funnel
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    gamma: np.ndarray
    sigma_w: np.ndarray
    network: RBFNetwork
    c_eta: float
    c_e2: float

    def __init__(self, funnel: Funnel | None = None, K1: Any = gains.PAPER_K1, K2: Any = gains.PAPER_K2,
                 K3: Any = gains.PAPER_K3, K4: Any = gains.PAPER_K4, gamma: ArrayLike = gains.PAPER_GAMMA,
                 sigma_w: ArrayLike = gains.PAPER_SIGMA_W, network: RBFNetwork | None = None,
                 c_eta: float = gains.DEFAULT_C, c_e2: float = gains.DEFAULT_C) -> None:
        funnel = Funnel.paper() if funnel is None else funnel
        if not isinstance(funnel, Funnel):
            raise ConfigError(f"funnel must be a Funnel, got {type(funnel).__name__}")
        network = RBFNetwork() if network is None else network
        if not isinstance(network, RBFNetwork):
            raise ConfigError(f"network must be an RBFNetwork, got {type(network).__name__}")
        object.__setattr__(self, "funnel", funnel)
        for name, val in (("K1", K1), ("K2", K2), ("K3", K3), ("K4", K4)):
            object.__setattr__(self, name, validate_gain(name, val))
        object.__setattr__(self, "gamma", positive("gamma", gamma))
        object.__setattr__(self, "sigma_w", positive("sigma_w", sigma_w))
        object.__setattr__(self, "network", network)
        object.__setattr__(self, "c_eta", validate_regularisation("c_eta", c_eta))
        object.__setattr__(self, "c_e2", validate_regularisation("c_e2", c_e2))
        sizes = {a.shape[0] for a in (self.K1, self.K2, self.K3, self.K4, self.gamma, self.sigma_w)} - {1}
        sizes |= {funnel.size} - {1}
        if len(sizes) > 1:
            raise ConfigError(f"per-joint NNFT parameters disagree in length: {sorted(sizes)}")

    @classmethod
    def paper(cls, **changes: Any) -> NNFT:
        """The paper's printed gains (K1 = 2.5, K2 = 0.1, K3 = (0.5, 1, 0.5), K4 = (6, 2, 2), Gamma = 1,
        sigma = 0.5), funnel and network. Measured: the error rides the funnel boundary (docs/derivation.md 6)."""
        return cls(**changes)

    @classmethod
    def strong(cls, **changes: Any) -> NNFT:
        """The paper's NNFT with K3, K4 scaled by 20: K3 = (10, 20, 10) N m (above the 5 N m dead zone),
        K4 = (120, 40, 40); tracks inside the funnel (tests/test_nnft.py)."""
        kw: dict[str, Any] = {"K3": gains.STRONG_K3, "K4": gains.STRONG_K4}
        kw.update(changes)
        return cls(**kw)

    # -- Controller interface -------------------------------------------------------------------------
    def check_compatible(self, m: int) -> None:
        self.funnel.check_compatible(m)
        for name in ("K1", "K2", "K3", "K4", "gamma", "sigma_w"):
            per_joint(name, getattr(self, name), m)
        self.network.check_compatible(m)

    def gains(self, m: int) -> tuple[np.ndarray, ...]:
        """(K1, K2, K3, K4, gamma, sigma_w) as per-joint vectors of length m."""
        return tuple(per_joint(n, getattr(self, n), m) for n in ("K1", "K2", "K3", "K4", "gamma", "sigma_w"))

    def pack(self, m: int) -> np.ndarray:
        self.check_compatible(m)
        K1, K2, K3, K4, G, sg = self.gains(m)
        return LAYOUT.pack(**funnel_law_parts(m, self.funnel, K1, K2, K3, K4, self.c_eta, self.c_e2), gamma=G,
                           sigma_w=sg, network=self.network.pack(m))

    def workspace_size(self, m: int) -> int:
        return nnft_workspace(m, self.network)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "nnft", "funnel": self.funnel.to_dict(), "K1": self.K1.tolist(), "K2": self.K2.tolist(),
            "K3": self.K3.tolist(), "K4": self.K4.tolist(), "gamma": self.gamma.tolist(),
            "sigma_w": float(self.sigma_w[0]) if self.sigma_w.shape[0] == 1 else self.sigma_w.tolist(),
            "network": self.network.to_dict(), "c_eta": self.c_eta,
            "c_e2": self.c_e2,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NNFT:
        if d.get("type", "nnft") != "nnft":
            raise ConfigError(f"not an NNFT description: type = {d.get('type')!r}")
        kw = {k: v for k, v in d.items() if k != "type"}
        if "funnel" in kw:
            kw["funnel"] = Funnel.from_dict(kw["funnel"])
        if "network" in kw:
            kw["network"] = RBFNetwork.from_dict(kw["network"])
        return cls(**kw)

    # -- analysis -------------------------------------------------------------------------------------
    def fixed_time_bound(self, robot: Robot | None = None, **assumptions: float) -> FixedTimeBound:
        """Theorem 2's bound, corrected (control/bounds.py) for plant ``robot`` (default Robot.paper()).

        ``assumptions``: ideal_weight_norm, kappa1, kappa2, eps_bar, omega (see :func:`bounds.nnft_bound`).
        """
        robot = Robot.paper() if robot is None else robot
        K1, K2, K3, K4, G, sg = self.gains(robot.n_dof)
        return nnft_bound(K1, K2, K3, K4, G, sg, robot, **assumptions)

    def virtual_control(self, t: Any, e1: Any, de1: Any, dqd: Any, ddqd: Any) -> dict[str, np.ndarray]:
        """alpha, alpha_dot, eta, rho, g, xi at samples (t (K,), others (K, m)), as the compiled law sees them."""
        e1a = np.atleast_2d(np.asarray(e1, dtype=np.float64))
        m = e1a.shape[1]
        K1, K2 = self.gains(m)[:2]
        dqda = np.atleast_2d(np.asarray(dqd, dtype=np.float64))
        return funnel_signals(self.funnel, K1, K2, self.c_eta, t, e1a, np.asarray(de1) + dqda,
                              np.zeros_like(e1a), dqda, ddqd)

    def internal_signals(self, res: Any, robot: Robot | None = None) -> dict[str, np.ndarray]:
        """From a SimulationResult: alpha, alpha_dot, eta, rho, g, xi, e2, V1, V2 (D of ``robot``, default
        Robot.paper()), the features S (K, N), the weights W (K, N, m) and the network output W^T S (K, m)."""
        sig = self.virtual_control(res.t, res.e, res.de, res.dqd, res.ddqd)
        sig = _with_lyapunov(sig, res, Robot.paper() if robot is None else robot)
        m = res.q.shape[1]
        S = features_along(self.network, res.q, res.dq, res.qd, res.dqd, res.ddqd)
        W = self.weights(res.z, m)
        sig["S"] = S
        sig["W"] = W
        sig["nn_output"] = np.einsum("kjm,kj->km", W, S)
        return sig


@kernel
def nnft_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled NNFT law (signature of control/base.py); returns 1 if a barrier is outside its set.

    Scratch (``ws``, offsets in units of m): alpha 0, alpha_dot 1, eta 2, rho 3, complex parts 4-7, e2 8,
    then Z (n_inputs) and S (N).
    """
    m = q.shape[0]
    o_f, o_k1, o_k2, o_k3, o_k4, o_c = funnel_law_offsets(cp)
    c_eta = cp[o_c]
    c_e2 = cp[o_c + 1]
    o_g = int(cp[_S_GAMMA])
    o_sg = int(cp[_S_SIGMA])
    o_n = int(cp[_S_NET])
    if virtual_control(cp, o_f, o_k1, o_k2, c_eta, t, q, dq, qd, dqd, ddqd, ws, 0) != 0:
        return 1
    oa, oe, orh, oe2 = 0, 2 * m, 3 * m, 8 * m
    N = int(cp[o_n])
    oz = 9 * m
    os_ = oz + int(cp[o_n + 1]) * m
    s2 = 0.0
    for i in range(m):
        x = dq[i] - ws[oa + i]
        ws[oe2 + i] = x
        s2 += x * x
    inv = 1.0 / np.sqrt(s2 + c_e2)
    rbf_features(cp, o_n, q, dq, qd, dqd, ddqd, ws, oz, os_)
    for i in range(m):
        x = ws[oe2 + i]
        nn = 0.0
        ww = 0.0
        for j in range(N):
            w = z[j * m + i]
            nn += w * ws[os_ + j]
            ww += w * w
        v[i] = -ws[orh + i] * ws[oe + i] - 0.5 * x - cp[o_k3 + i] * x * inv - cp[o_k4 + i] * x * s2 + nn
        G = cp[o_g + i]
        sg = cp[o_sg + i]
        for j in range(N):
            w = z[j * m + i]
            dz[j * m + i] = -G * (ws[os_ + j] * x + ww * w + sg * w)
    return 0


NNFT.law = staticmethod(nnft_law)
