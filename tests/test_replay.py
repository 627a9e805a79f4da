"""A result's inputs rebuilt from its meta (sr.replay_inputs) run it again bit for bit, also after save/load, for
every built-in controller, with an environment, a sampled controller, a free-floating base and a task-space
reference; a changed input gives a changed run (the negative control), and a damaged record is one line."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.environment import Disturbance, Environment, MeasurementNoise
from spacerobot.result import SimulationResult

ROBOT = sr.Robot.paper()
PLANT = ROBOT.replace(masses=[44.0, 4.8, 3.6])


def _same(a: SimulationResult, b: SimulationResult) -> None:
    for k in ("t", "q", "dq", "z", "qd", "v", "tau"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.status == b.status and a.meta == b.meta


CASES = {
    "pd": lambda: sr.simulate(PLANT, sr.PD.default(ROBOT), q0=[1.5, 1.0, 1.0], t_final=0.5),
    "mbft dead zone": lambda: sr.simulate(PLANT, sr.MBFT.paper(), q0=[1.5, 1.0, 1.0], t_final=0.3, dt=1e-4,
                                          actuator=sr.Actuator.paper()),
    "nnft strong": lambda: sr.simulate(PLANT, sr.NNFT.strong(), q0=[1.5, 1.0, 1.0], t_final=0.3, dt=1e-4,
                                       actuator=sr.Actuator.paper()),
    "smc, pnn on dopri5": lambda: sr.simulate(PLANT, sr.PNN.default(ROBOT), q0=[0.2, 0.1, 0.0], t_final=0.5,
                                              method="dopri5", rtol=1e-7, atol=1e-9, max_steps=50_000),
    "smc saturated": lambda: sr.simulate(PLANT, sr.SMC.default(ROBOT, switching="tanh"), q0=[0.2, 0.1, 0.0],
                                         t_final=0.5, actuator=sr.Actuator(saturation=sr.Saturation(upper=50.0))),
    "environment, sampled": lambda: sr.simulate(
        PLANT, sr.PD.default(ROBOT), q0=[0.2, 0.1, 0.0], t_final=0.5, sample_period=2e-3,
        environment=Environment(disturbance=Disturbance.band_limited(2.0, 1.0, 3, n_coordinates=3),
                                noise=MeasurementNoise(sigma_q=1e-3, seed=4), delay_samples=2)),
    "free base": lambda: sr.simulate(PLANT, sr.PD.default(ROBOT), q0=[0.0, 0.3, 0.2], t_final=0.3,
                                     actuator=sr.Actuator.free_floating()),
    "z0 given": lambda: sr.simulate(PLANT, sr.PNN.default(ROBOT), q0=[0.0, 0.3, 0.2], t_final=0.3,
                                    z0=np.full(15, 0.01)),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_a_run_replayed_from_its_saved_result_is_bit_identical(case, tmp_path) -> None:
    res = CASES[case]()
    loaded = SimulationResult.load(res.save(tmp_path / "r"))
    again = sr.simulate(**sr.replay_inputs(loaded))
    _same(again, res)


def test_a_task_space_scenario_replays_from_its_result() -> None:
    sc = scenarios.load_shipped("task_space_mbft_line", overrides=["solver.t_final=0.2"])
    res = sc.simulate()
    _same(sr.simulate(**sr.replay_inputs(res)), res)


def test_a_changed_input_changes_the_run_and_a_damaged_record_is_one_line() -> None:
    res = CASES["pd"]()
    inputs = sr.replay_inputs(res)
    inputs["controller"] = inputs["controller"].replace(kp=[100.0, 30.0, 7.0])
    assert not np.array_equal(sr.simulate(**inputs).q, res.q)  # the negative control: the record matters
    bad = SimulationResult(**{k: getattr(res, k) for k in ("t", "q", "dq", "z", "qd", "dqd", "ddqd", "v", "tau")},
                           meta={**res.meta, "actuator": {"dead_zone": {"b_rite": [1.0]}}})
    with pytest.raises(sr.ConfigError, match=r"^this result's meta record of its actuator cannot be rebuilt: "
                                             r"DeadZone: unknown keyword\(s\) \['b_rite'\]"):
        sr.replay_inputs(bad)
    bare = SimulationResult(**{k: getattr(res, k) for k in ("t", "q", "dq", "z", "qd", "dqd", "ddqd", "v", "tau")})
    with pytest.raises(sr.ConfigError, match=r"^this result has no meta record of its inputs"):
        sr.replay_inputs(bare)
    with pytest.raises(sr.ConfigError, match=r"^unknown reference type 'spline'"):
        sr.reference_from_dict({"type": "spline"})
