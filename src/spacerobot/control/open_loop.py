"""Open-loop torque profiles (a sum of sines per input), for tests of the plant such as power balance."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, check_keywords
from ..reference import SumOfSines, sines_into
from .base import Controller


@check_keywords
@dataclass(frozen=True, eq=False)
class OpenLoop(Controller):
    """``v_i(t) = offset_i + sum_k A_ik sin(w_ik t + p_ik)`` [N m], independent of the state.

    The parameters are those of :class:`~spacerobot.reference.SumOfSines` (amplitude [N m], frequency [rad/s],
    phase [rad], offset [N m]); ``OpenLoop.zero()`` applies no torque at all.
    """

    type_name: ClassVar[str] = "open_loop"
    label: ClassVar[str] = "open loop"
    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    offset: np.ndarray

    def __init__(self, amplitude: ArrayLike = 0.0, frequency: ArrayLike = 0.0, phase: ArrayLike = 0.0,
                 offset: ArrayLike = 0.0) -> None:
        p = SumOfSines(amplitude, frequency, phase, offset)  # validates
        for name in ("amplitude", "frequency", "phase", "offset"):
            object.__setattr__(self, name, getattr(p, name))

    @property
    def profile(self) -> SumOfSines:
        """The torque profile as a sum of sines."""
        return SumOfSines(self.amplitude, self.frequency, self.phase, self.offset)

    @classmethod
    @check_call_keywords
    def zero(cls) -> OpenLoop:
        return cls()

    def workspace_size(self, m: int) -> int:
        return 2 * m

    def pack(self, m: int) -> np.ndarray:
        return self.profile.pack(m)


@kernel(refcounts=False)
def open_loop_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """The compiled open-loop law: v from the packed sum of sines (its rates go to scratch)."""
    m = q.shape[0]
    sines_into(cp, t, v, ws[:m], ws[m : 2 * m])
    return 0


OpenLoop.law = staticmethod(open_loop_law)
