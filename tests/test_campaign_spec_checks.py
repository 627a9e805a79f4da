"""Spec checks at load: integer fields of the scenario (a grid of integers passes Python ints and gives an int64
column; a continuous draw or a fraction is refused naming the path) and ``scale`` on a zero nominal (refused, as
``relative`` was). Before the fix a grid over ``environment.delay_samples`` made every run ``invalid`` ("must be
an integer, got 1.0") and ``scale`` of a zero nominal silently left every run at the nominal."""

from __future__ import annotations

import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from spacerobot import campaigns
from spacerobot.campaigns import run_campaign
from spacerobot.campaigns.replayer import replay
from spacerobot.campaigns.spec import integer_field
from spacerobot.errors import ConfigError
from spacerobot.scenarios import shipped_text


def _spec(scenario: str, *, grid: list[dict] | None = None, parameter: list[dict] | None = None,
          runs: int | None = None, method: str = "rk4") -> dict:
    d: dict = {"schema_version": 1, "name": "ints", "title": "ints", "scenario": scenario, "chunk_size": 3,
               "solver": {"method": method, "t_final": 0.05}}
    if grid:
        d["grid"] = grid
    if parameter:
        d["parameter"] = parameter
    if runs is not None:
        d["runs"] = runs
    return d


def test_the_schema_says_which_fields_are_integers() -> None:
    import tomllib

    arm4 = tomllib.loads(shipped_text("arm4_environment"))
    mbft = tomllib.loads(shipped_text("mbft"))
    assert integer_field(arm4, "environment.delay_samples")
    assert integer_field(arm4, "environment.disturbance.n_terms")
    assert integer_field(arm4, "environment.noise.seed")
    assert integer_field(mbft, "controller.funnel.order") and integer_field(mbft, "controller.funnel.order[1]")
    assert not integer_field(mbft, "controller.funnel.Ts") and not integer_field(mbft, "plant.masses[1]")
    assert not integer_field(arm4, "environment.disturbance.rms") and not integer_field(mbft, "solver.t_final")


def test_a_grid_of_integers_on_an_integer_field_runs_stores_int64_and_replays_ints(tmp_path: Path) -> None:
    sp = campaigns.from_dict(_spec("arm4_environment", grid=[{"path": "environment.delay_samples",
                                                              "values": [0, 1, 2], "mode": "absolute"}]))
    col = sp.columns[0]
    assert col.is_integer
    raw = sp.variant_raw(1, sp.draws([1])[0])
    assert raw["environment"]["delay_samples"] == 1 and type(raw["environment"]["delay_samples"]) is int
    with ThreadPoolExecutor(1) as ex:
        res = run_campaign(sp, tmp_path / "c", executor=ex, report=False)
    t = res.table
    assert t["status"].tolist() == ["ok"] * 3, t["message"].tolist()
    assert str(t["environment.delay_samples"].dtype) == "int64"
    assert t["environment.delay_samples"].tolist() == [0, 1, 2]
    r = replay(tmp_path / "c", 2)
    assert r.reproduces
    text = r.path.read_text(encoding="utf-8")
    assert re.search(r"^delay_samples = 2$", text, re.M), text
    assert "environment.delay_samples = 2\n" in text  # the header comment names the draw as an integer


@pytest.mark.parametrize("scenario, path, dist", [
    ("mbft", "controller.funnel.order", {"distribution": "uniform", "low": 1.0, "high": 3.0, "mode": "absolute"}),
    ("arm4_environment", "environment.delay_samples", {"distribution": "uniform", "low": 0.0, "high": 2.0,
                                                       "mode": "absolute"}),
    ("arm4_environment", "environment.disturbance.n_terms", {"distribution": "normal", "std": 2.0,
                                                             "mode": "offset"}),
])
def test_a_continuous_draw_on_an_integer_field_is_refused_naming_the_path(scenario: str, path: str,
                                                                          dist: dict) -> None:
    with pytest.raises(ConfigError) as exc:
        campaigns.from_dict(_spec(scenario, parameter=[{"path": path, **dist}], runs=4))
    msg = str(exc.value)
    assert "\n" not in msg and path in msg and "is an integer" in msg and "[[grid]] of integer values" in msg


@pytest.mark.parametrize("grid, said", [
    ({"values": [0, 0.5, 1], "mode": "absolute"}, "the grid value 0.5 gives 0.5"),
    ({"values": [0.5, 1.5], "mode": "offset"}, "offset of the grid value 0.5 gives 1.5"),
    ({"values": [0.25, 0.5], "mode": "relative"}, "relative of the grid value 0.25 gives 1.25"),
])
def test_a_grid_with_fractions_on_an_integer_field_is_refused(grid: dict, said: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(said)) as exc:  # arm4_environment: delay_samples = 1
        campaigns.from_dict(_spec("arm4_environment", grid=[{"path": "environment.delay_samples", **grid}]))
    assert "environment.delay_samples is an integer" in str(exc.value) and "\n" not in str(exc.value)


def test_scale_of_a_zero_nominal_is_refused_like_relative() -> None:
    for mode in ("scale", "relative"):
        with pytest.raises(ConfigError, match=rf"initial.dq0\[1\] is 0 in the base scenario, so a {mode} change "
                                              "does nothing; use mode absolute or offset"):
            campaigns.from_dict(_spec("pd", parameter=[{"path": "initial.dq0[1]", "distribution": "uniform",
                                                        "low": 0.5, "high": 2.0, "mode": mode}], runs=4,
                                      method="dopri5"))
    # a non-zero nominal still scales
    sp = campaigns.from_dict(_spec("pd", parameter=[{"path": "plant.masses[1]", "distribution": "uniform",
                                                     "low": 0.5, "high": 2.0, "mode": "scale"}], runs=4,
                                   method="dopri5"))
    assert sp.variant_raw(0, [2.0])["robot"]["masses"][1] == 2.0 * sp.base_raw["robot"]["masses"][1]


def test_a_seed_draw_needs_a_seed_and_an_integer_grid_fits_the_int64_column() -> None:
    """A seed draw on delay_samples made every run invalid (a delay of ~1e9 samples); a grid value of 1e20 was
    stored as -2^63 and the replay blamed the folder. Both are refused at load; their negative controls load."""
    with pytest.raises(ConfigError, match=r"environment.delay_samples is an integer but not a random-number seed"):
        campaigns.from_dict(_spec("arm4_environment", runs=2, parameter=[{"path": "environment.delay_samples",
                                                                          "distribution": "seed"}]))
    campaigns.from_dict(_spec("arm4_environment", runs=2, parameter=[{"path": "environment.noise.seed",
                                                                      "distribution": "seed"}]))
    with pytest.raises(ConfigError, match=r"gives 1e\+20, beyond the 64-bit integers"):
        campaigns.from_dict(_spec("arm4_environment", grid=[{"path": "environment.delay_samples",
                                                             "values": [1e20], "mode": "absolute"}]))
    campaigns.from_dict(_spec("arm4_environment", grid=[{"path": "environment.delay_samples", "values": [2],
                                                         "mode": "absolute"}]))


def test_a_mistyped_base_scenario_suggests_the_close_shipped_name() -> None:
    with pytest.raises(ConfigError, match=r"^<string>: scenario: no shipped scenario named 'mbtf' \(did you mean "
                                          r"'mbft'\?\) \(known: "):
        campaigns.from_dict(_spec("mbtf", parameter=[{"path": "plant.masses[1]", "distribution": "uniform",
                                                     "low": -0.1, "high": 0.1, "mode": "relative"}], runs=2))
    # nothing close: no guess
    with pytest.raises(ConfigError, match=r"^<string>: scenario: no shipped scenario named 'zzz' \(known: "):
        campaigns.from_dict(_spec("zzz", parameter=[{"path": "plant.masses[1]", "distribution": "uniform",
                                                    "low": -0.1, "high": 0.1, "mode": "relative"}], runs=2))


@pytest.mark.parametrize("name", campaigns.shipped_campaigns())
def test_a_runs_scenario_is_the_base_with_each_draw_set_in_turn(name: str) -> None:
    """variant_raw sets every target with one copy (set_paths); the result is that of chained set_path calls."""
    from spacerobot.campaigns.spec import run_scenario_name
    from spacerobot.scenarios import set_path

    sp = campaigns.load_shipped(name)
    for run_id, row in enumerate(sp.draws([0, 1, 2])):
        chained = dict(sp.base_raw)
        for col, x in zip(sp.columns, row, strict=True):
            for t in col.targets:
                chained = set_path(chained, t.path, t.value(col.mode, float(x)))
        chained["name"] = run_scenario_name(sp.name, run_id)
        chained["title"] = f"campaign {sp.name}, run {run_id} (base: {sp.base_raw.get('name', '?')})"
        assert sp.variant_raw(run_id, row) == chained
        assert run_id == 0 or sp.variant_raw(run_id, row) != sp.variant_raw(0, sp.draws([0])[0])  # can fail


def _uniform(path: str, low: float, high: float) -> dict:
    return {"path": path, "distribution": "uniform", "mode": "absolute", "low": low, "high": high}


@pytest.mark.parametrize("order", ["entry first", "whole first"])
def test_a_draw_on_a_whole_value_and_one_of_its_entries_is_refused(order: str) -> None:
    """arm4_mbft writes K3 as one number for every coordinate: a draw on controller.K3[1] and another on
    controller.K3 used to be accepted, and the whole value's draw replaced the entry's in every run (the table
    held K3[1] in 5.0-5.5 while every run simulated one K3 near 0.56)."""
    entry, whole = _uniform("controller.K3[1]", 5.0, 6.0), _uniform("controller.K3", 0.5, 0.6)
    items = [entry, whole] if order == "entry first" else [whole, entry]
    with pytest.raises(ConfigError, match=r"^<string>: parameter\[1\]\.path: controller\.K3(\[1\])? overlaps "
                                          r"controller\.K3(\[1\])?, which parameter\[0\] already sets"):
        campaigns.from_dict(_spec("arm4_mbft", parameter=items, runs=2))
    grid = [{"path": "controller.K3[1]", "mode": "absolute", "values": [2.0, 8.0]}]
    with pytest.raises(ConfigError, match=r"^<string>: parameter\[0\]\.path: controller\.K3 overlaps "
                                          r"controller\.K3\[1\]"):
        campaigns.from_dict(_spec("arm4_mbft", grid=grid, parameter=[whole], runs=2))
    # negative control: two different entries of the same one-number value are two draws, both applied
    sp = campaigns.from_dict(_spec("arm4_mbft", parameter=[entry, _uniform("controller.K3[2]", 7.0, 8.0)], runs=2))
    raw = sp.variant_raw(0, sp.draws([0])[0])
    k3 = raw["controller"]["K3"]
    assert 5.0 <= k3[1] <= 6.0 and 7.0 <= k3[2] <= 8.0 and k3[0] == k3[3] == 1.0


def test_a_grid_of_one_point_between_different_ends_is_refused() -> None:
    grid = [{"path": "plant.masses[1]", "mode": "absolute", "start": 0.1, "stop": 0.5, "num": 1}]
    with pytest.raises(ConfigError, match=r"num = 1 gives one point, but start \(0.1\) and stop \(0.5\) differ"):
        campaigns.from_dict(_spec("pd", grid=grid))
    point = {"path": "plant.masses[1]", "mode": "absolute", "start": 0.5, "stop": 0.5, "num": 1}
    one = campaigns.from_dict(_spec("pd", grid=[point]))
    assert one.runs == 1  # start == stop with one point stays valid
