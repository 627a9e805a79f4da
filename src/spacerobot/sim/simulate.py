"""``simulate`` and ``simulate_batch``: validate a description, pack it, run the compiled driver.

Python objects only describe and assemble; the loop itself is :func:`spacerobot.sim.driver.run_closed_loop`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import positive_scalar, vector
from ..actuators import Actuator
from ..control.base import Controller
from ..errors import ConfigError, SimulationError
from ..model import Robot
from ..reference import Reference, SumOfSines
from ..result import SimulationResult, coordinate_names
from . import driver

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

METHODS = {"rk4": 0, "dopri5": 1}


@dataclass(frozen=True)
class _Plan:
    """Everything the driver needs for one run, validated and packed."""

    y0: np.ndarray
    m: int
    t_final: float
    dt: float
    method: int
    rtol: float
    atol: float
    rec_every: int
    rec_dt: float
    nrec: int
    zoh_every: int
    dt_min: float
    state_limit: float
    max_steps: int
    rp: np.ndarray
    ap: np.ndarray
    refp: np.ndarray
    ckind: int
    cp: np.ndarray
    nz: int
    meta: dict[str, Any]
    state_labels: tuple[str, ...]


def _plan(
    robot: Robot,
    controller: Controller,
    reference: Reference | None,
    *,
    q0: Any,
    dq0: Any = None,
    z0: Any = None,
    t_final: float,
    dt: float = 1e-3,
    actuator: Actuator | None = None,
    method: str = "rk4",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    record_dt: float | None = None,
    sample_period: float | None = None,
    dt_min: float | None = None,
    state_limit: float = 1e6,
    max_steps: int = 10_000_000,
) -> _Plan:
    if not isinstance(robot, Robot):
        raise ConfigError(f"robot must be a spacerobot.Robot, got {type(robot).__name__}")
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller must be a spacerobot controller, got {type(controller).__name__}")
    reference = SumOfSines.paper() if reference is None else reference
    if not isinstance(reference, Reference):
        raise ConfigError(f"reference must be a spacerobot reference, got {type(reference).__name__}")
    actuator = Actuator() if actuator is None else actuator
    if not isinstance(actuator, Actuator):
        raise ConfigError(f"actuator must be a spacerobot.Actuator, got {type(actuator).__name__}")
    m = robot.n_dof
    t_final = positive_scalar("t_final", t_final)
    dt = positive_scalar("dt", dt)
    if dt > t_final:
        raise ConfigError(f"dt = {dt} must not exceed t_final = {t_final}")
    if method not in METHODS:
        raise ConfigError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    rtol = positive_scalar("rtol", rtol)
    atol = positive_scalar("atol", atol)
    state_limit = positive_scalar("state_limit", state_limit)
    if t_final > reference.duration_limit() * (1 + 1e-12):
        raise ConfigError(f"t_final = {t_final} s runs past the end of the sampled reference "
                          f"({reference.duration_limit()} s)")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ConfigError(f"max_steps must be a positive integer, got {max_steps!r}")
    # record grid
    if record_dt is None:
        record_dt = dt * max(1, round(1e-3 / dt)) if method == "rk4" else 1e-3
        record_dt = min(record_dt, t_final)
    record_dt = positive_scalar("record_dt", record_dt)
    if record_dt > t_final:
        raise ConfigError(f"record_dt = {record_dt} must not exceed t_final = {t_final}")
    rec_every = 1
    if method == "rk4":
        rec_every = round(record_dt / dt)
        if rec_every < 1 or abs(rec_every * dt - record_dt) > 1e-9 * record_dt:
            raise ConfigError(f"record_dt = {record_dt} must be a whole multiple of dt = {dt} with rk4")
        n_steps = t_final / dt
        if abs(n_steps - round(n_steps)) > 1e-6 * max(1.0, n_steps):
            raise ConfigError(f"t_final = {t_final} must be a whole multiple of dt = {dt} with rk4")
        n_steps = round(n_steps)
        # a record every rec_every steps, and one at t_final when record_dt does not divide it
        nrec = n_steps // rec_every + 1 + (1 if n_steps % rec_every else 0)
    else:
        nrec = math.floor(t_final / record_dt * (1 + 1e-12)) + 1
        if (nrec - 1) * record_dt < t_final * (1 - 1e-12):
            nrec += 1  # a last record exactly at t_final
    zoh_every = 0
    if sample_period is not None:
        sample_period = positive_scalar("sample_period", sample_period)
        if method != "rk4":
            raise ConfigError("sample_period (zero-order hold) needs method='rk4'")
        zoh_every = round(sample_period / dt)
        if zoh_every < 1 or abs(zoh_every * dt - sample_period) > 1e-9 * sample_period:
            raise ConfigError(f"sample_period = {sample_period} must be a whole multiple of dt = {dt}")
    if dt_min is None:
        dt_min = dt / 1024.0 if method == "rk4" else 1e-12 * max(1.0, t_final)
    dt_min = positive_scalar("dt_min", dt_min)
    # state
    controller.check_compatible(m)
    q0a = vector("q0", q0, m, broadcast=False)
    dq0a = np.zeros(m) if dq0 is None else vector("dq0", dq0, m, broadcast=False)
    nz = controller.state_size(m)
    z0a = controller.initial_state(m) if z0 is None else vector("z0", z0, nz, broadcast=False)
    y0 = np.concatenate([q0a, dq0a, z0a]).astype(np.float64)
    meta = {
        "robot": robot.to_dict(),
        "controller": controller.to_dict(),
        "reference": reference.to_dict(),
        "actuator": {
            "dead_zone": None if actuator.dead_zone is None else actuator.dead_zone.to_dict(),
            "saturation": None if actuator.saturation is None else actuator.saturation.to_dict(),
        },
        "settings": {"t_final": t_final, "dt": dt, "method": method, "rtol": rtol, "atol": atol,
                     "record_dt": record_dt, "sample_period": sample_period, "dt_min": dt_min,
                     "state_limit": state_limit, "q0": q0a.tolist(), "dq0": dq0a.tolist()},
    }
    return _Plan(
        y0=y0, m=m, t_final=t_final, dt=dt, method=METHODS[method], rtol=rtol, atol=atol, rec_every=rec_every,
        rec_dt=record_dt, nrec=nrec, zoh_every=zoh_every, dt_min=dt_min, state_limit=state_limit,
        max_steps=int(max_steps), rp=np.array(robot.packed), ap=actuator.pack(m),
        refp=reference.pack(m), ckind=int(controller.kind), cp=np.ascontiguousarray(controller.pack(m),
                                                                                     dtype=np.float64),
        nz=nz, meta=meta, state_labels=tuple(controller.state_labels(m)),
    )


def _message(status: int, cause: int, t_stop: float) -> str:
    if status == driver.ST_OK:
        return ""
    return f"{driver.STATUS_NAMES[status]} at t = {t_stop:.6g} s: {driver.CAUSE_TEXT[cause]}"


def _result(plan: _Plan, T, Y, V, TAU, REF, info, raise_on_failure: bool) -> SimulationResult:
    status, t_stop, cause, k = int(info[0]), float(info[1]), int(info[2]), int(info[3])
    m = plan.m
    msg = _message(status, cause, t_stop)
    if status != driver.ST_OK and raise_on_failure:
        raise SimulationError(msg)
    return SimulationResult(
        t=T[:k].copy(), q=Y[:k, :m].copy(), dq=Y[:k, m : 2 * m].copy(), z=Y[:k, 2 * m :].copy(),
        qd=REF[:k, :m].copy(), dqd=REF[:k, m : 2 * m].copy(), ddqd=REF[:k, 2 * m :].copy(),
        v=V[:k].copy(), tau=TAU[:k].copy(), status=driver.STATUS_NAMES[status],
        status_time=t_stop if status != driver.ST_OK else plan.t_final, message=msg,
        stats={"n_steps": int(info[4]), "n_rejected": int(info[5]), "n_rhs": int(info[6])},
        meta=plan.meta, state_labels=plan.state_labels,
    )


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference | None = None,
    *,
    q0: Any,
    t_final: float,
    dq0: Any = None,
    z0: Any = None,
    dt: float = 1e-3,
    actuator: Actuator | None = None,
    method: str = "rk4",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    record_dt: float | None = None,
    sample_period: float | None = None,
    dt_min: float | None = None,
    state_limit: float = 1e6,
    max_steps: int = 10_000_000,
    raise_on_failure: bool = False,
) -> SimulationResult:
    """Simulate the closed loop ``robot`` + ``actuator`` + ``controller`` tracking ``reference``.

    Args:
        robot: the plant (the controller may carry its own, different, nominal robot).
        controller: a controller configuration (PD, SMC, MBFT, NNFT, PNN, OpenLoop).
        reference: q_d(t); default the paper's ``q_d = sin t``.
        q0, dq0: initial state [rad, rad/s] (dq0 defaults to rest); z0: controller state (default its own).
        t_final: duration [s]; dt: step (rk4) or first step (dopri5) [s].
        actuator: dead zone and limits (default ideal: tau = v).
        method: "rk4" (fixed step, default) or "dopri5" (error-controlled, ``rtol``/``atol``; records between
            its steps come from its 4th-order continuous extension, so ``record_dt`` does not cap the step).
        record_dt: output interval [s] (default 1 ms, a multiple of dt for rk4).
        sample_period: zero-order-hold period of a digital controller [s] (rk4 only; None = continuous).
        dt_min: smallest step when the funnel guard halves a step (default dt/1024) [s].
        state_limit: |state| above which the run counts as diverged.
        raise_on_failure: raise SimulationError instead of returning a non-"ok" status.

    Returns:
        A :class:`~spacerobot.result.SimulationResult`; a run that diverges or leaves the funnel stops there
        and says when and why in ``status``, ``status_time`` and ``message``.
    """
    plan = _plan(robot, controller, reference, q0=q0, dq0=dq0, z0=z0, t_final=t_final, dt=dt,
                 actuator=actuator, method=method, rtol=rtol, atol=atol, record_dt=record_dt,
                 sample_period=sample_period, dt_min=dt_min, state_limit=state_limit, max_steps=max_steps)
    ny = plan.y0.shape[0]
    T = np.zeros(plan.nrec)
    Y = np.zeros((plan.nrec, ny))
    V = np.zeros((plan.nrec, plan.m))
    TAU = np.zeros((plan.nrec, plan.m))
    REF = np.zeros((plan.nrec, 3 * plan.m))
    info = np.zeros(8)
    driver.run_closed_loop(plan.y0, plan.m, plan.t_final, plan.dt, plan.method, plan.rtol, plan.atol,
                           plan.rec_every, plan.rec_dt, plan.zoh_every, plan.dt_min, plan.state_limit,
                           plan.max_steps, plan.rp, plan.ap, plan.refp, plan.ckind, plan.cp, T, Y, V, TAU, REF,
                           info)
    return _result(plan, T, Y, V, TAU, REF, info, raise_on_failure)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Stacked results of :func:`simulate_batch`: arrays have a leading run axis.

    Runs that stopped early keep their last state in the remaining rows and are flagged in ``status``
    (``n_recorded`` says how many rows are real).
    """

    t: np.ndarray  #: (N,) common record times
    q: np.ndarray  #: (R, N, m)
    dq: np.ndarray
    z: np.ndarray
    qd: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    status: tuple[str, ...]
    status_time: np.ndarray
    n_recorded: np.ndarray
    results: tuple[SimulationResult, ...]

    def __len__(self) -> int:
        return self.q.shape[0]

    def __getitem__(self, i: int) -> SimulationResult:
        """Run i as a full :class:`SimulationResult` (needs ``keep_results=True``)."""
        if not self.results:
            raise ConfigError("this batch was run with keep_results=False; use its stacked arrays or to_dataframe()")
        return self.results[i]

    @property
    def e(self) -> np.ndarray:
        """Tracking errors q - q_d [rad], (R, N, m)."""
        return self.q - self.qd

    def to_dataframe(self) -> pd.DataFrame:
        """A long table: one row per (run, record) that was really recorded, columns ``run``, ``t``, ``status``
        and ``q_*``, ``e_*``, ``v_*``, ``tau_*`` per coordinate (base, joint1, ...)."""
        import pandas as pd

        names = coordinate_names(self.q.shape[2])
        frames = []
        for r in range(len(self)):
            k = int(self.n_recorded[r])
            cols: dict[str, Any] = {"run": np.full(k, r), "t": self.t[:k], "status": [self.status[r]] * k}
            for key, arr in (("q", self.q), ("e", self.e), ("v", self.v), ("tau", self.tau)):
                for j, name in enumerate(names):
                    cols[f"{key}_{name}"] = arr[r, :k, j]
            frames.append(pd.DataFrame(cols))
        return pd.concat(frames, ignore_index=True)


def simulate_batch(variants: Sequence[Mapping[str, Any]], *, keep_results: bool = True,
                   **common: Any) -> BatchResult:
    """Run many variants of one closed loop in parallel across the cores.

    ``common`` holds the :func:`simulate` arguments shared by every run (including ``robot``,
    ``controller`` and ``reference`` by name); each entry of ``variants`` overrides some of them (e.g.
    ``{"q0": ...}``, ``{"robot": ...}``, ``{"controller": PD(...)}``). Every run must use the same controller
    type, number of coordinates and time grid. ``keep_results=False`` skips building per-run result objects.
    """
    if isinstance(variants, Mapping) or not isinstance(variants, Sequence) or len(variants) == 0:
        raise ConfigError("variants must be a non-empty list of dicts of simulate() arguments")
    allowed = set(simulate.__code__.co_varnames[: simulate.__code__.co_argcount
                                                + simulate.__code__.co_kwonlyargcount])
    allowed.discard("raise_on_failure")
    unknown = set(common) - allowed
    if unknown:
        raise ConfigError(f"unknown simulate_batch argument(s) {sorted(unknown)}")
    plans = []
    for i, var in enumerate(variants):
        bad = set(var) - allowed
        if bad:
            raise ConfigError(f"variant {i}: unknown argument(s) {sorted(bad)}")
        kw = {**common, **var}
        try:
            robot = kw.pop("robot")
            controller = kw.pop("controller")
        except KeyError as exc:
            raise ConfigError(f"variant {i}: {exc.args[0]} is required") from None
        reference = kw.pop("reference", None)
        try:
            plans.append(_plan(robot, controller, reference, **kw))
        except ConfigError as exc:
            raise ConfigError(f"variant {i}: {exc}") from None
    p0 = plans[0]
    for i, p in enumerate(plans[1:], 1):
        same = (p.m, p.ckind, p.nz, p.nrec, p.t_final, p.dt, p.method, p.rec_every, p.rec_dt, p.zoh_every) == (
            p0.m, p0.ckind, p0.nz, p0.nrec, p0.t_final, p0.dt, p0.method, p0.rec_every, p0.rec_dt, p0.zoh_every)
        if not same:
            raise ConfigError(f"variant {i} differs from variant 0 in controller type, size or time grid; "
                              "a batch shares those")
    R = len(plans)

    def stack(attr: str) -> np.ndarray:
        rows = [getattr(p, attr) for p in plans]
        width = max(r.shape[0] for r in rows)
        out = np.zeros((R, width))
        for r, row in enumerate(rows):
            out[r, : row.shape[0]] = row
        return out

    Y0 = np.stack([p.y0 for p in plans])
    ny = Y0.shape[1]
    m, nrec = p0.m, p0.nrec
    T = np.zeros((R, nrec))
    Y = np.zeros((R, nrec, ny))
    V = np.zeros((R, nrec, m))
    TAU = np.zeros((R, nrec, m))
    REF = np.zeros((R, nrec, 3 * m))
    INFO = np.zeros((R, 8))
    def per_run(attr: str, dtype: type = np.float64) -> np.ndarray:
        return np.array([getattr(p, attr) for p in plans], dtype=dtype)

    driver.run_batch(Y0, m, p0.t_final, p0.dt, p0.method, per_run("rtol"), per_run("atol"), p0.rec_every,
                     p0.rec_dt, p0.zoh_every, per_run("dt_min"), per_run("state_limit"),
                     per_run("max_steps", np.int64), stack("rp"), stack("ap"), stack("refp"), p0.ckind,
                     stack("cp"), T, Y, V, TAU, REF, INFO)
    results = tuple(_result(p, T[r], Y[r], V[r], TAU[r], REF[r], INFO[r], False) for r, p in
                    enumerate(plans)) if keep_results else ()
    t_grid = T[int(np.argmax(INFO[:, 3]))]
    return BatchResult(
        t=t_grid, q=Y[:, :, :m], dq=Y[:, :, m : 2 * m], z=Y[:, :, 2 * m :], qd=REF[:, :, :m], v=V, tau=TAU,
        status=tuple(driver.STATUS_NAMES[int(s)] for s in INFO[:, 0]), status_time=INFO[:, 1].copy(),
        n_recorded=INFO[:, 3].astype(int), results=results,
    )
