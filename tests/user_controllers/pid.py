"""A user's controller with internal state, defined outside the package: PID, whose state is the error integral.

    v = -Kp e - Kd e_dot - Ki z,   dz/dt = e,   e = q - q_d,   z(0) = z0

The simulator integrates z with the plant (the law only writes dz); tests/test_user_controllers.py checks the
recorded z against an independent quadrature of the recorded e. Public interface only (spacerobot.Controller,
spacerobot.Layout).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

import spacerobot as sr

LAYOUT = sr.Layout("kp", "kd", "ki")
KP, KD, KI = (LAYOUT.slot(n) for n in LAYOUT.names)


@njit(cache=True)
def pid_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd, oki = int(cp[KP]), int(cp[KD]), int(cp[KI])
    for i in range(q.shape[0]):
        e = q[i] - qd[i]
        v[i] = -cp[okp + i] * e - cp[okd + i] * (dq[i] - dqd[i]) - cp[oki + i] * z[i]
        dz[i] = e
    return 0


@dataclass(frozen=True, eq=False)
class PID(sr.Controller):
    """PID on every coordinate: Kp [N m/rad], Kd [N m s/rad], Ki [N m/(rad s)]; z0 [rad s], the initial integral."""

    label: ClassVar[str] = "PID"
    law = staticmethod(pid_law)
    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    z0: np.ndarray

    def __init__(self, kp: float | list[float] = 400.0, kd: float | list[float] = 200.0,
                 ki: float | list[float] = 50.0, z0: float | list[float] = 0.0) -> None:
        for name, val in (("kp", kp), ("kd", kd), ("ki", ki)):
            object.__setattr__(self, name, sr.validate_gain(name, val, allow_zero=True))
        object.__setattr__(self, "z0", np.atleast_1d(np.asarray(z0, dtype=np.float64)))

    def check_compatible(self, m: int) -> None:
        for name in ("kp", "kd", "ki", "z0"):
            sr.per_joint(name, getattr(self, name), m)

    def state_size(self, m: int) -> int:
        return m

    def initial_state(self, m: int) -> np.ndarray:
        return sr.per_joint("z0", self.z0, m)

    def state_labels(self, m: int) -> list[str]:
        return [f"integral_e{i}" for i in range(m)]

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=sr.per_joint("kp", self.kp, m), kd=sr.per_joint("kd", self.kd, m),
                           ki=sr.per_joint("ki", self.ki, m))


def pid_numpy(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    """The same law in plain NumPy: the prototyping path."""
    e = q - qd
    v[:] = -LAYOUT.section(cp, "kp") * e - LAYOUT.section(cp, "kd") * (dq - dqd) - LAYOUT.section(cp, "ki") * z
    dz[:] = e
    return 0


class PIDNumPy(PID):
    """The NumPy twin: same parameters, plain-Python law."""

    label: ClassVar[str] = "PID (NumPy)"
    law = staticmethod(pid_numpy)
