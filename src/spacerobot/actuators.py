"""Actuator models: the input dead zone of the paper's eq. (2), its exact inverse, and torque saturation.

The chain is ``command v -> DeadZone -> Saturation -> applied torque tau`` (per joint, base torque first).
The dead zone (right breakpoint ``b_right`` >= ``b_left``, slopes ``h_right``, ``h_left`` > 0)::

    tau = h_right (v - b_right)   if v >= b_right
          0                        if b_left < v < b_right
          h_left  (v - b_left)     if v <= b_left

(the paper's text swaps the words "left" and "right"; see docs/derivation.md). Packed layout for the kernels::

    ap = [m, b_right (m), b_left (m), h_right (m), h_left (m), has_limits, lower (m), upper (m)]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._equality import ByValue
from ._jit import kernel
from ._validate import ArrayLike, check_call_keywords, check_keywords, from_table, positive, vector
from .errors import ConfigError


def _of_coordinate(i: int, size: int) -> str:
    """" of the base" / " of joint i" for entry i of a per-coordinate array of ``size`` entries (coordinate 0 is
    the base attitude), "" for one number shared by every coordinate."""
    if size <= 1:
        return ""
    return " of the base" if i == 0 else f" of joint {i}"

@check_keywords
@dataclass(frozen=True, eq=False)
class DeadZone(ByValue):
    """Per-joint dead zone [N m]; scalars broadcast to every joint when packed.

    Args:
        b_right: right breakpoint [N m] (paper: +5).
        b_left: left breakpoint [N m] (paper: -5); must satisfy ``b_left <= b_right``.
        h_right, h_left: slopes outside the dead band [-] (paper: 1), > 0.
    """

    b_right: np.ndarray
    b_left: np.ndarray
    h_right: np.ndarray
    h_left: np.ndarray

    def __init__(
        self,
        b_right: ArrayLike = 5.0,
        b_left: ArrayLike = -5.0,
        h_right: ArrayLike = 1.0,
        h_left: ArrayLike = 1.0,
    ) -> None:
        br = vector("b_right", b_right)
        bl = vector("b_left", b_left)
        hr = positive("h_right", h_right)
        hl = positive("h_left", h_left)
        size = max(a.shape[0] for a in (br, bl, hr, hl))
        arrs = []
        for name, a in (("b_right", br), ("b_left", bl), ("h_right", hr), ("h_left", hl)):
            if a.shape[0] not in (1, size):
                raise ConfigError(f"{name} has {a.shape[0]} entries but another dead-zone parameter has {size}")
            arrs.append(a if a.shape[0] == size else np.full(size, a[0]))
        br, bl, hr, hl = arrs
        bad = np.nonzero(bl > br)[0]
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"dead zone{_of_coordinate(i, size)}: left breakpoint b_left = {bl[i]} is above the right breakpoint "
                f"b_right = {br[i]} (need b_left <= b_right)"
            )
        for name, a in (("b_right", br), ("b_left", bl), ("h_right", hr), ("h_left", hl)):
            b = np.array(a)
            b.setflags(write=False)
            object.__setattr__(self, name, b)

    @classmethod
    @check_call_keywords
    def paper(cls) -> DeadZone:
        """The paper's dead zone: breakpoints +-5 N m, slopes 1."""
        return cls(5.0, -5.0, 1.0, 1.0)

    @classmethod
    @check_call_keywords
    def none(cls) -> DeadZone:
        """No dead zone (the identity)."""
        return cls(0.0, 0.0, 1.0, 1.0)

    def _per_joint(self, m: int) -> tuple[np.ndarray, ...]:
        out = []
        for a in (self.b_right, self.b_left, self.h_right, self.h_left):
            if a.shape[0] == 1:
                out.append(np.full(m, a[0]))
            elif a.shape[0] == m:
                out.append(np.asarray(a))
            else:
                raise ConfigError(f"dead zone has {a.shape[0]} entries per parameter, the robot has {m} inputs")
        return tuple(out)

    def __call__(self, v: ArrayLike) -> np.ndarray:
        """tau = DZ(v) [N m], element-wise over the last axis (length 1 or the number of joints)."""
        va = np.asarray(v, dtype=np.float64)
        br, bl, hr, hl = self._per_joint(va.shape[-1] if va.ndim else 1)
        return np.where(va >= br, hr * (va - br), np.where(va <= bl, hl * (va - bl), 0.0))

    def inverse(self, u: ArrayLike) -> np.ndarray:
        """The exact right-inverse: v with DZ(v) = u [N m].

        For u = 0 any v in [b_left, b_right] works; we take the point of the band nearest to 0 (0 itself
        when the band contains 0, as in the paper), so that DZ(inverse(0)) = 0 for every valid dead zone.
        """
        ua = np.asarray(u, dtype=np.float64)
        br, bl, hr, hl = self._per_joint(ua.shape[-1] if ua.ndim else 1)
        return np.where(ua > 0, ua / hr + br, np.where(ua < 0, ua / hl + bl, np.clip(0.0, bl, br)))

    def to_dict(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("b_right", "b_left", "h_right", "h_left")}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> DeadZone:
        """The inverse of :meth:`to_dict`."""
        return from_table(cls, d)


@check_keywords
@dataclass(frozen=True, eq=False)
class Saturation(ByValue):
    """Per-joint torque limits ``lower <= tau <= upper`` [N m]; ``Saturation(50)`` means +-50 N m.

    Without ``lower`` the limits are ``-upper .. upper``, so ``upper`` must then be > 0; with it, ``lower < upper``
    on every joint. An unknown keyword is a ConfigError.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __init__(self, upper: ArrayLike, lower: ArrayLike | None = None) -> None:
        up = vector("upper", upper)
        if lower is None and np.any(up <= 0):
            i = int(np.nonzero(up <= 0)[0][0])
            where = f" ({_of_coordinate(i, up.shape[0]).removeprefix(' of ')})" if up.shape[0] > 1 else ""
            raise ConfigError(f"upper = {up[i]}{where} must be > 0 when lower is not given (the limits are then "
                              f"+-upper); give lower too for limits that do not contain 0")
        lo = vector("lower", -np.asarray(up) if lower is None else lower)
        if lo.shape[0] != up.shape[0] and 1 not in (lo.shape[0], up.shape[0]):
            raise ConfigError(f"lower has {lo.shape[0]} entries, upper has {up.shape[0]}")
        size = max(lo.shape[0], up.shape[0])
        lo = np.broadcast_to(lo, size).copy()
        up = np.broadcast_to(up, size).copy()
        bad = np.nonzero(lo >= up)[0]
        if bad.size:
            i = int(bad[0])
            raise ConfigError(f"torque limits{_of_coordinate(i, size)}: lower = {lo[i]} must be below upper = {up[i]}")
        lo.setflags(write=False)
        up.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", up)

    def __call__(self, tau: ArrayLike) -> np.ndarray:
        return np.clip(np.asarray(tau, dtype=np.float64), self.lower, self.upper)

    def to_dict(self) -> dict[str, list[float]]:
        return {"lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Saturation:
        """The inverse of :meth:`to_dict`."""
        return from_table(cls, d)


@check_keywords
@dataclass(frozen=True)
class Actuator:
    """The composed actuator ``v -> DeadZone -> Saturation -> tau``; either part may be absent (None).

    ``free_base=True`` makes the robot *free-floating*: the base attitude has no actuator (its torque is 0
    whatever the controller commands), so the base turns only by the reaction to the arm, with the angular
    momentum conserved unless an environment's disturbance puts a torque on the base (its first entry).
    Controllers whose design needs the base actuated refuse it (``needs_base_actuation``).
    """

    dead_zone: DeadZone | None = None
    saturation: Saturation | None = None
    free_base: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.free_base, bool):
            raise ConfigError(f"free_base must be True or False, got {self.free_base!r}")
        if self.dead_zone is not None and not isinstance(self.dead_zone, DeadZone):
            raise ConfigError(f"dead_zone must be a DeadZone or None, got {type(self.dead_zone).__name__}")
        if self.saturation is not None and not isinstance(self.saturation, Saturation):
            raise ConfigError(f"saturation must be a Saturation or None, got {type(self.saturation).__name__}")

    @classmethod
    @check_call_keywords
    def paper(cls) -> Actuator:
        """The paper's actuator: the +-5 N m dead zone, no torque limit."""
        return cls(dead_zone=DeadZone.paper())

    @classmethod
    @check_call_keywords
    def free_floating(cls, dead_zone: DeadZone | None = None, saturation: Saturation | None = None) -> Actuator:
        """Joint actuators only (``free_base=True``): the base attitude is not controlled."""
        return cls(dead_zone=dead_zone, saturation=saturation, free_base=True)

    def __call__(self, v: ArrayLike) -> np.ndarray:
        tau = np.asarray(v, dtype=np.float64)
        if self.dead_zone is not None:
            tau = self.dead_zone(tau)
        if self.saturation is not None:
            tau = self.saturation(tau)
        if self.free_base:
            tau = np.array(tau, dtype=np.float64)
            tau[..., 0] = 0.0
        return tau

    def to_dict(self) -> dict[str, Any]:
        """``{"dead_zone": ... or None, "saturation": ... or None}``, and ``"free_base": True`` when set (as a
        result's ``meta["actuator"]`` records it)."""
        return {"dead_zone": None if self.dead_zone is None else self.dead_zone.to_dict(),
                "saturation": None if self.saturation is None else self.saturation.to_dict(),
                **({"free_base": True} if self.free_base else {})}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> Actuator:
        """The inverse of :meth:`to_dict`."""
        return from_table(cls, d, {"dead_zone": DeadZone.from_dict, "saturation": Saturation.from_dict})

    def pack(self, m: int) -> np.ndarray:
        """Packed parameters for :func:`actuate_into` (see the module docstring)."""
        dz = self.dead_zone if self.dead_zone is not None else DeadZone.none()
        br, bl, hr, hl = dz._per_joint(m)
        if self.saturation is None:
            has, lo, up = 0.0, np.full(m, -np.inf), np.full(m, np.inf)
        else:
            has = 1.0
            lo, up = (np.broadcast_to(a, m) if a.shape[0] == 1 else a for a in (self.saturation.lower,
                                                                                  self.saturation.upper))
            if lo.shape[0] != m:
                raise ConfigError(f"saturation has {lo.shape[0]} entries, the robot has {m} inputs")
        if self.free_base:  # the base's limits [0, 0]: its torque is exactly 0, through the same kernel
            has = 1.0
            lo, up = np.array(lo, dtype=np.float64), np.array(up, dtype=np.float64)
            lo[0] = up[0] = 0.0
        return np.concatenate([[float(m)], br, bl, hr, hl, [has], lo, up]).astype(np.float64)


@kernel(refcounts=False)
def actuate_into(ap: np.ndarray, v: np.ndarray, tau: np.ndarray) -> None:
    """tau = Saturation(DeadZone(v)) [N m] for packed actuator parameters ``ap``."""
    m = int(ap[0])
    has = ap[1 + 4 * m] > 0.5
    for i in range(m):
        br = ap[1 + i]
        bl = ap[1 + m + i]
        x = v[i]
        if x >= br:
            y = ap[1 + 2 * m + i] * (x - br)
        elif x <= bl:
            y = ap[1 + 3 * m + i] * (x - bl)
        else:
            y = 0.0
        if has:
            lo = ap[2 + 4 * m + i]
            up = ap[2 + 5 * m + i]
            if y < lo:
                y = lo
            elif y > up:
                y = up
        tau[i] = y


@kernel(refcounts=False)
def dead_zone_inverse_into(ap: np.ndarray, u: np.ndarray, v: np.ndarray) -> None:
    """v = DZinv(u): the command whose dead-zone output is exactly u [N m] (ignores the saturation).

    For u = 0 it returns the point of [b_left, b_right] nearest to 0 (0 when the band contains 0).
    """
    m = int(ap[0])
    for i in range(m):
        x = u[i]
        if x > 0.0:
            v[i] = x / ap[1 + 2 * m + i] + ap[1 + i]
        elif x < 0.0:
            v[i] = x / ap[1 + 3 * m + i] + ap[1 + m + i]
        else:
            v[i] = min(max(0.0, ap[1 + m + i]), ap[1 + i])


@kernel(inline="always")
def dead_zone_inverse_scalar(ap, o_ap, i, u) -> float:
    """v with DZ(v) = u for joint i of a packed actuator at ``ap[o_ap:]`` (same rule as
    dead_zone_inverse_into, inlined without array views; equality tested in tests/test_mbft.py)."""
    m = int(ap[o_ap])
    if u > 0.0:
        return u / ap[o_ap + 1 + 2 * m + i] + ap[o_ap + 1 + i]
    if u < 0.0:
        return u / ap[o_ap + 1 + 3 * m + i] + ap[o_ap + 1 + m + i]
    return min(max(0.0, ap[o_ap + 1 + m + i]), ap[o_ap + 1 + i])  # the band's point nearest 0
