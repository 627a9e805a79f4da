"""Figures of a run in the robot's own terms, computed from its results: the hand's path against a task-space
reference's desired path, and the drift of a free-floating base against the generalised Jacobian's prediction.

:func:`hand_path_figure` draws the hand of the recorded q (forward kinematics,
:func:`~spacerobot.model.kinematics.end_effector_position`) over the path the reference asks for
(:meth:`TaskSpaceReference.desired_hand` at the record times) and the distance between the two [mm] against time.
:func:`base_drift_figure` draws the recorded base attitude of a free-floating run against
:func:`~spacerobot.model.kinematics.free_floating_base_attitude` of the recorded joint path (the line integral of
``-H_bb^-1 H_bm dq_m``, plus ``int L0 / H_bb dt`` when the run starts with an angular momentum L0 != 0).
:func:`motion_summary` computes the summary figures of whichever applies to a scenario's run, and
:func:`motion_figures` writes the figures too (``spacerobot run``; ``--no-figures`` computes the summary only).
Figures are Matplotlib ``Figure`` objects, never pyplot.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError
from .model import Robot
from .model.kinematics import angular_momentum, end_effector_position, free_floating_base_attitude
from .task_space import TaskSpaceReference

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .result import SimulationResult

__all__ = ["base_drift", "base_drift_figure", "hand_path_deviation", "hand_path_figure", "motion_figures",
           "motion_summary"]


def hand_path_deviation(result: SimulationResult, reference: TaskSpaceReference, robot: Robot
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hand [m] (N, 2), desired [m] (N, 2), distance [m] (N,)) at the record times of ``result``."""
    if not isinstance(reference, TaskSpaceReference):
        raise ConfigError(f"reference must be a TaskSpaceReference, got {type(reference).__name__}")
    hand = end_effector_position(robot, result.q)
    want = reference.desired_hand(result.t)[0]
    return hand, want, np.hypot(*(hand - want).T)


def hand_path_figure(result: SimulationResult, reference: TaskSpaceReference, robot: Robot, title: str = ""
                     ) -> Figure:
    """The hand's path (x, y) against the desired one, and their distance [mm] against time [s]."""
    from matplotlib.figure import Figure

    hand, want, dist = hand_path_deviation(result, reference, robot)
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, width_ratios=[1.1, 1.0])
    ax.plot(want[:, 0], want[:, 1], color="0.55", lw=5.0, alpha=0.5, solid_capstyle="round", label="desired path")
    ax.plot(hand[:, 0], hand[:, 1], color="tab:orange", lw=1.4, label="hand (simulated)")
    ax.plot(*hand[0], "o", color="tab:orange", ms=5, label=f"t = {result.t[0]:g} s")
    ax.plot(*hand[-1], "s", color="tab:orange", ms=5, label=f"t = {result.t[-1]:g} s")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m] (from the system CoM)")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("hand path", fontsize="medium")
    ax2.plot(result.t, 1e3 * dist, color="tab:blue", lw=1.2)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("|p - p_d| [mm]")
    ax2.grid(alpha=0.3)
    ax2.set_title(f"distance from the desired hand position (max {1e3 * dist.max():.3g} mm)", fontsize="medium")
    if title:
        fig.suptitle(title)
    return fig


def base_drift(result: SimulationResult, robot: Robot) -> tuple[np.ndarray, float]:
    """(predicted base attitude [rad] (N,), angular momentum L0 at the start [kg m^2/s], signed: positive
    counter-clockwise, as q_0) for a free-floating run:
    :func:`free_floating_base_attitude` of the recorded joint path from the recorded initial attitude, at the
    run's initial angular momentum L0 (``int L0 / H_bb dt`` over the record times is added when L0 != 0)."""
    L0 = float(robot.angular_momentum(result.q[0], result.dq[0]))
    pred = free_floating_base_attitude(robot, result.q[:, 1:], base0=float(result.q[0, 0]), angular_momentum=L0,
                                       t=result.t)
    return pred, L0


#: |change of the angular momentum| [kg m^2/s] below which a run counts as conserving it (integration error only)
_L_CONSERVED = 1e-6


def angular_momentum_change(result: SimulationResult, robot: Robot) -> float:
    """L(end) - L(0) [kg m^2/s] of a run: zero (to integration error) unless an external torque acts on the base,
    which breaks the premise of the generalised Jacobian's prediction."""
    return float(robot.angular_momentum(result.q[-1], result.dq[-1]) - robot.angular_momentum(result.q[0],
                                                                                               result.dq[0]))


def angular_momentum_largest_change(result: SimulationResult, robot: Robot) -> float:
    """L(t) - L(0) [kg m^2/s] at the record where it is largest in magnitude (signed): what breaks the prediction's
    premise even when L returns to L(0) by the end (a base torque that averages to zero over the run)."""
    dL = angular_momentum(robot, result.q, result.dq) - angular_momentum(robot, result.q[0], result.dq[0])
    return float(dL[np.argmax(np.abs(dL))])


def base_drift_figure(result: SimulationResult, robot: Robot, title: str = "") -> Figure:
    """The base attitude of a free-floating run against the generalised Jacobian's prediction, and the joints."""
    from matplotlib.figure import Figure

    pred, L0 = base_drift(result, robot)
    fig = Figure(figsize=(8.0, 5.2), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    ax.plot(result.t, result.q[:, 0], color="tab:blue", lw=2.2, label="base attitude q_0 (simulated)")
    rest = " + int L(0) / H_bb dt" if L0 != 0.0 else ""
    ax.plot(result.t, pred, color="k", lw=1.0, ls="--", label=f"predicted: q_0(0) + int -H_bb^-1 H_bm dq_m{rest}")
    ax.set_ylabel("q_0 [rad]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    title_text = (f"base drift {result.q[-1, 0] - result.q[0, 0]:+.4g} rad (unactuated base); "
                  f"max |simulated - predicted| = {np.abs(result.q[:, 0] - pred).max():.2g} rad")
    dL = angular_momentum_largest_change(result, robot)
    if abs(dL) > _L_CONSERVED:
        pushed = (result.meta.get("environment") or {}).get("disturbance") is not None
        why = "an external torque" if pushed else "the integration error (no external torque acts)"
        title_text += (f"\nthe prediction assumes the angular momentum conserved; {why} changed it by up to "
                       f"{dL:+.3g} kg m^2/s")
    ax.set_title(title_text, fontsize="medium")
    for j in range(1, result.q.shape[1]):
        ax2.plot(result.t, result.q[:, j], lw=1.2, label=f"joint {j}")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("q_j [rad]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def motion_summary(scenario: Any, result: SimulationResult) -> dict[str, float]:
    """The summary figures of a scenario's run in the robot's own terms, computed, not drawn (empty when
    neither applies): ``hand_path_max_deviation_m`` [m] for a task-space reference; ``base_drift_rad`` [rad],
    ``base_drift_max_prediction_error_rad`` [rad], ``initial_angular_momentum`` (L(0), signed),
    ``angular_momentum_change`` (L(end) - L(0)) and ``angular_momentum_largest_change`` (L(t) - L(0) where largest
    in magnitude; the prediction assumes 0, which an external torque on the base breaks) [kg m^2/s] for a
    free-floating base. ``spacerobot run`` writes them into ``run.json``, with or without figures."""
    out: dict[str, float] = {}
    robot = scenario.robot
    if isinstance(scenario.reference, TaskSpaceReference):
        _, _, dist = hand_path_deviation(result, scenario.reference, robot)
        out["hand_path_max_deviation_m"] = float(dist.max())
    if getattr(scenario.actuator, "free_base", False):
        pred, L0 = base_drift(result, robot)
        out["base_drift_rad"] = float(result.q[-1, 0] - result.q[0, 0])
        out["base_drift_max_prediction_error_rad"] = float(np.abs(result.q[:, 0] - pred).max())
        out["initial_angular_momentum"] = L0
        out["angular_momentum_change"] = angular_momentum_change(result, robot)  # 0 unless a disturbance acts
        out["angular_momentum_largest_change"] = angular_momentum_largest_change(result, robot)
    return out


def motion_figures(scenario: Any, result: SimulationResult, directory: str | os.PathLike[str]) -> list[str]:
    """Write ``hand_path`` (task-space reference) and ``base_drift`` (free-floating base) figures of a scenario's
    run into ``directory`` (PNG and SVG); returns the names of those written (empty when neither applies). Their
    summary figures are :func:`motion_summary`'s."""
    from .plotting import save_figure

    robot = scenario.robot
    written = []
    if isinstance(scenario.reference, TaskSpaceReference):
        save_figure(hand_path_figure(result, scenario.reference, robot, f"{scenario.name}: hand path"), directory,
                    "hand_path")
        written.append("hand_path")
    if getattr(scenario.actuator, "free_base", False):
        save_figure(base_drift_figure(result, robot, f"{scenario.name}: base attitude drift"), directory,
                    "base_drift")
        written.append("base_drift")
    return written
