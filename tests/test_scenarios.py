"""Scenario files: every shipped one loads, matches the documented presets, round-trips, and bad files are rejected
with one message that names the key."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from spacerobot import scenarios
from spacerobot.control import gains
from spacerobot.errors import ConfigError
from spacerobot.experiments import run_names
from spacerobot.model import Robot
from spacerobot.scenarios.schema import control_class

SHIPPED = scenarios.shipped_names()
PAPER = sorted(run_names())  #: the reproduction's scenarios (the paper's robot)
EXAMPLES = sorted(n for n in set(SHIPPED) - set(PAPER) if not n.startswith("tuned_"))  #: the example robots
PLANT = {"masses": [44.0, 4.8, 3.6], "inertias": [18.337, 1.8, 1.8], "lengths": [1.0, 1.0, 1.0],
         "com_offsets": [0.5, 0.55, 0.55]}
CASES = {1: [1.5, 1.0, 1.0], 2: [1.2, 0.8, 0.8], 3: [1.0, 0.5, 0.5]}


def per_joint(d, m: int = 3):
    """A to_dict() with every length-1 list broadcast to m entries (the presets use scalars, files vectors)."""
    if isinstance(d, dict):
        return {k: per_joint(v, m) for k, v in d.items()}
    if isinstance(d, list) and len(d) == 1 and not isinstance(d[0], list):
        return d * m
    if isinstance(d, list):
        return [per_joint(v, m) for v in d]
    return d


def raw(name: str) -> dict:
    return tomllib.loads(scenarios.shipped_text(name))


def test_the_reproduction_runs_are_all_shipped_and_the_examples_are_not_among_them():
    assert set(PAPER) <= set(SHIPPED)
    arms = [name for name in EXAMPLES if name.startswith("arm")]  # arm<n>_<controller>: the example robots
    assert len(PAPER) == 10 and len(arms) == 10
    assert set(EXAMPLES) - set(arms) == {"task_space_mbft_line", "free_floating_pd_drift"}  # test_task_space_scenarios


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_and_names_itself_after_its_file(name):
    sc = scenarios.load_shipped(name)
    assert sc.name == name
    m = 3 if name in PAPER else len(sc.raw["robot"]["masses"])
    assert sc.robot.n_dof == m and sc.q0.shape == (m,) and sc.dq0.shape == (m,)
    assert sc.controller.to_dict()["type"] == sc.controller_type


@pytest.mark.parametrize("name", PAPER)
def test_every_shipped_plant_is_the_documented_perturbation_of_the_paper_robot(name):
    sc = scenarios.load_shipped(name)
    assert sc.robot == Robot(**PLANT)
    assert sc.robot.lengths[0] - sc.robot.com_offsets[0] == 0.5  # base CoM to joint 1, as in the nominal robot
    if sc.nominal is not None:
        assert sc.nominal == Robot.paper()
    assert sc.solver.method == "rk4" and sc.solver.t_final == 30.0 and sc.solver.record_dt == 1e-3
    np.testing.assert_array_equal(sc.dq0, 0.0)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_scenario_round_trips_through_toml(name):
    sc = scenarios.load_shipped(name)
    back = scenarios.loads(sc.to_toml())
    assert back.raw == sc.raw
    assert back.controller.to_dict() == sc.controller.to_dict()
    assert back.robot == sc.robot


def test_initial_conditions_are_the_paper_three_cases():
    for setting in ("paper", "strong"):
        for k, q0 in CASES.items():
            assert scenarios.load_shipped(f"nnft_{setting}_case{k}").q0.tolist() == q0
    for name in ("mbft", "pd", "smc", "pnn"):
        assert scenarios.load_shipped(name).q0.tolist() == CASES[1]


def test_mbft_scenario_is_the_paper_preset():
    sc = scenarios.load_shipped("mbft")
    ref = control_class("MBFT").paper()
    # the same values; the file states K3, K4 (given) where the preset derives them from its nominal robot
    assert sc.controller.to_dict().get("derived") is None and ref.to_dict()["derived"] == ["K3", "K4"]
    assert per_joint(sc.controller.to_dict()) == per_joint({k: v for k, v in ref.to_dict().items() if k != "derived"})


def test_pd_scenario_is_the_documented_inertia_scaled_design():
    sc = scenarios.load_shipped("pd")
    kp, kd = gains.pd_gains(Robot.paper())
    np.testing.assert_allclose(sc.controller.kp, kp, rtol=1e-15)
    np.testing.assert_allclose(sc.controller.kd, kd, rtol=1e-15)


def test_nnft_scenarios_are_the_paper_and_strong_presets():
    NNFT = control_class("NNFT")
    for setting, preset in (("paper", NNFT.paper()), ("strong", NNFT.strong())):
        for k in CASES:
            sc = scenarios.load_shipped(f"nnft_{setting}_case{k}")
            mine, ref = per_joint(sc.controller.to_dict()), per_joint(preset.to_dict())
            net, ref_net = mine.pop("network"), ref.pop("network")
            assert mine == ref, (setting, k)
            # the file spells the centres out; the preset uses the default levels: the same matrix
            np.testing.assert_array_equal(sc.controller.network.centre_matrix(3), preset.network.centre_matrix(3))
            assert (net["width"], net["n_nodes"], net["inputs"]) == (ref_net["width"], ref_net["n_nodes"],
                                                                     ref_net["inputs"])
    # negative control: the two settings do differ
    assert NNFT.paper().to_dict() != NNFT.strong().to_dict()


def test_smc_and_pnn_scenarios_use_the_documented_baseline_gains():
    smc = scenarios.load_shipped("smc").raw["controller"]
    assert smc["lam"] == [gains.SMC_LAMBDA] * 3 and smc["k_sw"] == [gains.SMC_K_SWITCH] * 3
    np.testing.assert_allclose(smc["ks"], gains.smc_ks(Robot.paper()), rtol=1e-15)
    pnn = scenarios.load_shipped("pnn").raw["controller"]
    np.testing.assert_allclose(pnn["kd"], gains.pnn_kd(Robot.paper()), rtol=1e-15)
    assert pnn["Gamma"] == gains.PNN_GAMMA and pnn["gamma_h"] == gains.PNN_GAMMA_H
    assert pnn["lam"] == [gains.PNN_LAMBDA] * 3


def test_override_changes_a_value_and_validates_again():
    sc = scenarios.load_shipped("mbft")
    short = sc.override({"solver.t_final": 3.0, "controller.funnel.Ts": 1.5})
    assert short.solver.t_final == 3.0 and short.funnel.Ts == 1.5
    assert sc.solver.t_final == 30.0  # the original is unchanged
    with pytest.raises(ConfigError, match=r"solver\.dt: -1.0 s must not exceed|solver\.dt: must be a finite"):
        sc.override({"solver.dt": -1.0})
    with pytest.raises(ConfigError, match=r"^mbft: cannot override solver.t_finale: solver.t_finale: no key "
                                          r"'t_finale' in solver; keys there: method, t_final"):
        sc.override({"solver.t_finale": 3.0})
    assert not scenarios.load_shipped("pd").has("controller.funnel.Ts")


def test_override_takes_the_paths_of_set_aliases_and_indices_included():
    """Scenario.override knew only the file's dotted keys: plant.masses[1], which --set takes, was 'no table'."""
    sc = scenarios.load_shipped("pd")
    heavy = sc.override({"plant.masses[1]": 5.0, "initial.q0[0]": 0.5})
    assert heavy.robot.masses[1] == 5.0 and heavy.q0[0] == 0.5
    assert heavy.robot == scenarios.load_shipped("pd", overrides=["plant.masses[1]=5.0", "initial.q0[0]=0.5"]).robot
    assert sc.has("plant.masses[1]") and not sc.has("plant.masses[7]")


def _set(d: dict, key: str, value) -> dict:
    d = copy.deepcopy(d)
    node = d
    parts = key.split(".")
    for p in parts[:-1]:
        node = node[p]
    if value is _DELETE:
        del node[parts[-1]]
    else:
        node[parts[-1]] = value
    return d


_DELETE = object()

BAD = [
    # (scenario, key, value, message fragment)
    ("pd", "frobnicate", 1, "frobnicate: unknown key (allowed here: schema_version"),
    ("mbft", "controller.K5", [1.0, 1.0, 1.0], "controller.K5: unknown key (allowed here: type, nominal, funnel"),
    ("mbft", "controller.funnel.tau", 1.0, "controller.funnel.tau: unknown key"),
    ("mbft", "controller.K3", [0.5, 1.0], "controller.K3: must have 3 entries"),
    ("mbft", "controller.K3", "big", "controller.K3: must be a number or a list of numbers, got 'big'"),
    ("mbft", "controller.c_eta", 0.0, "controller.c_eta"),
    ("mbft", "controller.c_eta", -1e-4, "controller.c_eta"),
    ("mbft", "controller.funnel.Ts", 0.0, "controller.funnel.Ts: must be > 0"),
    ("mbft", "controller.funnel.order", 1.5, "controller.funnel.order: must be an integer"),
    ("mbft", "controller.funnel.lower_amplitude", 0.2, "controller.funnel"),
    ("mbft", "controller.nominal.masses", [40.0, 4.0], "controller.nominal.masses: must have 3 entries"),
    ("mbft", "controller.K1", [2.5, -1.0, 2.5], "controller.K1"),
    ("pd", "solver.dt", "fast", "solver.dt: must be a number, got 'fast' (a string)"),
    ("pd", "solver.dt", True, "solver.dt: must be a number, got True (a boolean)"),
    ("pd", "solver.dt", -1e-4, "solver.dt: must be a finite number > 0"),
    ("pd", "solver.record_dt", 1.5e-4, "solver.record_dt: 0.00015 s must be a whole multiple of solver.dt"),
    ("pd", "solver.method", "euler", "solver.method: must be one of 'rk4' or 'dopri5'"),
    ("pd", "solver.rtol", 1e-8, "solver.rtol: only used by method = \"dopri5\""),
    ("pd", "solver.t_final", _DELETE, "solver.t_final: missing (required)"),
    ("pd", "robot.masses", [-44.0, 4.8, 3.6], "robot.masses: must be > 0"),
    ("pd", "robot.com_offsets", [0.5, 1.5, 0.55], "robot.com_offsets[1] = 1.5 exceeds lengths[1]"),
    ("pd", "robot.inertias", [18.337, 1.8], "robot.inertias: must have 3 entries"),
    ("pd", "robot", "heavy", "robot: must be a table"),
    ("pd", "controller.type", "lqr", "controller.type: unknown controller type 'lqr'; expected one of"),
    # not a string, or left out: the same choices (pydantic's own list left out open_loop and import paths)
    ("pd", "controller.type", 123, "controller.type: must be a string, got 123 (an integer); choose one of "
                                   "['mbft', 'nnft', 'open_loop', 'pd', 'pnn', 'smc'] or an import path"),
    ("pd", "controller.type", _DELETE, "controller.type: missing; choose one of ['mbft', 'nnft', 'open_loop',"),
    ("pd", "controller.type", "spacerobot:PD", "controller.type: 'spacerobot:PD' is the built-in PD: write type = "
                                               "\"pd\""),
    ("pd", "controller.kp", [-1.0, 1.0, 1.0], "controller.kp"),
    ("pd", "initial_state.q0", [1.5, "a", 1.0], "initial_state.q0: entry 1 must be a number"),
    ("pd", "initial_state", _DELETE, "initial_state: missing (required)"),
    ("pd", "actuator.dead_zone.b_left", [6.0, -5.0, -5.0], "actuator.dead_zone"),
    ("pd", "reference.amplitude", [[1.0], [1.0]], "reference.amplitude: must have 1 row (shared) or 3 rows"),
    ("pd", "name", "Bad Name", "name: must match"),
    ("pd", "schema_version", 2, "schema_version: this spacerobot reads version 1"),
    ("nnft_paper_case1", "controller.network.n_nodes", 0, "controller.network.n_nodes: must be >= 1"),
    ("nnft_paper_case1", "controller.network.inputs", ["q", "torque"], "controller.network"),
    ("nnft_paper_case1", "controller.network.centres", [0.0, 1.0], "controller.network.centres: must have n_nodes"),
]


@pytest.mark.parametrize(("name", "key", "value", "fragment"), BAD, ids=[f"{b[0]}:{b[1]}" for b in BAD])
def test_a_bad_value_is_rejected_with_the_key_path_in_one_line(name, key, value, fragment):
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(_set(raw(name), key, value), source=f"{name}.toml")
    msg = str(info.value)
    assert msg.startswith(f"{name}.toml: ")
    assert fragment in msg, msg
    assert "\n" not in msg


def test_the_unmodified_files_pass_the_same_path_as_a_negative_control():
    for name in ("pd", "mbft", "nnft_paper_case1"):
        scenarios.from_dict(raw(name), source=f"{name}.toml")


def test_empty_not_toml_missing_and_binary_files_are_rejected(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("  \n")
    with pytest.raises(ConfigError, match=r"empty\.toml: the file is empty"):
        scenarios.load(empty)
    broken = tmp_path / "broken.toml"
    broken.write_text("[solver\nmethod = 'rk4'\n")
    with pytest.raises(ConfigError, match=r"broken\.toml: not valid TOML"):
        scenarios.load(broken)
    with pytest.raises(ConfigError, match="no such file"):
        scenarios.load(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="not a file"):
        scenarios.load(tmp_path)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ConfigError, match="not UTF-8"):
        scenarios.load(binary)
    only_comment = tmp_path / "comment.toml"
    only_comment.write_text("# nothing here\n")
    with pytest.raises(ConfigError, match="the scenario is empty"):
        scenarios.load(only_comment)


def test_an_unknown_shipped_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"known: arm1_mbft, .*, mbft, "):
        scenarios.shipped_path("nope")
    with pytest.raises(ConfigError):
        scenarios.shipped_path("../pyproject")


def test_a_dopri5_scenario_needs_its_tolerances():
    d = _set(raw("pd"), "solver.method", "dopri5")
    with pytest.raises(ConfigError, match=r"solver\.rtol: missing \(required for method = \"dopri5\"\)"):
        scenarios.from_dict(d)
    d = _set(_set(d, "solver.rtol", 1e-8), "solver.atol", 1e-10)
    sc = scenarios.from_dict(d)
    assert sc.solver.simulate_kwargs()["rtol"] == 1e-8


def test_a_saturation_table_is_optional_and_validated():
    d = _set(raw("pd"), "actuator.saturation", {"lower": [-100.0] * 3, "upper": [100.0] * 3})
    sc = scenarios.from_dict(d)
    assert sc.actuator.saturation.upper.tolist() == [100.0] * 3
    with pytest.raises(ConfigError, match=r"actuator\.saturation"):
        scenarios.from_dict(_set(d, "actuator.saturation.lower", [200.0] * 3))


def test_funnel_order_is_an_integer_or_a_list_of_integers():
    sc = scenarios.from_dict(_set(raw("mbft"), "controller.funnel.order", [2, 3, 3]))
    assert sc.funnel.order.tolist() == [2, 3, 3] and sc.funnel.order.dtype.kind == "i"
    assert isinstance(scenarios.load_shipped("mbft").funnel.order, int)
    for bad, shown in ((3.0, "3.0 (a number)"), (1.5, "1.5 (a number)"), (True, "True (a boolean)")):
        with pytest.raises(ConfigError, match=r"^controller\.funnel\.order: must be an integer or a list of "
                                              rf"integers, got {shown.replace('(', '[(]').replace(')', '[)]')}$"):
            scenarios.from_dict(_set(raw("mbft"), "controller.funnel.order", bad), source="")
    with pytest.raises(ConfigError, match=r"controller\.funnel\.order: entry 1 must be an integer, got 3\.0"):
        scenarios.from_dict(_set(raw("mbft"), "controller.funnel.order", [3, 3.0, 3]))
    with pytest.raises(ConfigError, match=r"controller\.funnel\.order: must be an integer >= 1, got \[0"):
        scenarios.from_dict(_set(raw("mbft"), "controller.funnel.order", 0))


def test_problems_in_several_sections_are_listed_in_file_order():
    d = _set(_set(_set(raw("mbft"), "actuator.dead_zone.b_left", "x"), "controller.K1", "y"), "solver.dt", "z")
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(_set(d, "controller.frob", 1), source="f.toml")
    assert str(info.value) == ("f.toml: actuator.dead_zone.b_left: must be a number or a list of numbers, got 'x' "
                               "(a string); controller.K1: must be a number or a list of numbers, got 'y' (a "
                               "string); controller.frob: "
                               "unknown key (allowed here: type, nominal, funnel, dead_zone, K1, K2, K3, K4, c_eta, "
                               "c_e2) (and 1 more)")


def test_the_controller_section_is_reached_through_three_functions():
    from spacerobot.scenarios.controllers import build_controller, check_controller, controller_spec_errors

    table = {"type": "pd", "kp": [1.0, 2.0, 3.0], "kd": [0.5, 0.5, 0.5]}
    assert controller_spec_errors(table) == []
    assert controller_spec_errors({"type": "pd", "kp": [1.0]}) == ["controller.kd: missing (required)"]
    assert controller_spec_errors({"type": "lqr"}, path="ctrl") == [
        "ctrl.type: unknown controller type 'lqr'; expected one of ['mbft', 'nnft', 'open_loop', 'pd', 'pnn', 'smc'] "
        "or an import path 'package.module:Class'"]
    check_controller(table, 3)
    with pytest.raises(ConfigError, match=r"^controller\.kp: must have 4 entries \(one per coordinate: base, "
                                          r"joint1, joint2, joint3\) or be one number for every coordinate, got 3 "
                                          r"entries$"):
        check_controller(table, 4)
    pd = build_controller(table, 3)
    assert pd.kp.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ConfigError, match=r"^controller\.kd"):
        build_controller({**table, "kd": [-1.0, 0.5, 0.5]}, 3)


def test_the_scenario_modules_import_downward_only():
    import ast
    import pathlib

    import spacerobot.scenarios as pkg

    folder = pathlib.Path(pkg.__file__).parent
    order = ["types", "errors", "specs", "toml", "paths", "build", "controllers", "notes", "load", "schema",
             "__init__"]
    assert sorted(order) == sorted(p.stem for p in folder.glob("*.py"))
    for mod in order:
        tree = ast.parse((folder / f"{mod}.py").read_text())
        deps = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1 and n.module}
        deps |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1
                 and n.module is None for a in n.names}
        for dep in deps:
            assert order.index(dep.split(".")[0]) < order.index(mod), (mod, dep)


OPTIONAL = ("description", "solver.record_dt", "solver.dt_min", "solver.state_limit")


def _without_optional(d: dict) -> dict:
    for key in OPTIONAL:
        d = _set(d, key, _DELETE)
    return d


@pytest.mark.parametrize(("method", "dt", "t_final", "expected"), [
    ("rk4", 1e-4, 30.0, {"record_dt": 1e-3, "dt_min": 1e-4 / 1024}),
    ("rk4", 3e-4, 3.0, {"record_dt": 9e-4, "dt_min": 3e-4 / 1024}),  # 1 ms rounded to a multiple of dt
    ("rk4", 2e-3, 4.0, {"record_dt": 2e-3, "dt_min": 2e-3 / 1024}),  # never below dt
    ("rk4", 1e-4, 5e-4, {"record_dt": 5e-4, "dt_min": 1e-4 / 1024}),  # never beyond t_final
    ("dopri5", 1e-3, 30.0, {"record_dt": 1e-3, "dt_min": 30e-12}),
    ("dopri5", 1e-3, 0.5, {"record_dt": 1e-3, "dt_min": 1e-12}),
])
def test_left_out_keys_get_documented_defaults(method, dt, t_final, expected):
    d = _without_optional(raw("pd"))
    d = _set(_set(_set(d, "solver.method", method), "solver.dt", dt), "solver.t_final", t_final)
    if method == "dopri5":
        d = _set(_set(d, "solver.rtol", 1e-6), "solver.atol", 1e-8)
    sc = scenarios.from_dict(d)
    assert sc.description == ""
    assert sc.solver.record_dt == pytest.approx(expected["record_dt"], rel=1e-12)
    assert sc.solver.dt_min == pytest.approx(expected["dt_min"], rel=1e-12)
    assert sc.solver.state_limit == 1e6
    assert "record_dt" not in sc.raw["solver"] and sc.to_toml() == scenarios.dumps_toml(d)  # the file as written


def test_the_defaults_are_the_ones_the_simulator_uses():
    from spacerobot import simulate

    for method, dt in (("rk4", 3e-4), ("dopri5", 1e-3)):
        d = _set(_set(_set(_without_optional(raw("pd")), "solver.method", method), "solver.dt", dt),
                 "solver.t_final", 0.03)
        if method == "dopri5":
            d = _set(_set(d, "solver.rtol", 1e-6), "solver.atol", 1e-8)
        sc = scenarios.from_dict(d)
        mine = sc.simulate().meta["settings"]
        kw = {"rtol": 1e-6, "atol": 1e-8} if method == "dopri5" else {}
        theirs = simulate(sc.robot, sc.controller, sc.reference, q0=sc.q0, t_final=0.03, dt=dt, method=method,
                          actuator=sc.actuator, **kw).meta["settings"]  # record_dt, dt_min, state_limit not given
        for key in ("record_dt", "dt_min", "state_limit"):
            assert mine[key] == theirs[key], (method, key)


def test_every_shipped_file_still_states_every_value():
    # `spacerobot show` prints the shipped text: the keys that now have defaults are still written out
    for name in PAPER:
        d = raw(name)
        assert d["description"].strip() and {"record_dt", "dt_min", "state_limit"} <= set(d["solver"]), name


def test_the_controllers_dead_zone_defaults_to_the_plants():
    d = _set(raw("mbft"), "controller.dead_zone", _DELETE)
    sc = scenarios.from_dict(d)
    assert sc.controller.dead_zone == sc.actuator.dead_zone
    assert scenarios.scenario_notes(sc) == []
    wider = scenarios.from_dict(d, overrides=["actuator.dead_zone.b_right=[7.0, 7.0, 7.0]"])
    assert wider.controller.dead_zone.b_right.tolist() == [7.0] * 3  # follows the plant
    assert scenarios.scenario_notes(wider) == []


def test_a_deliberate_dead_zone_mismatch_is_allowed_and_stated():
    sc = scenarios.load_shipped("mbft", overrides=["dead_zone.b_right=[7.0, 5.0, 5.0]"])  # the plant only
    assert sc.controller.dead_zone.b_right.tolist() == [5.0] * 3
    (note,) = scenarios.scenario_notes(sc)
    assert "inverts a dead zone other than the plant's" in note and "b_right [5, 5, 5] vs [7, 5, 5]" in note
    assert scenarios.scenario_notes(scenarios.load_shipped("mbft")) == []  # negative control: matched
    # controllers that invert no dead zone have nothing to mismatch
    assert scenarios.scenario_notes(scenarios.load_shipped("pd", overrides=["dead_zone.b_right=[7.0, 5.0, 5.0]"])) \
        == []


def test_a_funnel_time_not_inside_the_run_is_stated():
    for ts, t_final in ((40.0, 30.0), (3.0, 3.0)):
        sc = scenarios.load_shipped("mbft", overrides=[f"controller.funnel.Ts={ts}", f"solver.t_final={t_final}"])
        (note,) = scenarios.scenario_notes(sc)
        assert f"controller.funnel.Ts = {ts:g} s is not before solver.t_final = {t_final:g} s" in note
        assert "n/a" in note
    assert scenarios.scenario_notes(scenarios.load_shipped("mbft", overrides=["solver.t_final=15.5"])) == []
    # a controller without a funnel: the funnel its metrics use is passed in
    pd = scenarios.load_shipped("pd", overrides=["solver.t_final=10"])
    assert scenarios.scenario_notes(pd) == []
    (note,) = scenarios.scenario_notes(pd, funnel=control_class("Funnel").paper())
    assert note.startswith("the reference funnel's Ts = 15 s is not before solver.t_final = 10 s")


def test_overrides_change_values_without_editing_the_file():
    sc = scenarios.load_shipped("pd", overrides=["solver.t_final=10", "plant.masses[1]=5"])
    assert sc.solver.t_final == 10.0 and sc.robot.masses.tolist() == [44.0, 5.0, 3.6]
    assert sc.raw["solver"]["t_final"] == 10 and sc.source == "pd.toml"
    assert scenarios.load_shipped("pd").solver.t_final == 30.0
    sc = scenarios.load_shipped("pd", overrides=['solver.method="dopri5"', "solver.rtol=1e-6", "solver.atol=1e-8"])
    assert sc.solver.method == "dopri5" and sc.solver.rtol == 1e-6  # a key the file leaves out is added


@pytest.mark.parametrize(("overrides", "message"), [
    (["plant.masses[1]=-5"], "--set plant.masses[1]=-5: plant.masses: must be > 0"),
    (["robot.masses[1]=-5"], "--set robot.masses[1]=-5: robot.masses: must be > 0"),
    (["solver.t_final=10", "plant.mass=5"], "--set plant.mass=5: plant.mass: unknown key (allowed here: masses, "
                                             "inertias, lengths, com_offsets)"),
    (["plant.mass[1]=5"], "--set plant.mass[1]=5: plant.mass[1]: no key 'mass' in robot; keys there: masses, "),
    (["plant.masses[3]=5"], "--set plant.masses[3]=5: plant.masses[3]: index [3] is out of range"),
    (["solver.method=dopri5"], "--set solver.method=dopri5: 'dopri5' is not a TOML value (quote a string"),
    (["solver.t_final"], "--set solver.t_final: an override must be PATH=VALUE"),
    (["controller.frob=1"], "--set controller.frob=1: controller.frob: unknown key (allowed here: type, kp, kd)"),
    (["initial.q0=[1.0]"], "--set initial.q0=[1.0]: initial.q0: must have 3 entries"),
    (["solver.t_final=1", "solver.dt=0.5"], "--set solver.t_final=1 --set solver.dt=0.5: solver.record_dt: "),
    (['solver.method="dopri5"'], "--set solver.method=\"dopri5\": solver.rtol: missing (required for method"),
])
def test_a_bad_override_is_named_in_the_one_line_error(overrides, message):
    with pytest.raises(ConfigError) as info:
        scenarios.load_shipped("pd", overrides=overrides)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_a_problem_of_the_file_itself_is_the_files_even_with_overrides(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(scenarios.shipped_text("pd").replace("dt = 0.0001", "dt = -1.0"))
    with pytest.raises(ConfigError, match=r"^bad\.toml: solver\.dt: must be a finite number > 0"):
        scenarios.load(bad, overrides=["solver.t_final=10"])
    # negative control: an override that repairs the file makes it valid
    assert scenarios.load(bad, overrides=["solver.dt=1e-4"]).solver.dt == 1e-4


def test_the_toml_writer_escapes_every_control_character():
    text = 'quote " backslash \\ newline \n return \r tab \t nul \x00 escape \x1b del \x7f unicode é €'
    d = _set(raw("pd"), "description", text)
    out = scenarios.dumps_toml(d)
    assert tomllib.loads(out)["description"] == text
    assert scenarios.loads(out).description == text
    # negative control: written raw, the carriage return alone is not valid TOML
    with pytest.raises(tomllib.TOMLDecodeError):
        tomllib.loads('d = "a\rb"')


def test_the_listing_summary_of_every_shipped_scenario_equals_what_loading_it_gives() -> None:
    """`spacerobot list` reads summarize() (nothing built, nothing compiled); the independent check is the full
    load of the same file."""
    from spacerobot.scenarios import environment_summary, shipped_path, summarize

    for name in scenarios.shipped_names():
        s, sc = summarize(shipped_path(name)), scenarios.load_shipped(name)
        assert (s.name, s.title, s.controller_type, s.n_dof, s.t_final) == \
            (sc.name, sc.title, sc.controller_type, sc.robot.n_dof, sc.solver.t_final), name
        assert np.array_equal(s.q0, sc.q0), name
        assert environment_summary(s, short=True) == environment_summary(sc, short=True), name


def test_summarize_refuses_what_it_reads_as_load_does(tmp_path) -> None:
    from spacerobot.scenarios import shipped_text, summarize

    text = shipped_text("pd")
    bad_key = tmp_path / "bad_key.toml"
    bad_key.write_text(text.replace("[initial_state]", "[initial_state]\nq00 = 1.0"), encoding="utf-8")
    bad_plant = tmp_path / "bad_plant.toml"
    bad_plant.write_text(text.replace("inertias = [18.337, 1.8, 1.8]", "inertias = [18.337, 1.8]"), encoding="utf-8")
    for path, what in ((bad_key, "q00"), (bad_plant, "robot.inertias")):
        with pytest.raises(ConfigError) as e:
            summarize(path)
        assert what in str(e.value) and "\n" not in str(e.value)
        with pytest.raises(ConfigError):
            scenarios.load(path)  # the negative control of the same file: load refuses it too


def test_a_byte_order_mark_is_read_as_the_file_it_starts(tmp_path):
    """A scenario saved with a UTF-8 BOM (some Windows editors) was 'not valid TOML: Invalid statement (at line 1,
    column 1)', for a file that looks right in every editor. Negative control: the file without it loads the same."""
    text = scenarios.shipped_text("pd")
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    (tmp_path / "plain.toml").write_text(text, encoding="utf-8")
    assert scenarios.load(tmp_path / "bom.toml").raw == scenarios.load(tmp_path / "plain.toml").raw


@pytest.mark.parametrize(("key", "value"), [("q0", [float("inf"), 1.0, 1.0]), ("dq0", float("nan"))])
def test_a_non_finite_initial_state_names_the_file_and_the_key(key, value):
    """It said only 'q0 must be finite, got [inf, 1.0, 1.0]' (from simulate), without the file or the key."""
    with pytest.raises(ConfigError, match=rf"^pd.toml: initial_state.{key}: must be finite, got \["):
        scenarios.from_dict(_set(raw("pd"), f"initial_state.{key}", value), source="pd.toml")
