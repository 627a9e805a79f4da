"""Open-loop torque profiles (a sum of sines per input), for tests of the plant such as power balance."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike
from ..reference import SumOfSines, reference_into
from . import kinds
from .base import Controller


@dataclass(frozen=True, eq=False)
class OpenLoop(Controller):
    """``v_i(t) = offset_i + sum_k A_ik sin(w_ik t + p_ik)`` [N m], independent of the state.

    ``OpenLoop.zero()`` applies no torque at all.
    """

    kind: ClassVar[int] = kinds.OPEN_LOOP
    label: ClassVar[str] = "open loop"
    profile: SumOfSines

    def __init__(self, amplitude: ArrayLike = 0.0, frequency: ArrayLike = 0.0, phase: ArrayLike = 0.0,
                 offset: ArrayLike = 0.0) -> None:
        object.__setattr__(self, "profile", SumOfSines(amplitude, frequency, phase, offset))

    @classmethod
    def zero(cls) -> OpenLoop:
        return cls()

    def pack(self, m: int) -> np.ndarray:
        return self.profile.pack(m)

    def to_dict(self) -> dict[str, Any]:
        d = self.profile.to_dict()
        d["type"] = "open_loop"
        return d


@kernel
def open_loop_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    m = q.shape[0]
    reference_into(cp, t, v, ws[:m], ws[m : 2 * m])
    return 0
