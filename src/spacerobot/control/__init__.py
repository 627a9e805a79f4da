"""Controllers: immutable, validated configurations, each with a compiled law the simulator's driver runs.

* :class:`PD` (control/pd.py), :class:`OpenLoop` (control/open_loop.py);
* the paper's funnel controllers :class:`MBFT` (eq. 24) and :class:`NNFT` (eq. 29-30), with the error
  :class:`Funnel` (eq. 11-12) and the :class:`RBFNetwork`;
* baselines :class:`SMC` and :class:`PNN` (gains in control/gains.py);
* fixed-time bounds (Theorems 1-2, corrected) in control/bounds.py.

:func:`controller_from_dict` rebuilds any of them from its ``to_dict()``.
"""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from .base import Controller
from .bounds import FixedTimeBound, max_inertia_eigenvalue
from .funnel import BarrierValues, Funnel
from .mbft import MBFT
from .nnft import NNFT
from .open_loop import OpenLoop
from .pd import PD
from .pnn import PNN
from .rbf import RBFNetwork
from .smc import SMC


def controller_from_dict(d: dict[str, Any]) -> Controller:
    """Rebuild a controller from ``controller.to_dict()`` (dispatching on its "type")."""
    t = d.get("type") if isinstance(d, dict) else None
    if t == "pd":
        return PD(kp=d["kp"], kd=d["kd"])
    if t == "open_loop":
        return OpenLoop(**{k: v for k, v in d.items() if k != "type"})
    table = {"mbft": MBFT, "nnft": NNFT, "smc": SMC, "pnn": PNN}
    if t not in table:
        raise ConfigError(f"unknown controller type {t!r}; expected one of {['pd', 'open_loop', *table]}")
    return table[t].from_dict(d)


__all__ = [
    "MBFT",
    "NNFT",
    "PD",
    "PNN",
    "SMC",
    "BarrierValues",
    "Controller",
    "FixedTimeBound",
    "Funnel",
    "OpenLoop",
    "RBFNetwork",
    "controller_from_dict",
    "max_inertia_eigenvalue",
]
