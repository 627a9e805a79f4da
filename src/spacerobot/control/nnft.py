"""Neural-network fixed-time funnel control, NNFT (paper section 3.2, eq. 29-30; spec section 6).

::

    v        = -rho eta - e2/2 - K3 u_c(e2) - K4 e2 (e2.e2) + W^T S(Z)                      (29)
    W_i_dot  = -Gamma_i (S(Z) e2_i + (W_i . W_i) W_i + sigma_i W_i)    for each joint column i  (30)

with alpha, eta, rho exactly as in MBFT (the shared pieces of control/funnel_law.py) and the RBF network S(Z) of
control/rbf.py. There is no dead-zone inverse: the network is meant to learn -Delta_u. The weights W (N nodes x
m joints) are controller state integrated by the simulator (``z[j m + i] = W[j, i]``), starting at W(0) = 0.

The cubic leakage caps every column: ``d/dt |W_i|^2/2 = -Gamma_i (W_i.S e2_i + |W_i|^4 + sigma_i |W_i|^2) < 0``
whenever ``|W_i|^3 > |S| |e2_i|``, so on the attracting set ``|W_i| <= (|S||e2_i|)^(1/3)`` whatever Gamma is
and the network output is at most ``|S|^(4/3) |e2_i|^(1/3)`` (a few N m, below the 5 N m dead zone).

Packed parameters: :data:`LAYOUT`, i.e. a header of section offsets, then the funnel-law prefix (funnel (10 m),
K1, K2, K3, K4 (m each), c = [c_eta, c_e2]), Gamma (m), sigma_w (m) and the RBF network (control/rbf.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, check_keywords, positive
from ..errors import ConfigError
from ..model import Robot
from . import gains
from .base import Controller, Layout, NetworkWeights
from .bounds import FixedTimeBound, nnft_bound
from .funnel import Funnel
from .funnel_law import (
    FUNNEL_LAW,
    PROLOGUE_SCRATCH,
    WS_E2,
    WS_ETA,
    WS_RHO,
    FunnelLaw,
    funnel_law_prologue,
    require_plant,
)
from .rbf import RBFNetwork, features_along, rbf_features

#: packed parameters: the funnel-law prefix, then Gamma (m), sigma_w (m) and the RBF network (control/rbf.py)
LAYOUT = Layout(*FUNNEL_LAW.names, "gamma", "sigma_w", "network")
_S_GAMMA, _S_SIGMA, _S_NET = LAYOUT.slot("gamma"), LAYOUT.slot("sigma_w"), LAYOUT.slot("network")


def nnft_workspace(m: int, net: RBFNetwork) -> int:
    """float64 scratch used by :func:`nnft_law`: the prologue's, then Z (n_inputs) and S (N)."""
    return PROLOGUE_SCRATCH * m + net.n_inputs(m) + net.n_nodes


@check_keywords
@dataclass(frozen=True, eq=False)
class NNFT(NetworkWeights, FunnelLaw, Controller):
    """NN-based fixed-time funnel controller (paper eq. 29-30).

    Args:
        funnel: the error funnel (default: the paper's).
        K1, K2: virtual-control gains [rad/s], [1/(rad^2 s)]; K3 [N m], K4 [N m s^3/rad^3]; all diagonal
            positive definite (scalar, per-joint vector or diagonal matrix). The defaults are the paper's, K3
            and K4 with three entries; :meth:`paper` and :meth:`strong` size them to a given robot.
        gamma: update gain Gamma_i per joint column [-], > 0 (the paper's Gamma = diag[1 1 1]).
        sigma_w: sigma-leakage per joint column [-], > 0 (0.5).
        network: the RBF network (default: the paper's, control/rbf.py).
        c_eta, c_e2: regularisation constants of the unit vectors, > 0.
    """

    type_name: ClassVar[str] = "nnft"
    label: ClassVar[str] = "NNFT"
    needs_base_actuation: ClassVar[bool] = True  #: designed for an actuated base (refuses Actuator(free_base=True))
    gamma: np.ndarray
    sigma_w: np.ndarray
    network: RBFNetwork
    gain_names: ClassVar[tuple[str, ...]] = ("K1", "K2", "K3", "K4", "gamma", "sigma_w")
    _sizing_hint: ClassVar[str] = (" (the default gains are the paper's, for 3 coordinates: NNFT.paper(robot) or "
                                   "NNFT.strong(robot) sizes them to a robot)")

    def __init__(self, funnel: Funnel | None = None, K1: Any = gains.PAPER_K1, K2: Any = gains.PAPER_K2,
                 K3: Any = gains.PAPER_K3, K4: Any = gains.PAPER_K4, gamma: ArrayLike = gains.PAPER_GAMMA,
                 sigma_w: ArrayLike = gains.PAPER_SIGMA_W, network: RBFNetwork | None = None,
                 c_eta: float = gains.DEFAULT_C, c_e2: float = gains.DEFAULT_C) -> None:
        self._set_funnel_law(funnel, K1, K2, K3, K4, c_eta, c_e2)
        network = RBFNetwork() if network is None else network
        if not isinstance(network, RBFNetwork):
            raise ConfigError(f"network must be an RBFNetwork, got {type(network).__name__}")
        object.__setattr__(self, "gamma", positive("gamma", gamma))
        object.__setattr__(self, "sigma_w", positive("sigma_w", sigma_w))
        object.__setattr__(self, "network", network)
        sizes = {a.shape[0] for a in (self.K1, self.K2, self.K3, self.K4, self.gamma, self.sigma_w)} - {1}
        sizes |= {self.funnel.size} - {1}
        if len(sizes) > 1:
            raise ConfigError(f"per-joint NNFT parameters disagree in length: {sorted(sizes)}")

    @classmethod
    def _sized(cls, robot: Robot | None, K3: tuple[float, ...], K4: tuple[float, ...], changes: dict[str, Any]) \
            -> NNFT:
        kw: dict[str, Any] = {"K3": K3, "K4": K4}
        if robot is not None:
            if not isinstance(robot, Robot):
                raise ConfigError(f"robot must be a spacerobot.Robot (to size the gains), got {type(robot).__name__}")
            kw = {k: gains.sized_to(v, robot) for k, v in kw.items()}
        kw.update(changes)
        return cls(**kw)

    @classmethod
    def paper(cls, robot: Robot | None = None, **changes: Any) -> NNFT:
        """The paper's printed gains (K1 = 2.5, K2 = 0.1, K3 = (0.5, 1, 0.5), K4 = (6, 2, 2), Gamma = 1,
        sigma = 0.5), funnel and network. Measured: the error rides the funnel boundary (docs/derivation.md 7.1).

        ``robot``: size K3, K4 to it (control/gains.py::sized_to: as printed for 3 coordinates, else transferred
        by diag D(0) by role); None keeps the printed three entries."""
        return cls._sized(robot, gains.PAPER_K3, gains.PAPER_K4, changes)

    @classmethod
    def strong(cls, robot: Robot | None = None, **changes: Any) -> NNFT:
        """The paper's NNFT with K3, K4 scaled by 20: K3 = (10, 20, 10) N m (above the 5 N m dead zone),
        K4 = (120, 40, 40); tracks inside the funnel (tests/test_nnft.py). ``robot`` sizes K3, K4 as in
        :meth:`paper` (for other than 3 coordinates K3 may then fall below the dead zone on light links)."""
        return cls._sized(robot, gains.STRONG_K3, gains.STRONG_K4, changes)

    # -- Controller interface -------------------------------------------------------------------------
    def check_compatible(self, m: int) -> None:
        super().check_compatible(m)
        self.network.check_compatible(m)

    def pack(self, m: int) -> np.ndarray:
        self.check_compatible(m)
        G, sg = self.gains(m)[4:]
        return LAYOUT.pack(**self._funnel_law_parts(m), gamma=G, sigma_w=sg, network=self.network.pack(m))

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


    # -- analysis (virtual_control: control/funnel_law.py) -----------------------------------------------
    @check_call_keywords
    def fixed_time_bound(self, plant: Robot | None = None, **assumptions: float) -> FixedTimeBound:
        """Theorem 2's bound, corrected (control/bounds.py), for the plant ``plant`` (required).

        ``assumptions``: ideal_weight_norm, kappa1, kappa2, eps_bar, omega (see :func:`bounds.nnft_bound`).
        """
        plant = require_plant("NNFT.fixed_time_bound", plant)
        return nnft_bound(*self.gains(plant.n_dof), plant, **assumptions)

    def internal_signals(self, res: Any, plant: Robot | None = None) -> dict[str, np.ndarray]:
        """From a SimulationResult: alpha, alpha_dot, eta, rho, g, xi, e2, V1, V2 (D of ``plant``, the simulated
        Robot, required), the features S (K, N), the weights W (K, N, m) and the network output W^T S (K, m)."""
        sig = super().internal_signals(res, plant)
        m = res.q.shape[1]
        S = features_along(self.network, res.q, res.dq, res.qd, res.dqd, res.ddqd)
        W = self.weights(res.z, m)
        sig["S"] = S
        sig["W"] = W
        sig["nn_output"] = np.einsum("kjm,kj->km", W, S)
        return sig


@kernel(refcounts=False)
def nnft_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled NNFT law (signature of control/base.py); returns 1 if a barrier is outside its set.

    Scratch (``ws``, offsets in units of m): the funnel-law prologue's 0-8 (alpha 0, alpha_dot 1, eta 2, rho 3,
    complex parts 4-7, e2 8; control/funnel_law.py), then Z (n_inputs) and S (N).
    """
    m = q.shape[0]
    status, o_k3, o_k4, s2, inv = funnel_law_prologue(t, q, dq, qd, dqd, ddqd, cp, ws)
    if status != 0:
        return 1
    o_g = int(cp[_S_GAMMA])
    o_sg = int(cp[_S_SIGMA])
    o_n = int(cp[_S_NET])
    oe, orh, oe2 = WS_ETA * m, WS_RHO * m, WS_E2 * m
    N = int(cp[o_n])
    oz = PROLOGUE_SCRATCH * m
    os_ = oz + int(cp[o_n + 1]) * m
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
