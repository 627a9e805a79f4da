"""The parsed files that configuration objects keep (``raw``, ``base_raw``) are read-only (spacerobot._frozen).

Before, ``scenario.raw["controller"]["Kp"] = ...`` changed what ``to_toml`` wrote and what a campaign's or a
tuning run's resume hash said, while the validated controller stayed as it was: two descriptions of one object
that disagree. Each test mutates the way a user would and expects a TypeError; the negative controls show the
same operations work on the plain copies that ``dict(...)`` and ``set_path`` give.
"""

from __future__ import annotations

import copy
import json
import pickle

import pytest

from spacerobot import campaigns, scenarios, tuning
from spacerobot._frozen import FrozenDict, FrozenList, freeze
from spacerobot.scenarios import set_path


def _mutations(raw):
    """Ways a user might change a kept parsed file in place (each must raise)."""
    table = raw["controller"]
    yield lambda: table.__setitem__("type", "pd")
    yield lambda: raw.__setitem__("name", "x")
    yield lambda: raw.pop("name")
    yield lambda: raw.update(name="x")
    yield lambda: table.setdefault("new", 1)
    yield lambda: raw.__delitem__("name")
    yield lambda: raw.clear()
    masses = raw["robot"]["masses"]
    yield lambda: masses.append(1.0)
    yield lambda: masses.__setitem__(0, 1.0)
    yield lambda: masses.sort()
    yield lambda: masses.extend([1.0])


def _check_read_only(raw) -> None:
    before = json.dumps(raw, sort_keys=True)
    for k, change in enumerate(_mutations(raw)):
        with pytest.raises(TypeError, match="read-only"):
            change()
        assert json.dumps(raw, sort_keys=True) == before, f"mutation {k} changed the data before raising"


def test_scenario_raw_is_read_only_and_to_toml_stays_true() -> None:
    sc = scenarios.load_shipped("mbft")
    text = sc.to_toml()
    _check_read_only(sc.raw)
    assert sc.to_toml() == text
    # what still works: a changed copy, through override or set_path (plain, mutable)
    changed = sc.override({"robot.masses[1]": 5.0})
    assert changed.robot.masses[1] == 5.0 and sc.robot.masses[1] != 5.0
    plain = set_path(sc.raw, "robot.masses[1]", 5.0)
    plain["robot"]["masses"].append(1.0)  # negative control: the copy is an ordinary dict of lists
    assert type(plain) is dict and type(plain["robot"]["masses"]) is list
    shallow = dict(sc.raw)
    shallow["name"] = "mine"  # a shallow copy's own keys can change; its tables stay read-only
    assert sc.raw["name"] == "mbft"


def test_scenario_from_a_users_dict_is_decoupled_from_it() -> None:
    raw = set_path(scenarios.load_shipped("pd").raw, "solver.t_final", 1.0)
    sc = scenarios.from_dict(raw)
    raw["robot"]["masses"][1] = 99.0  # the user's own dict stays theirs to change ...
    assert sc.raw["robot"]["masses"][1] != 99.0  # ... and the scenario does not see it


def test_campaign_spec_raw_and_base_raw_are_read_only_and_hash_stays() -> None:
    spec = campaigns.load_shipped("mbft_uncertain", runs=8)
    h = spec.hash
    _check_read_only(spec.base_raw)
    with pytest.raises(TypeError, match="read-only"):
        spec.raw.__setitem__("seed", 1)
    with pytest.raises(TypeError, match="read-only"):
        spec.raw["parameter"][0].__setitem__("mode", "absolute")
    assert spec.hash == h


def test_tune_spec_raw_base_raw_and_plants_are_read_only() -> None:
    spec = tuning.load_shipped("pd_uncertain_100nm", budget=4)
    h = spec.hash
    _check_read_only(spec.base_raw)
    with pytest.raises(TypeError, match="read-only"):
        spec.raw.__setitem__("seed", 1)
    for plant in spec.plants:
        with pytest.raises(TypeError, match="read-only"):
            plant.raw["robot"].__setitem__("masses", [1.0])
    assert spec.hash == h


def test_frozen_data_behaves_as_plain_data_elsewhere() -> None:
    data = {"a": [1.0, {"b": (2, 3)}], "c": {"d": "e"}}
    f = freeze(data)
    assert f == {"a": [1.0, {"b": [2, 3]}], "c": {"d": "e"}}  # == with plain dicts and lists (tuples become lists)
    assert isinstance(f, FrozenDict) and isinstance(f["a"], FrozenList) and isinstance(f["a"][1]["b"], FrozenList)
    assert json.loads(json.dumps(f)) == f
    for g in (pickle.loads(pickle.dumps(f)), copy.copy(f)):
        assert g == f and isinstance(g, FrozenDict) and isinstance(g["a"], FrozenList)
        with pytest.raises(TypeError):
            g["c"]["d"] = "x"
    plain = copy.deepcopy(f)  # a deep copy is for changing: plain and mutable (a re-probe used it so)
    assert plain == f and type(plain) is dict and type(plain["a"]) is list and type(plain["a"][1]) is dict
    plain["c"]["d"] = "x"
    assert f["c"]["d"] == "e"
    assert freeze(f) is f
    data["c"]["d"] = "changed"  # the frozen copy is deep: the source stays the user's
    assert f["c"]["d"] == "e"
    with pytest.raises(TypeError):
        f |= {"x": 1}
    assert (f | {"x": 1})["x"] == 1  # `|` makes a new plain dict, as for any dict


def test_a_deep_copy_of_a_configuration_object_is_itself_and_stays_read_only() -> None:
    """Immutable objects are not copied (as tuples are not): their raw stays read-only in the 'copy'."""
    sc = scenarios.load_shipped("pd")
    assert copy.deepcopy(sc) is sc
    spec = campaigns.load_shipped("mbft_uncertain", runs=4)
    assert copy.deepcopy(spec) is spec
    t = tuning.load_shipped("pd_uncertain_100nm", budget=4)
    assert copy.deepcopy(t) is t and copy.deepcopy(t.plants[0]) is t.plants[0]
    r = copy.deepcopy(sc.raw)
    r["controller"]["kp"] = 1.0  # the usual idiom for a changed copy works
    assert scenarios.from_dict(r).raw["controller"]["kp"] == 1.0
