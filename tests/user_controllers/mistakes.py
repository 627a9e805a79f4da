"""Controllers with the mistakes a user plausibly makes, for tests/test_controller_contract.py.

Each class is the same joint PD (v = -kp e - kd e_dot) with one thing wrong; :class:`RightPD` is the correct one
(the negative control: the checks accept it). Public interface only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

import spacerobot as sr

LAYOUT = sr.Layout("kp", "kd")
KP, KD = LAYOUT.slot("kp"), LAYOUT.slot("kd")


@njit(cache=True)
def pd_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd = int(cp[KP]), int(cp[KD])
    for i in range(q.shape[0]):
        v[i] = -cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i])
    return 0


@njit(cache=True)
def pd_law_with_state(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd = int(cp[KP]), int(cp[KD])
    for i in range(q.shape[0]):
        v[i] = -cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i]) - z[i]
        dz[i] = q[i] - qd[i]
    return 0


@njit(cache=True)
def pd_law_with_a_forgotten_state(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    """pd_law_with_state that writes the derivative of every state entry but the last."""
    okp, okd = int(cp[KP]), int(cp[KD])
    for i in range(q.shape[0]):
        v[i] = -cp[okp + i] * (q[i] - qd[i]) - cp[okd + i] * (dq[i] - dqd[i]) - z[i]
        if i < q.shape[0] - 1:
            dz[i] = q[i] - qd[i]
    return 0


@njit(cache=True)
def pd_law_with_scratch(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd = int(cp[KP]), int(cp[KD])
    m = q.shape[0]
    for i in range(m):
        ws[i] = q[i] - qd[i]
    for i in range(m):
        v[i] = -cp[okp + i] * ws[i] - cp[okd + i] * (dq[i] - dqd[i])
    return 0


def pd_numpy(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    v[:] = -LAYOUT.section(cp, "kp") * (q - qd) - LAYOUT.section(cp, "kd") * (dq - dqd)
    return 0


def pd_numpy_rebinds_v(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    v = -LAYOUT.section(cp, "kp") * (q - qd) - LAYOUT.section(cp, "kd") * (dq - dqd)  # noqa: F841 - the mistake
    return 0


def pd_numpy_no_return(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    v[:] = -LAYOUT.section(cp, "kp") * (q - qd)


def pd_numpy_six_arguments(t, q, dq, qd, dqd, v):
    v[:] = -(q - qd)
    return 0


def pd_numpy_raises(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    raise ValueError("boom in my law")


@njit(cache=True)
def pd_law_writing_q(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd = int(cp[KP]), int(cp[KD])
    for i in range(q.shape[0]):
        q[i] -= qd[i]  # the mistake: q is the simulator's state
        v[i] = -cp[okp + i] * q[i] - cp[okd + i] * (dq[i] - dqd[i])
    return 0


@njit(cache=True)
def pd_law_writing_qd(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    okp, okd = int(cp[KP]), int(cp[KD])
    for i in range(q.shape[0]):
        qd[i] = q[i] - qd[i]  # the mistake: qd is the recorded reference
        v[i] = -cp[okp + i] * qd[i] - cp[okd + i] * (dq[i] - dqd[i])
    return 0


@njit(cache=True)
def terms_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    n = int(cp[0])  # the number of scratch terms comes from the parameters
    for j in range(n):
        ws[j] = 0.0
    for i in range(q.shape[0]):
        v[i] = -(q[i] - qd[i])
    return 0


@njit(cache=True)
def law_with_a_typo(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):
        v[i] = -(q[i] - qdd[i])  # noqa: F821 - the mistake: qdd is not defined
    return 0


@njit(cache=True)
def law_without_return(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):
        v[i] = -(q[i] - qd[i])


@njit("int32(float64, float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
      "float64[::1], float64[::1], float64[::1], float64[::1])", cache=True)
def law_returning_int32(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):
        v[i] = -(q[i] - qd[i])
    return 0


@njit(cache=True)
def law_returning_a_half(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    for i in range(q.shape[0]):
        v[i] = -(q[i] - qd[i])
    return 0.5


@dataclass(frozen=True, eq=False)
class RightPD(sr.Controller):
    """The correct PD: kp [N m/rad], kd [N m s/rad]."""

    label: ClassVar[str] = "my PD"
    law = staticmethod(pd_law)
    kp: np.ndarray
    kd: np.ndarray

    def __init__(self, kp: float | list[float] = 400.0, kd: float | list[float] = 200.0) -> None:
        object.__setattr__(self, "kp", sr.validate_gain("kp", kp))
        object.__setattr__(self, "kd", sr.validate_gain("kd", kd))

    def check_compatible(self, m: int) -> None:
        for name in ("kp", "kd"):
            sr.per_joint(name, getattr(self, name), m)

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=sr.per_joint("kp", self.kp, m), kd=sr.per_joint("kd", self.kd, m))

    @classmethod
    def default(cls, robot: sr.Robot, wn: float = 2.0) -> RightPD:
        """kp = wn^2 diag D(0), kd = 2 wn diag D(0), critically damped per joint [rad/s]."""
        d = np.diag(robot.mass_matrix(np.zeros(robot.n_dof)))
        return cls(kp=(wn ** 2 * d).tolist(), kd=(2 * wn * d).tolist())


class RightNumPyPD(RightPD):
    law = staticmethod(pd_numpy)


class ShortPack(RightPD):
    """pack() leaves out the broadcast: kp and kd have one entry for m coordinates, the law reads m."""

    def check_compatible(self, m: int) -> None:
        pass

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=self.kp, kd=self.kd)


class UndeclaredState(RightPD):
    """The law uses z and dz, but state_size is left at 0."""

    law = staticmethod(pd_law_with_state)


class DeclaredState(UndeclaredState):
    def state_size(self, m: int) -> int:
        return m


class ForgottenState(DeclaredState):
    """Declares m states and never writes the last one's derivative."""

    law = staticmethod(pd_law_with_a_forgotten_state)


class RepeatedLabels(DeclaredState):
    """Two states share a label (one column of the result table would hold both)."""

    def state_labels(self, m: int) -> tuple[str, ...]:
        return ("x_int",) * m


class LabelsClash(DeclaredState):
    """State labels that are already columns of the result table (t, e_base)."""

    def state_labels(self, m: int) -> tuple[str, ...]:
        return ("t", "e_base", *(f"s{i}" for i in range(2, m)))


class UndeclaredScratch(RightPD):
    """The law uses ws, but workspace_size is left at 0."""

    law = staticmethod(pd_law_with_scratch)


class DeclaredScratch(UndeclaredScratch):
    def workspace_size(self, m: int) -> int:
        return m


class LongInitialState(DeclaredState):
    def initial_state(self, m: int) -> np.ndarray:
        return np.zeros(m + 2)


class PackRaises(RightPD):
    def check_compatible(self, m: int) -> None:
        pass

    def pack(self, m: int) -> np.ndarray:
        return LAYOUT.pack(kp=np.broadcast_to(np.array([1.0, 2.0]), m), kd=self.kd)


class NoPack(sr.Controller):
    law = staticmethod(pd_law)


class RebindsV(RightPD):
    law = staticmethod(pd_numpy_rebinds_v)


class NoReturn(RightPD):
    law = staticmethod(pd_numpy_no_return)


class SixArguments(RightPD):
    law = staticmethod(pd_numpy_six_arguments)


class Raises(RightPD):
    law = staticmethod(pd_numpy_raises)


class Typo(RightPD):
    law = staticmethod(law_with_a_typo)


class NoReturnCompiled(RightPD):
    law = staticmethod(law_without_return)


class ReturnsInt32(RightPD):
    law = staticmethod(law_returning_int32)


class ReturnsAHalf(RightPD):
    law = staticmethod(law_returning_a_half)


class WritesQ(RightPD):
    law = staticmethod(pd_law_writing_q)


class WritesQd(RightPD):
    law = staticmethod(pd_law_writing_qd)


@dataclass(frozen=True, eq=False)
class Terms(sr.Controller):
    """Uses cp[0] scratch entries but declares 4: fine for n <= 4 only."""

    law = staticmethod(terms_law)
    n: int

    def pack(self, m: int) -> np.ndarray:
        return np.array([float(self.n)])

    def workspace_size(self, m: int) -> int:
        return 4


class CheckCompatibleBug(RightPD):
    """check_compatible with a user's bug (calls .shape on a list): an AttributeError, not a ConfigError."""

    def check_compatible(self, m: int) -> None:
        [self.kp.tolist()][0].shape  # noqa: B018 - the bug is the point


class InitBug(RightPD):
    """__init__ with a user's bug: a KeyError."""

    def __init__(self, kp: float | list[float] = 400.0, kd: float | list[float] = 200.0) -> None:
        super().__init__(kp, kd)
        {}["gains"]  # the bug is the point


def _allocating_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws):
    e = np.empty(q.shape[0])  # an allocation: a law compiled with _nrt=False cannot make one
    for i in range(q.shape[0]):
        e[i] = q[i] - qd[i]
        v[i] = -cp[int(cp[KP]) + i] * e[i]
    return 0


class AllocatesWithoutNRT(RightPD):
    """A law compiled with _nrt=False (docs/custom-controllers.md) that allocates an array; built on demand, as
    Numba versions without the option cannot take it."""

    @classmethod
    def make(cls) -> AllocatesWithoutNRT:
        cls.law = staticmethod(njit(_nrt=False)(_allocating_law))
        return cls()
