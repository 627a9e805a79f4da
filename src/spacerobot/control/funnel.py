"""The error funnel: switching function xi(t) (eq. 11), bounds Y_l(t), Y_u(t), barrier eta (eq. 12, reading A).

This module is the funnel alone (the :class:`Funnel` configuration and its compiled kernels); the pieces of the
funnel *laws* MBFT and NNFT share (virtual control, parameter prefix, common base class) are in
control/funnel_law.py.

Everything on the differentiated path is written so that it compiles for ``complex128`` as well as
``float64`` (no ``abs()`` of a differentiated quantity, no conjugation, branches chosen on real parts): the
virtual control alpha and its exact time derivative are obtained together from one complex evaluation of
:func:`funnel_point` (complex-step differentiation, spec section 5, docs/derivation.md section 5).

Per joint i (docs/derivation.md section 4)::

    theta   = pi (Ts - t) / (2 Ts)
    xi      = exp(-tan(theta)^(2n) / (2 sigma^(2n)))   0 < t < Ts;   0 for t <= 0;   1 for t >= Ts
    Y_l     = lower_offset + lower_amplitude sin(frequency t),   Y_u likewise          [rad]
    kappa   = xi e1,   g = (Y_l + kappa)(Y_u - kappa)   (feasible iff g > 0, i.e. -Y_l < kappa < Y_u)
    eta     = Y_l Y_u e1 / g
    rho = d eta/d e1,  phi = d eta/d xi,  eps = -d eta/d Y_u,  vs = d eta/d Y_l
    eta_dot = rho e1_dot + phi xi_dot - eps Y_u_dot + vs Y_l_dot

Packed layout (10 numbers per joint, joint-major)::

    fp[10 i : 10 i + 10] = [Ts, sigma, order, lower_offset, lower_amplitude, upper_offset, upper_amplitude,
                            frequency, t_cut, kcoef]

with ``kcoef = 1/(2 sigma^(2n))`` and ``t_cut`` the time below which xi < exp(-700) (set to 0).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .._equality import ByValue
from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, check_keywords, frozen, vector
from ..errors import ConfigError

FUNNEL_STRIDE = 10  #: packed numbers per joint
#: complex-step size [-]; Im f(x + i h)/h = f'(x) + O(h^2), exact to rounding for any h this small
CS_STEP = 1e-30
#: xi is set to 0 when -log(xi) = tan^(2n)/(2 sigma^(2n)) exceeds this (exp(-700) ~ 1e-304)
LOG_CUTOFF = 700.0
_LOG_CUTOFF_LOG = math.log(LOG_CUTOFF)
_LOG2 = math.log(2.0)


# -- compiled scalar kernels (float64 or complex128) -----------------------------------------------------


@kernel
def switching(t, Ts, sigma, order):
    """(xi, xi_dot) of eq. (11) at time ``t`` [s] (float or complex); ``order`` = n (integer-valued float).

    Evaluated in log space: the cutoff test uses ``log(-log xi) = 2n log|tan theta| - log 2 - 2n log sigma``
    in real arithmetic, so tan(pi/2) ~ 1.6e16, overflow of tan^(2n) and the NaN of inf * 0 never happen.
    Branches are taken on ``t.real``, so a complex argument gives the exact complex-step derivative.
    """
    zero = 0.0 * t
    tr = t.real
    if tr <= 0.0:
        return zero, zero
    if tr >= Ts:
        return zero + 1.0, zero
    n = int(order)
    theta = (np.pi / (2.0 * Ts)) * (Ts - t)
    tt = np.tan(theta)
    ttr = tt.real
    if ttr > 0.0:
        loglog = 2.0 * n * np.log(ttr) - _LOG2 - 2.0 * n * np.log(sigma)
        if loglog > _LOG_CUTOFF_LOG:
            return zero, zero
    p = tt * tt
    pn1 = zero + 1.0  # tan^(2n-2)
    for _ in range(n - 1):
        pn1 = pn1 * p
    s2n = sigma ** (2 * n)
    L = -(pn1 * p) / (2.0 * s2n)
    xi = np.exp(L)
    xi_dot = xi * (n * np.pi) * (pn1 * tt) * (1.0 + p) / (2.0 * Ts * s2n)
    return xi, xi_dot


@kernel(inline="always")
def switching_jet(t, Ts, order, t_cut, kcoef):
    """(xi, xi_dot, xi_ddot) at real t [s, 1/s, 1/s^2]: the fast path used by the compiled laws.

    ``t_cut`` (packed) is where ``-log xi = kcoef tan^(2n)`` reaches LOG_CUTOFF: below it xi = 0 to
    double precision. With T = tan(theta), a = pi/(2 Ts), k = kcoef = 1/(2 sigma^(2n))::

        L'  = 2 n k a T^(2n-1) (1 + T^2),     xi'  = xi L'
        L'' = -2 n k a^2 ((2n-1) T^(2n-2) + (2n+1) T^(2n)) (1 + T^2),   xi'' = xi (L'^2 + L'')

    tests/test_funnel.py checks xi' and xi'' against complex-step derivatives of :func:`switching`.
    """
    if t >= Ts:
        return 1.0, 0.0, 0.0
    if t <= t_cut or t <= 0.0:
        return 0.0, 0.0, 0.0
    n = int(order)
    a = np.pi / (2.0 * Ts)
    T = np.tan(a * (Ts - t))
    p = T * T
    p1 = 1.0  # T^(2n-2)
    for _ in range(n - 1):
        p1 *= p
    pn = p1 * p
    xi = np.exp(-kcoef * pn)
    sec2 = 1.0 + p
    dL = 2.0 * n * kcoef * a * p1 * T * sec2
    ddL = -2.0 * n * kcoef * a * a * ((2.0 * n - 1.0) * p1 + (2.0 * n + 1.0) * pn) * sec2
    return xi, xi * dL, xi * (dL * dL + ddL)


@kernel
def bounds_at(fp, i, t):
    """(Y_l, Y_u, Y_l_dot, Y_u_dot) of joint i at time ``t`` (float or complex) [rad, rad/s]."""
    b = FUNNEL_STRIDE * i
    w = fp[b + 7]
    s = np.sin(w * t)
    c = np.cos(w * t)
    return (fp[b + 3] + fp[b + 4] * s, fp[b + 5] + fp[b + 6] * s, fp[b + 4] * w * c, fp[b + 6] * w * c)


@kernel(inline="always")
def _recip(z):
    """1/z for complex z, written out (exact reciprocal, cheaper than Numba's scaled complex division)."""
    d = z.real * z.real + z.imag * z.imag
    return complex(z.real / d, -z.imag / d)


@kernel(inline="always")
def _sqrt_cs(z):
    """sqrt(z) for z = x + i y with |y| << x (a complex-step argument): sqrt(x) + i y/(2 sqrt(x)).

    Exact to rounding when y = O(h) with h = CS_STEP (the neglected term is O(y^2/x^(3/2))).
    """
    r = np.sqrt(z.real)
    return complex(r, 0.5 * z.imag / r)


@kernel(inline="always")
def barrier(e, xi, Yl, Yu):
    """Barrier eq. (12), reading A, and its exact partials: (g, eta, rho, phi, eps, vs) (complex arguments).

    ``g = (Y_l + kappa)(Y_u - kappa)``; the caller must treat ``g.real <= 0`` as outside the feasible set
    (eta changes sign there, so it must never be used).
    """
    kappa = xi * e
    a = Yl + kappa
    b = Yu - kappa
    g = a * b
    ig = _recip(g)
    ig2 = ig * ig
    YY = Yl * Yu
    eta = YY * e * ig
    rho = YY * (YY + kappa * kappa) * ig2
    phi = YY * e * e * (Yl - Yu + 2.0 * kappa) * ig2
    eps = Yl * kappa * e * a * ig2
    vs = Yu * kappa * e * b * ig2
    return g, eta, rho, phi, eps, vs


@kernel(inline="always")
def funnel_time_part(p, b, t):
    """The t-only primitives of one joint (its 10 packed numbers at ``p[b:b+10]``) at real time t:
    ``(xi, xi_dot, xi_ddot, sin(w t), cos(w t))``."""
    xi, dxi, ddxi = switching_jet(t, p[b], p[b + 2], p[b + 8], p[b + 9])
    w = p[b + 7]
    return xi, dxi, ddxi, np.sin(w * t), np.cos(w * t)


@kernel(inline="always")
def same_time_part(p, b, a) -> bool:
    """True if joints at ``p[b:]`` and ``p[a:]`` have the same t-only primitives (Ts, order, frequency, t_cut,
    kcoef equal), so that :func:`funnel_time_part` of one is that of the other, bit for bit."""
    return (p[b] == p[a] and p[b + 2] == p[a + 2] and p[b + 7] == p[a + 7] and p[b + 8] == p[a + 8]
            and p[b + 9] == p[a + 9])


@kernel(inline="always")
def funnel_point_at(p, b, xi, dxi, ddxi, sn, cs, e, de):
    """:func:`funnel_point` with the t-only primitives given (from :func:`funnel_time_part`)."""
    h = CS_STEP
    w = p[b + 7]
    la = p[b + 4]
    ua = p[b + 6]
    Yl = complex(p[b + 3] + la * sn, h * la * w * cs)
    Yu = complex(p[b + 5] + ua * sn, h * ua * w * cs)
    dYl = complex(la * w * cs, -h * la * w * w * sn)
    dYu = complex(ua * w * cs, -h * ua * w * w * sn)
    g, eta, rho, phi, eps, vs = barrier(complex(e, h * de), complex(xi, h * dxi), Yl, Yu)
    drift = -phi * complex(dxi, h * ddxi) + eps * dYu - vs * dYl
    return g, eta, rho, drift


@kernel(inline="always")
def funnel_point(p, b, t, e, de):
    """One joint (its 10 packed numbers at ``p[b:b+10]``) at real time t, error e and error rate de,
    complex-stepped along (1, de): returns complex (g, eta, rho, drift) evaluated at (t + i h, e + i h de).

    ``drift = -phi xi_dot + eps Y_u_dot - vs Y_l_dot``, so that ``eta_dot = rho e1_dot - drift``: the part of
    eta_dot that the virtual control must cancel (it appears in alpha with a plus sign). The t-only primitives
    (xi, xi_dot, the bounds and their rates) enter through their first-order complex extensions
    ``f(t + i h) = f(t) + i h f'(t)`` (exact to rounding for h = CS_STEP); everything after is complex
    arithmetic, so Im(.)/h is the exact directional derivative.
    """
    xi, dxi, ddxi, sn, cs = funnel_time_part(p, b, t)
    return funnel_point_at(p, b, xi, dxi, ddxi, sn, cs, e, de)


@kernel
def _switching_many(fp, ts, out_xi, out_dxi) -> None:
    m = out_xi.shape[1]
    for k in range(ts.shape[0]):
        for i in range(m):
            b = FUNNEL_STRIDE * i
            xi, dxi = switching(ts[k], fp[b], fp[b + 1], fp[b + 2])
            out_xi[k, i] = xi
            out_dxi[k, i] = dxi


@kernel
def _barrier_many(fp, ts, E, out) -> None:
    """out[:, :, 0..9] = g, eta, rho, phi, eps, vs, xi, xi_dot, Yl, Yu for each (t_k, e_k)."""
    m = E.shape[1]
    for k in range(ts.shape[0]):
        for i in range(m):
            b = FUNNEL_STRIDE * i
            xi, dxi = switching(ts[k], fp[b], fp[b + 1], fp[b + 2])
            Yl, Yu, _, _ = bounds_at(fp, i, ts[k])
            g, eta, rho, phi, eps, vs = barrier(complex(E[k, i], 0.0), complex(xi, 0.0), complex(Yl, 0.0),
                                                complex(Yu, 0.0))
            r = out[k, i]
            r[0], r[1], r[2], r[3], r[4], r[5] = g.real, eta.real, rho.real, phi.real, eps.real, vs.real
            r[6], r[7], r[8], r[9] = xi, dxi, Yl, Yu


# -- Python configuration --------------------------------------------------------------------------------


class BarrierValues(NamedTuple):
    """Barrier quantities at given (t, e1), each of shape (len(t), m)."""

    g: np.ndarray  #: (Y_l + kappa)(Y_u - kappa); feasible iff > 0 [rad^2]
    eta: np.ndarray  #: barrier [rad]
    rho: np.ndarray  #: d eta / d e1 [-]
    phi: np.ndarray  #: d eta / d xi [rad]
    eps: np.ndarray  #: -d eta / d Y_u [-]
    vs: np.ndarray  #: d eta / d Y_l [-]
    xi: np.ndarray  #: switching function [-]
    xi_dot: np.ndarray  #: its derivative [1/s]
    Yl: np.ndarray  #: lower bound [rad]
    Yu: np.ndarray  #: upper bound [rad]


_FIELDS = ("Ts", "sigma", "order", "lower_offset", "lower_amplitude", "upper_offset", "upper_amplitude",
           "frequency")


@check_keywords
@dataclass(frozen=True, eq=False)
class Funnel(ByValue):
    """The prescribed-performance funnel of the paper: switching function xi(t) and sinusoidal bounds.

    Every parameter is a scalar (all joints) or a per-joint vector. After ``Ts`` the error must satisfy
    ``-Y_l(t) < e1 < Y_u(t)`` with ``Y_l = lower_offset + lower_amplitude sin(frequency t)`` and
    ``Y_u = upper_offset + upper_amplitude sin(frequency t)`` [rad].

    Args:
        Ts: time at which the constraint is fully imposed [s], > 0.
        sigma: switching-function constant [-], > 0 (a *smaller* sigma delays and steepens the rise, the
            opposite of the paper's Remark 1; half-rise time Ts (1 - 2/pi atan(sigma (2 ln 2)^(1/2n)))).
        order: n in eq. (11), an integer >= 1. xi is C^(2n-1) at Ts; with order 1, xi_ddot (hence alpha_dot
            and the MBFT torque) jumps at Ts, so a warning is issued. Default 3.
        lower_offset, lower_amplitude, upper_offset, upper_amplitude: bound parameters [rad]; each offset
            must exceed the magnitude of its amplitude so the bound stays positive at all times.
        frequency: angular frequency of both bounds [rad/s].
    """

    Ts: float | np.ndarray
    sigma: float | np.ndarray
    order: int | np.ndarray
    lower_offset: float | np.ndarray
    lower_amplitude: float | np.ndarray
    upper_offset: float | np.ndarray
    upper_amplitude: float | np.ndarray
    frequency: float | np.ndarray

    def __init__(self, Ts: ArrayLike = 15.0, sigma: ArrayLike = 0.5, order: ArrayLike = 3,
                 lower_offset: ArrayLike = 0.1, lower_amplitude: ArrayLike = 0.025, upper_offset: ArrayLike = 0.1,
                 upper_amplitude: ArrayLike = 0.02, frequency: ArrayLike = 1.0) -> None:
        vals = dict(zip(_FIELDS, (Ts, sigma, order, lower_offset, lower_amplitude, upper_offset,
                                  upper_amplitude, frequency), strict=True))
        arrs = {k: vector(k, v) for k, v in vals.items()}
        size = max(a.shape[0] for a in arrs.values())
        for k, a in arrs.items():
            if a.shape[0] not in (1, size):
                raise ConfigError(f"funnel parameter {k} has {a.shape[0]} entries but another has {size}; "
                                  "give scalars or vectors of one common length")
        for k in ("Ts", "sigma"):
            if np.any(arrs[k] <= 0):
                raise ConfigError(f"{k} must be > 0 in every entry, got {arrs[k].tolist()}")
        o = arrs["order"]
        if np.any(o < 1) or np.any(o != np.round(o)):
            raise ConfigError(f"order must be an integer >= 1, got {o.tolist()}")
        if np.any(o > 50):
            raise ConfigError(f"order must be <= 50 (tan^(2n) is evaluated directly), got {o.tolist()}")
        if np.any(o == 1):
            warnings.warn("Funnel order = 1: xi is only C^1 at Ts, so xi_ddot, alpha_dot and the MBFT torque "
                          "jump at t = Ts; choose order >= 2 (default 3)", stacklevel=2)
        for side in ("lower", "upper"):
            off, amp = arrs[f"{side}_offset"], arrs[f"{side}_amplitude"]
            bad = np.nonzero(np.broadcast_to(off, size) <= np.abs(np.broadcast_to(amp, size)))[0]
            if bad.size:
                j = int(bad[0])
                raise ConfigError(
                    f"{side} bound must stay positive: {side}_offset = {np.broadcast_to(off, size)[j]} must "
                    f"exceed |{side}_amplitude| = {abs(np.broadcast_to(amp, size)[j])} (entry {j}); a bound that "
                    "reaches 0 closes the funnel and the barrier becomes infinite")
        for k, a in arrs.items():
            if a.shape[0] == 1:  # scalars stay plain numbers (readable, formattable)
                object.__setattr__(self, k, int(a[0]) if k == "order" else float(a[0]))
            else:
                object.__setattr__(self, k, a.astype(np.int64) if k == "order" else a)

    @classmethod
    @check_call_keywords
    def paper(cls) -> Funnel:
        """The paper's funnel: Ts = 15 s, sigma = 0.5, n = 3, Y_l = 0.1 + 0.025 sin t, Y_u = 0.1 + 0.02 sin t."""
        return cls()

    # -- sizes and packing ------------------------------------------------------------------------------
    def _arr(self, k: str) -> np.ndarray:
        return np.atleast_1d(np.asarray(getattr(self, k), dtype=np.float64))

    @property
    def size(self) -> int:
        """1 if every parameter is a scalar, else the common per-joint length."""
        return max(self._arr(k).shape[0] for k in _FIELDS)

    def check_compatible(self, m: int) -> None:
        if self.size not in (1, m):
            raise ConfigError(f"funnel has per-joint parameters of length {self.size}, the robot has {m} "
                              "coordinates")

    def pack(self, m: int) -> np.ndarray:
        """10 numbers per joint (see the module docstring)."""
        self.check_compatible(m)
        cols = [np.broadcast_to(self._arr(k), m) for k in _FIELDS]
        Ts, sigma, n = cols[0], cols[1], cols[2]
        kcoef = 1.0 / (2.0 * sigma ** (2 * n))
        t_cut = Ts * (1.0 - (2.0 / np.pi) * np.arctan((LOG_CUTOFF / kcoef) ** (1.0 / (2 * n))))
        cols += [t_cut, kcoef]
        return np.ascontiguousarray(np.stack(cols, axis=1).ravel(), dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k in _FIELDS
                for v in (getattr(self, k),)}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Funnel:
        unknown = set(d) - set(_FIELDS)
        if unknown:
            raise ConfigError(f"unknown funnel parameter(s) {sorted(unknown)}; expected {list(_FIELDS)}")
        return cls(**d)

    def _m(self, m: int | None) -> int:
        return self.size if m is None else m

    # -- evaluation (Python API over the compiled kernels) -----------------------------------------------
    def _times(self, t: ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=np.float64)))

    def _squeeze(self, a: np.ndarray, m: int | None) -> np.ndarray:
        return a[:, 0] if (m is None and self.size == 1) else a

    @check_call_keywords
    def xi(self, t: ArrayLike, m: int | None = None) -> np.ndarray:
        """xi(t) [-]: shape (len(t),) for a scalar funnel, else (len(t), m)."""
        ts = self._times(t)
        k = self._m(m)
        xi, dxi = np.empty((ts.shape[0], k)), np.empty((ts.shape[0], k))
        _switching_many(self.pack(k), ts, xi, dxi)
        return self._squeeze(xi, m)

    @check_call_keywords
    def xi_dot(self, t: ArrayLike, m: int | None = None) -> np.ndarray:
        """d xi/dt [1/s], shaped like :meth:`xi`."""
        ts = self._times(t)
        k = self._m(m)
        xi, dxi = np.empty((ts.shape[0], k)), np.empty((ts.shape[0], k))
        _switching_many(self.pack(k), ts, xi, dxi)
        return self._squeeze(dxi, m)

    @check_call_keywords
    def bounds(self, t: ArrayLike, m: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(Y_l(t), Y_u(t)) [rad], each of shape (len(t),) for a scalar funnel, else (len(t), m)."""
        ts = self._times(t)[:, None]
        k = self._m(m)
        p = self.pack(k).reshape(k, FUNNEL_STRIDE)
        s = np.sin(p[:, 7] * ts)
        lo = p[:, 3] + p[:, 4] * s
        up = p[:, 5] + p[:, 6] * s
        return self._squeeze(lo, m), self._squeeze(up, m)

    @check_call_keywords
    def contains(self, t: ArrayLike, e: ArrayLike) -> np.ndarray:
        """Boolean array, True where ``-Y_l(t) < e < Y_u(t)``; e has shape (len(t), m) (or (len(t),)).

        The constraint is only imposed for t >= Ts: mask with ``t >= funnel.Ts`` when judging a run.
        """
        ts = self._times(t)
        ea = np.asarray(e, dtype=np.float64)
        m = 1 if ea.ndim == 1 else ea.shape[1]
        lo, up = self.bounds(ts, m)
        if ea.ndim == 1:
            lo, up = lo[:, 0], up[:, 0]
        return (ea > -lo) & (ea < up)

    @check_call_keywords
    def barrier(self, t: ArrayLike, e: ArrayLike) -> BarrierValues:
        """Barrier quantities at each (t_k, e_k); ``e`` has shape (len(t), m)."""
        ts = self._times(t)
        E = np.ascontiguousarray(np.atleast_2d(np.asarray(e, dtype=np.float64)))
        if E.shape[0] != ts.shape[0]:
            raise ConfigError(f"e has {E.shape[0]} rows but t has {ts.shape[0]} entries")
        out = np.empty((ts.shape[0], E.shape[1], 10))
        _barrier_many(self.pack(E.shape[1]), ts, E, out)
        return BarrierValues(*(out[:, :, j] for j in range(10)))

    @check_call_keywords
    def half_rise_time(self) -> np.ndarray:
        """t at which xi = 1/2 [s]: Ts (1 - (2/pi) atan(sigma (2 ln 2)^(1/(2n))))."""
        n, Ts, sg = self._arr("order"), self._arr("Ts"), self._arr("sigma")
        return frozen(Ts * (1.0 - (2.0 / np.pi) * np.arctan(sg * (2.0 * np.log(2.0)) ** (1.0 / (2 * n)))))

    @property
    def Ts_max(self) -> float:
        """The latest Ts over the joints [s] (after it every joint is constrained)."""
        return float(np.max(self._arr("Ts")))

    def __repr__(self) -> str:
        return "Funnel(" + ", ".join(f"{k}={v}" for k, v in self.to_dict().items()) + ")"
