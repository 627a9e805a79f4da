"""A campaign or tuning folder made with a user's controller is not resumed with other code behind the same name.

The spec names the controller by import path (``type = "my_controllers:ComputedTorque"``), so the spec hash does
not see its law change. Before, a resumed or extended campaign then mixed rows of the old and the new law in one
table, and ``campaign replay`` of an old row said it "DOES NOT reproduce". The folders now record a fingerprint of
the user's modules (spacerobot._user_code) and refuse a resume when it differs; the negative controls resume
with the code unchanged, and again once it is restored.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from spacerobot import campaigns
from spacerobot._user_code import changed_code, user_code
from spacerobot.campaigns.store import folder_state, open_folder, read_manifest
from spacerobot.errors import ConfigError
from spacerobot.scenarios import load_shipped
from test_user_controllers import _user_folder

TUNE = '''schema_version = 1
name = "ct_tune"
title = "computed torque gains"
scenario = "ct.toml"
budget = 4
seed = 1

[cost]
weights = { rmse = 1.0 }

[[gain]]
path = "controller.kp"
low = 5.0
high = 50.0
'''


def _own_module(home: Path, name: str) -> Path:
    """The user folder's controller module under a name of this test's own: the class registry keeps the first
    ``my_controllers:ComputedTorque`` a process imports (another test file's copy, in another folder)."""
    module = home / f"{name}.py"
    (home / "my_controllers.py").rename(module)
    ct = home / "ct.toml"
    ct.write_text(ct.read_text(encoding="utf-8").replace("my_controllers:", f"{name}:"), encoding="utf-8")
    return module


def _edit(module: Path) -> str:
    text = module.read_text(encoding="utf-8")
    module.write_text(text.replace("v[i] = ", "v[i] = 0.5 * ", 1) if "v[i] = " in text else text + "\n# edited\n",
                      encoding="utf-8")
    assert module.read_text(encoding="utf-8") != text
    return text


def test_builtin_controllers_have_no_user_code() -> None:
    sc = load_shipped("mbft")
    assert user_code(sc.controller, sc.reference) == {}
    assert changed_code({"a": "1"}, {"a": "1"}) == [] and changed_code({"a": "1"}, {"a": "2", "b": "3"}) == ["a", "b"]


def test_campaign_resume_refuses_a_changed_user_law(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    home = _user_folder(tmp_path)
    module = _own_module(home, "my_campaign_controllers")
    monkeypatch.syspath_prepend(str(home))
    spec = campaigns.load(home / "camp.toml")
    out = tmp_path / "c"
    open_folder(out, spec)
    recorded = read_manifest(out)["user_code"]
    assert list(recorded) == ["my_campaign_controllers"] and len(recorded["my_campaign_controllers"]) == 64
    assert folder_state(out, spec) == "resume"  # negative control: the same code resumes
    original = _edit(module)
    with pytest.raises(ConfigError, match=r"out folder .*: its campaign was made with other code in my_campaign_con"):
        folder_state(out, campaigns.load(home / "camp.toml"))
    with pytest.raises(ConfigError, match="other code in my_campaign_controllers"):  # extending it too (--runs 8)
        folder_state(out, campaigns.load(home / "camp.toml", runs=8))
    module.write_text(original, encoding="utf-8")  # restored: it resumes again
    assert folder_state(out, campaigns.load(home / "camp.toml")) == "resume"


def test_tuning_resume_refuses_a_changed_user_law(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from spacerobot import tuning
    from spacerobot.tuning.store import open_folder as open_tuning

    home = _user_folder(tmp_path)
    module = _own_module(home, "my_tuned_controllers")
    monkeypatch.syspath_prepend(str(home))
    (home / "tune.toml").write_text(TUNE, encoding="utf-8")
    spec = tuning.load(home / "tune.toml")
    out = tmp_path / "t"
    assert open_tuning(out, spec) is False
    assert open_tuning(out, spec) is True  # negative control: the same code resumes
    original = _edit(module)
    with pytest.raises(ConfigError, match=r"--out .*: its tuning run was made with other code in my_tuned_controllers"):
        open_tuning(out, tuning.load(home / "tune.toml"))
    module.write_text(original, encoding="utf-8")
    assert open_tuning(out, tuning.load(home / "tune.toml")) is True


def test_a_change_in_a_helper_module_the_law_imports_is_seen(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A re-probe changed ``mygains.SCALE``, which the controller's module imports, and the campaign extended its
    table with the new law. The user's own modules that the controller's module imports (transitively) are
    hashed too; installed packages (numpy here) and the standard library are not."""
    home = _user_folder(tmp_path)
    module = _own_module(home, "my_helped_controllers")
    (home / "my_gains_helper.py").write_text("SCALE = 1.0\n", encoding="utf-8")
    module.write_text(module.read_text(encoding="utf-8") + "\nimport my_gains_helper  # noqa: E402, F401\n",
                      encoding="utf-8")
    monkeypatch.syspath_prepend(str(home))
    spec = campaigns.load(home / "camp.toml")
    recorded = user_code(spec.base.controller, spec.base.reference)
    assert sorted(recorded) == ["my_gains_helper", "my_helped_controllers"]
    out = tmp_path / "c"
    open_folder(out, spec)
    (home / "my_gains_helper.py").write_text("SCALE = 2.0\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="other code in my_gains_helper"):
        folder_state(out, campaigns.load(home / "camp.toml"))
    (home / "my_gains_helper.py").write_text("SCALE = 1.0\n", encoding="utf-8")
    assert folder_state(out, campaigns.load(home / "camp.toml")) == "resume"  # negative control
