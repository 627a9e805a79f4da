"""A user's preset given ``[controller.nominal]``, and studies whose plants a preset designs the gains for.

1. A user's class without a Robot field whose preset takes the robot (``RightPD.default(robot, wn)``): given
   ``[controller.nominal]``, the preset used to receive the raw table and the run ended in an internal error
   (AttributeError: 'dict' object has no attribute 'mass_matrix'). It now receives the table as a Robot, with its
   keys checked like ``[robot]``'s.
2. A campaign or tuning run that draws the plant, on a base scenario whose preset has no ``[controller.nominal]``,
   re-designs the gains for every drawn plant from its true inertia: the study quietly tests the design rule,
   not one set of gains. ``spacerobot run`` said so for one run; the campaign and the tuning run now carry the
   note too (``spec.notes``, printed before the runs start). The negative controls: with a nominal, or without
   plant draws, there is no note.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import campaigns, tuning
from spacerobot.scenarios import from_dict, shipped_text
from spacerobot.scenarios.schema import dumps_toml

sys.path.insert(0, str(Path(__file__).parent / "user_controllers"))
import mistakes as M  # noqa: N812

NOMINAL = {"masses": [30.0, 3.0, 2.0], "inertias": [12.0, 1.0, 1.0], "lengths": [1.0, 1.0, 1.0],
           "com_offsets": [0.5, 0.5, 0.5]}


def _raw(controller: dict) -> dict:
    raw = tomllib.loads(shipped_text("pd"))
    raw["controller"] = controller
    raw["solver"]["t_final"] = 1.0
    return raw


def test_a_users_preset_designs_for_the_nominal_table_as_a_robot() -> None:
    sc = from_dict(_raw({"type": "mistakes:RightPD", "preset": "default", "wn": 3.0, "nominal": NOMINAL}))
    want = M.RightPD.default(sr.Robot(**NOMINAL), wn=3.0)
    assert np.array_equal(sc.controller.kp, want.kp) and np.array_equal(sc.controller.kd, want.kd)
    plant_design = M.RightPD.default(sc.robot, wn=3.0)  # negative control: the plant's design differs
    assert not np.array_equal(sc.controller.kp, plant_design.kp)
    assert sc.simulate().status.name == "OK"
    bad = dict(NOMINAL, masses=[30.0, -3.0, 2.0])
    with pytest.raises(sr.ConfigError, match=r"controller\.nominal.*masses"):
        from_dict(_raw({"type": "mistakes:RightPD", "preset": "default", "nominal": bad}))


CAMPAIGN = '''schema_version = 1
name = "preset_study"
title = "t"
scenario = "base.toml"
runs = 4
seed = 1
[[parameter]]
path = "{path}"
distribution = "uniform"
low = -0.1
high = 0.1
mode = "relative"
'''

TUNE = '''schema_version = 1
name = "preset_tune"
title = "t"
scenario = "base.toml"
budget = 4
seed = 1
[cost]
weights = { rmse = 1.0 }
[[gain]]
path = "controller.wn"
low = 1.0
high = 5.0
[plants]
include_base = true
draws = 2
[[plants.parameter]]
path = "plant.masses"
distribution = "uniform"
mode = "relative"
low = -0.1
high = 0.1
'''


@pytest.mark.parametrize("with_nominal", [False, True])
def test_campaigns_and_tuning_say_when_the_preset_designs_for_each_plant(tmp_path: Path, with_nominal: bool) -> None:
    table = {"type": "mistakes:RightPD", "preset": "default", "wn": 3.0}
    if with_nominal:
        table["nominal"] = NOMINAL
    (tmp_path / "base.toml").write_text(dumps_toml(_raw(table)), encoding="utf-8")
    (tmp_path / "plant.toml").write_text(CAMPAIGN.format(path="plant.masses"), encoding="utf-8")
    (tmp_path / "q0.toml").write_text(CAMPAIGN.format(path="initial.q0"), encoding="utf-8")
    (tmp_path / "tune.toml").write_text(TUNE, encoding="utf-8")
    plant_draws = campaigns.load(tmp_path / "plant.toml").notes
    tune_notes = [n for n in tuning.load(tmp_path / "tune.toml").notes if "preset" in n]
    if with_nominal:
        assert plant_draws == () and tune_notes == []
    else:
        assert len(plant_draws) == 1 and "designs the mistakes:RightPD gains anew for each run's own [robot]" in \
            plant_draws[0] and "give [controller.nominal]" in plant_draws[0]
        assert len(tune_notes) == 1 and "for each plant's own [robot]" in tune_notes[0]
    assert campaigns.load(tmp_path / "q0.toml").notes == ()  # draws that leave the plant alone: no note


@pytest.mark.parametrize(("cls", "said"), [
    ("CheckCompatibleBug", "controller: CheckCompatibleBug.check_compatible(3) failed: AttributeError: 'list' "
                           "object has no attribute 'shape'"),
    ("InitBug", "controller: InitBug.from_dict failed: KeyError: 'gains'"),
])
def test_a_bug_in_a_users_class_is_its_one_line_config_error_not_an_internal_error(cls: str, said: str) -> None:
    """An exception other than ConfigError/TypeError/ValueError from a user's __init__ or check_compatible ended
    a scenario file's run as "internal error (AttributeError)", exit 3, blaming the package. It is now a
    ConfigError (exit 2) naming the class and the method. Negative control: the correct class builds."""
    with pytest.raises(sr.ConfigError) as info:
        from_dict(_raw({"type": f"mistakes:{cls}"}))
    assert str(info.value) == f"<string>: {said}"
    assert isinstance(from_dict(_raw({"type": "mistakes:RightPD"})).controller, M.RightPD)


@pytest.mark.parametrize("debug", [True, False], ids=["SPACEROBOT_DEBUG=1", "negative-control-without-it"])
def test_spacerobot_debug_shows_the_traceback_of_a_users_bug_behind_its_one_line(tmp_path: Path, debug: bool) -> None:
    """The docs said SPACEROBOT_DEBUG=1 re-raises; it did only for internal errors, so the one error a user most
    needs to trace, their own class's, stayed one line (found by a user probe). Now the line comes first, then
    the traceback down to the user's file; the exit status stays 2. Without the variable: the line alone."""
    import os
    import subprocess

    (tmp_path / "bug.toml").write_text(dumps_toml(_raw({"type": "mistakes:CheckCompatibleBug"})), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "SPACEROBOT_DEBUG"}
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                         str(Path(__file__).parent / "user_controllers")])
    if debug:
        env["SPACEROBOT_DEBUG"] = "1"
    p = subprocess.run([sys.executable, "-m", "spacerobot.cli", "run", "bug.toml", "--out", "o"], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    first, *rest = p.stderr.splitlines()
    assert first.startswith("spacerobot: error: bug.toml: controller: CheckCompatibleBug.check_compatible(3) failed")
    if debug:
        assert "Traceback" in p.stderr and f"user_controllers{os.sep}mistakes.py" in p.stderr, p.stderr
        assert "AttributeError: 'list' object has no attribute 'shape'" in p.stderr
    else:
        assert rest == [] and "Traceback" not in p.stderr
