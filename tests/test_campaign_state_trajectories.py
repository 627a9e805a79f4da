"""A campaign stores the controller's internal state ``z`` with its trajectories (workflow probe, session 15)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from spacerobot import campaigns
from spacerobot.errors import ConfigError
from test_missing_extras import SPEC


def test_a_campaign_stores_the_controllers_internal_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``variables = ["z"]`` stores the controller's internal state (a user's PID integrator here), with its
    labels; it was refused ("'z' is not one of q, dq, qd, e, v, tau": workflow probe). A controller without
    state refuses it in one line (negative control)."""
    import tomllib

    import numpy as np

    from spacerobot.scenarios import shipped_text
    from spacerobot.scenarios.schema import dumps_toml

    pytest.importorskip("zarr")
    monkeypatch.syspath_prepend(str(Path(__file__).parent / "user_controllers"))
    raw = tomllib.loads(shipped_text("pd"))
    raw["controller"] = {"type": "pid:PID", "kp": 400.0, "kd": 200.0, "ki": 50.0}
    raw["solver"]["t_final"] = 0.5
    (tmp_path / "pid.toml").write_text(dumps_toml(raw), encoding="utf-8")
    spec = SPEC.replace('scenario = "pd"', 'scenario = "pid.toml"')
    spec = spec.replace('variables = ["e"]', 'variables = ["e", "z"]')
    (tmp_path / "c.toml").write_text(spec, encoding="utf-8")
    with ThreadPoolExecutor(1) as ex:
        campaigns.run_campaign(tmp_path / "c.toml", tmp_path / "c", executor=ex, report=False)
    tr = campaigns.read_trajectories(tmp_path / "c")
    sim = campaigns.replay(tmp_path / "c", 1, tmp_path / "r1.toml").scenario.simulate()
    assert tr["z"].shape == (2, sim.z[::10].shape[0], 3) and np.any(tr["z"][1] != 0)
    assert np.array_equal(tr["z"][1], sim.z[::10].astype(np.float32))
    assert list(tr["z"].attrs["labels"]) == list(sim.state_labels) and list(tr["e"].attrs["labels"]) == \
        ["base", "joint1", "joint2"]
    (tmp_path / "pd.toml").write_text(SPEC.replace('variables = ["e"]', 'variables = ["z"]'), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"trajectories.variables: 'z' is the controller's internal state, and "
                                          r"the base scenario's pd controller has none"):
        campaigns.load(tmp_path / "pd.toml")
