"""Drawing a campaign's parameters: distributions, designs (random, Latin hypercube, Sobol) and grid sweeps.

Every draw goes through one uniform number u in (0, 1) and the distribution's inverse CDF (scipy.stats), so the
three designs differ only in where the u come from:

- ``random``: run ``i`` gets ``numpy.random.default_rng([seed, i]).random(d)``: its draw depends on the seed and
  its run id only, so it is the same whatever the chunking, the worker count or the number of runs;
- ``lhs`` / ``sobol``: :class:`scipy.stats.qmc.LatinHypercube` / scrambled :class:`~scipy.stats.qmc.Sobol` over
  all runs at once, seeded from ``seed``: the design depends on the seed and the number of runs (a Sobol design
  is balanced best when that is a power of two).

A grid sweep (one or two axes) is the full product of the axes' values; with random parameters as well, each
grid point gets ``runs / points`` runs (run ``i`` sits at grid point ``i // (runs / points)``, first axis
slowest).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["DISTRIBUTIONS", "SAMPLINGS", "SEED_RANGE", "Distribution", "design", "grid_values", "uniforms"]

#: distribution name -> (required keys, optional keys with their defaults)
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], dict[str, float]]] = {
    "uniform": (("low", "high"), {}),
    "normal": (("std",), {"mean": 0.0}),
    "truncnormal": (("std", "low", "high"), {"mean": 0.0}),
    "lognormal": (("sigma",), {"mu": 0.0}),
    "seed": ((), {}),
}
#: a ``seed`` draw is an integer in [0, SEED_RANGE): every run gets its own random-number seed (a disturbance's or
#: the measurement noise's realisation), exactly representable as a float64 table column
SEED_RANGE = 2**31
SAMPLINGS = ("random", "lhs", "sobol")
_U_MIN = 2.0**-53  # u is kept inside (0, 1): the inverse CDF of an unbounded distribution is infinite at 0 and 1


@dataclass(frozen=True)
class Distribution:
    """One scalar distribution (units of the value it draws).

    ``uniform(low, high)``; ``normal(mean, std)``; ``truncnormal(mean, std, low, high)``: a normal restricted
    to [low, high]; ``lognormal(mu, sigma)``: exp of a normal(mu, sigma) draw (median exp(mu)); ``seed``: an
    integer uniform over 0 .. SEED_RANGE - 1, for a scenario's random-number seed (no parameters).
    """

    kind: str
    params: tuple[tuple[str, float], ...]

    @classmethod
    def make(cls, kind: str, values: dict[str, float | None], where: str) -> Distribution:
        """Check the keys and ranges for ``kind``; ``values`` holds every possible key (None when absent)."""
        if kind not in DISTRIBUTIONS:
            raise ConfigError(f"{where}.distribution: must be one of {', '.join(DISTRIBUTIONS)}, got {kind!r}")
        required, optional = DISTRIBUTIONS[kind]
        takes = required + tuple(optional)
        for key, v in values.items():
            if v is not None and key not in takes:
                raise ConfigError(f"{where}.{key}: not a parameter of the {kind} distribution (it takes "
                                  f"{', '.join(takes)})")
        p: dict[str, float] = {}
        for key in required:
            if values.get(key) is None:
                raise ConfigError(f"{where}.{key}: missing (required by the {kind} distribution)")
            p[key] = float(values[key])  # type: ignore[arg-type]
        for key, default in optional.items():
            v = values.get(key)
            p[key] = default if v is None else float(v)
        for key, v in p.items():
            if not math.isfinite(v):
                raise ConfigError(f"{where}.{key}: must be a finite number, got {v!r}")
        for key in ("std", "sigma"):
            if key in p and not p[key] > 0:
                raise ConfigError(f"{where}.{key}: must be > 0 (a standard deviation), got {p[key]!r}")
        if "low" in p and not p["low"] < p["high"]:
            raise ConfigError(f"{where}.low: must be < high = {p['high']!r}, got {p['low']!r}")
        dist = cls(kind, tuple(sorted(p.items())))
        if kind == "truncnormal":
            from scipy import stats

            a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
            if not stats.norm.cdf(b) - stats.norm.cdf(a) > 1e-12:
                raise ConfigError(f"{where}: [low, high] = [{p['low']}, {p['high']}] holds no probability of the "
                                  f"normal({p['mean']}, {p['std']}); move the bounds or the mean")
        return dist

    @property
    def p(self) -> dict[str, float]:
        return dict(self.params)

    def _frozen(self) -> Any:
        from scipy import stats  # here, not at import: the workers unpickle distributions but never draw

        p = self.p
        if self.kind == "uniform":
            return stats.uniform(loc=p["low"], scale=p["high"] - p["low"])
        if self.kind == "normal":
            return stats.norm(loc=p["mean"], scale=p["std"])
        if self.kind == "truncnormal":
            a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
            return stats.truncnorm(a, b, loc=p["mean"], scale=p["std"])
        return stats.lognorm(s=p["sigma"], scale=math.exp(p["mu"]))

    @property
    def is_seed(self) -> bool:
        """True for the ``seed`` distribution (integer draws that name a realisation, not a magnitude)."""
        return self.kind == "seed"

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF at ``u`` in (0, 1) (values outside are clipped into it)."""
        if self.is_seed:  # floor(u 2^31): whole numbers, exact in float64
            return np.floor(np.clip(np.asarray(u, dtype=float), 0.0, 1.0 - _U_MIN) * SEED_RANGE)
        x = np.asarray(self._frozen().ppf(np.clip(np.asarray(u, dtype=float), _U_MIN, 1.0 - _U_MIN)), dtype=float)
        if self.kind in ("uniform", "truncnormal"):  # the inverse CDF may round a hair outside [low, high]
            x = np.clip(x, self.p["low"], self.p["high"])
        return x

    def describe(self) -> str:
        p = self.p
        if self.kind == "uniform":
            return f"uniform({p['low']:g}, {p['high']:g})"
        if self.kind == "normal":
            return f"normal(mean {p['mean']:g}, std {p['std']:g})"
        if self.kind == "truncnormal":
            return f"normal(mean {p['mean']:g}, std {p['std']:g}) truncated to [{p['low']:g}, {p['high']:g}]"
        if self.is_seed:
            return f"a seed per run (an integer, uniform over 0 .. {SEED_RANGE - 1})"
        return f"log-normal(mu {p['mu']:g}, sigma {p['sigma']:g})"


def _qmc(engine: type, d: int, rng: np.random.Generator, **kw: Any) -> Any:
    try:
        return engine(d, rng=rng, **kw)
    except TypeError:  # scipy < 1.15 names the argument seed
        return engine(d, seed=rng, **kw)


def uniforms(sampling: str, seed: int, run_ids: Sequence[int] | np.ndarray, d: int, n_runs: int) -> np.ndarray:
    """The uniform numbers of the given runs, shape (len(run_ids), d), in (0, 1).

    ``random``: from each run's own generator (seed, run id); ``lhs``/``sobol``: rows of the design over all
    ``n_runs`` runs (computed whole, then indexed, so any subset gives the same rows).
    """
    ids = np.asarray(run_ids, dtype=np.int64)
    if d == 0:
        return np.zeros((ids.shape[0], 0))
    if sampling == "random":
        out = np.empty((ids.shape[0], d))
        for k, i in enumerate(ids):
            out[k] = np.random.default_rng([int(seed), int(i)]).random(d)
        return out
    from scipy.stats import qmc

    rng = np.random.default_rng([int(seed), 0x5AC])  # one generator for the whole design
    if sampling == "lhs":
        full = _qmc(qmc.LatinHypercube, d, rng).random(n_runs)
    elif sampling == "sobol":
        with warnings.catch_warnings():  # "balance properties ... require n to be a power of 2": said in the docs
            warnings.simplefilter("ignore", UserWarning)
            full = _qmc(qmc.Sobol, d, rng, scramble=True).random(n_runs)
    else:
        raise ConfigError(f"sampling: must be one of {', '.join(SAMPLINGS)}, got {sampling!r}")
    return np.asarray(full, dtype=float)[ids]


def grid_values(values: Sequence[float] | None, start: float | None, stop: float | None, num: int | None,
                where: str) -> tuple[float, ...]:
    """An axis's values: the list ``values``, or ``num`` points from ``start`` to ``stop`` (both included)."""
    if values is not None:
        if any(x is not None for x in (start, stop, num)):
            raise ConfigError(f"{where}: give either values or start, stop and num, not both")
        if len(values) < 1:
            raise ConfigError(f"{where}.values: must hold at least one value")
        if len(set(values)) != len(values):
            raise ConfigError(f"{where}.values: holds a value twice")
        out = tuple(float(v) for v in values)
    else:
        for key, v in (("start", start), ("stop", stop), ("num", num)):
            if v is None:
                raise ConfigError(f"{where}.{key}: missing (an axis needs values, or start, stop and num)")
        assert num is not None and start is not None and stop is not None
        if num < 1:
            raise ConfigError(f"{where}.num: must be >= 1, got {num}")
        if num > 1 and start == stop:
            raise ConfigError(f"{where}: start and stop are equal ({start}) but num = {num}")
        if num == 1 and start != stop:  # linspace would give start alone: stop would be dropped without a word
            raise ConfigError(f"{where}: num = 1 gives one point, but start ({start}) and stop ({stop}) differ; "
                              f"set num >= 2, or values = [{start}] for one point")
        out = tuple(float(v) for v in np.linspace(start, stop, num))
    for v in out:
        if not math.isfinite(v):
            raise ConfigError(f"{where}: values must be finite numbers, got {v!r}")
    return out


def design(sampling: str, seed: int, run_ids: Sequence[int] | np.ndarray, n_runs: int,
           dists: Sequence[Distribution], axes: Sequence[Sequence[float]]) -> np.ndarray:
    """The draws of the given runs: shape (len(run_ids), len(axes) + len(dists)), grid axes first.

    A function of (sampling, seed, n_runs, run id) only: the same run gets the same row in any subset.
    """
    ids = np.asarray(run_ids, dtype=np.int64)
    cols: list[np.ndarray] = []
    if axes:
        shape = tuple(len(a) for a in axes)
        points = int(np.prod(shape))
        per_point = n_runs // points
        idx = np.unravel_index(ids // per_point, shape)
        for a, ix in zip(axes, idx, strict=True):
            cols.append(np.asarray(a, dtype=float)[ix])
    if dists:
        u = uniforms(sampling, seed, ids, len(dists), n_runs)
        for k, dist in enumerate(dists):
            cols.append(dist.ppf(u[:, k]))
    if not cols:
        return np.zeros((ids.shape[0], 0))
    return np.stack(cols, axis=1)
