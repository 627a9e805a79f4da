"""Model-based fixed-time funnel control, MBFT (paper section 3.1, eq. 17 and 24, corrected; spec section 5).

::

    e1 = q - q_d,  e2 = dq - alpha,  u_c(x) = x / sqrt(x.x + c)
    alpha = dq_d + rho^-1 (-K1 u_c(eta) - K2 eta (eta.eta) - phi xi_dot + eps Y_u_dot - vs Y_l_dot)
    u     = -rho eta - K3 u_c(e2) - K4 e2 (e2.e2) + C^(q, dq) alpha + D^(q) alpha_dot
    v     = DZinv(u)          (the exact solution of the paper's algebraic loop v = u - Delta_u(v))

``^`` marks the controller's own nominal robot (it may differ from the plant; that is how model uncertainty
enters), and alpha_dot comes from one complex-step evaluation of alpha (control/funnel_law.py, shared with NNFT).
With an exact model and the same dead zone in the plant, ``V2 = eta.eta/2 + e2' D e2/2`` has
``V2_dot = -K1 |eta|^2/|eta|_c - K2 |eta|^4 - K3 |e2|^2/|e2|_c - K4 |e2|^4 <= 0`` (tests/test_mbft.py).

Packed parameters: :data:`LAYOUT`, i.e. a header of section offsets, then the funnel-law prefix (funnel (10 m),
K1, K2, K3, K4 (m each), c = [c_eta, c_e2]), ``has_dz`` (1 or 0), the nominal robot (``Robot.packed``,
1 + m^2 + m numbers) and the inverted dead zone (a packed Actuator).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import check_call_keywords, check_keywords
from ..actuators import Actuator, DeadZone, dead_zone_inverse_scalar
from ..errors import ConfigError
from ..model import Robot
from ..model.kernels import inertial_product
from . import gains
from .base import Controller, Layout
from .bounds import FixedTimeBound, mbft_bound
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

PAPER_DEAD_ZONE = DeadZone.paper()  #: default dead zone the MBFT inverts (immutable, shared)
#: packed parameters: the funnel-law prefix, then has_dz (1 or 0), the nominal robot (its ``packed`` array) and
#: the inverted dead zone (a packed Actuator)
LAYOUT = Layout(*FUNNEL_LAW.names, "has_dz", "nominal", "dead_zone")
_S_HAS_DZ, _S_NOMINAL, _S_DZ = LAYOUT.slot("has_dz"), LAYOUT.slot("nominal"), LAYOUT.slot("dead_zone")


def mbft_workspace(m: int) -> int:
    """float64 scratch used by :func:`mbft_law` for m coordinates: the prologue's, u (m), inertial_product's 5 m."""
    return (PROLOGUE_SCRATCH + 6) * m


@check_keywords
@dataclass(frozen=True, eq=False)
class MBFT(FunnelLaw, Controller):
    """Model-based fixed-time funnel controller (paper eq. 24, corrected).

    Args:
        nominal: the controller's model of the robot (D^, C^).
        funnel: the error funnel (default: the paper's).
        K1: virtual-control gain [rad/s], diagonal positive definite (scalar, vector or diagonal matrix).
        K2: virtual-control cubic gain [1/(rad^2 s)].
        K3: torque gain on u_c(e2) [N m]; default (None): the paper's (0.5, 1, 0.5) sized to the nominal robot
            (control/gains.py::sized_to: as printed for 3 coordinates, else transferred by diag D^(0) by role).
        K4: torque cubic gain [N m s^3/rad^3]; default (None): the paper's (6, 2, 2), sized likewise.
        c_eta, c_e2: regularisation of eta/|eta| and e2/|e2| [rad^2, rad^2/s^2], > 0 (c = 0 diverges).
        dead_zone: the dead zone the controller inverts exactly (``None``: no compensation, v = u).

    K3 and K4 left at None are sized again when ``replace(nominal=...)`` changes the number of coordinates.
    """

    type_name: ClassVar[str] = "mbft"
    derivable: ClassVar[tuple[str, ...]] = ("K3", "K4")  #: left at None: derived from the nominal robot
    label: ClassVar[str] = "MBFT"
    needs_base_actuation: ClassVar[bool] = True  #: designed for an actuated base (refuses Actuator(free_base=True))
    nominal: Robot
    dead_zone: DeadZone | None
    _sizing_hint: ClassVar[str] = " (leave K3, K4 out, as MBFT.paper(nominal=robot) does, to size the paper's to it)"

    def __init__(self, nominal: Robot, funnel: Funnel | None = None, K1: Any = gains.PAPER_K1,
                 K2: Any = gains.PAPER_K2, K3: Any = None, K4: Any = None, c_eta: float = gains.DEFAULT_C,
                 c_e2: float = gains.DEFAULT_C, dead_zone: DeadZone | None = PAPER_DEAD_ZONE) -> None:
        if not isinstance(nominal, Robot):
            raise ConfigError(f"nominal must be a spacerobot.Robot, got {type(nominal).__name__}")
        if dead_zone is not None and not isinstance(dead_zone, DeadZone):
            raise ConfigError(f"dead_zone must be a DeadZone or None, got {type(dead_zone).__name__}")
        m = nominal.n_dof
        self._set_funnel_law(funnel, K1, K2, gains.sized_to(gains.PAPER_K3, nominal) if K3 is None else K3,
                             gains.sized_to(gains.PAPER_K4, nominal) if K4 is None else K4, c_eta, c_e2)
        object.__setattr__(self, "nominal", nominal)
        object.__setattr__(self, "dead_zone", dead_zone)
        object.__setattr__(self, "_derived", frozenset(n for n, v in (("K3", K3), ("K4", K4)) if v is None))
        self.check_compatible(m)

    @classmethod
    def paper(cls, nominal: Robot | None = None, **changes: Any) -> MBFT:
        """The paper's gains (K1 = 2.5, K2 = 0.1, K3 = (0.5, 1, 0.5), K4 = (6, 2, 2); for a nominal robot with
        other than 3 coordinates K3, K4 are transferred by inertia, control/gains.py::sized_to) and funnel,
        c = 1e-4, the paper's dead zone inverted; nominal = Robot.paper() unless given."""
        return cls(Robot.paper() if nominal is None else nominal, **changes)

    # -- Controller interface -------------------------------------------------------------------------
    def check_compatible(self, m: int) -> None:
        if self.nominal.n_dof != m:
            raise ConfigError(f"the MBFT's nominal robot has {self.nominal.n_dof} coordinates, the plant has {m}")
        super().check_compatible(m)
        if self.dead_zone is not None:
            self.dead_zone._per_joint(m)

    def discontinuity(self, actuator: Actuator) -> str | None:
        """The dead-zone inverse puts out b_right (u -> 0+) or b_left (u -> 0-): the applied torque jumps from
        DZ(b_left) to DZ(b_right) when u changes sign unless the plant's dead zone DZ maps both to the same torque
        (the same dead zone, or an inverted one inside the plant's dead band: an under-compensation)."""
        if self.dead_zone is None:
            return None
        m = self.nominal.n_dof
        plant = actuator.dead_zone if actuator.dead_zone is not None else DeadZone.none()
        b_right, b_left, _, _ = self.dead_zone._per_joint(m)
        jump = np.abs(plant(b_right) - plant(b_left))
        if not jump.max() > 0.0:
            return None
        return (f"the dead zone MBFT inverts is not the plant's: the applied torque jumps by up to {jump.max():g} "
                "N m whenever u changes sign")

    def pack(self, m: int) -> np.ndarray:
        self.check_compatible(m)
        dz = self.dead_zone if self.dead_zone is not None else DeadZone.none()
        ap = Actuator(dead_zone=dz).pack(m)
        return LAYOUT.pack(**self._funnel_law_parts(m), has_dz=0.0 if self.dead_zone is None else 1.0,
                           nominal=self.nominal.packed, dead_zone=ap)

    def workspace_size(self, m: int) -> int:
        return mbft_workspace(m)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "mbft", "nominal": self.nominal.to_dict(), "funnel": self.funnel.to_dict(),
            "K1": self.K1.tolist(), "K2": self.K2.tolist(), "K3": self.K3.tolist(), "K4": self.K4.tolist(),
            "c_eta": self.c_eta, "c_e2": self.c_e2,
            "dead_zone": None if self.dead_zone is None else self.dead_zone.to_dict(), **self._derived_entry(),
        }


    # -- analysis (virtual_control and internal_signals: control/funnel_law.py) --------------------------
    @check_call_keywords
    def fixed_time_bound(self, plant: Robot | None = None) -> FixedTimeBound:
        """Theorem 1's settling-time bound, corrected (control/bounds.py), for the plant ``plant`` (required: the
        theorem assumes an exact model, so pass ``self.nominal`` for that case)."""
        plant = require_plant("MBFT.fixed_time_bound", plant, self.nominal.n_dof)
        return mbft_bound(*self.gains(self.nominal.n_dof), plant)


@kernel(refcounts=False)
def mbft_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled MBFT law (signature of control/base.py); returns 1 if a barrier is outside its set.

    Scratch (``ws``, offsets in units of m): the funnel-law prologue's 0-8 (alpha 0, alpha_dot 1, eta 2, rho 3,
    complex parts 4-7, e2 8; control/funnel_law.py), then u 9 and inertial-product scratch 10-14.
    """
    m = q.shape[0]
    status, o_k3, o_k4, s2, inv = funnel_law_prologue(t, q, dq, qd, dqd, ddqd, cp, ws)
    if status != 0:
        return 1
    has_dz = cp[int(cp[_S_HAS_DZ])] > 0.5
    o_rp = int(cp[_S_NOMINAL])
    o_ap = int(cp[_S_DZ])
    oe, orh, oe2, ou = WS_ETA * m, WS_RHO * m, WS_E2 * m, PROLOGUE_SCRATCH * m
    inertial_product(cp, o_rp, q, dq, ws, 0, m, ou, ou + m)  # D^ alpha_dot + C^ alpha
    for i in range(m):
        x = ws[oe2 + i]
        u = ws[ou + i] - ws[orh + i] * ws[oe + i] - cp[o_k3 + i] * x * inv - cp[o_k4 + i] * x * s2
        v[i] = dead_zone_inverse_scalar(cp, o_ap, i, u) if has_dz else u
    return 0


MBFT.law = staticmethod(mbft_law)
