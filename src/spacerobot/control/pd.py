"""Proportional-derivative control ``v = -Kp e1 - Kd e1_dot`` (no dead-zone compensation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, gain
from ..model import Robot
from . import kinds
from .base import Controller, per_joint


@dataclass(frozen=True, eq=False)
class PD(Controller):
    """PD on the tracking error ``e1 = q - q_d``.

    Args:
        kp: proportional gains [N m/rad], > 0 (scalar or one per coordinate).
        kd: derivative gains [N m s/rad], > 0.
    """

    kind: ClassVar[int] = kinds.PD
    label: ClassVar[str] = "PD"
    kp: np.ndarray
    kd: np.ndarray

    def __init__(self, kp: ArrayLike, kd: ArrayLike) -> None:
        kp_a = np.atleast_1d(np.asarray(kp, dtype=np.float64))
        kd_a = np.atleast_1d(np.asarray(kd, dtype=np.float64))
        object.__setattr__(self, "kp", gain("kp", kp_a, kp_a.shape[0]))
        object.__setattr__(self, "kd", gain("kd", kd_a, kd_a.shape[0]))

    @classmethod
    def from_inertia(cls, robot: Robot, wn: float = 5.0, zeta: float = 1.0) -> PD:
        """Gains from the diagonal of D(0): ``Kp = wn^2 diag D(0)``, ``Kd = 2 zeta wn diag D(0)`` (wn [rad/s])."""
        dd = np.diag(robot.mass_matrix(np.zeros(robot.n_dof)))
        return cls(kp=wn * wn * dd, kd=2.0 * zeta * wn * dd)

    def check_compatible(self, m: int) -> None:
        per_joint("kp", self.kp, m)
        per_joint("kd", self.kd, m)

    def pack(self, m: int) -> np.ndarray:
        return np.concatenate([[float(m)], per_joint("kp", self.kp, m), per_joint("kd", self.kd, m)])

    def to_dict(self) -> dict[str, Any]:
        return {"type": "pd", "kp": self.kp.tolist(), "kd": self.kd.tolist()}


@kernel
def pd_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    m = q.shape[0]
    for i in range(m):
        v[i] = -cp[1 + i] * (q[i] - qd[i]) - cp[1 + m + i] * (dq[i] - dqd[i])
    return 0
