"""Campaigns over disturbance and noise realisations: the ``seed`` distribution gives every run its own integer
random-number seed, so a Monte Carlo campaign draws the disturbance and the measurement noise afresh per run
(issue 9: "draw ... disturbances many times"), deterministically, stored as int64 columns and replayed."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from spacerobot import campaigns
from spacerobot.campaigns.sampling import SEED_RANGE
from spacerobot.errors import ConfigError

DIST, NOISE = "environment.disturbance.seed", "environment.noise.seed"


def spec_dict(parameters: list[dict], runs: int = 6) -> dict:
    return {"schema_version": 1, "name": "env_seeds", "title": "realisations", "scenario": "arm4_environment",
            "runs": runs, "seed": 5, "chunk_size": 3, "solver": {"method": "rk4", "t_final": 0.2},
            "parameter": parameters}


SEEDS = [{"path": DIST, "distribution": "seed"}, {"path": NOISE, "distribution": "seed"}]


def test_each_run_gets_its_own_integer_seeds_and_so_its_own_disturbance_and_noise() -> None:
    sp = campaigns.from_dict(spec_dict(SEEDS))
    draws = sp.draws(range(sp.runs))
    assert draws.shape == (6, 2) and np.all(draws == np.floor(draws)) and np.all((draws >= 0) & (draws < SEED_RANGE))
    assert len(set(draws[:, 0])) == 6 and len(set(draws[:, 1])) == 6  # independent realisations
    np.testing.assert_array_equal(sp.draws([4]), draws[[4]])  # a run's seeds depend on its id only
    np.testing.assert_array_equal(campaigns.from_dict(spec_dict(SEEDS)).draws(range(6)), draws)
    t = np.linspace(0.0, 0.2, 41)
    m = sp.base.robot.n_dof
    signals, noises = [], []
    for run_id in (0, 1):
        sc = sp.variant(run_id, draws[run_id])
        env = sc.environment
        seed = sc.raw["environment"]["disturbance"]["seed"]
        assert isinstance(seed, int) and seed == draws[run_id, 0]  # a TOML integer, as a file has it
        assert env.noise.seed == draws[run_id, 1]
        signals.append(env.disturbance.evaluate(t, m))
        noises.append(env.noise.table(10, m))
    assert np.abs(signals[0] - signals[1]).max() > 1e-3 and np.abs(noises[0] - noises[1]).max() > 1e-6
    # negative control: without seed columns every run has the scenario's one realisation
    other = campaigns.from_dict(spec_dict([{"path": "plant.masses[1]", "distribution": "uniform", "low": -0.1,
                                            "high": 0.1, "mode": "relative"}]))
    a, b = (other.variant(k, other.draws([k])[0]).environment for k in (0, 1))
    np.testing.assert_array_equal(a.disturbance.evaluate(t, m), b.disturbance.evaluate(t, m))
    np.testing.assert_array_equal(a.noise.table(10, m), b.noise.table(10, m))


@pytest.mark.parametrize(("parameter", "fragment"), [
    ({"path": "plant.masses[1]", "distribution": "seed"}, "plant.masses[1] is 6.6 (a number); a seed distribution"),
    ({"path": DIST, "distribution": "seed", "mode": "relative"}, "parameter[0].mode: a seed is drawn as the integer"),
    ({"path": DIST, "distribution": "seed", "low": 1.0}, "parameter[0].low: not a parameter of the seed"),
    ({"path": f"-{DIST}", "distribution": "seed"}, "a '-' target only makes sense"),
    ({"path": "plant.masses[1]", "distribution": "uniform", "low": 0.0, "high": 1.0}, "parameter[0].mode: missing"),
])
def test_a_bad_seed_parameter_is_one_line_naming_the_key(parameter: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        campaigns.from_dict(spec_dict([parameter]))
    msg = str(info.value)
    assert fragment in msg and "\n" not in msg, msg


def test_a_seed_campaign_stores_int64_seeds_ranks_no_seed_and_replays(tmp_path: Path) -> None:
    sp = campaigns.from_dict(spec_dict([*SEEDS, {"path": "plant.masses[1]", "distribution": "uniform",
                                                 "low": -0.1, "high": 0.1, "mode": "relative"}], runs=4))
    out = tmp_path / "c"
    with ThreadPoolExecutor(2) as pool:
        res = campaigns.run_campaign(sp, out, executor=pool)
    table = res.table
    assert str(table[DIST].dtype) == "int64" and str(table[NOISE].dtype) == "int64"
    np.testing.assert_array_equal(table[[DIST, NOISE]].to_numpy(), sp.draws(range(4))[:, :2])
    assert (table["status"] == "ok").all() and table["rmse.joint1"].nunique() == 4
    html = res.report.read_text(encoding="utf-8")
    assert "Not ranked: environment.disturbance.seed, environment.noise.seed" in html
    sens = html[html.index("<h2>Sensitivity"):html.index("<h2>Distributions")]
    assert "plant.masses[1]" in sens and "<th>environment.disturbance.seed" not in sens
    rep = campaigns.replay(out, 3)
    assert rep.reproduces
    assert f"{DIST} = {int(table[DIST].iloc[3])}," in rep.path.read_text(encoding="utf-8")
