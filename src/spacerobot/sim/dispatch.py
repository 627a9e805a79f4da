"""One compiled entry point for every controller law: the driver calls :func:`controller_law`.

Adding a controller means: a kind code in ``control/kinds.py``, a law with the signature documented in
``control/base.py``, and one branch here. There is one driver for all controllers (no per-controller copy).
"""

from __future__ import annotations

from .._jit import kernel
from ..control import kinds
from ..control.mbft import mbft_law
from ..control.nnft import nnft_law
from ..control.open_loop import open_loop_law
from ..control.pd import pd_law
from ..control.pnn import pnn_law
from ..control.smc import smc_law

WORKSPACE_SIZE = 1024  #: float64 scratch handed to every law


@kernel
def controller_law(kind, t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws) -> int:
    """Evaluate the law of controller ``kind``: writes v and dz, returns a status (0 = ok)."""
    if kind == kinds.PD:
        return pd_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if kind == kinds.OPEN_LOOP:
        return open_loop_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if kind == kinds.MBFT:
        return mbft_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if kind == kinds.NNFT:
        return nnft_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if kind == kinds.SMC:
        return smc_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    if kind == kinds.PNN:
        return pnn_law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, ws)
    return -1
