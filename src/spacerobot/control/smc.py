"""Sliding-mode control (a baseline; the paper gives no design, spec section 7, control/gains.py).

::

    s       = e1_dot + Lam e1,   qr_dot = dq_d - Lam e1,   qr_ddot = ddq_d - Lam e1_dot
    v       = D^(q) qr_ddot + C^(q, dq) qr_dot - Ks s - k_sw sw(s)

with the controller's nominal robot (D^, C^) and the switching function ``sw`` chosen as

* ``"sign"``: sgn(s) (discontinuous; use fixed-step integration only),
* ``"saturation"``: clip(s/phi, -1, 1) (boundary layer of width phi = ``boundary``),
* ``"tanh"``: tanh(s/phi).

No dead-zone compensation: ``k_sw = 10 N m`` exceeds the dead zone's |Delta_u| <= 5 N m.

Packed layout: :data:`LAYOUT` (Lam, Ks, k_sw (m each), the switching mode, boundary (m), the nominal robot).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_keywords, positive
from ..actuators import Actuator
from ..errors import ConfigError
from ..model import Robot
from ..model.kernels import inertial_product
from . import gains
from .base import Controller, Layout, per_joint, validate_gain

SWITCHING = {"sign": 0, "saturation": 1, "tanh": 2}
LAYOUT = Layout("lam", "ks", "k_sw", "mode", "boundary", "nominal")  #: packed parameters
_S_LAM, _S_KS, _S_KSW, _S_MODE, _S_B, _S_NOM = (LAYOUT.slot(n) for n in LAYOUT.names)


@check_keywords
@dataclass(frozen=True, eq=False)
class SMC(Controller):
    """Sliding-mode controller with a computed-torque nominal part.

    Args:
        nominal: the controller's model of the robot (D^, C^).
        lam: sliding-surface slope Lam [1/s], > 0.
        ks: linear gain on s [N m s/rad], > 0; default ``Lam diag D^(0)`` (control/gains.py).
        k_sw: switching gain [N m], > 0 (default 10 = 2x the dead-zone breakpoint).
        switching: "sign", "saturation" or "tanh".
        boundary: boundary-layer width phi [rad/s], > 0 (used by "saturation" and "tanh").
    """

    type_name: ClassVar[str] = "smc"
    derivable: ClassVar[tuple[str, ...]] = ("ks",)  #: left at None: derived from the nominal robot
    label: ClassVar[str] = "SMC"
    needs_base_actuation: ClassVar[bool] = True  #: designed for an actuated base (refuses Actuator(free_base=True))
    nominal: Robot
    lam: np.ndarray
    ks: np.ndarray
    k_sw: np.ndarray
    switching: str
    boundary: np.ndarray

    def __init__(self, nominal: Robot, lam: ArrayLike = gains.SMC_LAMBDA, ks: Any = None,
                 k_sw: ArrayLike = gains.SMC_K_SWITCH, switching: str = "sign",
                 boundary: ArrayLike = gains.SMC_BOUNDARY) -> None:
        if not isinstance(nominal, Robot):
            raise ConfigError(f"nominal must be a spacerobot.Robot, got {type(nominal).__name__}")
        if switching not in SWITCHING:
            raise ConfigError(f"switching must be one of {list(SWITCHING)}, got {switching!r}")
        lam_a = positive("lam", lam)
        object.__setattr__(self, "nominal", nominal)
        object.__setattr__(self, "lam", lam_a)
        ks_v = gains.smc_ks(nominal, per_joint("lam", lam_a, nominal.n_dof)) if ks is None else ks
        object.__setattr__(self, "ks", validate_gain("ks", ks_v))
        object.__setattr__(self, "_derived", frozenset({"ks"}) if ks is None else frozenset())
        object.__setattr__(self, "k_sw", positive("k_sw", k_sw))
        object.__setattr__(self, "switching", switching)
        object.__setattr__(self, "boundary", positive("boundary", boundary))
        self.check_compatible(nominal.n_dof)

    @classmethod
    def default(cls, nominal: Robot, **changes: Any) -> SMC:
        """Our baseline (control/gains.py): Lam = 5, Ks = Lam diag D^(0), k_sw = 10, sign switching."""
        return cls(nominal, **changes)

    def check_compatible(self, m: int) -> None:
        if self.nominal.n_dof != m:
            raise ConfigError(f"the SMC's nominal robot has {self.nominal.n_dof} coordinates, the plant has {m}")
        for name in ("lam", "ks", "k_sw", "boundary"):
            per_joint(name, getattr(self, name), m)

    def discontinuity(self, actuator: Actuator) -> str | None:
        """The sign switching jumps (by 2 k_sw when s changes sign); saturation and tanh are continuous."""
        if self.switching != "sign":
            return None
        return "SMC's switching = 'sign' (v jumps by 2 k_sw whenever s changes sign)"

    def pack(self, m: int) -> np.ndarray:
        self.check_compatible(m)
        lam, ks, k_sw = (per_joint(n, getattr(self, n), m) for n in ("lam", "ks", "k_sw"))
        return LAYOUT.pack(lam=lam, ks=ks, k_sw=k_sw, mode=SWITCHING[self.switching],
                           boundary=per_joint("boundary", self.boundary, m), nominal=self.nominal.packed)

    def workspace_size(self, m: int) -> int:
        return 8 * m

    def to_dict(self) -> dict[str, Any]:
        return {"type": "smc", "nominal": self.nominal.to_dict(), "lam": self.lam.tolist(),
                "ks": self.ks.tolist(), "k_sw": self.k_sw.tolist(), "switching": self.switching,
                "boundary": float(self.boundary[0]) if self.boundary.shape[0] == 1 else self.boundary.tolist(),
                **self._derived_entry()}


@kernel(refcounts=False)
def smc_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled SMC law (signature of control/base.py). Scratch: qr_dot 0, qr_ddot m, out 2m, tmp 3m-8m."""
    m = q.shape[0]
    o_l, o_ks, o_sw = int(cp[_S_LAM]), int(cp[_S_KS]), int(cp[_S_KSW])
    mode = int(cp[int(cp[_S_MODE])])
    o_b = int(cp[_S_B])
    o_rp = int(cp[_S_NOM])
    for i in range(m):
        lam = cp[o_l + i]
        ws[i] = dqd[i] - lam * (q[i] - qd[i])
        ws[m + i] = ddqd[i] - lam * (dq[i] - dqd[i])
    inertial_product(cp, o_rp, q, dq, ws, 0, m, 2 * m, 3 * m)  # D^ qr_ddot + C^ qr_dot
    for i in range(m):
        s = (dq[i] - dqd[i]) + cp[o_l + i] * (q[i] - qd[i])
        if mode == 0:
            sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        elif mode == 1:
            x = s / cp[o_b + i]
            sw = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
        else:
            sw = np.tanh(s / cp[o_b + i])
        v[i] = ws[2 * m + i] - cp[o_ks + i] * s - cp[o_sw + i] * sw
    return 0


SMC.law = staticmethod(smc_law)
