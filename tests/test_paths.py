"""Value paths into raw scenarios (spacerobot.scenarios.paths): read, copy-on-write, aliases, broadcast, errors."""

from __future__ import annotations

import copy

import pytest

from spacerobot import scenarios
from spacerobot.errors import ConfigError
from spacerobot.scenarios.paths import canonical, get_path, parse_override, parse_path, set_path


@pytest.fixture(scope="module")
def raw() -> dict:
    return copy.deepcopy(dict(scenarios.load_shipped("mbft").raw))


def test_parse_path_splits_keys_and_indices() -> None:
    assert parse_path("reference.amplitude[0][1]") == ("reference", "amplitude", 0, 1)
    assert parse_path(" solver.t_final ") == ("solver", "t_final")
    for bad in ("", "solver..t_final", "robot.masses[-1]", "robot.masses[x]", "robot.masses]1[", "1robot.x"):
        with pytest.raises(ConfigError):
            parse_path(bad)


def test_get_path_reads_the_scenarios_own_names_and_the_aliases(raw) -> None:
    assert get_path(raw, "solver.t_final") == 30.0
    assert get_path(raw, "robot.masses[1]") == 4.8
    assert get_path(raw, "plant.masses[1]") == 4.8
    assert get_path(raw, "dead_zone.b_right") == [5.0, 5.0, 5.0]
    assert get_path(raw, "dead_zone.b_right") is raw["actuator"]["dead_zone"]["b_right"]
    assert get_path(raw, "initial.q0[0]") == 1.5
    assert get_path(raw, "controller.nominal.masses[0]") == 40.0  # the controller's model, not the plant
    assert canonical("plant.masses[1]") == "robot.masses[1]"
    assert canonical("dead_zone.h_left[2]") == "actuator.dead_zone.h_left[2]"
    assert canonical("controller.dead_zone.b_left") == "controller.dead_zone.b_left"  # not an alias there


def test_set_path_returns_a_new_dict_and_leaves_the_input_alone(raw) -> None:
    before = copy.deepcopy(raw)
    new = set_path(raw, "plant.masses[1]", 5.0)
    assert raw == before  # no mutation, at any depth
    assert new["robot"]["masses"] == [44.0, 5.0, 3.6]
    assert new["robot"]["masses"] is not raw["robot"]["masses"]
    value = [1.0, 2.0, 3.0]
    new2 = set_path(raw, "initial.dq0", value)
    value[0] = 99.0  # the stored value is a copy, too
    assert new2["initial_state"]["dq0"] == [1.0, 2.0, 3.0]
    # the new dict validates like a file
    sc = scenarios.from_dict(set_path(raw, "solver.t_final", 2.0))
    assert sc.solver.t_final == 2.0


def test_unknown_paths_name_the_path_and_the_keys_there(raw) -> None:
    with pytest.raises(ConfigError, match=r"^plant\.mass: no key 'mass' in robot; keys there: masses, inertias, "
                                          r"lengths, com_offsets$"):
        get_path(raw, "plant.mass")
    with pytest.raises(ConfigError, match=r"^solvr\.dt: no key 'solvr' in \(top level\); keys there: .*solver"):
        set_path(raw, "solvr.dt", 1e-3)
    with pytest.raises(ConfigError, match=r"index \[3\] is out of range, robot\.masses has 3 entries"):
        set_path(raw, "robot.masses[3]", 1.0)
    with pytest.raises(ConfigError, match=r"solver\.t_final is a number \(30\.0\), not a list"):
        set_path(raw, "solver.t_final[0]", 1.0)
    with pytest.raises(ConfigError, match=r"robot is a table; it has no \[0\]"):
        get_path(raw, "robot[0]")
    with pytest.raises(ConfigError, match=r"robot\.masses is not a table, it has no key 'x'"):
        get_path(raw, "robot.masses.x")


def test_create_adds_a_missing_key_only_when_asked(raw) -> None:
    with pytest.raises(ConfigError, match="no key 'rtol' in solver"):
        set_path(raw, "solver.rtol", 1e-6)
    new = set_path(raw, "solver.rtol", 1e-6, create=True)
    assert new["solver"]["rtol"] == 1e-6 and "rtol" not in raw["solver"]
    new = set_path(raw, "actuator.saturation.upper", [1.0, 1.0, 1.0], create=True)
    assert new["actuator"]["saturation"] == {"upper": [1.0, 1.0, 1.0]}


def test_indexing_a_broadcast_number_expands_it_when_the_length_is_known(raw) -> None:
    assert raw["controller"]["funnel"]["Ts"] == 15.0
    assert get_path(raw, "controller.funnel.Ts[2]") == 15.0
    with pytest.raises(ConfigError, match="out of range"):
        get_path(raw, "controller.funnel.Ts[3]")
    new = set_path(raw, "controller.funnel.Ts[1]", 10.0)
    assert new["controller"]["funnel"]["Ts"] == [15.0, 10.0, 15.0]
    assert raw["controller"]["funnel"]["Ts"] == 15.0
    sc = scenarios.from_dict(new)
    assert list(sc.funnel.Ts) == [15.0, 10.0, 15.0]
    # the length is unknown without robot.masses: a clear error, not a guess
    lone = {"controller": {"funnel": {"Ts": 15.0}}}
    with pytest.raises(ConfigError, match=r"one number for all entries and the number of entries \(one per "
                                          r"coordinate \(robot\.masses\)\) is unknown"):
        set_path(lone, "controller.funnel.Ts[0]", 1.0)
    # the network width broadcasts over nodes, not coordinates
    nn = copy.deepcopy(dict(scenarios.load_shipped("pnn").raw))
    assert len(set_path(nn, "controller.network.width[4]", 2.0)["controller"]["network"]["width"]) == 5


def test_parse_override_reads_toml_values() -> None:
    assert parse_override("solver.t_final=10") == ("solver.t_final", 10)
    assert parse_override("plant.masses[1] = 5.5") == ("plant.masses[1]", 5.5)
    assert parse_override('solver.method="dopri5"') == ("solver.method", "dopri5")
    assert parse_override("initial.q0=[0.1, 0.2, 0.3]") == ("initial.q0", [0.1, 0.2, 0.3])
    assert parse_override("solver.t_final=1e1") == ("solver.t_final", 10.0)
    with pytest.raises(ConfigError, match=r"^solver\.t_final: an override must be PATH=VALUE"):
        parse_override("solver.t_final")
    with pytest.raises(ConfigError, match="no value after"):
        parse_override("solver.t_final=")
    with pytest.raises(ConfigError, match=r"'dopri5' is not a TOML value \(quote a string: "
                                          r"solver\.method=\"dopri5\"\)"):
        parse_override("solver.method=dopri5")
    with pytest.raises(ConfigError, match="not a value path"):
        parse_override("solver t_final=3")
    with pytest.raises(ConfigError, match="is not a TOML value"):
        parse_override("solver.t_final=3\nname = 'x'")


def test_set_paths_equals_chained_set_path_with_one_copy(raw) -> None:
    from spacerobot.scenarios import set_paths

    items = [("controller.funnel.lower_offset[2]", 0.3),  # a broadcast number expanded, as set_path does
             ("plant.masses[1]", 5.0), ("robot.masses[1]", 6.0),  # a later path sees the earlier one
             ("initial.q0", [0.1, 0.2, 0.3]), ("dead_zone.b_right[0]", 4.0)]
    chained = raw
    for path, value in items:
        chained = set_path(chained, path, value)
    before = copy.deepcopy(raw)
    new = set_paths(raw, items)
    assert new == chained and raw == before
    assert new["robot"]["masses"][1] == 6.0
    assert set_paths(raw, items[:1]) != set_paths(raw, items[:2])  # negative control: the comparison can fail
    with pytest.raises(ConfigError, match="no key 'nope'"):
        set_paths(raw, [("robot.masses[0]", 1.0), ("robot.nope", 1.0)])
    with pytest.raises(ConfigError, match="empty value path"):
        parse_path(["robot"])  # not a string: the same one-line error as before the cache


def test_contains_says_which_paths_set_the_same_numbers() -> None:
    from spacerobot.scenarios.paths import contains

    assert contains("plant.masses", "robot.masses[1]") and contains("robot.masses[1]", "plant.masses[1]")
    assert contains("controller.funnel", "controller.funnel.Ts")
    assert not contains("controller.K3[1]", "controller.K3")  # the entry does not hold the whole value
    assert not contains("controller.K3", "controller.K30") and not contains("robot.masses[1]", "robot.masses[10]")
