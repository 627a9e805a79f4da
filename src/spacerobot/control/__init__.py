"""Controllers: immutable, validated configurations, each with a compiled law the simulator's driver runs.

* the public interface every controller uses, built in or a user's: :class:`Controller`, :class:`Layout`,
  :data:`LAW_SIGNATURE` (control/base.py; docs/custom-controllers.md);
* :class:`PD` (control/pd.py), :class:`OpenLoop` (control/open_loop.py);
* the paper's funnel controllers :class:`MBFT` (eq. 24, control/mbft.py) and :class:`NNFT` (eq. 29-30,
  control/nnft.py), built on the shared :class:`FunnelLaw` (control/funnel_law.py), with the error
  :class:`Funnel` (eq. 11-12, control/funnel.py) and the :class:`RBFNetwork` (control/rbf.py);
* baselines :class:`SMC` and :class:`PNN`;
* every gain choice in control/gains.py, and the fixed-time bounds (Theorems 1-2, corrected) in control/bounds.py.

Presets are named alike: ``paper(...)`` for the paper's setting (``MBFT.paper``, ``NNFT.paper``, and
``NNFT.strong``, the paper's K3, K4 x20), ``default(robot)`` for a baseline designed from the robot
(``PD.default``, formerly ``PD.from_inertia``, still an alias; ``SMC.default``, ``PNN.default``). Each takes
the robot first and is sized to it (control/gains.py).

:func:`controller_from_dict` rebuilds any of them (or a user's, by import path) from its ``to_dict()``.
"""

from __future__ import annotations

from .base import (
    LAW_SIGNATURE,
    LAW_TYPE,
    OK,
    OUTSIDE_FUNNEL,
    Controller,
    Layout,
    NetworkWeights,
    builtin_names,
    controller_class,
    controller_from_dict,
    per_joint,
    validate_gain,
)
from .bounds import FixedTimeBound, max_inertia_eigenvalue
from .funnel import BarrierValues, Funnel
from .funnel_law import FunnelLaw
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
    "OK",
    "OUTSIDE_FUNNEL",
    "PD",
    "PNN",
    "SMC",
    "BarrierValues",
    "Controller",
    "FixedTimeBound",
    "Funnel",
    "FunnelLaw",
    "Layout",
    "NetworkWeights",
    "OpenLoop",
    "RBFNetwork",
    "builtin_names",
    "controller_class",
    "controller_from_dict",
    "max_inertia_eigenvalue",
    "per_joint",
    "validate_gain",
]
