"""Settling-time bounds of Theorems 1 (MBFT) and 2 (NNFT), corrected (spec section 5, docs/derivation.md 7).

Lemma 4 of the paper: if ``V_dot <= -alpha V^p - beta V^q`` with p > 1 > q > 0, the origin is reached within
``T_max = 1/(alpha (p - 1)) + 1/(beta (1 - q))``.

Theorem 1 (MBFT, exact model, c -> 0)::

    V2_dot <= -sqrt2 chi1 V2^(1/2) - 2 chi2 V2^2
    chi1 = min(lmin K1, lmin K3 / sqrt(lmax D))       (paper: lmin K3 / lmax D)
    chi2 = min(lmin K2, lmin K4 / lmax(D)^2)
    T_max = 1/(2 chi2) + sqrt2/chi1                   (p = 2, q = 1/2; the paper swaps p and q)

Theorem 2 (NNFT): with V3 = V2 + sum_i |W~_i|^2/(2 Gamma_i) over m weight columns, ideal weights of norm w,
Young constants kappa1, kappa2 and NN approximation error bound eps_bar, our derivation gives::

    V3_dot <= -sqrt2 chi3 V3^(1/2) - (4 chi4/(m + 2)) V3^2 + C
    chi3 = min(lmin K1, lmin K3/sqrt(lmax D), min_i (sigma_i + 2 w^2) sqrt(Gamma_i))
    chi4 = min(lmin K2, lmin K4/lmax(D)^2, min_i c4 Gamma_i^2),  c4 = 1 - 9/(4 kappa1^(4/3)) - 1/(4 kappa2^4) > 0
    C    = sum_i [(3/4 kappa1^4 + 3/4 kappa2^(4/3)) w^4 + (1 + sigma_i/2) w^2 + sigma_i/2] + eps_bar^2/2

For ``V3^2 >= C/(omega b)`` (b = 4 chi4/(m+2), 0 < omega < 1), ``V3_dot <= -sqrt2 chi3 V3^(1/2) - (1-omega) b V3^2``,
so V3 reaches ``V3 <= sqrt(C/(omega b))`` within ``T_max = 1/((1-omega) b) + sqrt2/chi3``. The paper prints
``1/(2 chi4) + sqrt2/chi3``: it uses the two-block factor 2 (Lemma 2 with m + 2 blocks gives 4/(m+2)), writes
(omega + 1) for (1 - omega), divides by lmax(D) in chi3/chi4 where sqrt(lmax D) and lmax(D)^2 belong, and
drops eps_bar^2/2 from C. Both values are returned.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validate import positive_scalar
from ..errors import ConfigError
from ..model import Robot


@dataclass(frozen=True)
class FixedTimeBound:
    """A settling-time bound and the constants it used (times in s)."""

    theorem: int  #: 1 (MBFT) or 2 (NNFT)
    T_max: float  #: corrected bound [s]
    T_max_paper: float  #: the paper's formula with the paper's constants [s]
    chi: MappingProxyType  #: corrected constants, e.g. {"chi1": .., "chi2": ..}
    chi_paper: MappingProxyType  #: the paper's constants
    lambda_max_D: float  #: max over joint angles of the largest eigenvalue of D [kg m^2]
    residual_V: float = 0.0  #: level of the attracting set (0 for Theorem 1 with c -> 0)
    assumptions: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"theorem": self.theorem, "T_max": self.T_max, "T_max_paper": self.T_max_paper,
                "chi": dict(self.chi), "chi_paper": dict(self.chi_paper), "lambda_max_D": self.lambda_max_D,
                "residual_V": self.residual_V, "assumptions": dict(self.assumptions), "note": self.note}


@functools.lru_cache(maxsize=32)
def max_inertia_eigenvalue(robot: Robot, samples: int = 2048, seed: int = 0) -> float:
    """max over joint angles of lambda_max(D(q)) [kg m^2] (D does not depend on the base angle q_0).

    Random joint angles plus q = 0, then a Nelder-Mead refinement of the three best samples. For the paper's
    robot the maximum is at the stretched configuration q = 0: 39.74 kg m^2.
    """
    n = robot.n_links
    m = robot.n_dof
    rng = np.random.default_rng(seed)
    Q = np.concatenate([np.zeros((1, n)), rng.uniform(-np.pi, np.pi, size=(samples, n))])

    def lam(qj: np.ndarray) -> float:
        return float(np.linalg.eigvalsh(robot.mass_matrix(np.concatenate([[0.0], qj])))[m - 1])

    vals = np.array([lam(qj) for qj in Q])
    best = float(vals.max())
    from scipy.optimize import minimize  # imported here: SciPy's optimize costs ~0.5-1 s at import

    for k in np.argsort(vals)[-3:]:
        res = minimize(lambda x: -lam(x), Q[k], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def _lmin(x: np.ndarray) -> float:
    return float(np.min(x))


def mbft_bound(K1: np.ndarray, K2: np.ndarray, K3: np.ndarray, K4: np.ndarray, robot: Robot) -> FixedTimeBound:
    """Theorem 1, corrected, for diagonal gains (per-joint vectors) and the plant ``robot``."""
    lam = max_inertia_eigenvalue(robot)
    chi1 = min(_lmin(K1), _lmin(K3) / math.sqrt(lam))
    chi2 = min(_lmin(K2), _lmin(K4) / lam**2)
    chi1_p = min(_lmin(K1), _lmin(K3) / lam)
    T = 1.0 / (2.0 * chi2) + math.sqrt(2.0) / chi1
    Tp = 1.0 / (2.0 * chi2) + 2.0 / (math.sqrt(2.0) * chi1_p)
    return FixedTimeBound(
        theorem=1, T_max=T, T_max_paper=Tp, chi=MappingProxyType({"chi1": chi1, "chi2": chi2}),
        chi_paper=MappingProxyType({"chi1": chi1_p, "chi2": chi2}), lambda_max_D=lam,
        note="exact model and c -> 0; with c > 0 convergence is practical (to a ball of size ~ sqrt(c))")


def nnft_bound(K1: np.ndarray, K2: np.ndarray, K3: np.ndarray, K4: np.ndarray, Gamma: np.ndarray,
               sigma_w: np.ndarray, robot: Robot, *, ideal_weight_norm: float = 0.0, kappa1: float = 2.0,
               kappa2: float = 2.0, eps_bar: float = 0.0, omega: float = 0.5) -> FixedTimeBound:
    """Theorem 2, corrected (module docstring). The ideal-weight norm w, eps_bar, kappa1/2 and omega are
    assumptions the paper never quantifies; the defaults (w = 0, eps_bar = 0) give the most favourable bound.
    """
    w = float(ideal_weight_norm)
    if not math.isfinite(w) or w < 0:
        raise ConfigError(f"ideal_weight_norm must be a finite number >= 0, got {ideal_weight_norm!r}")
    k1 = positive_scalar("kappa1", kappa1)
    k2 = positive_scalar("kappa2", kappa2)
    eb = float(eps_bar)
    if not math.isfinite(eb) or eb < 0:
        raise ConfigError(f"eps_bar must be a finite number >= 0, got {eps_bar!r}")
    om = float(omega)
    if not 0.0 < om < 1.0:
        raise ConfigError(f"omega must lie strictly between 0 and 1, got {omega!r}")
    c4 = 1.0 - 9.0 / (4.0 * k1 ** (4.0 / 3.0)) - 1.0 / (4.0 * k2**4)
    if c4 <= 0.0:
        raise ConfigError(f"kappa1 = {k1}, kappa2 = {k2} give 1 - 9/(4 kappa1^(4/3)) - 1/(4 kappa2^4) = {c4:.3g} "
                          "<= 0; Theorem 2 needs it positive (increase kappa1 or kappa2)")
    lam = max_inertia_eigenvalue(robot)
    m = robot.n_dof
    G = np.broadcast_to(Gamma, m)
    sg = np.broadcast_to(sigma_w, m)
    chi3 = min(_lmin(K1), _lmin(K3) / math.sqrt(lam), float(np.min((sg + 2 * w * w) * np.sqrt(G))))
    chi4 = min(_lmin(K2), _lmin(K4) / lam**2, float(np.min(c4 * G**2)))
    b = 4.0 * chi4 / (m + 2)
    C = float(np.sum((0.75 * k1**4 + 0.75 * k2 ** (4.0 / 3.0)) * w**4 + (1 + sg / 2) * w * w + sg / 2)) + eb * eb / 2
    T = 1.0 / ((1.0 - om) * b) + math.sqrt(2.0) / chi3
    chi3_p = min(_lmin(K1), _lmin(K2) / lam, float(np.min(sg + 2 * w * w)) / float(np.max(G)))
    chi4_p = min(_lmin(K2), _lmin(K4) / lam, c4 / float(np.max(G)) ** 2)
    Tp = 1.0 / (2.0 * chi4_p) + 2.0 / (math.sqrt(2.0) * chi3_p)
    return FixedTimeBound(
        theorem=2, T_max=T, T_max_paper=Tp,
        chi=MappingProxyType({"chi3": chi3, "chi4": chi4, "b": b, "C": C, "c4": c4}),
        chi_paper=MappingProxyType({"chi3": chi3_p, "chi4": chi4_p}), lambda_max_D=lam,
        residual_V=math.sqrt(C / (om * b)),
        assumptions=MappingProxyType({"ideal_weight_norm": w, "kappa1": k1, "kappa2": k2, "eps_bar": eb,
                                      "omega": om}),
        note="practical fixed time: V3 reaches V3 <= residual_V within T_max (c -> 0); the NN terms of the "
             "bound depend on the unknown ideal weights")
