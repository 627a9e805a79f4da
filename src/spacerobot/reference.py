"""Reference trajectories q_d(t) with exact first and second derivatives.

Each reference packs into one float64 array ``[kind, m, ...]`` evaluated by the compiled
:func:`reference_into`. Kinds:

* :class:`SumOfSines` (kind 0): ``q_d,i = offset_i + sum_k A_ik sin(w_ik t + p_ik)``; :func:`Sinusoid` and
  :func:`SumOfSines.paper` (``q_d = sin t`` on every coordinate) are special cases.
* :class:`Quintic` (kind 1): a rest-to-rest point-to-point move from ``start`` to ``goal`` over
  ``[t_start, t_end]`` with the 10-15-6 quintic, held before and after.
* :class:`Sampled` (kind 2): a table of samples interpolated by a C2 cubic spline (SciPy's ``CubicSpline``
  coefficients evaluated in the kernel), with the spline's exact derivatives.
* :class:`QuinticHermite` (kind 3): nodes at evenly spaced times with q, dq and ddq given at each, joined by the
  quintic Hermite polynomial that matches all three at both ends of every interval (C2, exact derivatives of the
  interpolant); the joint-space form of a task-space reference (:mod:`spacerobot.task_space`).

Units: rad, rad/s, rad/s^2 and s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import types

from ._equality import ByValue, generic_to_dict_for_users
from ._jit import kernel
from ._validate import (
    ArrayLike,
    check_call_keywords,
    check_keywords,
    finite_scalar,
    float_array,
    from_table,
    frozen,
    positive_scalar,
    vector,
)
from .errors import ConfigError

KIND_SINES, KIND_QUINTIC, KIND_SAMPLED, KIND_HERMITE = 0, 1, 2, 3


class Reference(ByValue):
    """Base class: a reference knows its size (or broadcasts) and packs itself for its compiled kernel.

    A subclass sets ``kernel``, a compiled function with :data:`REFERENCE_SIGNATURE` that evaluates the packed
    array ``pack(m)`` at a time t; the simulator's driver receives it as a first-class function.
    """

    kernel: ClassVar[Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        generic_to_dict_for_users(cls, Reference)

    def pack(self, m: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Every dataclass field as plain data, with ``"type"`` the class's import path ``"module:Class"`` (a
        user's reference; the built-in ones write their short type): what a result's ``meta`` records, and what
        :meth:`from_dict` and :func:`spacerobot.reference_from_dict` read back."""
        out: dict[str, Any] = {"type": f"{type(self).__module__}:{type(self).__qualname__}"}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Reference:
        """The inverse of :meth:`to_dict` (its ``"type"`` aside): the entries as keyword arguments. A class whose
        constructor does not take its fields by name needs its own ``to_dict`` and ``from_dict``."""
        try:
            return from_table(cls, {k: v for k, v in d.items() if k != "type"})
        except ConfigError as exc:
            if "keyword" not in str(exc) and "missing" not in str(exc):
                raise
            raise ConfigError(f"{exc} (a reference class whose constructor does not take its fields by name needs "
                              "its own to_dict and from_dict)") from None

    def duration_limit(self) -> float:
        """Largest t [s] at which the reference is defined (inf unless sampled)."""
        return np.inf

    def evaluate(self, t: ArrayLike, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, dq_d, ddq_d) at times ``t`` (shape (len(t), m) each)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        p = self.pack(m)
        out = np.empty((3, ts.shape[0], m))
        _evaluate_many(p, ts, out)
        return out[0], out[1], out[2]


def _array(name: str, value: ArrayLike) -> np.ndarray:
    """``value`` as an at-least-1-d float64 array, or a ConfigError naming the parameter (a boolean or a string
    is not a number)."""
    return np.atleast_1d(float_array(name, value, "a number or an array of numbers"))


def _per_joint(name: str, a: np.ndarray, m: int) -> np.ndarray:
    if a.shape[0] == 1:
        return np.full(m, a[0])
    if a.shape[0] != m:
        raise ConfigError(f"{name} has {a.shape[0]} entries, the robot has {m} coordinates")
    return np.asarray(a)


@check_keywords
@dataclass(frozen=True, eq=False)
class SumOfSines(Reference):
    """``q_d,i(t) = offset_i + sum_k amplitude[i,k] sin(frequency[i,k] t + phase[i,k])``.

    Arrays have shape (m, K) or (K,) (the same terms for every coordinate); ``offset`` is (m,) or a scalar.
    Frequencies are in rad/s.
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    offset: np.ndarray

    def __init__(
        self, amplitude: ArrayLike, frequency: ArrayLike, phase: ArrayLike = 0.0, offset: ArrayLike = 0.0
    ) -> None:
        A, W, P = (_array(name, a) for name, a in (("amplitude", amplitude), ("frequency", frequency),
                                                    ("phase", phase)))
        try:
            shape = np.broadcast_shapes(A.shape, W.shape, P.shape) if A.ndim <= 2 else None
        except ValueError:
            raise ConfigError(f"amplitude, frequency and phase must have broadcastable shapes, got "
                              f"{A.shape}, {W.shape} and {P.shape}") from None
        if shape is None or len(shape) > 2:
            raise ConfigError("amplitude, frequency and phase must be arrays of shape (K,) or (m, K)")
        for name, a in (("amplitude", A), ("frequency", W), ("phase", P)):
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"{name} must be finite, got {a.tolist()}")
        if np.any(np.broadcast_to(W, shape) < 0):
            raise ConfigError("frequency must be >= 0 (rad/s); use the phase for a sign change")
        object.__setattr__(self, "amplitude", frozen(np.broadcast_to(A, shape)))
        object.__setattr__(self, "frequency", frozen(np.broadcast_to(W, shape)))
        object.__setattr__(self, "phase", frozen(np.broadcast_to(P, shape)))
        object.__setattr__(self, "offset", vector("offset", offset))

    @classmethod
    @check_call_keywords
    def paper(cls) -> SumOfSines:
        """The paper's reference: ``q_d = sin t`` on the base attitude and both joints."""
        return cls(1.0, 1.0)

    def pack(self, m: int) -> np.ndarray:
        def rows(name: str, a: np.ndarray) -> np.ndarray:
            if a.ndim == 1:
                return np.tile(a, (m, 1))
            if a.shape[0] == 1:
                return np.tile(a[0], (m, 1))
            if a.shape[0] != m:
                raise ConfigError(f"{name} has {a.shape[0]} rows, the robot has {m} coordinates")
            return np.asarray(a)

        A, W, P = rows("amplitude", self.amplitude), rows("frequency", self.frequency), rows("phase", self.phase)
        K = A.shape[1]
        off = _per_joint("offset", self.offset, m)
        return np.concatenate([[KIND_SINES, m, K], off, A.ravel(), W.ravel(), P.ravel()]).astype(np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "sum_of_sines",
            "amplitude": self.amplitude.tolist(),
            "frequency": self.frequency.tolist(),
            "phase": self.phase.tolist(),
            "offset": self.offset.tolist(),
        }


@check_call_keywords
def Sinusoid(amplitude: ArrayLike = 1.0, frequency: ArrayLike = 1.0, phase: ArrayLike = 0.0,
             offset: ArrayLike = 0.0) -> SumOfSines:
    """A single sinusoid per coordinate (vectors of length m or scalars): ``offset + A sin(w t + p)``."""
    col = [_array(n, a)[:, None] for n, a in (("amplitude", amplitude), ("frequency", frequency), ("phase", phase))]
    return SumOfSines(col[0], col[1], col[2], offset)


@check_keywords
@dataclass(frozen=True, eq=False)
class Quintic(Reference):
    """Rest-to-rest move from ``start`` to ``goal`` [rad] between ``t_start`` and ``t_end`` [s]."""

    start: np.ndarray
    goal: np.ndarray
    t_start: float
    t_end: float

    def __init__(self, start: ArrayLike, goal: ArrayLike, t_end: float, t_start: float = 0.0) -> None:
        s = vector("start", start)
        g = vector("goal", goal)
        t0 = finite_scalar("t_start", t_start)
        if t0 < 0.0:
            raise ConfigError(f"t_start must be >= 0, got {t_start!r}")
        t1 = finite_scalar("t_end", t_end)
        if t1 <= t0:
            raise ConfigError(f"t_end = {t1} must be after t_start = {t0}")
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "goal", g)
        object.__setattr__(self, "t_start", t0)
        object.__setattr__(self, "t_end", t1)

    def pack(self, m: int) -> np.ndarray:
        s = _per_joint("start", self.start, m)
        g = _per_joint("goal", self.goal, m)
        return np.concatenate([[KIND_QUINTIC, m, self.t_start, self.t_end], s, g]).astype(np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "quintic", "start": self.start.tolist(), "goal": self.goal.tolist(),
                "t_start": self.t_start, "t_end": self.t_end}


@check_keywords
@dataclass(frozen=True, eq=False)
class Sampled(Reference):
    """A sampled table ``values[k, i]`` at strictly increasing ``times[k]`` [s], interpolated by a C2 cubic
    spline (``bc_type`` as in ``scipy.interpolate.CubicSpline``; "clamped" starts and ends at rest).

    The table must cover the run: ``times[0] <= 0`` (checked here) and ``times[-1] >= t_final`` (checked by
    ``simulate``), so the spline is never extrapolated."""

    times: np.ndarray
    values: np.ndarray
    bc_type: str

    def __init__(self, times: ArrayLike, values: ArrayLike, bc_type: str = "not-a-knot") -> None:
        t = vector("times", times)
        v = _array("values", values)
        if v.ndim == 1:
            v = v[:, None]
        if v.ndim != 2 or v.shape[0] != t.shape[0]:
            raise ConfigError(f"values must have one row per time ({t.shape[0]}), got shape {v.shape}")
        if t.shape[0] < 4:
            raise ConfigError("a sampled reference needs at least 4 samples")
        if np.any(np.diff(t) <= 0):
            raise ConfigError("times must be strictly increasing")
        if t[0] > 0.0:
            # simulations start at t = 0; before the first sample the spline would be extrapolated silently
            raise ConfigError(f"times must start at or before t = 0 s (simulations start there), got {t[0]}")
        if not np.all(np.isfinite(v)):
            raise ConfigError("values must be finite")
        if bc_type not in ("not-a-knot", "clamped", "natural"):
            raise ConfigError(f"bc_type must be 'not-a-knot', 'clamped' or 'natural', got {bc_type!r}")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", frozen(v))
        object.__setattr__(self, "bc_type", bc_type)

    def duration_limit(self) -> float:
        return float(self.times[-1])

    def pack(self, m: int) -> np.ndarray:
        vals = self.values
        if vals.shape[1] == 1:
            vals = np.tile(vals, (1, m))
        elif vals.shape[1] != m:
            raise ConfigError(f"values has {vals.shape[1]} columns, the robot has {m} coordinates")
        from scipy.interpolate import CubicSpline  # imported here: SciPy's interpolate costs ~0.3 s at import

        with np.errstate(all="ignore"):  # samples far too close overflow: refused just below
            cs = CubicSpline(self.times, vals, bc_type=self.bc_type, axis=0)
        if not np.all(np.isfinite(cs.c)):  # samples 1e-300 s apart: a NaN reference, blamed on the command
            gap = float(np.diff(self.times).min())
            raise ConfigError(f"the cubic spline through the samples is not finite (samples {gap:g} s apart): "
                              "space the times further")
        _warn_overshoot(cs, self.times, vals)
        nk = self.times.shape[0]
        # coefficients c[p, k, i], p = 0..3 for (x - x_k)^(3-p)
        return np.concatenate([[KIND_SAMPLED, m, nk], self.times, cs.c.ravel()]).astype(np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "sampled", "times": self.times.tolist(), "values": self.values.tolist(),
                "bc_type": self.bc_type}


#: a spline that leaves its samples' range by more than this fraction of the range (per coordinate) is warned of
OVERSHOOT_FRACTION = 0.1


def _warn_overshoot(cs: Any, times: np.ndarray, vals: np.ndarray) -> None:
    """Warn when the spline swings well outside its samples: a step in the table (two samples 1 ms apart among
    1 s ones) made a not-a-knot spline through values in [0, 1] reach 74,332 rad, and the run said ok.

    Each piece's extremes are exact: its ends (the samples) and the roots of its derivative inside the interval.
    """
    c0, c1, c2, c3 = cs.c  # piece k, coordinate i: c0 x^3 + c1 x^2 + c2 x + c3 for x in [0, h_k]
    h = np.diff(times)[:, None]
    with np.errstate(all="ignore"):
        disc = np.sqrt(np.maximum(c1 * c1 - 3.0 * c0 * c2, 0.0))
        roots = [(-c1 + disc) / (3.0 * c0), (-c1 - disc) / (3.0 * c0), -c2 / (2.0 * c1)]  # cubic, cubic, quadratic
    y = [vals]
    for x in roots:
        x = np.where(np.isfinite(x) & (x > 0.0) & (x < h), x, 0.0)  # outside the piece: its start, a sample
        y.append(((c0 * x + c1) * x + c2) * x + c3)
    y = np.concatenate(y, axis=0)
    lo, hi = vals.min(axis=0), vals.max(axis=0)
    span = np.maximum(hi - lo, 1e-3)  # rad: a constant column is judged against 1 mrad
    out = np.maximum(y.max(axis=0) - hi, lo - y.min(axis=0)) / span
    i = int(np.argmax(out))
    if out[i] > OVERSHOOT_FRACTION:
        import warnings

        warnings.warn(f"the sampled reference's cubic spline leaves the samples' range [{lo[i]:.6g}, {hi[i]:.6g}] "
                      f"of coordinate {i} by {out[i] * span[i]:.3g} ({out[i]:.3g} times its width): samples much "
                      "closer together than their neighbours (a step) make a cubic spline swing; space them evenly, "
                      "or give a smooth table", UserWarning, stacklevel=4)


@check_keywords
@dataclass(frozen=True, eq=False)
class QuinticHermite(Reference):
    """Nodes ``t_k = t0 + k dt`` (k = 0..K-1) with ``q[k]`` [rad], ``dq[k]`` [rad/s] and ``ddq[k]`` [rad/s^2]
    (each (K, m)), joined on every interval by the quintic polynomial matching q, dq and ddq at both ends.

    The result is C2 and its derivatives are the interpolant's own (exact, no finite differences); before
    ``t0`` it holds ``q[0]`` at rest and after the last node ``q[-1]`` at rest, so the nodes should start and end
    at rest (``dq = ddq = 0``) for the reference to stay C2 there (checked: a ConfigError otherwise). Between
    nodes the interpolation error of a smooth q(t) is ~ dt^6 |q^(6)| / 10^5.
    """

    t0: float
    dt: float
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def __init__(self, t0: float, dt: float, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike) -> None:
        start = finite_scalar("t0", t0)
        step = float(positive_scalar("dt", dt))
        arrays = []
        for name, a in (("q", q), ("dq", dq), ("ddq", ddq)):
            x = _array(name, a)
            if x.ndim != 2 or x.shape[0] < 2:
                raise ConfigError(f"{name} must have shape (K, m) with K >= 2 nodes, got {x.shape}")
            if not np.all(np.isfinite(x)):
                raise ConfigError(f"{name} must be finite")
            arrays.append(x)
        if not (arrays[0].shape == arrays[1].shape == arrays[2].shape):
            raise ConfigError(f"q, dq and ddq must have the same shape, got {arrays[0].shape}, {arrays[1].shape} "
                              f"and {arrays[2].shape}")
        scale = max(1.0, float(np.max(np.abs(arrays[1]))), float(np.max(np.abs(arrays[2]))))
        for k, where in ((0, "first"), (-1, "last")):
            if np.max(np.abs(arrays[1][k])) > 1e-9 * scale or np.max(np.abs(arrays[2][k])) > 1e-9 * scale:
                raise ConfigError(f"the {where} node must be at rest (dq = ddq = 0): the reference holds it before "
                                  "the first and after the last node")
        object.__setattr__(self, "t0", start)
        object.__setattr__(self, "dt", step)
        for name, x in zip(("q", "dq", "ddq"), arrays, strict=True):
            object.__setattr__(self, name, frozen(x))

    @property
    def times(self) -> np.ndarray:
        """The node times [s], shape (K,)."""
        return self.t0 + self.dt * np.arange(self.q.shape[0])

    def pack(self, m: int) -> np.ndarray:
        if self.q.shape[1] != m:
            raise ConfigError(f"the nodes have {self.q.shape[1]} coordinates, the robot has {m}")
        return np.concatenate([[KIND_HERMITE, m, self.q.shape[0], self.t0, self.dt],
                               hermite_coefficients(self.dt, self.q, self.dq, self.ddq).ravel()]).astype(np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "quintic_hermite", "t0": self.t0, "dt": self.dt, "q": self.q.tolist(),
                "dq": self.dq.tolist(), "ddq": self.ddq.tolist()}


def hermite_coefficients(dt: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """Coefficients c[k, p, i] (p = 0..5, of x^p with x = t - t_k in [0, dt]) of the quintic on each interval k
    matching q, dq, ddq at both of its ends; shape (K-1, 6, m)."""
    h = dt
    q0, q1 = q[:-1], q[1:]
    v0, v1 = dq[:-1], dq[1:]
    a0, a1 = ddq[:-1], ddq[1:]
    c = np.empty((q0.shape[0], 6, q.shape[1]))
    c[:, 0] = q0
    c[:, 1] = v0
    c[:, 2] = 0.5 * a0
    # the three remaining coefficients solve the end conditions at x = h (the standard closed form)
    d = q1 - q0 - v0 * h - 0.5 * a0 * h * h
    e = v1 - v0 - a0 * h
    f = a1 - a0
    c[:, 3] = (10.0 * d - 4.0 * e * h + 0.5 * f * h * h) / h**3
    c[:, 4] = (-15.0 * d + 7.0 * e * h - f * h * h) / h**4
    c[:, 5] = (6.0 * d - 3.0 * e * h + 0.5 * f * h * h) / h**5
    return c


#: The compiled signature of a reference kernel: ``ref(rp, t, qd, dqd, ddqd) -> 0`` (rp: the packed reference)
REFERENCE_SIGNATURE = types.int64(types.float64[::1], types.float64, types.float64[::1], types.float64[::1],
                                  types.float64[::1])
#: its Numba type as the driver receives it (a first-class function)
REFERENCE_TYPE = types.FunctionType(REFERENCE_SIGNATURE)


@kernel(refcounts=False)
def sines_into(rp: np.ndarray, t: float, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray) -> int:
    """A packed :class:`SumOfSines` at time t [s] into (q_d, dq_d, ddq_d)."""
    m = int(rp[1])
    K = int(rp[2])
    a0 = 3 + m
    w0 = a0 + m * K
    p0 = w0 + m * K
    # coordinates often share a term (the paper: sin t on all three): reuse sin/cos of an argument that
    # equals the previous coordinate's, which removes two thirds of the trigonometric calls there
    last_arg = np.nan
    s = 0.0
    c = 1.0
    for i in range(m):
        x = rp[3 + i]
        dx = 0.0
        ddx = 0.0
        for k in range(K):
            A = rp[a0 + i * K + k]
            w = rp[w0 + i * K + k]
            arg = w * t + rp[p0 + i * K + k]
            if arg != last_arg:
                s = np.sin(arg)
                c = np.cos(arg)
                last_arg = arg
            x += A * s
            dx += A * w * c
            ddx -= A * w * w * s
        qd[i] = x
        dqd[i] = dx
        ddqd[i] = ddx
    return 0


@kernel(refcounts=False)
def quintic_into(rp: np.ndarray, t: float, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray) -> int:
    """A packed :class:`Quintic` at time t [s] into (q_d, dq_d, ddq_d)."""
    m = int(rp[1])
    t0 = rp[2]
    t1 = rp[3]
    T = t1 - t0
    s = (t - t0) / T
    if s <= 0.0:
        p, dp, ddp = 0.0, 0.0, 0.0
    elif s >= 1.0:
        p, dp, ddp = 1.0, 0.0, 0.0
    else:
        p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
        dp = 30.0 * s * s * (1.0 - s) * (1.0 - s) / T
        ddp = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T)
    for i in range(m):
        d = rp[4 + m + i] - rp[4 + i]
        qd[i] = rp[4 + i] + d * p
        dqd[i] = d * dp
        ddqd[i] = d * ddp
    return 0


@kernel(refcounts=False)
def sampled_into(rp: np.ndarray, t: float, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray) -> int:
    """A packed :class:`Sampled` table at time t [s] into (q_d, dq_d, ddq_d)."""
    m = int(rp[1])
    nk = int(rp[2])
    tk = rp[3 : 3 + nk]
    c0 = 3 + nk
    nseg = nk - 1
    # locate the segment (binary search), clamping to the table
    lo = 0
    hi = nseg - 1
    if t >= tk[nk - 1]:
        lo = nseg - 1
    elif t > tk[0]:
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if tk[mid] <= t:
                lo = mid
            else:
                hi = mid - 1
    x = t - tk[lo]
    for i in range(m):
        c3 = rp[c0 + (0 * nseg + lo) * m + i]
        c2 = rp[c0 + (1 * nseg + lo) * m + i]
        c1 = rp[c0 + (2 * nseg + lo) * m + i]
        cc = rp[c0 + (3 * nseg + lo) * m + i]
        qd[i] = ((c3 * x + c2) * x + c1) * x + cc
        dqd[i] = (3.0 * c3 * x + 2.0 * c2) * x + c1
        ddqd[i] = 6.0 * c3 * x + 2.0 * c2
    return 0


@kernel(refcounts=False)
def hermite_into(rp: np.ndarray, t: float, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray) -> int:
    """A packed :class:`QuinticHermite` at time t [s] into (q_d, dq_d, ddq_d); held at rest outside its nodes."""
    m = int(rp[1])
    nk = int(rp[2])
    t0 = rp[3]
    h = rp[4]
    c0 = 5
    nseg = nk - 1
    s = (t - t0) / h
    if s <= 0.0:
        k = 0
        x = 0.0
    elif s >= nseg:
        k = nseg - 1
        x = h
    else:
        k = int(s)
        if k > nseg - 1:
            k = nseg - 1
        x = t - (t0 + k * h)
    base = c0 + k * 6 * m
    outside = s <= 0.0 or s >= nseg
    for i in range(m):
        a0 = rp[base + i]
        a1 = rp[base + m + i]
        a2 = rp[base + 2 * m + i]
        a3 = rp[base + 3 * m + i]
        a4 = rp[base + 4 * m + i]
        a5 = rp[base + 5 * m + i]
        qd[i] = ((((a5 * x + a4) * x + a3) * x + a2) * x + a1) * x + a0
        if outside:
            dqd[i] = 0.0
            ddqd[i] = 0.0
        else:
            dqd[i] = (((5.0 * a5 * x + 4.0 * a4) * x + 3.0 * a3) * x + 2.0 * a2) * x + a1
            ddqd[i] = ((20.0 * a5 * x + 12.0 * a4) * x + 6.0 * a3) * x + 2.0 * a2
    return 0


@kernel(refcounts=False)
def reference_into(rp: np.ndarray, t: float, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray) -> None:
    """Evaluate any built-in packed reference (dispatching on its kind code), for analysis outside the driver."""
    kind = int(rp[0])
    if kind == KIND_SINES:
        sines_into(rp, t, qd, dqd, ddqd)
    elif kind == KIND_QUINTIC:
        quintic_into(rp, t, qd, dqd, ddqd)
    elif kind == KIND_SAMPLED:
        sampled_into(rp, t, qd, dqd, ddqd)
    else:
        hermite_into(rp, t, qd, dqd, ddqd)


@kernel
def _evaluate_many(rp: np.ndarray, ts: np.ndarray, out: np.ndarray) -> None:
    for k in range(ts.shape[0]):
        reference_into(rp, ts[k], out[0, k], out[1, k], out[2, k])


# each reference class names its compiled kernel (REFERENCE_SIGNATURE); the driver receives it as a function
SumOfSines.kernel = staticmethod(sines_into)
Quintic.kernel = staticmethod(quintic_into)
Sampled.kernel = staticmethod(sampled_into)
QuinticHermite.kernel = staticmethod(hermite_into)
