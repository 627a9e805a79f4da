"""What the two funnel laws, MBFT (control/mbft.py) and NNFT (control/nnft.py), share: one mechanism, no copies.

* :class:`FunnelLaw`, the mixin both configurations derive from: the funnel, K1..K4 and the regularisation
  constants c_eta, c_e2 (validated once), :meth:`FunnelLaw.gains`, :meth:`FunnelLaw.virtual_control`, the
  Lyapunov analysis :meth:`FunnelLaw.internal_signals` and the packing of the shared parameter prefix;
* :data:`FUNNEL_LAW`, that prefix as a :class:`~spacerobot.control.base.Layout`
  (funnel (10 m), K1, K2, K3, K4 (m each), c = [c_eta, c_e2]); each law's layout extends it;
* the compiled pieces: :func:`virtual_control` (alpha, eq. 17 corrected, and its exact time derivative) and
  :func:`funnel_law_prologue`, the first lines of both laws (offsets, virtual control, e2 = dq - alpha and
  ``|e2|^2``), so that MBFT and NNFT run the same floating-point operations in the same order as each did alone.

Shared scratch (``ws``, offsets in units of m, written by the prologue): alpha 0, alpha_dot 1, eta 2, rho 3,
complex parts of eta, rho and the drift 4-7, e2 8; a law's own scratch starts at :data:`PROLOGUE_SCRATCH` m.

Neither law module is imported by any other compiled module (this one imports only the funnel and the base), so
editing mbft.py recompiles MBFT's law only, and editing nnft.py NNFT's (tests/test_nnft.py checks it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._jit import kernel
from .._validate import ArrayLike, check_call_keywords, number_check
from ..errors import ConfigError
from ..model import Robot
from .base import Layout, per_joint, validate_gain
from .funnel import (
    CS_STEP,
    FUNNEL_STRIDE,
    Funnel,
    _recip,
    _sqrt_cs,
    bounds_at,
    funnel_point_at,
    funnel_time_part,
    same_time_part,
    switching,
)

#: The parameter prefix shared by the funnel laws (MBFT, NNFT): the funnel (10 m), K1..K4 (m each) and
#: c = [c_eta, c_e2]. A funnel law's layout extends it (``Layout(*FUNNEL_LAW.names, ...)``), so the slots below
#: are the same in every funnel law.
FUNNEL_LAW = Layout("funnel", "K1", "K2", "K3", "K4", "c")
_S_F, _S_K1, _S_K2, _S_K3, _S_K4, _S_C = (FUNNEL_LAW.slot(n) for n in FUNNEL_LAW.names)

#: scratch offsets (units of m) written by :func:`funnel_law_prologue`
WS_ALPHA, WS_ALPHA_DOT, WS_ETA, WS_RHO, WS_E2 = 0, 1, 2, 3, 8
#: scratch (units of m) used by the prologue; a law's own scratch starts at ``PROLOGUE_SCRATCH * m``
PROLOGUE_SCRATCH = 9


def funnel_law_parts(m: int, funnel: Funnel, K1, K2, K3, K4, c_eta: float, c_e2: float) -> dict[str, Any]:
    """The FUNNEL_LAW sections of a funnel law, for ``layout.pack(**parts, ...)``."""
    return {"funnel": funnel.pack(m), "K1": K1, "K2": K2, "K3": K3, "K4": K4, "c": [c_eta, c_e2]}


@kernel(inline="always")
def funnel_law_offsets(cp):
    """Offsets of (funnel, K1, K2, K3, K4, c) in a packed funnel law (c_e2 follows c_eta)."""
    return int(cp[_S_F]), int(cp[_S_K1]), int(cp[_S_K2]), int(cp[_S_K3]), int(cp[_S_K4]), int(cp[_S_C])


@kernel(inline="always")
def virtual_control(cp, o_f, o_k1, o_k2, c_eta, t, q, dq, qd, dqd, ddqd, ws, o) -> int:
    """alpha (eq. 17, corrected) and its exact time derivative for every joint; returns 1 if any g <= 0.

    ``alpha = dqd + rho^-1 (-K1 eta/sqrt(eta.eta + c) - K2 eta (eta.eta) - phi xi_dot + eps Yu_dot - vs Yl_dot)``
    with e1 = q - qd. The funnel part f(t, e1) is evaluated once at ``(t + i h, e1 + i h e1_dot)``: its real
    part is f and its imaginary part / h is ``df/dt + (df/de1) e1_dot`` exactly (no differencing).

    Reads the funnel at ``cp[o_f:]`` and K1, K2 at ``cp[o_k1:]``, ``cp[o_k2:]``. Writes, in ``ws`` from offset o,
    ``alpha (m), alpha_dot (m), eta (m), rho (m)`` and uses 4 m more entries as scratch (complex parts kept as
    pairs of reals). Indexing by offsets (no array views) keeps the law free of reference-counting traffic.
    """
    m = q.shape[0]
    h = CS_STEP
    oa, oad, oe, orh, oei, ori, odr, odi = o, o + m, o + 2 * m, o + 3 * m, o + 4 * m, o + 5 * m, o + 6 * m, o + 7 * m
    status = 0
    s = complex(0.0, 0.0)
    xi, dxi, ddxi, sn, cs = funnel_time_part(cp, o_f, t)
    for i in range(m):
        b = o_f + FUNNEL_STRIDE * i
        if i > 0 and not same_time_part(cp, b, b - FUNNEL_STRIDE):  # joints usually share them: computed once
            xi, dxi, ddxi, sn, cs = funnel_time_part(cp, b, t)
        g, et, rh, dr = funnel_point_at(cp, b, xi, dxi, ddxi, sn, cs, q[i] - qd[i], dq[i] - dqd[i])
        if not g.real > 0.0:
            status = 1
        ws[oe + i] = et.real
        ws[oei + i] = et.imag
        ws[orh + i] = rh.real
        ws[ori + i] = rh.imag
        ws[odr + i] = dr.real
        ws[odi + i] = dr.imag
        s += et * et
    if status != 0:
        return 1
    inv = _recip(_sqrt_cs(s + c_eta))
    for i in range(m):
        et = complex(ws[oe + i], ws[oei + i])
        f = (-cp[o_k1 + i] * et * inv - cp[o_k2 + i] * et * s + complex(ws[odr + i], ws[odi + i])) \
            * _recip(complex(ws[orh + i], ws[ori + i]))
        ws[oa + i] = dqd[i] + f.real
        ws[oad + i] = ddqd[i] + f.imag / h
    return 0


@kernel(inline="always")
def funnel_law_prologue(t, q, dq, qd, dqd, ddqd, cp, ws):
    """The first lines of every funnel law: returns ``(status, o_k3, o_k4, s2, inv)``.

    Evaluates :func:`virtual_control` into ``ws[0:8m]`` (alpha, alpha_dot, eta, rho, ...), then
    ``e2 = dq - alpha`` into ``ws[8m:9m]``, ``s2 = e2.e2`` and ``inv = 1/sqrt(s2 + c_e2)`` (so that
    ``u_c(e2) = e2 inv``). ``status`` is 1 (and the rest meaningless) if a barrier is outside its feasible set.
    ``o_k3``, ``o_k4`` are the offsets of K3 and K4 in ``cp``.
    """
    m = q.shape[0]
    o_f, o_k1, o_k2, o_k3, o_k4, o_c = funnel_law_offsets(cp)
    if virtual_control(cp, o_f, o_k1, o_k2, cp[o_c], t, q, dq, qd, dqd, ddqd, ws, 0) != 0:
        return 1, o_k3, o_k4, 0.0, 0.0
    oa = WS_ALPHA * m
    oe2 = WS_E2 * m
    s2 = 0.0
    for i in range(m):
        x = dq[i] - ws[oa + i]
        ws[oe2 + i] = x
        s2 += x * x
    return 0, o_k3, o_k4, s2, 1.0 / np.sqrt(s2 + cp[o_c + 1])


@kernel
def virtual_control_many(cp, c_eta, ts, Q, dQ, Qd, dQd, ddQd, out) -> None:
    """Along a record: out[k, i, 0..5] = alpha, alpha_dot, eta, rho, g, xi (NaN where some g <= 0).

    ``cp = [funnel (10 m), K1 (m), K2 (m)]``.
    """
    m = Q.shape[1]
    ws = np.empty(8 * m)
    o_k1 = FUNNEL_STRIDE * m
    for k in range(ts.shape[0]):
        st = virtual_control(cp, 0, o_k1, o_k1 + m, c_eta, ts[k], Q[k], dQ[k], Qd[k], dQd[k], ddQd[k], ws, 0)
        for i in range(m):
            b = FUNNEL_STRIDE * i
            xi, _ = switching(ts[k], cp[b], cp[b + 1], cp[b + 2])
            Yl, Yu, _, _ = bounds_at(cp, i, ts[k])
            e = Q[k, i] - Qd[k, i]
            out[k, i, 4] = (Yl + xi * e) * (Yu - xi * e)
            out[k, i, 5] = xi
            for j in range(4):
                out[k, i, j] = ws[j * m + i] if st == 0 else np.nan


def funnel_signals(funnel: Funnel, K1: np.ndarray, K2: np.ndarray, c_eta: float, t: ArrayLike, q: ArrayLike,
                   dq: ArrayLike, qd: ArrayLike, dqd: ArrayLike, ddqd: ArrayLike) -> dict[str, np.ndarray]:
    """alpha, alpha_dot, eta, rho, g and xi at samples (t (K,), the rest (K, m)); NaN outside the funnel."""
    def arr(x: ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))

    Q = arr(q)
    K, m = Q.shape
    cp = np.concatenate([funnel.pack(m), np.broadcast_to(K1, m), np.broadcast_to(K2, m)]).astype(np.float64)
    out = np.empty((K, m, 6))
    virtual_control_many(cp, float(c_eta), np.ascontiguousarray(np.atleast_1d(t), dtype=np.float64), Q, arr(dq),
                         arr(qd), arr(dqd), arr(ddqd), out)
    return {k: out[:, :, j] for j, k in enumerate(("alpha", "alpha_dot", "eta", "rho", "g", "xi"))}


# -- Python configuration --------------------------------------------------------------------------------------


def validate_regularisation(name: str, value: float) -> float:
    """The constant c of the smooth unit vector x/sqrt(x.x + c); must be > 0."""
    number_check(name, value, "a number")
    try:
        c = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(c) or c <= 0.0:
        raise ConfigError(
            f"{name} must be a finite number > 0, got {value!r}: the unit vector x/|x| must be regularised as "
            f"x/sqrt(x.x + {name}); with {name} = 0 its derivative grows like 1/|x| near x = 0 and the closed "
            "loop diverges (|v| reaches 1e11, docs/derivation.md section 5)")
    return c


def require_plant(where: str, plant: Any, m: int | None = None) -> Robot:
    """``plant`` checked to be the simulated Robot (with m coordinates if given); a ConfigError otherwise."""
    if plant is None:
        raise ConfigError(f"{where} needs the plant: pass the Robot that was simulated (its inertia matrix enters "
                          "the result; there is no default robot)")
    if not isinstance(plant, Robot):
        raise ConfigError(f"{where}: plant must be a spacerobot.Robot, got {type(plant).__name__}")
    if m is not None and plant.n_dof != m:
        raise ConfigError(f"{where}: the plant has {plant.n_dof} coordinates, the result has {m}")
    return plant


def with_lyapunov(sig: dict[str, np.ndarray], res: Any, plant: Robot) -> dict[str, np.ndarray]:
    """Add e2 = dq - alpha, ``V1 = eta.eta/2`` and ``V2 = V1 + e2' D e2/2`` (D of ``plant``) to ``sig``."""
    e2 = res.dq - sig["alpha"]
    sig["e2"] = e2
    V1 = 0.5 * np.sum(sig["eta"] ** 2, axis=1)
    De = np.array([plant.mass_matrix(q) @ x for q, x in zip(res.q, e2, strict=True)])
    sig["V1"] = V1
    sig["V2"] = V1 + 0.5 * np.sum(e2 * De, axis=1)
    return sig


@dataclass(frozen=True, eq=False)
class FunnelLaw:
    """Mixin of the funnel controllers (``class MBFT(FunnelLaw, Controller)``): their shared parameters and
    everything computed from them alone.

    Fields: ``funnel`` (:class:`~spacerobot.control.funnel.Funnel`); K1 [rad/s], K2 [1/(rad^2 s)], K3 [N m],
    K4 [N m s^3/rad^3], each diagonal positive definite, stored as a read-only vector (one entry broadcasts to
    every coordinate); ``c_eta`` [rad^2] and ``c_e2`` [rad^2/s^2], the regularisation of the unit vectors, > 0.
    A subclass validates them with :meth:`_set_funnel_law` in its ``__init__`` and lists the per-joint gains
    :meth:`gains` returns in ``gain_names``.
    """

    funnel: Funnel
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    c_eta: float
    c_e2: float
    #: the per-joint parameters :meth:`gains` returns, in order (a subclass appends its own)
    gain_names: ClassVar[tuple[str, ...]] = ("K1", "K2", "K3", "K4")
    #: the presets that size the paper's three-entry gains to another robot (named in the length error)
    _sizing_hint: ClassVar[str] = ""

    def _set_funnel_law(self, funnel: Funnel | None, K1: Any, K2: Any, K3: Any, K4: Any, c_eta: float,
                        c_e2: float) -> None:
        """Validate and set the shared fields (``funnel=None``: the paper's funnel)."""
        funnel = Funnel.paper() if funnel is None else funnel
        if not isinstance(funnel, Funnel):
            raise ConfigError(f"funnel must be a Funnel, got {type(funnel).__name__}")
        object.__setattr__(self, "funnel", funnel)
        for name, val in (("K1", K1), ("K2", K2), ("K3", K3), ("K4", K4)):
            object.__setattr__(self, name, validate_gain(name, val))
        object.__setattr__(self, "c_eta", validate_regularisation("c_eta", c_eta))
        object.__setattr__(self, "c_e2", validate_regularisation("c_e2", c_e2))

    def check_compatible(self, m: int) -> None:
        """The funnel and every per-joint gain must fit m coordinates (one entry or m)."""
        self.funnel.check_compatible(m)
        for name in self.gain_names:
            try:
                per_joint(name, getattr(self, name), m)
            except ConfigError as exc:
                raise ConfigError(f"{exc}{self._sizing_hint}") from None

    @check_call_keywords
    def gains(self, m: int) -> tuple[np.ndarray, ...]:
        """The parameters named by ``gain_names`` (K1, K2, K3, K4, ...) as per-joint vectors of length m."""
        return tuple(per_joint(n, getattr(self, n), m) for n in self.gain_names)

    def _funnel_law_parts(self, m: int) -> dict[str, Any]:
        """The FUNNEL_LAW sections of :meth:`pack` (gains sized to m)."""
        K1, K2, K3, K4 = self.gains(m)[:4]
        return funnel_law_parts(m, self.funnel, K1, K2, K3, K4, self.c_eta, self.c_e2)

    # -- analysis -------------------------------------------------------------------------------------
    @check_call_keywords
    def virtual_control(self, t: Any, e1: Any, de1: Any, dqd: Any, ddqd: Any) -> dict[str, np.ndarray]:
        """alpha, alpha_dot, eta, rho, g, xi at samples (t (K,), others (K, m)), as the compiled law sees them."""
        e1a = np.atleast_2d(np.asarray(e1, dtype=np.float64))
        m = e1a.shape[1]
        K1, K2 = self.gains(m)[:2]
        dqda = np.atleast_2d(np.asarray(dqd, dtype=np.float64))
        # the kernel forms e1 = q - qd and e1_dot = dq - dqd: feed q = e1, qd = 0, dq = e1_dot + dqd
        return funnel_signals(self.funnel, K1, K2, self.c_eta, t, e1a, np.asarray(de1) + dqda,
                              np.zeros_like(e1a), dqda, ddqd)

    @check_call_keywords
    def internal_signals(self, res: Any, plant: Robot | None = None) -> dict[str, np.ndarray]:
        """From a SimulationResult: alpha, alpha_dot, eta, rho, g, xi, e2 and the Lyapunov functions
        ``V1 = eta.eta/2`` and ``V2 = V1 + e2' D e2/2``, with D the inertia matrix of ``plant``, the Robot that
        was simulated (required: a ConfigError if it is missing)."""
        plant = require_plant(f"{type(self).__name__}.internal_signals", plant, np.asarray(res.q).shape[1])
        sig = self.virtual_control(res.t, res.e, res.de, res.dqd, res.ddqd)
        return with_lyapunov(sig, res, plant)
