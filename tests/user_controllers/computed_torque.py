"""A user's controller, defined outside the package: computed torque on the controller's own nominal robot.

    v = D^(q) a + C^(q, dq) dq,   a = ddq_d - Kp e - Kd e_dot,   e = q - q_d

With an exact model (and no dead zone) the closed loop is e_ddot + Kd e_dot + Kp e = 0. This module uses only
the public interface (spacerobot.Controller, spacerobot.Layout, the model kernels); tests/test_user_controllers.py
runs it like any built-in controller, and a scenario names it as ``type = "computed_torque:ComputedTorque"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

import spacerobot as sr
from spacerobot.model.kernels import coriolis_matrix_into, inertial_product, mass_matrix_into

LAYOUT = sr.Layout("kp", "kd", "nominal")
KP, KD, NOMINAL = (LAYOUT.slot(n) for n in LAYOUT.names)


@njit(cache=True)
def computed_torque_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    m = q.shape[0]
    okp, okd, onom = int(cp[KP]), int(cp[KD]), int(cp[NOMINAL])
    for i in range(m):  # ws[0:m] = dq, ws[m:2m] = the commanded acceleration a
        ws[i] = dq[i]
        ws[m + i] = ddqd[i] - cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i])
    inertial_product(cp, onom, q, dq, ws, 0, m, 2 * m, 3 * m)  # ws[2m:3m] = D^ a + C^ dq
    for i in range(m):
        v[i] = ws[2 * m + i]
    return 0


@dataclass(frozen=True, eq=False)
class ComputedTorque(sr.Controller):
    """Computed torque with gains Kp [N m/rad per kg m^2, i.e. 1/s^2] and Kd [1/s] on the acceleration."""

    label: ClassVar[str] = "computed torque"
    law = staticmethod(computed_torque_law)
    nominal: sr.Robot
    kp: np.ndarray
    kd: np.ndarray

    def __init__(self, nominal: sr.Robot, kp: float | list[float] = 25.0, kd: float | list[float] = 10.0) -> None:
        if not isinstance(nominal, sr.Robot):
            raise sr.ConfigError(f"nominal must be a spacerobot.Robot, got {type(nominal).__name__}")
        object.__setattr__(self, "kp", sr.validate_gain("kp", kp))
        object.__setattr__(self, "kd", sr.validate_gain("kd", kd))
        object.__setattr__(self, "nominal", nominal)

    def check_compatible(self, m: int) -> None:
        if self.nominal.n_dof != m:
            raise sr.ConfigError(f"the nominal robot has {self.nominal.n_dof} coordinates, the plant has {m}")
        for name in ("kp", "kd"):
            sr.per_joint(name, getattr(self, name), m)

    def workspace_size(self, m: int) -> int:
        return 8 * m

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=sr.per_joint("kp", self.kp, m), kd=sr.per_joint("kd", self.kd, m),
                           nominal=self.nominal.packed)


def computed_torque_numpy(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    """The same law in plain NumPy (matrices formed explicitly): the prototyping path."""
    m = q.shape[0]
    kp = LAYOUT.section(cp, "kp")
    kd = LAYOUT.section(cp, "kd")
    rp = LAYOUT.section(cp, "nominal")
    D = np.empty((m, m))
    C = np.empty((m, m))
    mass_matrix_into(rp, q, D)
    coriolis_matrix_into(rp, q, dq, C)
    v[:] = D @ (ddqd - kp * (q - qd) - kd * (dq - dqd)) + C @ dq
    return 0


class ComputedTorqueNumPy(ComputedTorque):
    """The NumPy twin: same parameters, plain-Python law."""

    label: ClassVar[str] = "computed torque (NumPy)"
    law = staticmethod(computed_torque_numpy)
