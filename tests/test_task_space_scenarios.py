"""Scenario files with a task-space reference and a free-floating base: the keys, their errors, the round trip of
the written scenario.toml, and the two shipped examples run through the CLI with the claims of their descriptions
checked from the written results."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.errors import ConfigError
from spacerobot.model.kinematics import end_effector_position, free_floating_base_attitude
from spacerobot.result import SimulationResult
from spacerobot.scenarios.schema import dumps_toml

ENV = {**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}
LINE = "task_space_mbft_line"
DRIFT = "free_floating_pd_drift"


def cli_run(name: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spacerobot.cli", "run", name, "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=900, env=ENV, check=False)


def raw(name: str) -> dict:
    return tomllib.loads(scenarios.shipped_text(name))


def error_of(data: dict) -> str:
    with pytest.raises(ConfigError) as exc:
        scenarios.from_dict(data, source="x.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_the_line_example_loads_a_task_space_reference_and_starts_at_q_d_0() -> None:
    sc = scenarios.load_shipped(LINE)
    ref = sc.reference
    assert isinstance(ref, sr.TaskSpaceReference) and ref.robot == sc.robot  # solved on the plant
    assert np.linalg.norm(ref.path.end - ref.path.start) == pytest.approx(0.5)
    assert ref.base_attitude.is_hold and ref.base_attitude.start == 0.0
    q, dq, _ = ref.evaluate(0.0, 3)
    np.testing.assert_allclose(sc.q0, q[0], atol=1e-8)  # "at rest at q_d(0)"
    assert np.all(dq == 0)


def test_task_space_keys_and_their_errors_name_the_key() -> None:
    base = raw(LINE)

    def with_(path: str, value) -> dict:
        return scenarios.set_path(base, path, value, create=True)

    assert "reference.path.end: must have 2 entries" in error_of(with_("reference.path.end", [1.0]))
    assert "reference.joints_guess: must have 2 entries" in error_of(with_("reference.joints_guess", [1.0, 1, 1]))
    msg = error_of(with_("reference.path.end", [2.9, 0.8]))
    assert msg.startswith("x.toml: reference: the path leaves the workspace at t = ") and "p = (" in msg
    assert "reference: the path passes near a singularity at t =" in error_of(
        with_("reference.min_singular_value", 0.7))
    assert "reference.path.duration: must be a finite number > 0" in error_of(with_("reference.path.duration", -1))
    assert "reference.path" in error_of(with_("reference.path.kind", "spiral"))
    assert "reference.path.nosuch" in error_of(with_("reference.path.nosuch", 1.0))
    assert "reference.base_attitude.t_end" in error_of(
        with_("reference.base_attitude", {"kind": "quintic", "start": 0.0, "goal": 0.1, "t_end": 0.0}))
    # a quintic base profile and a circle load
    sc = scenarios.from_dict(scenarios.set_path(with_("reference.base_attitude", {
        "kind": "quintic", "start": 0.0, "goal": 0.05, "t_end": 3.0, "t_start": 1.0}), "reference.path",
        {"kind": "circle", "center": [1.2, 0.55], "radius": 0.25, "duration": 3.0, "start_angle": -1.5708,
         "t_start": 1.0}))
    assert isinstance(sc.reference.path, sr.CirclePath) and sc.reference.base_attitude.goal == 0.05


def test_free_base_key_and_its_errors() -> None:
    sc = scenarios.load_shipped(DRIFT)
    assert sc.actuator.free_base is True
    assert scenarios.load_shipped("pd").actuator.free_base is False  # absent: actuated
    assert "actuator.free_base: must be true or false, got 1 (an integer)" in error_of(
        scenarios.set_path(raw(DRIFT), "actuator.free_base", 1))
    mbft = scenarios.set_path(raw("mbft"), "actuator.free_base", True, create=True)
    assert "actuator.free_base: the mbft controller needs the base attitude actuated" in error_of(mbft)


@pytest.mark.parametrize("name", [LINE, DRIFT])
def test_the_written_scenario_round_trips(name: str) -> None:
    sc = scenarios.load_shipped(name)
    back = scenarios.loads(sc.to_toml())
    assert back.raw == sc.raw and tomllib.loads(dumps_toml(back.raw)) == sc.raw
    assert np.array_equal(back.reference.pack(3), sc.reference.pack(3))
    assert np.array_equal(back.actuator.pack(3), sc.actuator.pack(3))
    assert back.actuator.free_base == sc.actuator.free_base


def test_the_line_example_runs_through_the_cli_and_keeps_its_claims(tmp_path: Path) -> None:
    out = tmp_path / "line"
    p = cli_run(LINE, out)
    assert p.returncode == 0, p.stderr
    for ext in ("svg", "png"):
        assert (out / "figures" / f"hand_path.{ext}").stat().st_size > 5000
    res = SimulationResult.load(out / "result.npz")
    sc = scenarios.load(out / "scenario.toml")  # the written scenario reproduces the reference
    assert np.array_equal(sc.reference.pack(3), scenarios.load_shipped(LINE).reference.pack(3))
    # independent check: forward kinematics of the recorded q against the path's own positions
    hand = end_effector_position(sc.robot, res.q)
    want = sc.reference.desired_hand(res.t)[0]
    dist = np.hypot(*(hand - want).T)
    assert dist.max() < 5e-4  # "within 0.5 mm of the desired hand position throughout"
    assert np.ptp(hand[:, 1]) == pytest.approx(0.5, abs=1e-3)  # the hand really moved 0.5 m
    assert np.abs(res.q[:, 0]).max() < 1e-3  # "the base attitude within 1 mrad of 0"
    run = json.loads((out / "run.json").read_text())
    assert run["motion"]["hand_path_max_deviation_m"] == pytest.approx(dist.max(), rel=1e-12)
    metrics = json.loads((out / "metrics.json").read_text())["runs"][LINE]
    assert metrics["status"] == "ok" and all(j["in_funnel_after_ts"] is True for j in metrics["joints"].values())
    # negative control: the hand of a run whose reference is the joint-space line between the same end points
    # (a quintic in q, not in p) leaves the straight line
    nodes = sc.reference.nodes
    straight_q = sr.Quintic(nodes.q[0], nodes.q[-1], t_end=4.0, t_start=1.0).evaluate(res.t, 3)[0]
    assert np.hypot(*(end_effector_position(sc.robot, straight_q) - want).T).max() > 1e-2


def test_the_free_floating_example_runs_through_the_cli_and_keeps_its_claims(tmp_path: Path) -> None:
    out = tmp_path / "drift"
    p = cli_run(DRIFT, out)
    assert p.returncode == 0, p.stderr
    assert (out / "figures" / "base_drift.svg").stat().st_size > 5000
    res = SimulationResult.load(out / "result.npz")
    robot = scenarios.load_shipped(DRIFT).robot
    assert np.all(res.tau[:, 0] == 0.0) and np.abs(res.v[:, 0]).max() > 1.0  # "the base torque applied is 0"
    L = np.array([robot.angular_momentum(q, dq) for q, dq in zip(res.q[::50], res.dq[::50], strict=True)])
    assert np.abs(L).max() < 1e-9
    drift = res.q[-1, 0] - res.q[0, 0]
    assert drift == pytest.approx(-0.34, abs=0.01)  # "turns by about -0.34 rad"
    after = res.t >= 4.5  # PD has settled: the arm has (almost) stopped, and so has the base
    assert np.abs(res.dq[after, 1:]).max() < 2e-3 and np.ptp(res.q[after, 0]) < 2e-4  # "stays there"
    pred = free_floating_base_attitude(robot, res.q[:, 1:], base0=res.q[0, 0])
    assert np.abs(res.q[:, 0] - pred).max() < 1e-6  # the generalised Jacobian's prediction
    run = json.loads((out / "run.json").read_text())
    assert run["motion"]["base_drift_rad"] == pytest.approx(drift, rel=1e-12)
    # negative control: the same run with the base actuated holds the base, far from the free-floating prediction
    held = scenarios.load_shipped(DRIFT, overrides=["actuator.free_base=false"]).simulate()
    assert np.abs(held.q[:, 0]).max() < 0.05
    assert np.abs(held.q[:, 0] - free_floating_base_attitude(robot, held.q[:, 1:])).max() > 0.1
