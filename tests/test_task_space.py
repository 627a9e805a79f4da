"""Task-space references: the hand of q_d(t) follows the path (position, velocity, acceleration) by independent
forward kinematics, dq_d and ddq_d are the derivatives of q_d, the base follows its profile; workspace and
singularity errors; negative controls (a wrong Jdot term, a perturbed node) fail the same checks."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.model import kinematics as kin
from spacerobot.reference import QuinticHermite
from spacerobot.task_space import (
    AttitudeProfile,
    CirclePath,
    LinePath,
    TaskSpaceReference,
    WaypointPath,
    path_from_dict,
    workspace,
)

ROBOT = sr.Robot.paper()
ARM3 = sr.Robot(masses=[40.0, 4.0, 3.0, 2.0], inertias=[16.67, 1.5, 1.5, 1.0], lengths=[1.0, 1.0, 1.0, 0.8],
                com_offsets=[0.5, 0.5, 0.5, 0.4])
# many times, most of them between the 10 ms nodes
TIMES = np.linspace(0.0, 3.2, 4013)


def hand_errors(robot: sr.Robot, ref: TaskSpaceReference, t: np.ndarray = TIMES) -> tuple[float, float, float]:
    q, dq, ddq = ref.evaluate(t, robot.n_dof)
    p, v, a = ref.desired_hand(t)
    return (float(np.abs(kin.end_effector_position(robot, q) - p).max()),
            float(np.abs(kin.end_effector_velocity(robot, q, dq) - v).max()),
            float(np.abs(kin.end_effector_acceleration(robot, q, dq, ddq) - a).max()))


@pytest.fixture(scope="module")
def line() -> TaskSpaceReference:
    # the example's move: 0.5 m up, base attitude held at 0.2 rad
    return TaskSpaceReference.line(ROBOT, [1.2, 0.6], [1.2, 1.1], 2.0, t_start=0.5, base_attitude=0.2)


def test_the_hand_of_q_d_follows_the_line(line: TaskSpaceReference) -> None:
    ep, ev, ea = hand_errors(ROBOT, line)
    assert ep < 1e-10 and ev < 1e-8 and ea < 1e-6
    _, v, a = line.desired_hand(TIMES)
    assert np.abs(v).max() > 0.3 and np.abs(a).max() > 0.5  # the checks compare something that moves


def test_derivatives_are_those_of_q_d(line: TaskSpaceReference) -> None:
    h = 1e-5
    t = TIMES[(TIMES > 0.1) & (TIMES < 3.0)]
    _, dq, ddq = line.evaluate(t, 3)
    qp, dqp, _ = line.evaluate(t + h, 3)
    qm, dqm, _ = line.evaluate(t - h, 3)
    assert np.abs((qp - qm) / (2 * h) - dq).max() < 1e-7
    assert np.abs((dqp - dqm) / (2 * h) - ddq).max() < 1e-5
    assert np.abs(dq).max() > 0.2


def test_the_base_follows_its_profile_and_the_reference_is_at_rest_outside_the_move() -> None:
    prof = AttitudeProfile.quintic(0.1, -0.2, t_end=2.5, t_start=0.5)
    ref = TaskSpaceReference.line(ROBOT, [1.2, 0.6], [1.1, 1.0], 2.0, t_start=0.3, base_attitude=prof)
    q, dq, ddq = ref.evaluate(TIMES, 3)
    want = prof.evaluate(TIMES)
    assert np.abs(q[:, 0] - want[:, 0]).max() < 1e-12  # a quintic is interpolated exactly by quintic Hermite
    assert np.abs(dq[:, 0] - want[:, 1]).max() < 1e-10 and np.abs(ddq[:, 0] - want[:, 2]).max() < 1e-8
    assert np.ptp(q[:, 0]) == pytest.approx(0.3)
    ep, ev, ea = hand_errors(ROBOT, ref)  # the arm compensates the base's turn
    assert ep < 1e-10 and ev < 1e-8 and ea < 1e-6
    late = ref.evaluate([ref.end_time + 0.5, 100.0], 3)
    assert np.all(late[1] == 0.0) and np.all(late[2] == 0.0)
    assert np.allclose(late[0][0], ref.nodes.q[-1])


def test_circle_with_a_redundant_arm_uses_minimum_norm_rates() -> None:
    ref = TaskSpaceReference.circle(ARM3, [1.0, 0.9], 0.3, 3.0, start_angle=0.5, base_attitude=0.0,
                                    joints_guess=[0.6, 0.6, 0.6])
    ep, ev, ea = hand_errors(ARM3, ref)
    assert ep < 1e-9 and ev < 1e-7 and ea < 1e-5
    nodes = ref.nodes
    J = kin.jacobian(ARM3, nodes.q)[:, :, 1:]
    # minimum-norm: the joint rates lie in the row space of J_m, i.e. have no null-space part
    pinv = np.linalg.pinv(J)
    null_part = nodes.dq[:, 1:] - np.einsum("kij,kjl,kl->ki", pinv, J, nodes.dq[:, 1:])
    assert np.abs(null_part).max() < 1e-10 and np.abs(nodes.dq).max() > 0.1
    p, _, _ = ref.desired_hand(TIMES)
    assert np.hypot(*(p - [1.0, 0.9]).T) == pytest.approx(0.3, abs=1e-12)


def test_waypoints_stop_at_every_point() -> None:
    pts = [[1.2, 0.6], [1.0, 0.9], [1.3, 1.0]]
    ref = TaskSpaceReference.waypoints(ROBOT, pts, [0.2, 1.2, 2.4])
    ep, ev, ea = hand_errors(ROBOT, ref)
    assert ep < 1e-10 and ev < 1e-8 and ea < 1e-6
    q, dq, _ = ref.evaluate([0.2, 1.2, 2.4], 3)
    assert np.allclose(kin.end_effector_position(ROBOT, q), pts, atol=1e-12)
    assert np.abs(dq).max() < 1e-9


def test_negative_control_a_wrong_jdot_term_or_a_perturbed_node_fails_the_checks(line: TaskSpaceReference) -> None:
    n = line.nodes
    # ddq without the Jdot dq term: J ddq = a - J_b ddq_0 only
    J = kin.jacobian(ROBOT, n.q)
    _, _, a = line.desired_hand(n.times)
    wrong = n.ddq.copy()
    wrong[:, 1:] = np.linalg.solve(J[:, :, 1:], (a - J[:, :, 0] * n.ddq[:, :1])[..., None])[..., 0]
    bad = QuinticHermite(0.0, n.dt, n.q, n.dq, wrong)
    t = TIMES
    q, dq, ddq = bad.evaluate(t, 3)
    assert np.abs(kin.end_effector_acceleration(ROBOT, q, dq, ddq) - line.desired_hand(t)[2]).max() > 1e-2
    # one node moved by 1e-4 rad: the hand leaves the path near it
    moved = n.q.copy()
    moved[150, 1] += 1e-4
    q = QuinticHermite(0.0, n.dt, moved, n.dq, n.ddq).evaluate(t, 3)[0]
    assert np.abs(kin.end_effector_position(ROBOT, q) - line.desired_hand(t)[0]).max() > 1e-5


def test_a_path_out_of_the_workspace_is_one_line_error_saying_where() -> None:
    r_min, r_max = workspace(ROBOT)
    assert 0 < r_min < r_max
    with pytest.raises(sr.ConfigError, match=r"leaves the workspace at t = 1\.\d+ s, p = \(2\.\d+, 0\.5\) m"):
        TaskSpaceReference.line(ROBOT, [1.2, 0.5], [2.6, 0.5], 2.0)
    with pytest.raises(sr.ConfigError, match=r"inside its inner radius"):
        TaskSpaceReference.line(ROBOT, [1.2, 0.5], [0.42, 0.01], 2.0)


def test_a_path_near_a_singularity_is_one_line_error_saying_where() -> None:
    # the hand to 0.5 mm inside the reach: the arm almost straight
    c0 = kin.end_effector_levers(ROBOT)[0]
    r_max = workspace(ROBOT)[1]
    end = [c0 + r_max - 5e-4, 0.0]
    with pytest.raises(sr.ConfigError, match=r"near a singularity at t = \d\.\d+ s, p = \(.+\) m: the smallest "
                                             r"singular value of the joint Jacobian J_m is .* below min_singular"):
        TaskSpaceReference.line(ROBOT, [1.2, 0.5], end, 2.0)
    # control: a path well inside the workspace passes
    TaskSpaceReference.line(ROBOT, [1.2, 0.5], [1.5, 0.3], 2.0)


def test_validation_and_round_trip(line: TaskSpaceReference) -> None:
    back = TaskSpaceReference.from_dict(ROBOT, line.to_dict())
    assert np.array_equal(back.pack(3), line.pack(3))
    for p in (LinePath([0, 0], [1, 1], 1.0), CirclePath([0, 0], 1.0, 2.0), WaypointPath([[0, 0], [1, 0]], [0, 1])):
        assert path_from_dict(p.to_dict()).to_dict() == p.to_dict()
    with pytest.raises(sr.ConfigError, match="at least 2 joints"):
        TaskSpaceReference.line(sr.Robot(masses=[10, 1], inertias=[1, 1], lengths=[1, 1], com_offsets=[0.5, 0.5]),
                                [0, 1], [0, 1.2], 1.0)
    with pytest.raises(sr.ConfigError, match=r"path\.duration"):
        LinePath([0, 0], [1, 1], -1.0)
    with pytest.raises(sr.ConfigError, match=r"path\.times"):
        WaypointPath([[0, 0], [1, 0]], [1, 0])
    with pytest.raises(sr.ConfigError, match="joints_guess"):
        TaskSpaceReference.line(ROBOT, [1.2, 0.6], [1.2, 1.1], 2.0, joints_guess=[1, 2, 3])
    with pytest.raises(sr.ConfigError, match="this one has 4"):
        line.pack(4)
    with pytest.raises(AttributeError):
        line._path = None  # type: ignore[misc]


def test_the_path_between_the_nodes_is_checked_too() -> None:
    """The workspace and the hand's distance from the path were checked at the nodes only: with node_dt = 2 s a
    waypoint 2.07 m away (reach 1.86 m) was accepted and the hand of q_d was 1.67 m off the path."""
    import re

    import spacerobot as sr

    robot = sr.Robot.paper()
    with pytest.raises(sr.ConfigError, match=r"^the path leaves the workspace at t = 0\.25 s"):
        sr.TaskSpaceReference.waypoints(robot, [[1.2, 0.0], [2.5, 0.0], [1.2, 0.3]], [0.0, 0.3, 2.0], node_dt=2.0)
    with pytest.raises(sr.ConfigError, match=r"^with node_dt = 5 s the interpolated joint angles put the hand "
                                             r"0\.\d+ m off the path"):
        sr.TaskSpaceReference.line(robot, [1.2, 0.3], [1.2, 0.8], 1.0, node_dt=5.0)
    with pytest.raises(sr.ConfigError, match=r"more than 1e-06 m: the path moves too fast for its nodes\); "
                                             r"node_dt = [0-9.e-]+ s meets it$") as info:
        sr.TaskSpaceReference.circle(robot, [1.2, 0.3], 0.3, 0.2)  # 9.4 m/s
    finer = float(re.search(r"node_dt = ([0-9.e-]+) s meets it$", str(info.value)).group(1))
    ref = sr.TaskSpaceReference.circle(robot, [1.2, 0.3], 0.3, 0.2, node_dt=finer)  # the advice works
    t = np.linspace(0.0, 0.2, 2001)
    q = ref.evaluate(t, 3)[0]
    from spacerobot.model.kinematics import end_effector_position

    assert np.max(np.hypot(*(end_effector_position(robot, q) - ref.desired_hand(t)[0]).T)) < 1e-6
    with pytest.raises(sr.ConfigError) as info:
        sr.TaskSpaceReference.line(robot, [1.2, 0.3], [1.2, 0.8], 1.0, node_dt=5.0)
    finer = float(re.search(r"node_dt = ([0-9.e-]+) s meets it$", str(info.value)).group(1))
    sr.TaskSpaceReference.line(robot, [1.2, 0.3], [1.2, 0.8], 1.0, node_dt=finer)  # far from the asymptotic rate
    sr.TaskSpaceReference.circle(robot, [1.2, 0.3], 0.3, 1.0)  # the negative control: a normal speed is accepted
