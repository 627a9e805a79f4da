"""dopri5 against a torque that jumps (sim/chatter.py, Controller.discontinuity).

The predicate is checked two independent ways: against the applied torque on both sides of u = 0 computed with
the actuator's own NumPy functions (DeadZone.inverse, Actuator.__call__), and against the integrator itself (a
law it calls discontinuous makes dopri5 take many times the steps of its continuous twin; one it calls
continuous does not). Negative controls: SMC with a boundary layer, an MBFT whose inverted dead zone lies inside
the plant's (under-compensation: a kink, no jump), rk4.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import spacerobot as sr
from cli_in_process import cli
from spacerobot.actuators import Actuator, DeadZone
from spacerobot.campaigns.spec import loads as campaign_loads
from spacerobot.errors import ChatterWarning, ConfigError
from spacerobot.scenarios import load_shipped
from spacerobot.tuning.spec import loads as tune_loads

DOPRI = ['solver.method="dopri5"', "solver.rtol=1e-6", "solver.atol=1e-8", "solver.record_dt=0.01"]


def _applied_jump(inverted: DeadZone, plant: DeadZone, m: int = 3) -> float:
    """max over joints of |tau(0+) - tau(0-)|, tau = DZ_plant(DZinv(u)), from the NumPy functions."""
    act = Actuator(dead_zone=plant)
    eps = 1e-12
    plus = act(inverted.inverse(np.full(m, eps)))
    minus = act(inverted.inverse(np.full(m, -eps)))
    return float(np.max(np.abs(plus - minus)))


@pytest.mark.parametrize("b_plant, b_inverted", [(3.0, 5.0), (4.5, 5.0), (5.0, 5.0), (7.0, 5.0), (0.0, 2.0),
                                                 (5.0, 0.0)])
def test_mbft_says_a_jump_exactly_when_the_applied_torque_jumps(b_plant, b_inverted) -> None:
    plant, inverted = DeadZone(b_plant, -b_plant), DeadZone(b_inverted, -b_inverted)
    ctl = sr.MBFT.paper(dead_zone=inverted)
    reason = ctl.discontinuity(Actuator(dead_zone=plant))
    jump = _applied_jump(inverted, plant)
    assert (reason is not None) == (jump > 1e-9), (reason, jump)
    if reason is not None:  # the size it names is the one computed here
        assert f"up to {jump:g} N m" in reason


def test_continuous_laws_say_none() -> None:
    robot = sr.Robot.paper()
    act = Actuator.paper()
    assert sr.MBFT.paper(dead_zone=None).discontinuity(act) is None
    assert sr.MBFT.paper().discontinuity(act) is None  # the paper's inverse of the paper's dead zone
    assert sr.MBFT.paper().discontinuity(Actuator()) is not None  # over-compensates a plant without a dead zone
    assert sr.PD.from_inertia(robot).discontinuity(act) is None
    sc = load_shipped("smc")
    assert "sign" in sc.controller.discontinuity(sc.actuator)
    for mode in ("saturation", "tanh"):
        assert sc.controller.replace(switching=mode).discontinuity(sc.actuator) is None


def test_dopri5_takes_many_more_steps_exactly_where_a_jump_is_said() -> None:
    """The integrator's own evidence, bounded by max_steps: sign switching hits the cap within 1 s, the same
    SMC with a tanh boundary layer (the negative control) finishes with a few hundred steps."""
    counts = {}
    for mode in ("sign", "tanh"):
        sc = load_shipped("smc", overrides=[*DOPRI, f'controller.switching="{mode}"', "solver.t_final=1.0"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ChatterWarning)
            res = sc.simulate(metrics=True, max_steps=20_000)
        counts[mode] = (res.status, res.stats["n_steps"])
    assert counts["sign"][0] == "too many steps", counts
    assert counts["tanh"][0] == "ok" and counts["tanh"][1] < 2_000, counts


def test_simulate_warns_only_for_dopri5_on_a_jump() -> None:
    sc = load_shipped("smc", overrides=[*DOPRI, "solver.t_final=0.02"])
    with pytest.warns(ChatterWarning, match="switching = 'sign'.*use method = \"rk4\""):
        sc.simulate()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChatterWarning)  # the negative controls: no warning
        load_shipped("smc", overrides=["solver.t_final=0.02"]).simulate()  # rk4
        load_shipped("smc", overrides=[*DOPRI, "solver.t_final=0.02", 'controller.switching="tanh"']).simulate()


@pytest.fixture()
def out_dir(tmp_path):
    return tmp_path / "res"


def test_spacerobot_run_prints_the_note_on_stdout_and_no_python_warning(out_dir) -> None:
    p = cli("run", "smc", "--set", 'solver.method="dopri5"', "--set", "solver.rtol=1e-6", "--set",
            "solver.atol=1e-8", "--set", "solver.t_final=0.02", "--set", "solver.record_dt=0.01", "--no-figures", "-o",
            str(out_dir))
    assert p.returncode == 0, p.stderr
    notes = [ln for ln in p.stdout.splitlines() if ln.startswith("warning: ") and "dopri5" in ln]
    assert len(notes) == 1 and "switching = 'sign'" in notes[0]
    assert "ChatterWarning" not in p.stderr and "ChatterWarning" not in p.stdout


CAMPAIGN = """
schema_version = 1
name = "c"
title = "t"
scenario = "{scenario}"
runs = 4
requirement = "ok"
overrides = {overrides}
{solver}
[[parameter]]
path = "{path}"
distribution = "uniform"
mode = "{mode}"
low = {low}
high = {high}
"""


def _campaign(scenario="smc", solver="", overrides="[]", path="plant.masses", mode="relative", low=-0.1,
              high=0.1):
    return campaign_loads(CAMPAIGN.format(scenario=scenario, solver=solver, overrides=overrides, path=path,
                                          mode=mode, low=low, high=high))


def test_a_campaign_refuses_dopri5_on_a_jump_with_one_line_naming_the_fix() -> None:
    with pytest.raises(ConfigError) as e:
        _campaign()  # dopri5 is the campaign default
    msg = str(e.value)
    assert "\n" not in msg and '(the default)' in msg and "the base scenario" in msg and "rk4" in msg
    with pytest.raises(ConfigError) as e:
        _campaign(solver='[solver]\nmethod = "dopri5"')
    assert "(the default)" not in str(e.value)
    # negative controls: the same campaign on rk4, or with a boundary layer, loads
    assert _campaign(solver='[solver]\nmethod = "rk4"').base.solver.method == "rk4"
    assert _campaign(overrides='["controller.switching=\\"tanh\\""]').base.solver.method == "dopri5"


def test_a_campaign_refuses_dopri5_when_its_draws_make_the_torque_jump() -> None:
    """The base MBFT inverts its plant's dead zone exactly; draws below 5 N m make it over-compensate."""
    with pytest.raises(ConfigError, match=r"run \d+: the dead zone MBFT inverts is not the plant's"):
        _campaign("mbft", path="dead_zone.b_right", mode="absolute", low=2.0, high=4.0)
    # the same draws above 5 N m (inside the plant's band: a kink, no jump) load
    sp = _campaign("mbft", path="dead_zone.b_right", mode="absolute", low=6.0, high=9.0)
    assert sp.base.solver.method == "dopri5"


def test_a_jump_at_one_end_of_a_range_is_found_even_when_no_spread_run_falls_there() -> None:
    """4-12 N m with MBFT inverting 5: only draws below 5 jump, and the eight runs spread over a 24-run campaign
    (a probe's case) missed them all; the ends of each range are probed too."""
    with pytest.raises(ConfigError, match=r"at its low end.*the dead zone MBFT inverts is not the plant's"):
        _campaign("mbft", path="dead_zone.b_right", mode="absolute", low=4.9, high=12.0)
    _campaign("mbft", path="dead_zone.b_right", mode="absolute", low=5.0, high=12.0)  # the negative control


TUNE = """
schema_version = 1
name = "t"
title = "t"
scenario = "smc"
budget = 4
{solver}
[cost]
weights = {{ rmse_after_ts = 1.0 }}

[[gain]]
path = "controller.lam"
low = 1.0
high = 10.0
"""


def test_tuning_refuses_dopri5_on_a_jump_and_the_shipped_smc_spec_loads() -> None:
    with pytest.raises(ConfigError, match="switching = 'sign'"):
        tune_loads(TUNE.format(solver=""))
    assert tune_loads(TUNE.format(solver='[solver]\nmethod = "rk4"')).base.solver.method == "rk4"


def test_the_shipped_mbft_tuning_spec_loads_and_names_its_chattering_plants() -> None:
    """Its plants' dead zones are drawn from 2-8 N m while MBFT inverts 5 N m: the draws below 5 N m jump. The
    spec loads (its study in docs/tuning.md ran that way) and says which plants, as notes; the independent
    check: a plant is named exactly when its drawn dead zone is below the inverted one."""
    from spacerobot.tuning.spec import load_shipped as tune_shipped

    sp = tune_shipped("mbft_uncertain_100nm")
    named = {n.split(":")[0].removeprefix("plant ") for n in sp.notes}
    below = {p.name for p in sp.plants
             if min(p.raw["actuator"]["dead_zone"]["b_right"]) < 5.0 - 1e-12
             or max(p.raw["actuator"]["dead_zone"]["b_left"]) > -5.0 + 1e-12}
    assert named == below and named, (named, below)
    assert tune_shipped("nnft_uncertain_100nm").notes == ()  # NNFT has no dead-zone inverse


def test_no_shipped_scenario_runs_dopri5_on_a_jump() -> None:
    """A shipped scenario that chattered would crawl for every user who runs it (and `run` would print the
    note); the SMC scenarios keep their RK4, the dopri5 ones have no jump."""
    from spacerobot.scenarios import shipped_names
    from spacerobot.sim.chatter import chatter_reason

    methods = set()
    for name in shipped_names():
        sc = load_shipped(name)
        methods.add(sc.solver.method)
        assert chatter_reason(sc.controller, sc.actuator, sc.solver.method) is None, name
    assert methods == {"rk4", "dopri5"}  # the check saw both kinds
