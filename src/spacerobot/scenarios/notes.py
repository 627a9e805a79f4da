"""Caveats of a valid scenario that a run summary or report should state (not errors: the run is allowed).

* The controller inverts a dead zone other than the plant's (``[controller.dead_zone]`` differs from
  ``[actuator.dead_zone]``): allowed, it is a kind of model uncertainty, but it must not go unnoticed.
* The funnel's fixed time is not inside the run (``Ts >= t_final``): the "after Ts" metrics do not apply.
* A preset of a controller without a model (pd, nnft) with no ``[controller.nominal]`` is designed for the plant
  ``[robot]`` itself: its gains use the true inertia, which a real controller would not know.
* dopri5 on a law whose torque jumps (sim/chatter.py): allowed, but the run crawls.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..model import Robot
from ..sim.chatter import chatter_reason
from .build import SolverSettings

__all__ = ["environment_summary", "preset_per_plant_note", "scenario_notes"]

_DEAD_ZONE_FIELDS = ("b_right", "b_left", "h_right", "h_left")


class _ScenarioLike(Protocol):
    """What the notes read of a :class:`~spacerobot.scenarios.Scenario`."""

    robot: Robot
    controller: Any
    actuator: Any
    solver: SolverSettings
    raw: Any


def _numbers(x: Any) -> str:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    return f"{a[0]:g}" if a.size == 1 else "[" + ", ".join(f"{v:g}" for v in a) + "]"


def _dead_zone_note(sc: _ScenarioLike) -> str | None:
    inverted = getattr(sc.controller, "dead_zone", None)
    plant = sc.actuator.dead_zone
    if inverted is None or plant is None:
        return None
    m = sc.robot.n_dof
    diffs = []
    for key in _DEAD_ZONE_FIELDS:
        a = np.broadcast_to(np.asarray(getattr(inverted, key), dtype=float), (m,))
        b = np.broadcast_to(np.asarray(getattr(plant, key), dtype=float), (m,))
        if not np.array_equal(a, b):
            diffs.append(f"{key} {_numbers(a)} vs {_numbers(b)}")
    if not diffs:
        return None
    return ("the controller inverts a dead zone other than the plant's ([controller.dead_zone] vs "
            f"[actuator.dead_zone]: {'; '.join(diffs)}): a deliberate mismatch is model uncertainty")


def _ts_note(sc: _ScenarioLike, funnel: Any, whose: str) -> str | None:
    if funnel is None:
        return None
    Ts = np.atleast_1d(np.asarray(funnel.Ts, dtype=float))
    t_final = sc.solver.t_final
    if not (Ts >= t_final).any():
        return None
    return (f"{whose}Ts = {_numbers(Ts)} s is not before solver.t_final = {t_final:g} s: the run ends before "
            "the funnel's fixed time, so the metrics after Ts (RMSE, max |e|, in the funnel) are n/a")


def _preset_note(sc: _ScenarioLike) -> str | None:
    table = getattr(sc, "raw", {}).get("controller", {})
    if "preset" not in table or "nominal" in table or getattr(sc.controller, "nominal", None) is not None:
        return None
    return (f"controller.preset = {table['preset']!r} designs the {table.get('type', '')} gains for the plant "
            "[robot] itself (no [controller.nominal] given): they use the true inertia, not a model of it")


def preset_per_plant_note(sc: _ScenarioLike, what: str) -> str | None:
    """For a study that varies the plant (a campaign's runs, a tuning run's plants: ``what``): the base
    scenario's preset without ``[controller.nominal]`` designs the gains anew for each plant, from its true
    inertia, so the study does not test one set of gains against plant uncertainty. None otherwise."""
    if _preset_note(sc) is None:
        return None
    table = sc.raw.get("controller", {})
    return (f"controller.preset = {table['preset']!r} of the base scenario has no [controller.nominal], so it "
            f"designs the {table.get('type', '')} gains anew for each {what}'s own [robot], from its true inertia: "
            f"the {what}s do not test one set of gains against the plant's uncertainty; give [controller.nominal] "
            "to design them once")


def _chatter_note(sc: _ScenarioLike) -> str | None:
    return chatter_reason(sc.controller, sc.actuator, sc.solver.method)


def scenario_notes(scenario: _ScenarioLike, funnel: Any = None) -> list[str]:
    """The caveats of ``scenario`` as sentences ([] if none).

    Args:
        scenario: a loaded scenario.
        funnel: the funnel its metrics are checked against, when not the controller's own (e.g. the paper's
            funnel for a controller without one); default the controller's funnel, if it has one.
    """
    notes = []
    own = getattr(scenario.controller, "funnel", None)
    for note in (_dead_zone_note(scenario),
                 _ts_note(scenario, own if funnel is None else funnel,
                          "controller.funnel." if funnel is None or funnel is own else "the reference funnel's "),
                 _preset_note(scenario), _chatter_note(scenario)):
        if note:
            notes.append(note)
    return notes


def environment_summary(scenario: Any, *, short: bool = False) -> str | None:
    """The scenario's ``[environment]`` in words (None when it has none), for a run summary or a listing.

    ``short``: the parts only ("disturbance, noise, delay"), for a table column.
    """
    env = getattr(scenario, "environment", None)
    if env is None:
        return None
    parts = []
    if env.disturbance is not None:
        d = env.disturbance.description
        kind = d.get("kind", "sum_of_sines")
        if short:
            parts.append("disturbance")
        else:
            detail = {"constant": lambda: f"{_numbers(d['torque'])} N m",
                      "sinusoid": lambda: f"amplitude {_numbers(d['amplitude'])} N m, frequency "
                                          f"{_numbers(d['frequency'])} rad/s",
                      "band_limited": lambda: f"rms {_numbers(d['rms'])} N m below {d['bandwidth']:g} Hz, seed "
                                              f"{d['seed']}"}.get(kind, lambda: "sum of sines")()
            parts.append(f"{kind} disturbance ({detail})")
    n = env.noise
    if n is not None:
        if short:
            parts.append("noise")
        else:
            parts.append(f"measurement noise (sigma_q {_numbers(n.sigma_q)} rad, sigma_dq {_numbers(n.sigma_dq)} "
                         f"rad/s, resolution {_numbers(n.resolution)} rad, seed {n.seed})")
    k = int(env.delay_samples)
    if k:
        if short:
            parts.append(f"delay {k}")
        else:
            sp = scenario.solver.sample_period
            parts.append(f"input delay {k} sample{'s' if k > 1 else ''} ({k * sp * 1e3:g} ms at "
                         f"solver.sample_period = {sp * 1e3:g} ms)")
    if not parts:
        return "off" if short else "every part off"
    return ", ".join(parts) if short else "; ".join(parts)
