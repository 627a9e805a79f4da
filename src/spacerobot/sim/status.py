"""How a run ended: :class:`Status`, a string-valued enum (``res.status == "ok"`` works, and so does
``res.status is Status.OK``)."""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """The end of a run; every value but ``OK`` means the run stopped early, at ``status_time``."""

    OK = "ok"
    DIVERGED = "diverged"  #: non-finite or too large state, non-finite command, singular mass matrix
    LEFT_FUNNEL = "left the funnel"  #: a stage left a barrier's feasible set even at the smallest step
    STEP_TOO_SMALL = "step size too small"  #: dopri5's error control asked for a step below dt_min
    MAX_STEPS = "too many steps"  #: dopri5 took max_steps steps before t_final
    INTERNAL = "internal error"  #: the law returned a status other than 0 or 1 (a bug in the law)


#: the driver's integer status codes (sim/driver.py ST_*) in order
STATUS_BY_CODE = (Status.OK, Status.DIVERGED, Status.LEFT_FUNNEL, Status.STEP_TOO_SMALL, Status.MAX_STEPS,
                  Status.INTERNAL)
