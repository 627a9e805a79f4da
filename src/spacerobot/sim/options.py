"""Solver options in one validated, immutable object: :class:`SolverOptions`.

``simulate(..., t_final=30, dt=1e-4, method="dopri5")`` and ``SolverOptions(t_final=30, dt=1e-4,
method="dopri5")`` take the same keywords; an unknown keyword is a :class:`~spacerobot.errors.ConfigError` that
lists the valid ones.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._validate import (
    check_call_keywords,
    check_keywords,
    did_you_mean,
    from_table,
    positive_int,
    positive_scalar,
    whole_multiple,
)
from ..errors import ConfigError, UnknownKeywordError

METHODS = ("rk4", "dopri5")
#: dopri5's rtol must lie in this range (rtol = 0.5 let a stable loop "diverge"; 1e-200 reported a non-finite
#: derivative that does not exist, and 1e-22 took 1e7 steps)
RTOL_RANGE = (1e-13, 0.1)
#: the most rk4 steps a run may plan (1e11 steps: about a day at a microsecond a step)
MAX_RK4_STEPS = 1e11
#: the smallest step [s] (rk4) or first step (dopri5) a run may ask for
MIN_DT = 1e-12


#: the default bound on |state| [rad, rad/s, ...]: a run beyond it is reported as diverged
STATE_LIMIT = 1e6


def solver_defaults(method: str, t_final: float, dt: float) -> dict[str, float]:
    """The values :func:`spacerobot.simulate` uses for ``record_dt``, ``dt_min`` and ``state_limit`` when not given
    (one rule for the Python API and for scenario files).

    ``record_dt``: 1 ms, rounded to a whole multiple of ``dt`` for rk4 (at least ``dt``), at most ``t_final``;
    ``dt_min``: ``dt / 1024`` for rk4 (ten halvings of the step), ``1e-12 * max(1, t_final)`` for dopri5 (never
    above ``dt``); ``state_limit``: :data:`STATE_LIMIT`. Units: s.
    """
    record_dt = dt * max(1, round(1e-3 / dt)) if method == "rk4" else 1e-3
    dt_min = dt / 1024.0 if method == "rk4" else min(dt, 1e-12 * max(1.0, t_final))
    return {"record_dt": min(record_dt, t_final), "dt_min": dt_min, "state_limit": STATE_LIMIT}


@check_keywords
@dataclass(frozen=True)
class SolverOptions:
    """How to integrate a closed loop.

    Args:
        t_final: duration [s], > 0.
        dt: step [s] for rk4 (t_final and record_dt must be whole multiples of it); the first step for dopri5.
        method: "rk4" (fixed step, with the funnel stage guard) or "dopri5" (Dormand-Prince 5(4), steps set by
            error control alone; records between steps come from its 4th-order continuous extension).
        rtol, atol: dopri5's relative and absolute tolerances [-, state units]; default 1e-8 and 1e-10 here (a
            scenario file must state both for dopri5; campaigns and tuning default to 1e-6 and 1e-8).
        record_dt: output interval [s]; default 1 ms (rounded to a whole multiple of dt for rk4), capped at
            t_final. It never limits dopri5's step.
        sample_period: zero-order-hold period of a digital controller [s] (rk4 only, a whole multiple of dt;
            None = continuous-time control).
        dt_min: smallest step [s]. rk4: the funnel guard halves a step whose stage leaves a barrier's feasible
            set, down to dt_min (default dt/1024), then stops with "left the funnel". dopri5: the same halving
            on a barrier violation, and error control asking for a step below dt_min stops the run with "step
            size too small"; default 1e-12 max(1, t_final) (a step that small no longer advances t reliably).
        state_limit: |state| above which the run counts as diverged [state units], > 0 (default 1e6).
        max_steps: dopri5 only: the most steps (accepted and rejected) before the run stops with "too many
            steps" (default 10^7, ~20 s of compute for the paper's robot); rk4's step count is t_final/dt.
    """

    t_final: float
    dt: float = 1e-3
    method: str = "rk4"
    rtol: float = 1e-8
    atol: float = 1e-10
    record_dt: float | None = None
    sample_period: float | None = None
    dt_min: float | None = None
    state_limit: float = STATE_LIMIT
    max_steps: int = 10_000_000
    #: the options among record_dt, dt_min that were left to their defaults (set by __post_init__; not a field)
    _derived: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        t_final = positive_scalar("t_final", self.t_final)
        dt = positive_scalar("dt", self.dt)
        if dt > t_final:
            raise ConfigError(f"dt = {dt} must not exceed t_final = {t_final}")
        if dt < MIN_DT:  # 1e-320 overflowed t_final / dt and 1e-3 / dt into an OverflowError
            raise ConfigError(f"dt = {dt:g} s is below {MIN_DT:g} s")
        if self.method not in METHODS:
            raise ConfigError(f"method must be one of {sorted(METHODS)}, got {self.method!r}")
        if self.method == "rk4" and t_final / dt > MAX_RK4_STEPS:  # also an overflowing t_final / dt (dt ~ 1e-320)
            raise ConfigError(f"t_final / dt = {t_final / dt:.3g} rk4 steps, more than {MAX_RK4_STEPS:.0e} (days of "
                              "computing): raise dt, shorten t_final, or use method = 'dopri5'")
        set_(self, "t_final", t_final)
        set_(self, "dt", dt)
        rtol = positive_scalar("rtol", self.rtol)
        if not RTOL_RANGE[0] <= rtol <= RTOL_RANGE[1]:  # below: rounding noise drives the steps; above: no control
            raise ConfigError(f"rtol = {rtol:g} must be between {RTOL_RANGE[0]:g} (below it the error estimate is "
                              f"rounding noise and the step shrinks without end) and {RTOL_RANGE[1]:g} (above it the "
                              "error control no longer follows the solution)")
        set_(self, "rtol", rtol)
        set_(self, "atol", positive_scalar("atol", self.atol))
        set_(self, "state_limit", positive_scalar("state_limit", self.state_limit))
        set_(self, "max_steps", positive_int("max_steps", self.max_steps))
        # which defaults were derived from the other options (replace() derives those again, and keeps given ones)
        set_(self, "_derived", frozenset(n for n in ("record_dt", "dt_min") if getattr(self, n) is None))
        record_dt = self.record_dt
        if record_dt is None:
            record_dt = solver_defaults(self.method, t_final, dt)["record_dt"]
        record_dt = positive_scalar("record_dt", record_dt)
        if record_dt > t_final:
            raise ConfigError(f"record_dt = {record_dt} must not exceed t_final = {t_final}")
        set_(self, "record_dt", record_dt)
        if self.method == "rk4":
            if not whole_multiple(record_dt, dt):
                raise ConfigError(f"record_dt = {record_dt} must be a whole multiple of dt = {dt} with rk4")
            if not whole_multiple(t_final, dt):
                raise ConfigError(f"t_final = {t_final} must be a whole multiple of dt = {dt} with rk4")
        if self.sample_period is not None:
            sp = positive_scalar("sample_period", self.sample_period)
            if self.method != "rk4":
                raise ConfigError("sample_period (zero-order hold) needs method='rk4'")
            if not whole_multiple(sp, dt):
                raise ConfigError(f"sample_period = {sp} must be a whole multiple of dt = {dt}")
            set_(self, "sample_period", sp)
        dt_min = self.dt_min
        if dt_min is None:
            dt_min = solver_defaults(self.method, t_final, dt)["dt_min"]
        dt_min = positive_scalar("dt_min", dt_min)
        if dt_min > dt:
            raise ConfigError(f"dt_min = {dt_min} must not exceed dt = {dt} (the smallest step the funnel guard or the "
                              "error control may take)")
        set_(self, "dt_min", dt_min)

    @classmethod
    @check_call_keywords
    def names(cls) -> tuple[str, ...]:
        """The keyword names (the same in simulate())."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_keywords(cls, **kw: Any) -> SolverOptions:
        """Like the constructor, but an unknown keyword is a ConfigError naming the valid ones."""
        unknown = sorted(set(kw) - set(cls.names()))
        if unknown:
            raise UnknownKeywordError(f"unknown keyword(s) {unknown}{did_you_mean(unknown, cls.names())}; the solver "
                                      f"options are {list(cls.names())}")
        if "t_final" not in kw:
            raise ConfigError("t_final is required")
        return cls(**kw)

    @classmethod
    @check_call_keywords
    def from_dict(cls, d: dict[str, Any]) -> SolverOptions:
        """The inverse of :meth:`to_dict` (its keys; a one-line ConfigError for an unknown one)."""
        return from_table(cls, d)

    def replace(self, **changes: Any) -> SolverOptions:
        """A copy with some options changed (validated again). record_dt and dt_min, if they were left to their
        defaults (derived from dt, method and t_final), are derived again; a value that was given stays as given."""
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for derived in self._derived:
            if derived not in changes:
                kw[derived] = None
        kw.update(changes)
        return SolverOptions.from_keywords(**kw)

    # -- derived grid quantities ----------------------------------------------------------------------------
    @property
    def rec_every(self) -> int:
        """rk4: steps between records."""
        return round(self.record_dt / self.dt) if self.method == "rk4" else 1  # type: ignore[operator]

    @property
    def zoh_every(self) -> int:
        """Steps between zero-order-hold samples (0: continuous)."""
        return 0 if self.sample_period is None else round(self.sample_period / self.dt)

    @property
    def n_records(self) -> int:
        """Number of records: one at t = 0, every record_dt, and one at t_final if record_dt does not divide it."""
        rec = float(self.record_dt)  # type: ignore[arg-type]
        if self.method == "rk4":
            n_steps = round(self.t_final / self.dt)
            return n_steps // self.rec_every + 1 + (1 if n_steps % self.rec_every else 0)
        nrec = math.floor(self.t_final / rec * (1 + 1e-12)) + 1
        if (nrec - 1) * rec < self.t_final * (1 - 1e-12):
            nrec += 1  # a last record exactly at t_final
        return nrec

    def record_times(self) -> np.ndarray:
        """The planned record times [s], (n_records,), as the driver computes them (bit for bit): rk4 records at
        the end of every ``rec_every``-th step of dt and of the last step; dopri5 at ``min(k record_dt, t_final)``.
        A run that stops early recorded a prefix of them."""
        n = self.n_records
        if self.method == "rk4":
            n_steps = round(self.t_final / self.dt)
            steps = np.arange(self.rec_every, n_steps + 1, self.rec_every, dtype=np.int64)
            if n_steps % self.rec_every:
                steps = np.append(steps, n_steps)
            times = np.concatenate([[0.0], steps * self.dt])
        else:
            times = np.minimum(np.arange(n, dtype=np.int64) * float(self.record_dt), self.t_final)  # type: ignore[arg-type]
        assert times.shape[0] == n
        return times

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
