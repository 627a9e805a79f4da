"""The operating environment of a run: disturbance torques, measurement noise and controller delay.

Each part is an immutable, validated configuration, off by default, and applied in the compiled loop
(sim/driver.py). With every part off a run is bit for bit what it was without this module.

* :class:`Disturbance`: generalised torques added to the actuator's output on every coordinate [N m],
  ``d_i(t) = offset_i + sum_k A_ik sin(w_ik t + p_ik)``. ``d_i`` acts where the actuator ``tau_i`` acts: ``d_0``
  is an external torque on the base (it changes the system's angular momentum by its integral), and ``d_i``,
  i >= 1, is a torque at joint i, between link i and link i - 1 (internal: it leaves the angular momentum
  unchanged, like a joint's friction or a motor's ripple). An external torque on link i is not one of these: it
  is a torque ``tau`` on every coordinate ``k <= i`` (``d_k = tau``). :meth:`Disturbance.constant`,
  :meth:`Disturbance.sinusoid` and :meth:`Disturbance.band_limited` (a random process with a seed: a sum of
  ``n_terms`` sinusoids at random frequencies below the bandwidth with random phases, scaled to the requested RMS;
  smooth, so it suits both integrators) are the three kinds. The recorded torque ``tau`` stays the actuator's.
* :class:`MeasurementNoise`: what the controller sees at each sample is ``q + n_q``, ``dq + n_dq`` with Gaussian
  ``n`` (a seed; one independent draw per sample and coordinate), then ``q`` is quantised to an encoder
  resolution (round to nearest, error within +-resolution/2). Needs a sampled controller.
* :class:`Environment` bundles them with the controller's input delay ``delay_samples`` (whole samples of the
  zero-order-hold period ``sample_period``): the command computed at sample j is applied from sample j + k; before
  the first delayed command arrives the actuators receive 0. A result's ``v`` is the command as it reaches the
  actuator (delayed: ``v(t_j+k)`` is what the law computed at ``t_j``); the law's own state derivative is not
  delayed.

Random parts are reproducible from their seed, also in batches (each variant carries its own environment).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ._equality import ByValue
from ._jit import kernel
from ._validate import ArrayLike, check_call_keywords, check_keywords, from_table, nonnegative, positive_int, vector
from ._validate import seed as _seed
from .errors import ConfigError
from .reference import SumOfSines


@check_keywords
@dataclass(frozen=True, eq=False)
class Disturbance(ByValue):
    """Disturbance torque ``d_i(t) = offset_i + sum_k amplitude[i,k] sin(frequency[i,k] t + phase[i,k])`` [N m].

    A generalised torque on coordinate i, added where the actuator's ``tau_i`` acts: ``d_0`` on the base is
    external (it changes the angular momentum), ``d_i`` for i >= 1 acts at joint i between links i - 1 and i
    (internal). See the module's docstring for an external torque on a link.

    Arrays are (m, K) or (K,) (the same terms on every coordinate); ``offset`` is (m,) or a scalar. Frequencies
    in rad/s. ``description`` records how it was made (for tables and files): the factories
    (:meth:`constant`, :meth:`sinusoid`, :meth:`band_limited`) set it, and :meth:`to_dict` writes it in place of
    the terms, so it must describe them. One given to the constructor is checked to make the same terms (a
    ConfigError if not); it is stored read-only.
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    description: Mapping[str, Any] = field(default_factory=dict)

    def __init__(self, amplitude: ArrayLike = 0.0, frequency: ArrayLike = 0.0, phase: ArrayLike = 0.0,
                 offset: ArrayLike = 0.0, description: Mapping[str, Any] | None = None) -> None:
        p = SumOfSines(amplitude, frequency, phase, offset)
        for name in ("amplitude", "frequency", "phase", "offset"):
            object.__setattr__(self, name, getattr(p, name))
        object.__setattr__(self, "description", MappingProxyType({"kind": "sum_of_sines"}))
        if description is not None:
            object.__setattr__(self, "description", MappingProxyType(self._checked_description(description)))

    def _checked_description(self, description: Any) -> dict[str, Any]:
        """``description`` (a user's) if it makes exactly these terms, else a one-line ConfigError."""
        kinds = ("sum_of_sines", "constant", "sinusoid", "band_limited")
        if not isinstance(description, Mapping) or description.get("kind") not in kinds:
            raise ConfigError(f"description must be a dict with kind one of {list(kinds)} that makes this "
                              f"disturbance (as Disturbance.constant, sinusoid and band_limited write it; "
                              f"to_dict writes it in place of the terms), got {description!r}")
        d = dict(description)
        if d["kind"] == "sum_of_sines":
            if set(d) != {"kind"}:
                raise ConfigError(f"description: a sum_of_sines description has only its kind (the terms are the "
                                  f"arrays), got {d!r}")
            return d
        made = Disturbance.from_dict(d)
        if not all(np.array_equal(getattr(made, n), getattr(self, n)) for n in ("amplitude", "frequency", "phase",
                                                                                 "offset")):
            raise ConfigError(f"description {d!r} does not make this disturbance's terms: it would record a "
                              "different torque (leave description out)")
        return d

    @classmethod
    def _made(cls, description: dict[str, Any], *terms: Any, **named: Any) -> Disturbance:
        """A factory's disturbance: the terms, and the description that makes them (true by construction)."""
        out = cls(*terms, **named)
        object.__setattr__(out, "description", MappingProxyType(description))
        return out

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its terms and description (a read-only mapping does not pickle; a campaign's workers get
        scenarios by pickle)."""
        return (Disturbance._made, (dict(self.description), self.amplitude, self.frequency, self.phase, self.offset))

    @classmethod
    @check_call_keywords
    def constant(cls, torque: ArrayLike) -> Disturbance:
        """A constant torque [N m] (a scalar for every coordinate, or one per coordinate)."""
        t = vector("torque", torque)
        return cls._made({"kind": "constant", "torque": t.tolist()}, offset=t)

    @classmethod
    @check_call_keywords
    def sinusoid(cls, amplitude: ArrayLike, frequency: ArrayLike, phase: ArrayLike = 0.0) -> Disturbance:
        """``amplitude_i sin(frequency_i t + phase_i)`` [N m, rad/s, rad] per coordinate."""
        a, w, p = (vector(n, x) for n, x in (("amplitude", amplitude), ("frequency", frequency), ("phase", phase)))
        size = max(a.shape[0], w.shape[0], p.shape[0])
        lengths = {"amplitude": a.shape[0], "frequency": w.shape[0], "phase": p.shape[0]}
        if any(n not in (1, size) for n in lengths.values()):
            given = ", ".join(f"{k} {n}" for k, n in lengths.items())
            raise ConfigError(f"sinusoid: amplitude, frequency and phase must each have 1 entry (for every "
                              f"coordinate) or the same number, one per coordinate; got {given}")
        col = [np.broadcast_to(x, size)[:, None] for x in (a, w, p)]
        return cls._made({"kind": "sinusoid", "amplitude": a.tolist(), "frequency": w.tolist(),
                          "phase": p.tolist()}, col[0], col[1], col[2])

    @classmethod
    @check_call_keywords
    def band_limited(cls, rms: ArrayLike, bandwidth: float, seed: int, n_terms: int = 64,
                     n_coordinates: int | None = None) -> Disturbance:
        """A random torque with the given RMS [N m] per coordinate and no content above ``bandwidth`` [Hz].

        ``n_terms`` sinusoids per coordinate at frequencies drawn uniformly in (0, bandwidth] with uniform random
        phases, each of amplitude ``rms sqrt(2 / n_terms)`` (so the long-run RMS is ``rms``); reproducible from
        ``seed`` (an integer >= 0); independent between coordinates. Over a run shorter than a few periods of the
        lowest drawn frequency the RMS seen varies with the seed: over 30 s at a 2 Hz bandwidth, 0.81-1.14 times
        ``rms`` for 50 seeds (a term drawn near 0 Hz acts as an offset).

        ``rms`` has one entry per coordinate, or one for all of them with ``n_coordinates`` (the robot's
        ``n_dof``) saying how many to draw. A single entry without ``n_coordinates`` is drawn once, for one
        coordinate: applied to a robot with more it is a ConfigError (it would be the same torque on every
        coordinate, not independent ones).
        """
        r = nonnegative("rms", rms)
        if n_coordinates is not None:
            n_coordinates = positive_int("n_coordinates", n_coordinates)
            if r.shape[0] not in (1, n_coordinates):
                raise ConfigError(f"rms has {r.shape[0]} entries; with n_coordinates = {n_coordinates} it must have "
                                  f"1 (for every coordinate) or {n_coordinates}")
            r = np.broadcast_to(r, int(n_coordinates)).copy()
        if isinstance(bandwidth, bool) or not (isinstance(bandwidth, int | float | np.integer | np.floating)
                                               and bandwidth > 0 and np.isfinite(bandwidth)):
            raise ConfigError(f"bandwidth must be a positive number of Hz, got {bandwidth!r}")
        n_terms = positive_int("n_terms", n_terms)
        bandwidth = float(bandwidth)
        rng = np.random.default_rng(_seed("seed", seed))
        size = r.shape[0]
        w = 2.0 * np.pi * bandwidth * (1.0 - rng.random((size, n_terms)))  # in (0, 2 pi bandwidth]
        ph = rng.uniform(0.0, 2.0 * np.pi, (size, n_terms))
        a = r[:, None] * np.sqrt(2.0 / n_terms) * np.ones((size, n_terms))
        return cls._made({"kind": "band_limited", "rms": r.tolist(), "bandwidth": float(bandwidth),
                          "seed": int(seed), "n_terms": n_terms}, a, w, ph)

    def pack(self, m: int) -> np.ndarray:
        """``[K, offset (m), A (m K), w (m K), p (m K)]`` for :func:`add_disturbance`."""
        if m > 1 and self.description.get("kind") == "band_limited" and len(self.description["rms"]) == 1:
            raise ConfigError(f"this band-limited disturbance was drawn for one coordinate (rms = "
                              f"{self.description['rms'][0]:g}), the robot has {m}: give rms one entry per "
                              f"coordinate or n_coordinates = {m}, so that each coordinate gets an independent "
                              "torque")
        try:
            sp = SumOfSines(self.amplitude, self.frequency, self.phase, self.offset).pack(m)
        except ConfigError as exc:  # say it in the terms the disturbance was made with, not the sum's arrays
            kind = self.description.get("kind", "sum_of_sines")
            given = {"constant": "torque", "band_limited": "rms", "sinusoid": "amplitude"}.get(kind)
            if given is None:
                raise ConfigError(f"the disturbance (sum_of_sines): {exc}") from None
            n = len(self.description[given])
            fix = (f"{m} (or 1 with n_coordinates = {m})" if kind == "band_limited"
                   else f"1 (for every coordinate) or {m}")
            raise ConfigError(f"the disturbance ({kind}) has {n} entries of {given}, the robot has {m} coordinates: "
                              f"give {fix}") from None
        return sp[2:].copy()  # drop the reference's [kind, m] header

    def evaluate(self, t: ArrayLike, m: int) -> np.ndarray:
        """d(t) [N m], shape (len(t), m) (for tests and plots)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.zeros((ts.shape[0], m))
        dp = self.pack(m)
        for k in range(ts.shape[0]):
            add_disturbance(dp, float(ts[k]), out[k])
        return out

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.description)
        if d.get("kind") == "sum_of_sines":
            d.update(amplitude=self.amplitude.tolist(), frequency=self.frequency.tolist(),
                     phase=self.phase.tolist(), offset=self.offset.tolist())
        return d

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Disturbance:
        kw = {k: v for k, v in d.items() if k != "kind"}
        kind = d.get("kind", "sum_of_sines")
        makers = {"constant": cls.constant, "sinusoid": cls.sinusoid, "band_limited": cls.band_limited,
                  "sum_of_sines": cls}
        if kind not in makers:
            raise ConfigError(f"disturbance kind must be one of {sorted(makers)}, got {kind!r}")
        try:
            return makers[kind](**kw)
        except TypeError as exc:
            raise ConfigError(f"disturbance ({kind}): {exc}") from None


@check_keywords
@dataclass(frozen=True, eq=False)
class MeasurementNoise(ByValue):
    """Gaussian noise on the measured q [rad] and dq [rad/s], and an encoder resolution on q [rad].

    Args:
        sigma_q, sigma_dq: standard deviations (scalar or per coordinate), >= 0.
        resolution: encoder quantum of q per coordinate [rad], >= 0 (0: none).
        seed: seed of the noise sequence, an integer >= 0.
    """

    sigma_q: np.ndarray
    sigma_dq: np.ndarray
    resolution: np.ndarray
    seed: int

    def __init__(self, sigma_q: ArrayLike = 0.0, sigma_dq: ArrayLike = 0.0, resolution: ArrayLike = 0.0,
                 seed: int = 0) -> None:
        seed = _seed("seed", seed)
        object.__setattr__(self, "sigma_q", nonnegative("sigma_q", sigma_q))
        object.__setattr__(self, "sigma_dq", nonnegative("sigma_dq", sigma_dq))
        object.__setattr__(self, "resolution", nonnegative("resolution", resolution))
        object.__setattr__(self, "seed", seed)

    def table(self, n_samples: int, m: int) -> np.ndarray:
        """(n_samples, 2m) noise added at each sample: columns q then dq."""
        sq = np.broadcast_to(self.sigma_q, m) if self.sigma_q.shape[0] in (1, m) else None
        sdq = np.broadcast_to(self.sigma_dq, m) if self.sigma_dq.shape[0] in (1, m) else None
        if sq is None or sdq is None:
            raise ConfigError(f"noise sigmas must have 1 or {m} entries")
        z = np.random.default_rng(self.seed).standard_normal((n_samples, 2 * m))
        return np.ascontiguousarray(z * np.concatenate([sq, sdq]))

    def quanta(self, m: int) -> np.ndarray:
        if self.resolution.shape[0] not in (1, m):
            raise ConfigError(f"resolution has {self.resolution.shape[0]} entries, the robot has {m} coordinates")
        return np.array(np.broadcast_to(self.resolution, m), dtype=np.float64)  # a writable copy for the driver

    @property
    def has_noise(self) -> bool:
        return bool(np.any(self.sigma_q > 0) or np.any(self.sigma_dq > 0))

    def to_dict(self) -> dict[str, Any]:
        return {"sigma_q": self.sigma_q.tolist(), "sigma_dq": self.sigma_dq.tolist(),
                "resolution": self.resolution.tolist(), "seed": self.seed}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> MeasurementNoise:
        """The inverse of :meth:`to_dict`."""
        return from_table(cls, d)


def samples_before(t_final: float, sample_period: float) -> int:
    """How many samples (t = 0, T, 2T, ...) a sampled controller takes before t_final [s]: an input delay of at
    least that many samples lets no command act during the run (the command of sample 0 acts at delay T)."""
    return max(1, math.ceil(t_final / sample_period - 1e-9))


@check_keywords
@dataclass(frozen=True, eq=False)
class Environment(ByValue):
    """Disturbance, measurement noise and input delay of a run (each None / 0 = off).

    ``delay_samples`` is the controller's input delay in whole samples of ``sample_period`` (a solver option):
    the command computed at sample j acts from sample j + delay_samples. Noise and delay need a sampled
    controller (``sample_period`` set, rk4).
    """

    disturbance: Disturbance | None = None
    noise: MeasurementNoise | None = None
    delay_samples: int = 0

    def __post_init__(self) -> None:
        if self.disturbance is not None and not isinstance(self.disturbance, Disturbance):
            raise ConfigError(f"disturbance must be a Disturbance, got {type(self.disturbance).__name__}")
        if self.noise is not None and not isinstance(self.noise, MeasurementNoise):
            raise ConfigError(f"noise must be a MeasurementNoise, got {type(self.noise).__name__}")
        k = self.delay_samples
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0:
            raise ConfigError(f"delay_samples must be an integer >= 0, got {k!r}")

    @property
    def needs_sampling(self) -> bool:
        return self.noise is not None or self.delay_samples > 0

    def pack(self, m: int, n_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """(disturbance, noise table, quanta, delay buffer, delay) for the driver; empty arrays for parts off.

        No check of the delay against the run here: short warm-up runs (one step) of a delayed scenario are
        legitimate. A delay at least as long as the run makes :func:`~spacerobot.simulate` warn
        (:class:`~spacerobot.errors.InputDelayWarning`), and a scenario with one is refused when it is loaded
        (scenarios/build.py, ``check_environment``).
        """
        # a delay beyond the run's samples acts like one of n_samples (no command arrives): the buffer is sized
        # for that, not for the delay (10**12 samples asked for terabytes)
        k = min(int(self.delay_samples), max(n_samples, 0))
        dist = np.zeros(0) if self.disturbance is None else self.disturbance.pack(m)
        if self.noise is not None and self.noise.has_noise:
            noise = self.noise.table(n_samples, m)
        else:
            noise = np.zeros((0, 2 * m))
        quanta = np.zeros(0) if self.noise is None or not np.any(self.noise.resolution > 0) \
            else self.noise.quanta(m)
        return dist, noise, quanta, np.zeros((k + 1, m)), k

    def to_dict(self) -> dict[str, Any]:
        return {"disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
                "noise": None if self.noise is None else self.noise.to_dict(), "delay_samples": int(self.delay_samples)}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Environment:
        """The inverse of :meth:`to_dict` (as a result's ``meta["environment"]`` records it)."""
        return from_table(cls, d, {"disturbance": Disturbance.from_dict, "noise": MeasurementNoise.from_dict})


NO_ENVIRONMENT = Environment()


@kernel(refcounts=False)
def add_disturbance(dp: np.ndarray, t: float, tau: np.ndarray) -> None:
    """tau += d(t) for a packed :class:`Disturbance` ``dp = [K, offset (m), A, w, p]`` [N m]."""
    m = tau.shape[0]
    K = int(dp[0])
    a0 = 1 + m
    w0 = a0 + m * K
    p0 = w0 + m * K
    for i in range(m):
        x = dp[1 + i]
        for k in range(K):
            x += dp[a0 + i * K + k] * np.sin(dp[w0 + i * K + k] * t + dp[p0 + i * K + k])
        tau[i] += x
