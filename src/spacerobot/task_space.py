"""Task-space references: a hand path and a base-attitude profile, turned into q_d, dq_d, ddq_d.

A :class:`TaskSpaceReference` takes

* a **hand path** ``p_d(t)`` [m] in the inertial frame with the system centre of mass at the origin (the frame of
  :mod:`spacerobot.model.kinematics`): a straight line (:class:`LinePath`), a circular arc (:class:`CirclePath`) or
  straight segments through waypoints (:class:`WaypointPath`), each timed by the rest-to-rest 10-15-6 quintic, so
  the hand starts and ends every move at rest; the path gives its velocity and acceleration analytically;
* a **base-attitude profile** ``q_0(t)`` [rad] (:class:`AttitudeProfile`): held constant, or a quintic from a start
  to a target attitude;

and solves the inverse kinematics at evenly spaced nodes (``node_dt``, default 10 ms) with
:func:`spacerobot.model.inverse_kinematics.solve_nodes`: Newton on the compiled forward kinematics for the
positions, and the **exact** rates and accelerations from J and Jdot at each node (for a redundant arm, n > 2
joints, the minimum-norm joint rates, integrated consistently from node to node). Between nodes the reference is
the quintic Hermite polynomial through q, dq and ddq of the two neighbouring nodes
(:class:`spacerobot.reference.QuinticHermite`, a compiled reference kernel), so dq_d and ddq_d are the exact
derivatives of q_d and the hand of ``q_d(t)`` follows the path to ~ node_dt^6 (about 1e-10 m with the defaults).

Errors (one-line :class:`~spacerobot.errors.ConfigError`, saying where): a path point outside the arm's
workspace (the annulus the joints can reach about the point ``c_0 e_0`` fixed by the base attitude, see
:func:`workspace`); a path that passes through or near a singularity, i.e. where the smallest singular value of the
joint columns J_m of the Jacobian falls below ``min_singular_value`` [m/rad] (default 0.05 of the arm's reach, the
sum of the levers |c_1| + ... + |c_n|); a start point Newton cannot reach from ``joints_guess``.

The IK uses the robot it is given: in a scenario file, the simulated plant ``[robot]``, so that the hand path
of the run is compared with the hand path asked for. The base attitude is prescribed, so a task-space reference
is for an actuated base; with ``Actuator(free_base=True)`` the base row of q_d is not tracked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ._equality import ByValue
from ._validate import ArrayLike, check_call_keywords, check_keywords, frozen, number_check, positive_scalar
from .errors import ConfigError
from .model import Robot
from .model.inverse_kinematics import FAIL_NEWTON, FAIL_SINGULAR, newton_into, solve_nodes
from .model.kinematics import end_effector_levers, end_effector_position
from .reference import QuinticHermite, Reference, hermite_into

__all__ = ["PATH_KINDS", "AttitudeProfile", "CirclePath", "LinePath", "Path", "TaskSpaceReference",
           "WaypointPath", "path_from_dict", "quintic_timing", "workspace"]

PATH_KINDS = ("line", "circle", "waypoints")


def quintic_timing(t: np.ndarray, t_start: float, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rest-to-rest 10-15-6 quintic s(t) from 0 (at ``t_start``) to 1 (at ``t_start + duration``), held
    outside, with ds/dt [1/s] and d2s/dt2 [1/s^2]."""
    T = duration
    x = np.clip((np.asarray(t, dtype=np.float64) - t_start) / T, 0.0, 1.0)
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
    ds = 30.0 * x * x * (1.0 - x) ** 2 / T
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (T * T)
    return s, ds, dds


def _point(name: str, value: ArrayLike) -> np.ndarray:
    number_check(name, value, "a point [x, y] of two numbers [m]")
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a point [x, y] in metres, got {value!r}") from None
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ConfigError(f"{name} must be a point [x, y] of two finite numbers [m], got {value!r}")
    return frozen(p)


def _number(name: str, value: Any, *, minimum: float | None = None) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if minimum is not None and x < minimum:
        raise ConfigError(f"{name} must be >= {minimum:g}, got {x:g}")
    return x


class Path(ByValue):
    """A hand path p_d(t) [m] with its exact velocity [m/s] and acceleration [m/s^2]; at rest after ``end_time``."""

    kind: ClassVar[str]

    @property
    def end_time(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        """(p, v, a) at times t, each of shape (K, 2)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError


class _TimedPath(Path):
    """A path traversed once over ``duration`` [s] from ``t_start`` [s] (the subclass declares both fields)."""

    t_start: float
    duration: float

    @property
    def end_time(self) -> float:
        return self.t_start + self.duration


@check_keywords
@dataclass(frozen=True, eq=False)
class LinePath(_TimedPath):
    """A straight line from ``start`` to ``end`` [m] over ``duration`` [s] from ``t_start`` [s] (quintic timing)."""

    start: np.ndarray
    end: np.ndarray
    duration: float
    t_start: float = 0.0
    kind: ClassVar[str] = "line"

    def __init__(self, start: ArrayLike, end: ArrayLike, duration: float, t_start: float = 0.0) -> None:
        object.__setattr__(self, "start", _point("path.start", start))
        object.__setattr__(self, "end", _point("path.end", end))
        object.__setattr__(self, "duration", positive_scalar("path.duration", duration))
        object.__setattr__(self, "t_start", _number("path.t_start", t_start, minimum=0.0))

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = quintic_timing(np.atleast_1d(t), self.t_start, self.duration)
        d = self.end - self.start
        return self.start + s[:, None] * d, ds[:, None] * d, dds[:, None] * d

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "line", "start": self.start.tolist(), "end": self.end.tolist(), "duration": self.duration,
                "t_start": self.t_start}


@check_keywords
@dataclass(frozen=True, eq=False)
class CirclePath(_TimedPath):
    """An arc of the circle about ``center`` [m] of ``radius`` [m]: the polar angle runs from ``start_angle`` by
    ``sweep`` [rad] (2 pi: a full circle; negative: clockwise) over ``duration`` [s] from ``t_start`` (quintic)."""

    center: np.ndarray
    radius: float
    start_angle: float
    sweep: float
    duration: float
    t_start: float = 0.0
    kind: ClassVar[str] = "circle"

    def __init__(self, center: ArrayLike, radius: float, duration: float, start_angle: float = 0.0,
                 sweep: float = 2.0 * math.pi, t_start: float = 0.0) -> None:
        object.__setattr__(self, "center", _point("path.center", center))
        object.__setattr__(self, "radius", positive_scalar("path.radius", radius))
        object.__setattr__(self, "start_angle", _number("path.start_angle", start_angle))
        object.__setattr__(self, "sweep", _number("path.sweep", sweep))
        object.__setattr__(self, "duration", positive_scalar("path.duration", duration))
        object.__setattr__(self, "t_start", _number("path.t_start", t_start, minimum=0.0))

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = quintic_timing(np.atleast_1d(t), self.t_start, self.duration)
        th = self.start_angle + self.sweep * s
        w, dw = self.sweep * ds, self.sweep * dds
        u = np.stack([np.cos(th), np.sin(th)], axis=-1)
        up = np.stack([-np.sin(th), np.cos(th)], axis=-1)
        r = self.radius
        return self.center + r * u, r * w[:, None] * up, r * (dw[:, None] * up - (w * w)[:, None] * u)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "circle", "center": self.center.tolist(), "radius": self.radius,
                "start_angle": self.start_angle, "sweep": self.sweep, "duration": self.duration,
                "t_start": self.t_start}


@check_keywords
@dataclass(frozen=True, eq=False)
class WaypointPath(Path):
    """Straight segments through ``points`` (K, 2) [m], reached at ``times`` (K,) [s], each segment a rest-to-rest
    quintic (the hand stops at every waypoint); held at the first point before ``times[0]``."""

    points: np.ndarray
    times: np.ndarray
    kind: ClassVar[str] = "waypoints"

    def __init__(self, points: ArrayLike, times: ArrayLike) -> None:
        try:
            P = np.asarray(points, dtype=np.float64)
            T = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError("path.points must be a list of [x, y] points and path.times a list of times") from None
        if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < 2 or not np.all(np.isfinite(P)):
            raise ConfigError(f"path.points must list at least 2 finite points [x, y] [m], got shape {P.shape}")
        if T.shape != (P.shape[0],) or not np.all(np.isfinite(T)):
            raise ConfigError(f"path.times must list one finite time per point ({P.shape[0]}), got shape {T.shape}")
        if T[0] < 0 or np.any(np.diff(T) <= 0):
            raise ConfigError(f"path.times must start at >= 0 s and increase strictly, got {T.tolist()}")
        object.__setattr__(self, "points", frozen(P))
        object.__setattr__(self, "times", frozen(T))

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        i = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, self.times.shape[0] - 2)
        t0, t1 = self.times[i], self.times[i + 1]
        x = np.clip((ts - t0) / (t1 - t0), 0.0, 1.0)
        T = t1 - t0
        s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
        ds = 30.0 * x * x * (1.0 - x) ** 2 / T
        dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (T * T)
        d = self.points[i + 1] - self.points[i]
        return self.points[i] + s[:, None] * d, ds[:, None] * d, dds[:, None] * d

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "waypoints", "points": self.points.tolist(), "times": self.times.tolist()}


def path_from_dict(d: Any) -> Path:
    """The path of a ``to_dict()`` table: ``kind`` = "line", "circle" or "waypoints" and that path's keys."""
    if not isinstance(d, dict):
        raise ConfigError(f"path must be a table with a kind ({', '.join(PATH_KINDS)}), got {d!r}")
    args = dict(d)
    kind = args.pop("kind", None)
    cls = {"line": LinePath, "circle": CirclePath, "waypoints": WaypointPath}.get(kind)  # type: ignore[arg-type]
    if cls is None:
        raise ConfigError(f"path.kind must be one of {', '.join(PATH_KINDS)}, got {kind!r}")
    try:
        return cls(**args)
    except TypeError as exc:
        raise ConfigError(f"path ({kind}): {exc}") from None


@check_keywords
@dataclass(frozen=True, eq=False)
class AttitudeProfile(ByValue):
    """The base attitude q_0(t) [rad]: from ``start`` to ``goal`` between ``t_start`` and ``t_end`` [s] by the
    10-15-6 quintic, held outside; :meth:`hold` keeps one attitude throughout."""

    start: float
    goal: float
    t_start: float = 0.0
    t_end: float = 1.0

    def __init__(self, start: float, goal: float, t_end: float = 1.0, t_start: float = 0.0) -> None:
        a = _number("base_attitude.start", start)
        b = _number("base_attitude.goal", goal)
        t0 = _number("base_attitude.t_start", t_start, minimum=0.0)
        t1 = _number("base_attitude.t_end", t_end)
        if t1 <= t0:
            raise ConfigError(f"base_attitude.t_end = {t1:g} s must be after base_attitude.t_start = {t0:g} s")
        object.__setattr__(self, "start", a)
        object.__setattr__(self, "goal", b)
        object.__setattr__(self, "t_start", t0)
        object.__setattr__(self, "t_end", t1)

    @classmethod
    @check_call_keywords
    def hold(cls, angle: float = 0.0) -> AttitudeProfile:
        """The base attitude held at ``angle`` [rad]."""
        return cls(angle, angle)

    @classmethod
    @check_call_keywords
    def quintic(cls, start: float, goal: float, t_end: float, t_start: float = 0.0) -> AttitudeProfile:
        """A rest-to-rest turn of the base from ``start`` to ``goal`` [rad] between ``t_start`` and ``t_end`` [s]."""
        return cls(start, goal, t_end=t_end, t_start=t_start)

    @property
    def is_hold(self) -> bool:
        return self.start == self.goal

    @property
    def end_time(self) -> float:
        return 0.0 if self.is_hold else self.t_end

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """(K, 3): q_0 [rad], its rate [rad/s] and acceleration [rad/s^2] at times t."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        s, ds, dds = quintic_timing(ts, self.t_start, self.t_end - self.t_start)
        d = self.goal - self.start
        return np.stack([self.start + d * s, d * ds, d * dds], axis=-1)

    def to_dict(self) -> dict[str, Any]:
        if self.is_hold:
            return {"kind": "hold", "angle": self.start}
        return {"kind": "quintic", "start": self.start, "goal": self.goal, "t_start": self.t_start,
                "t_end": self.t_end}

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: Any) -> AttitudeProfile:
        """From ``{"kind": "hold", "angle": ..}`` or ``{"kind": "quintic", "start", "goal", "t_end", "t_start"}``."""
        if isinstance(d, int | float) and not isinstance(d, bool):
            return cls.hold(float(d))
        if not isinstance(d, dict) or d.get("kind") not in ("hold", "quintic"):
            raise ConfigError(f"base_attitude must be a number (held) or a table with kind = 'hold' or 'quintic', "
                              f"got {d!r}")
        args = {k: v for k, v in d.items() if k != "kind"}
        try:
            return cls.hold(**args) if d["kind"] == "hold" else cls.quintic(**args)
        except TypeError as exc:
            raise ConfigError(f"base_attitude ({d['kind']}): {exc}") from None


def _profile(value: Any) -> AttitudeProfile:
    if isinstance(value, AttitudeProfile):
        return value
    return AttitudeProfile.from_dict(value)


def workspace(robot: Robot) -> tuple[float, float]:
    """(r_min, r_max) [m]: with the base attitude q_0 fixed, the hand reaches exactly the annulus of these radii
    about the point ``c_0 e_0`` (``c_j`` the end-effector levers, :func:`~.kinematics.end_effector_levers`):
    ``r_max = sum_{j>=1} |c_j|``, ``r_min = max(0, 2 max_j |c_j| - r_max)``."""
    c = np.abs(end_effector_levers(robot)[1:])
    r_max = float(c.sum())
    return max(0.0, 2.0 * float(c.max()) - r_max), r_max


#: how far [m] the hand of the interpolated q_d may be from the path between the nodes (the nodes themselves are
#: solved to 1e-12 m); a path too fast for its node_dt is refused, naming a node_dt that meets it
PATH_TOLERANCE = 1e-6


@check_keywords
class TaskSpaceReference(Reference):
    """A joint-space reference q_d(t) whose hand follows ``path`` with the base attitude ``base_attitude``.

    Args:
        robot: the robot whose inverse kinematics is solved (n >= 2 links).
        path: a :class:`LinePath`, :class:`CirclePath` or :class:`WaypointPath` (or its ``to_dict()`` table).
        base_attitude: an :class:`AttitudeProfile`, or a number [rad] to hold (default 0).
        joints_guess: starting guess of the joint angles q_1..q_n [rad] for the first point (default 0.8 rad
            each: a bent arm; the solution found is the one nearest this guess, which picks the elbow).
        node_dt: spacing of the IK nodes [s] (default 0.01).
        min_singular_value: the singularity threshold on sigma_min(J_m) [m/rad] (default 0.05 of the reach).

    The nodes run from t = 0 to the end of the later of path and profile (rounded up to a node); after it the
    reference holds the final configuration (at rest), so it is defined for every t >= 0. Immutable.
    """

    kernel = staticmethod(hermite_into)

    def __init__(self, robot: Robot, path: Path | dict[str, Any], base_attitude: AttitudeProfile | float = 0.0, *,
                 joints_guess: ArrayLike | None = None, node_dt: float = 0.01,
                 min_singular_value: float | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError(f"robot must be a spacerobot.Robot, got {type(robot).__name__}")
        n = robot.n_links
        if n < 2:
            raise ConfigError(f"a task-space reference needs at least 2 joints (the hand has 2 coordinates); the "
                              f"robot has {n}")
        pth = path if isinstance(path, Path) else path_from_dict(path)
        prof = _profile(base_attitude)
        dt = positive_scalar("node_dt", node_dt)
        if joints_guess is None:
            guess = np.full(n, 0.8)
        else:
            guess = np.atleast_1d(np.asarray(joints_guess, dtype=np.float64))
            if guess.shape == (1,):
                guess = np.full(n, guess[0])
            if guess.shape != (n,) or not np.all(np.isfinite(guess)):
                raise ConfigError(f"joints_guess must have {n} finite entries (joint 1..{n}) [rad], got "
                                  f"{np.asarray(joints_guess).tolist()}")
        r_min, r_max = workspace(robot)
        floor = 0.05 * r_max if min_singular_value is None else _number("min_singular_value", min_singular_value,
                                                                            minimum=0.0)
        end = max(pth.end_time, prof.end_time)
        K = max(2, math.ceil(end / dt - 1e-9) + 1)
        if K > 2_000_001:
            raise ConfigError(f"node_dt = {dt:g} s gives {K} nodes over {end:g} s; use a larger node_dt")
        tau = 0.5 * dt * np.arange(2 * K - 1)
        P, V, A = pth.evaluate(tau)
        B = prof.evaluate(tau)
        c = end_effector_levers(robot)
        self._check_workspace(tau, P, B[:, 0], c, r_min, r_max)
        q = np.concatenate([[B[0, 0]], guess])
        J, G, p, step, y = np.empty((2, n + 1)), np.empty((2, 2)), np.empty(2), np.empty(n + 1), np.empty(2)
        if newton_into(c, q, np.ascontiguousarray(P[0]), 1e-12, 200, 0.25, J, G, p, step, y) < 0:
            raise ConfigError(f"inverse kinematics: cannot reach the path's start point p = {_xy(P[0])} m from "
                              f"joints_guess = {guess.tolist()} rad (try another guess)")
        Q, dQ, ddQ = np.zeros((K, n + 1)), np.zeros((K, n + 1)), np.zeros((K, n + 1))
        sigma = np.full(K, np.nan)
        status = np.zeros(2, dtype=np.int64)
        solve_nodes(c, q, dt, P, V, A, B, 1e-12, floor, Q, dQ, ddQ, sigma, status)
        code, k = int(status[0]), int(status[1])
        if code == FAIL_SINGULAR:
            raise ConfigError(f"the path passes near a singularity at t = {k * dt:.4g} s, p = {_xy(P[2 * k])} m: the "
                              f"smallest singular value of the joint Jacobian J_m is {sigma[k]:.3g} m/rad, below "
                              f"min_singular_value = {floor:.3g} m/rad")
        if code == FAIL_NEWTON:
            raise ConfigError(f"inverse kinematics failed to converge at t = {k * dt:.4g} s, p = {_xy(P[2 * k])} m "
                              "(the path moves too fast for node_dt; try a smaller node_dt)")
        nodes = QuinticHermite(0.0, dt, Q, dQ, ddQ)
        self._check_between_nodes(robot, pth, prof, nodes, dt, K, c, r_min, r_max)
        self._robot = robot
        self._path = pth
        self._profile = prof
        self._node_dt = dt
        self._joints_guess = frozen(guess.copy())
        self._min_singular_value = None if min_singular_value is None else floor
        self._floor = floor
        self._sigma = frozen(sigma)
        self._nodes = nodes

    @classmethod
    def _check_between_nodes(cls, robot: Robot, pth: Path, prof: AttitudeProfile, nodes: QuinticHermite, dt: float,
                             K: int, c: np.ndarray, r_min: float, r_max: float) -> None:
        """Between the nodes the path must stay in the workspace, and the interpolated q_d must put the hand on it
        to :data:`PATH_TOLERANCE`: the nodes alone miss a path whose features are shorter than node_dt (a point
        out of reach between two nodes, a circle in a few nodes). Checked at up to 8 times per node interval."""
        per = max(2, min(8, 400_000 // (K - 1)))
        tf = np.arange((K - 1) * per + 1) * (dt / per)
        P, _, _ = pth.evaluate(tf)
        B = prof.evaluate(tf)
        cls._check_workspace(tf, P, B[:, 0], c, r_min, r_max)
        qd, _, _ = nodes.evaluate(tf, robot.n_dof)
        miss = np.hypot(*(end_effector_position(robot, qd) - P).T)
        i = int(np.argmax(miss))
        if miss[i] > PATH_TOLERANCE:
            raise ConfigError(f"with node_dt = {dt:g} s the interpolated joint angles put the hand {miss[i]:.2g} m "
                              f"off the path at t = {tf[i]:.4g} s (more than {PATH_TOLERANCE:g} m: the path moves "
                              f"too fast for its nodes); {cls._finer_node_dt(robot, pth, prof, dt, miss[i])}")

    @classmethod
    def _finer_node_dt(cls, robot: Robot, pth: Path, prof: AttitudeProfile, dt: float, miss: float) -> str:
        """The advice of a path too fast for node_dt: a node_dt that was tried and meets PATH_TOLERANCE."""
        # the miss falls as node_dt^5-6 once the nodes resolve the path (measured), more slowly near the kinks
        # of the timing law at the ends of a move: start from that estimate and halve until one is accepted
        trial = float(f"{dt * 0.5 * (PATH_TOLERANCE / miss) ** 0.25:.2g}")
        for _ in range(6):
            if math.ceil(max(pth.end_time, prof.end_time) / trial) > 200_000:
                break
            try:
                cls(robot, pth, prof, node_dt=trial)
            except ConfigError as exc:
                if not str(exc).startswith("with node_dt"):
                    break  # another problem (a singularity at a finer node): the estimate is all we have
                trial = float(f"{trial / 2:.2g}")
                continue
            return f"node_dt = {trial:g} s meets it"
        return f"try a smaller node_dt (about {trial:.2g} s or less)"

    @staticmethod
    def _check_workspace(tau: np.ndarray, P: np.ndarray, q0: np.ndarray, c: np.ndarray, r_min: float,
                         r_max: float) -> None:
        centre = c[0] * np.stack([np.cos(q0), np.sin(q0)], axis=-1)
        r = np.hypot(*(P - centre).T)
        bad = np.nonzero((r > r_max) | (r < r_min))[0]
        if bad.size:
            i = int(bad[0])
            side = f"beyond the arm's reach {r_max:.6g} m" if r[i] > r_max else f"inside its inner radius {r_min:.6g} m"
            raise ConfigError(f"the path leaves the workspace at t = {tau[i]:.4g} s, p = {_xy(P[i])} m: it is "
                              f"{r[i]:.6g} m from the arm's base point c_0 e_0 = {_xy(centre[i])} m, {side}")

    # -- constructors ---------------------------------------------------------------------------------------
    @classmethod
    def line(cls, robot: Robot, start: ArrayLike, end: ArrayLike, duration: float, *, t_start: float = 0.0,
             base_attitude: AttitudeProfile | float = 0.0, **kw: Any) -> TaskSpaceReference:
        """The hand along a straight line from ``start`` to ``end`` [m] in ``duration`` [s] (see the class)."""
        return cls(robot, LinePath(start, end, duration, t_start), base_attitude, **kw)

    @classmethod
    def circle(cls, robot: Robot, center: ArrayLike, radius: float, duration: float, *, start_angle: float = 0.0,
               sweep: float = 2.0 * math.pi, t_start: float = 0.0, base_attitude: AttitudeProfile | float = 0.0,
               **kw: Any) -> TaskSpaceReference:
        """The hand around an arc of a circle (see :class:`CirclePath`)."""
        return cls(robot, CirclePath(center, radius, duration, start_angle, sweep, t_start), base_attitude, **kw)

    @classmethod
    def waypoints(cls, robot: Robot, points: ArrayLike, times: ArrayLike, *,
                  base_attitude: AttitudeProfile | float = 0.0, **kw: Any) -> TaskSpaceReference:
        """The hand through ``points`` at ``times``, stopping at each (see :class:`WaypointPath`)."""
        return cls(robot, WaypointPath(points, times), base_attitude, **kw)

    @classmethod
    @check_call_keywords
    def from_dict(cls, robot: Robot, d: dict[str, Any]) -> TaskSpaceReference:
        """From :meth:`to_dict` (the ``type`` key is optional) and the robot."""
        args = {k: v for k, v in d.items() if k != "type"}
        if "path" not in args:
            raise ConfigError("a task-space reference needs a path table")
        path = args.pop("path")
        base = args.pop("base_attitude", 0.0)
        unknown = set(args) - {"joints_guess", "node_dt", "min_singular_value"}
        if unknown:
            raise ConfigError(f"unknown task-space reference key(s) {sorted(unknown)}")
        return cls(robot, path, base, **args)

    # -- the Reference protocol -----------------------------------------------------------------------------
    def pack(self, m: int) -> np.ndarray:
        if m != self._robot.n_dof:
            raise ConfigError(f"the task-space reference was solved for a robot with {self._robot.n_dof} "
                              f"coordinates, this one has {m}")
        return self._nodes.pack(m)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": "task_space", "path": self._path.to_dict(),
                             "base_attitude": self._profile.to_dict(), "node_dt": self._node_dt,
                             "joints_guess": self._joints_guess.tolist()}
        if self._min_singular_value is not None:
            d["min_singular_value"] = self._min_singular_value
        return d

    # -- what it is made of ---------------------------------------------------------------------------------
    @property
    def robot(self) -> Robot:
        return self._robot

    @property
    def path(self) -> Path:
        return self._path

    @property
    def base_attitude(self) -> AttitudeProfile:
        return self._profile

    @property
    def nodes(self) -> QuinticHermite:
        """The joint-space nodes (times, q, dq, ddq) the reference interpolates."""
        return self._nodes

    @property
    def singular_values(self) -> np.ndarray:
        """sigma_min(J_m) [m/rad] at every node."""
        return self._sigma

    @property
    def min_singular_value(self) -> float:
        """The singularity threshold used [m/rad]."""
        return self._floor

    @property
    def end_time(self) -> float:
        """The time of the last node [s]; the reference is at rest afterwards."""
        return float(self._nodes.times[-1])

    def desired_hand(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The path's own (p, v, a) at times t [s] (each (K, 2)), for comparison with the hand of q_d or q."""
        return self._path.evaluate(t)

    def __repr__(self) -> str:
        return f"TaskSpaceReference({self.to_dict()!r})"

    def __setattr__(self, name: str, value: Any) -> None:
        if hasattr(self, "_nodes"):
            raise AttributeError(f"TaskSpaceReference is immutable (cannot set {name})")
        object.__setattr__(self, name, value)


def _xy(p: np.ndarray) -> str:
    return f"({p[0]:.4g}, {p[1]:.4g})"
