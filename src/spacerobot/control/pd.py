"""Proportional-derivative control ``v = -Kp e1 - Kd e1_dot`` (no dead-zone compensation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, check_keywords
from ..model import Robot
from . import gains
from .base import Controller, Layout, per_joint, validate_gain


@check_keywords
@dataclass(frozen=True, eq=False)
class PD(Controller):
    """PD on the tracking error ``e1 = q - q_d``.

    Args:
        kp: proportional gains [N m/rad], > 0 (scalar or one per coordinate).
        kd: derivative gains [N m s/rad], > 0.
    """

    type_name: ClassVar[str] = "pd"
    label: ClassVar[str] = "PD"
    kp: np.ndarray
    kd: np.ndarray

    def __init__(self, kp: ArrayLike, kd: ArrayLike) -> None:
        object.__setattr__(self, "kp", validate_gain("kp", kp))
        object.__setattr__(self, "kd", validate_gain("kd", kd))

    @classmethod
    @check_call_keywords
    def default(cls, robot: Robot, wn: float = gains.PD_WN, zeta: float = gains.PD_ZETA) -> PD:
        """Gains from the diagonal of D(0) (control/gains.py): ``Kp = wn^2 diag D(0)``, ``Kd = 2 zeta wn diag D(0)``
        with wn [rad/s] (default 5) and zeta [-] (default 1): every coordinate gets the same bandwidth."""
        kp, kd = gains.pd_gains(robot, wn, zeta)
        return cls(kp=kp, kd=kd)

    from_inertia = default  #: the former name of :meth:`default`, kept as an alias

    def check_compatible(self, m: int) -> None:
        per_joint("kp", self.kp, m)
        per_joint("kd", self.kd, m)

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=per_joint("kp", self.kp, m), kd=per_joint("kd", self.kd, m))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "pd", "kp": self.kp.tolist(), "kd": self.kd.tolist()}


LAYOUT = Layout("kp", "kd")  #: packed parameters: Kp (m), Kd (m)
_KP, _KD = LAYOUT.slot("kp"), LAYOUT.slot("kd")


@kernel(refcounts=False)
def pd_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled PD law (signature of control/base.py)."""
    okp = int(cp[_KP])
    okd = int(cp[_KD])
    for i in range(q.shape[0]):
        v[i] = -cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i])
    return 0


PD.law = staticmethod(pd_law)
