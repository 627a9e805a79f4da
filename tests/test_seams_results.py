"""Results seen through every view (batch tables, `spacerobot run`'s figures, animation titles, overlays) carry a
user controller's internal state and label as they carry a built-in one's (tests/user_controllers/pid.py: a
PID whose state is the error integral, labelled ``integral_e0..``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

import spacerobot as sr

sys.path.insert(0, str(Path(__file__).parent / "user_controllers"))
from computed_torque import ComputedTorque
from pid import PID

from cli_in_process import cli

ROBOT = sr.Robot.paper()
Q0S = [[0.2, -0.1, 0.1], [0.1, 0.1, 0.1]]
RUN = {"t_final": 0.2, "dt": 1e-3, "record_dt": 1e-2}


# -- 1. BatchResult.to_dataframe has SimulationResult.to_dataframe's columns, states included -------------------

@pytest.mark.parametrize("keep_results", [True, False])
def test_batch_table_rows_are_each_runs_own_table(keep_results):
    ctl = PID(ki=[50.0, 60.0, 70.0])
    batch = sr.simulate_batch([{"q0": q} for q in Q0S], robot=ROBOT, controller=ctl, keep_results=keep_results,
                              **RUN)
    assert batch.state_labels == ("integral_e0", "integral_e1", "integral_e2")
    df = batch.to_dataframe()
    for r, q0 in enumerate(Q0S):
        single = sr.simulate(ROBOT, ctl, q0=q0, **RUN).to_dataframe()
        rows = df[df["run"] == r]
        assert list(rows["status"]) == ["ok"] * len(single)
        mine = rows.drop(columns=["run", "status"]).reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, single, check_exact=True)
    assert list(df.columns[:3]) == ["run", "t", "status"]  # the run and its status lead, as before
    assert np.any(df["integral_e0"].to_numpy() != 0.0)  # the state really is there, not a column of zeros
    assert not (batch.dqd.flags.writeable or batch.ddqd.flags.writeable or batch.de.flags.writeable)


def test_batch_of_a_stateless_controller_has_no_state_columns():  # negative control: nothing invented
    batch = sr.simulate_batch([{"q0": q} for q in Q0S], robot=ROBOT, controller=sr.PD.from_inertia(ROBOT), **RUN)
    single = sr.simulate(ROBOT, sr.PD.from_inertia(ROBOT), q0=Q0S[1], **RUN).to_dataframe()
    assert batch.state_labels == ()
    assert list(batch.to_dataframe().columns) == ["run", "t", "status", *single.columns[1:]]


# -- 2. `spacerobot run` draws a non-NN state with the states view, not the NN weights view ---------------------

def _pid_scenario(folder: Path) -> Path:
    import tomllib

    from spacerobot import scenarios
    from spacerobot.scenarios.schema import dumps_toml

    raw = tomllib.loads(scenarios.shipped_text("pd"))
    raw["controller"] = {"type": "pid:PID", "kp": 400.0, "kd": 200.0, "ki": 50.0}
    raw["solver"]["t_final"] = 0.2
    path = folder / "pid.toml"
    path.write_text(dumps_toml(raw), encoding="utf-8")
    return path


def test_run_draws_a_user_controllers_integrator_with_the_states_view(tmp_path):
    import json

    p = cli("run", str(_pid_scenario(tmp_path)), "--out", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    figs = tmp_path / "r" / "figures"
    assert json.loads((tmp_path / "r" / "run.json").read_text())["figures"] == ["tracking", "errors", "torque",
                                                                              "states"]
    assert (figs / "states.png").is_file() and not (figs / "weights.png").exists()


# -- 3. the animation's title is the controller's label, not its upper-cased import path ------------------------

@pytest.fixture(scope="module")
def pid_runs():
    """Two short runs of the user's PID (the integrator states differ) and one of a built-in PD."""
    return [sr.simulate(ROBOT, PID(ki=ki), q0=Q0S[0], **RUN) for ki in (50.0, 80.0)] + [
        sr.simulate(ROBOT, sr.PD.from_inertia(ROBOT), q0=Q0S[0], **RUN)]


def test_animation_and_stroboscope_titles_use_the_controller_label(pid_runs):
    import dataclasses

    from spacerobot import animation as an

    pid, _, pd_run = pid_runs
    assert pid.meta["controller"]["type"] == "pid:PID"
    assert an.FrameRenderer(pid, fps=10).ax.get_title() == "PID"  # the class's label, not "PID:PID"
    assert an.stroboscope(pid, count=2).axes[0].get_title().startswith("PID snapshots at t = ")
    assert an.FrameRenderer(pd_run, fps=10).ax.get_title() == "PD"  # a built-in: its label, as before
    # a result whose controller's module is not imported here (a file from elsewhere): the class name
    meta = {**pid.meta, "controller": {**pid.meta["controller"], "type": "not_imported_here:MyPIDI"}}
    assert an.FrameRenderer(dataclasses.replace(pid, meta=meta), fps=10).ax.get_title() == "MyPIDI"
    assert an.FrameRenderer(pid, fps=10, title="mine").ax.get_title() == "mine"  # a title given is kept


# -- 4. overlay(..., "states") compares several runs' internal states -------------------------------------------

def test_overlay_states_draws_one_panel_per_state_with_every_run(pid_runs):
    from spacerobot.plotting import overlay

    a, b, _ = pid_runs
    fig = overlay([a, b], "states", labels=["ki 50", "ki 80"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["integral_e0", "integral_e1", "integral_e2"]
    for k, ax in enumerate(fig.axes):
        assert len(ax.lines) == 2
        for line, res in zip(ax.lines, (a, b), strict=True):  # each run's state k, drawn as recorded
            np.testing.assert_array_equal(line.get_ydata(), res.z[:, k])
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["ki 50", "ki 80"]
    one = overlay([a, b], "states", ax=fig.axes[0])  # one Axes: every state of every run in it
    assert one is fig and len(fig.axes[0].lines) == 2 + 6


def test_overlay_states_refuses_runs_whose_states_differ_in_one_line(pid_runs):
    from spacerobot.plotting import overlay

    a, _, pd_run = pid_runs
    with pytest.raises(sr.ConfigError, match=r"^overlay: kind 'states' needs runs whose controller states have the "
                                             r"same labels; run 1 has \['integral_e0', .*\], run 2 \[\]$") as info:
        overlay([a, pd_run], "states")
    assert "\n" not in str(info.value)
    with pytest.raises(sr.ConfigError, match=r"kind 'states' does not use coordinates"):
        overlay([a, a], "states", coordinates=[0])


def test_overlay_states_of_nn_weights_draws_one_panel_per_run():  # more states than MAX_STATE_PANELS
    from spacerobot.plotting import MAX_STATE_PANELS, overlay

    runs = [sr.simulate(ROBOT, sr.NNFT.paper(), q0=Q0S[0], t_final=0.05, dt=1e-3, record_dt=1e-2) for _ in range(2)]
    nz = runs[0].z.shape[1]
    assert nz > MAX_STATE_PANELS
    fig = overlay(runs, "states")
    assert len(fig.axes) == 2 and all(len(ax.lines) == nz for ax in fig.axes)


# -- 5. with an input delay, res.v is the delayed command as it reaches the actuator (and the docs say so) -------

def test_with_an_input_delay_v_is_the_law_k_samples_earlier_and_zero_before():
    kp, kd, k = 60.0, 30.0, 3
    res = sr.simulate(ROBOT, sr.PD(kp=kp, kd=kd), q0=Q0S[0], t_final=0.3, dt=1e-3, record_dt=1e-2,
                      sample_period=1e-2, environment=sr.Environment(delay_samples=k))
    law = -kp * res.e - kd * res.de  # what the law computed at each sample (no noise: it saw the recorded state)
    assert res.ok and np.all(res.v[:k] == 0.0) and np.all(res.tau[:k] == 0.0)
    np.testing.assert_allclose(res.v[k:], law[:-k], rtol=1e-13, atol=1e-12)
    assert np.max(np.abs(res.v[k:] - law[k:])) > 1e-3  # negative control: not the law at the record time


def test_the_docs_state_what_v_records_under_an_input_delay():
    doc = sr.SimulationResult.__doc__
    assert "v(t_j+k) = law(t_j)" in doc and "zeros before" in doc and "before the actuator)" not in doc
    page = (Path(__file__).parent.parent / "docs" / "custom-controllers.md").read_text(encoding="utf-8")
    assert "`v(t_j + k T) = law(t_j)`" in page and "*delayed* command as it" in page


# -- 6. needs_base_actuation: a user's law that drives the base is refused on a free base, as the built-ins are --

class BaseDrivingCT(ComputedTorque):
    """tests/user_controllers' computed torque, declaring that it drives the base (docs/custom-controllers.md)."""

    needs_base_actuation: ClassVar[bool] = True


def _free_base_refusal(controller) -> str:
    with pytest.raises(sr.ConfigError) as info:
        sr.simulate(ROBOT, controller, q0=Q0S[0], t_final=0.1, dt=1e-3, actuator=sr.Actuator(free_base=True))
    return str(info.value)


def test_a_user_controller_needing_the_base_is_refused_on_a_free_base_like_the_builtins():
    mine = _free_base_refusal(BaseDrivingCT(ROBOT))
    builtin = _free_base_refusal(sr.SMC.default(ROBOT))
    assert mine.startswith("BaseDrivingCT needs the base attitude actuated")
    assert mine.replace("BaseDrivingCT", "X") == builtin.replace("SMC", "X") and "\n" not in mine
    with pytest.raises(sr.ConfigError, match=r"^variant 0: BaseDrivingCT needs the base attitude actuated"):
        sr.simulate_batch([{"q0": Q0S[0]}], robot=ROBOT, controller=BaseDrivingCT(ROBOT), t_final=0.1,
                          actuator=sr.Actuator(free_base=True))
    # negative control: the same law without the flag runs on the free base (what the docs warn of)
    assert sr.simulate(ROBOT, ComputedTorque(ROBOT), q0=Q0S[0], t_final=0.1, dt=1e-3,
                       actuator=sr.Actuator(free_base=True)).ok


def test_a_scenario_naming_such_a_user_controller_is_refused_at_load_like_the_builtins():
    import tomllib

    from spacerobot import scenarios

    nominal = {"masses": [40.0, 4.0, 3.0], "inertias": [16.67, 1.5, 1.5], "lengths": [1.0, 1.0, 1.0],
               "com_offsets": [0.5, 0.5, 0.5]}
    messages = {}
    for name, controller in (("smc", None), ("pd", {"type": f"{__name__}:BaseDrivingCT", "nominal": nominal})):
        raw = tomllib.loads(scenarios.shipped_text(name))
        if controller is not None:
            raw["controller"] = controller
        raw.setdefault("actuator", {})["free_base"] = True
        with pytest.raises(sr.ConfigError) as info:
            scenarios.from_dict(raw, source="f.toml")
        messages[name] = str(info.value)
    assert "actuator.free_base: the smc controller needs the base attitude actuated" in messages["smc"]
    assert messages["pd"].replace(f"{__name__}:BaseDrivingCT", "smc") == messages["smc"]


def test_the_custom_controller_page_documents_needs_base_actuation():
    page = (Path(__file__).parent.parent / "docs" / "custom-controllers.md").read_text(encoding="utf-8")
    assert "needs_base_actuation: ClassVar[bool] = True" in page and "Actuator(free_base=True)" in page


def test_the_animation_page_says_the_title_is_the_controller_label():
    page = (Path(__file__).parent.parent / "docs" / "kinematics-and-animation.md").read_text(encoding="utf-8")
    assert "* the title: the controller's label" in page
