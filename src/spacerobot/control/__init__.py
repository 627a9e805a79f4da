"""Controllers: immutable, validated configurations, each with a compiled law the simulator's driver runs.

* the public interface every controller uses, built in or a user's: :class:`Controller`, :class:`Layout`,
  :data:`LAW_SIGNATURE` (control/base.py; docs/custom-controllers.md);
* :class:`PD` (control/pd.py), :class:`OpenLoop` (control/open_loop.py);
* the paper's funnel controllers :class:`MBFT` (eq. 24) and :class:`NNFT` (eq. 29-30), with the error
  :class:`Funnel` (eq. 11-12) and the :class:`RBFNetwork`;
* baselines :class:`SMC` and :class:`PNN` (gains in control/gains.py);
* fixed-time bounds (Theorems 1-2, corrected) in control/bounds.py.

:func:`controller_from_dict` rebuilds any of them (or a user's, by import path) from its ``to_dict()``.
"""

from __future__ import annotations

from .base import (
    LAW_SIGNATURE,
    LAW_TYPE,
    OUTSIDE_FUNNEL,
    Controller,
    Layout,
    builtin_names,
    controller_class,
    controller_from_dict,
)
from .bounds import FixedTimeBound, max_inertia_eigenvalue
from .funnel import BarrierValues, Funnel
from .mbft import MBFT
from .nnft import NNFT
from .open_loop import OpenLoop
from .pd import PD
from .pnn import PNN
from .rbf import RBFNetwork
from .smc import SMC

__all__ = [
    "LAW_SIGNATURE",
    "LAW_TYPE",
    "MBFT",
    "NNFT",
    "OUTSIDE_FUNNEL",
    "PD",
    "PNN",
    "SMC",
    "BarrierValues",
    "Controller",
    "FixedTimeBound",
    "Funnel",
    "Layout",
    "OpenLoop",
    "RBFNetwork",
    "builtin_names",
    "controller_class",
    "controller_from_dict",
    "max_inertia_eigenvalue",
]
