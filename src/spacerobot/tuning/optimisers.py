"""The search over the unit cube: CMA-ES with IPOP/BIPOP restarts (the ``cma`` package) or scipy's differential
evolution, both driving one batch evaluation per generation.

Both call ``evaluate(X, info)`` with ``X`` of shape (popsize, D) in [0, 1]^D and get one value per row
(smaller is better). Each is a deterministic function of the seed and of the values returned, so replaying the
stored values of an interrupted run reproduces its history exactly (:mod:`.run`).

CMA-ES (Hansen's ``cma``, ask/tell): bounds [0, 1] by its boundary transformation; its normal draws come from a
``numpy.random.Generator`` seeded with (seed, restart), so nothing depends on numpy's global state. A run stops
on ``tolx``/``tolfun`` (or cma's other criteria) and is restarted while budget remains:

- ``ipop``: from a uniform random point with the population doubled each time (Auger & Hansen 2005);
- ``bipop``: alternating a large regime (population doubled, sigma0) and a small one (population
  ``floor(lambda0 (lambda_large / (2 lambda0)) ** (U^2))``, step ``sigma0 10^(-2U)``), whichever has used less
  budget so far (Hansen 2009);
- ``none``: no restart (the search ends early if the run stops).

Differential evolution (:func:`scipy.optimize.differential_evolution`, ``vectorized=True``, ``updating =
"deferred"``, ``polish=False``): one generation per call; restarted with a new seed if it converges before the
budget is spent.

The budget counts candidate evaluations; the last generation is always completed, so a search may evaluate up
to popsize - 1 more.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["Evaluate", "default_popsize", "have_cma", "run_cma", "run_de"]

Evaluate = Callable[[np.ndarray, dict[str, Any]], np.ndarray]


def have_cma() -> bool:
    try:
        import cma  # noqa: F401
    except ImportError:
        return False
    return True


def default_popsize(method: str, dim: int) -> int:
    """cma: 4 + floor(3 ln D); de: 5 D (as measured best on the toy problems of the project's research)."""
    return 4 + int(3 * math.log(dim)) if method == "cma" else 5 * dim


def run_cma(x0: np.ndarray, evaluate: Evaluate, budget: int, *, seed: int, sigma0: float, popsize: int,
            restarts: str, tolx: float, tolfun: float) -> int:
    """CMA-ES with restarts until ``budget`` evaluations are done (or a run stops with ``restarts="none"``);
    returns the number of evaluations."""
    try:
        import cma
    except ImportError:
        raise ConfigError("optimiser.method = \"cma\" needs the cma package: pip install 'spacerobot[tune]' (or set "
                          "method = \"de\")") from None
    dim = x0.shape[0]
    lam0 = popsize or default_popsize("cma", dim)
    evals = 0
    restart = 0
    n_large = 0
    lam_large = lam0
    used = {"large": 0, "small": 0}
    while evals < budget:
        rng = np.random.default_rng([int(seed), restart, 0xC3A])
        if restart == 0:
            lam, sig, start, regime = lam0, sigma0, x0, "large"
        else:
            start = rng.random(dim)
            if restarts == "none":
                break
            if restarts == "ipop" or used["large"] <= used["small"]:
                n_large += 1
                lam_large = lam0 * 2 ** n_large
                lam, sig, regime = lam_large, sigma0, "large"
            else:
                u = rng.random()
                lam = max(2, int(lam0 * (lam_large / (2 * lam0)) ** (u * u)))
                sig, regime = sigma0 * 10 ** (-2 * u), "small"
        gen = np.random.default_rng([int(seed), restart, 0x5EED])

        def randn(*shape: int, _g: np.random.Generator = gen) -> np.ndarray:
            return _g.standard_normal(shape)

        opts = {"bounds": [0.0, 1.0], "popsize": int(lam), "seed": math.nan, "randn": randn, "verbose": -9,
                "verb_log": 0, "verb_disp": 0, "tolx": tolx, "tolfun": tolfun, "maxfevals": math.inf}
        es = cma.CMAEvolutionStrategy(np.clip(start, 0.0, 1.0).tolist(), sig, opts)
        generation = 0
        while not es.stop() and evals < budget:
            X = np.asarray(es.ask(), dtype=float)
            f = np.asarray(evaluate(X, {"restart": restart, "generation": generation, "regime": regime}), dtype=float)
            es.tell(list(X), f.tolist())
            evals += X.shape[0]
            used[regime] += X.shape[0]
            generation += 1
        restart += 1
    return evals


class _BudgetSpentError(Exception):
    """Raised inside the objective to end a DE search whose budget is spent (scipy has no other way out)."""


def run_de(x0: np.ndarray, evaluate: Evaluate, budget: int, *, seed: int, popsize: int) -> int:
    """Differential evolution (restarted with a new seed when it converges) until ``budget`` evaluations."""
    from scipy.optimize import differential_evolution

    dim = x0.shape[0]
    total = popsize or default_popsize("de", dim)
    mult = max(1, -(-total // dim))
    evals = 0
    restart = 0
    while evals < budget:
        state = {"generation": 0}

        def func(xt: np.ndarray, _r: int = restart, _s: dict[str, int] = state) -> np.ndarray:
            nonlocal evals
            if evals >= budget:  # scipy asks for a generation after the first before its first callback
                raise _BudgetSpentError
            X = np.atleast_2d(np.asarray(xt, dtype=float).T)
            f = np.asarray(evaluate(X, {"restart": _r, "generation": _s["generation"], "regime": "de"}), dtype=float)
            evals += X.shape[0]
            _s["generation"] += 1
            return f

        def callback(intermediate_result: Any) -> bool:
            return evals >= budget

        before = evals
        try:
            differential_evolution(func, [(0.0, 1.0)] * dim, vectorized=True, updating="deferred", popsize=mult,
                                   maxiter=10**9, seed=np.random.default_rng([int(seed), restart, 0xDE]),
                                   polish=False, init="latinhypercube", x0=x0 if restart == 0 else None,
                                   callback=callback)
        except _BudgetSpentError:
            break
        if evals == before:  # pragma: no cover - scipy evaluated nothing
            break
        restart += 1
    return evals
