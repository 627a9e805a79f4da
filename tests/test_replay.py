"""A result's inputs rebuilt from its meta (sr.replay_inputs) run it again bit for bit, also after save/load, for
every built-in controller, with an environment, a sampled controller, a free-floating base and a task-space
reference; a changed input gives a changed run (the negative control), and a damaged record is one line."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.control.pd import LAYOUT as PD_LAYOUT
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


@dataclasses.dataclass(frozen=True, eq=False)
class ScaledPD(sr.PD):
    """A user's subclass of a built-in controller, with a field of its own (its constructor takes its fields)."""

    scale: float = 1.0

    def __init__(self, kp, kd, scale=1.0):
        super().__init__(kp=kp, kd=kd)
        object.__setattr__(self, "scale", float(scale))

    def pack(self, m):
        return PD_LAYOUT.pack(kp=self.scale * sr.per_joint("kp", self.kp, m),
                              kd=self.scale * sr.per_joint("kd", self.kd, m))


@dataclasses.dataclass(frozen=True, eq=False)
class Hold(sr.Reference):
    """A user's reference of its own: a constant q_d (the sum-of-sines kernel with offsets only)."""

    value: float = 0.2
    kernel = sr.SumOfSines.kernel

    def pack(self, m):
        return sr.SumOfSines(0.0, 0.0, offset=self.value).pack(m)


def test_a_users_subclass_and_reference_replay_as_themselves() -> None:
    """A subclass of PD was recorded as a plain 'pd' and replayed as one, 0.094 rad off."""
    ctl = ScaledPD(kp=100.0, kd=20.0, scale=3.0)
    assert ctl.to_dict() == {"type": f"{__name__}:ScaledPD", "kp": [100.0], "kd": [20.0], "scale": 3.0}
    res = sr.simulate(ROBOT, ctl, Hold(0.3), q0=[0.2, 0.1, 0.1], t_final=0.5)
    inputs = sr.replay_inputs(res)
    assert type(inputs["controller"]) is ScaledPD and type(inputs["reference"]) is Hold
    _same(sr.simulate(**inputs), res)
    plain = sr.simulate(ROBOT, sr.PD(kp=100.0, kd=20.0), Hold(0.3), q0=[0.2, 0.1, 0.1], t_final=0.5)
    assert not np.array_equal(plain.q, res.q)  # the negative control: the parent would be another run
    assert sr.PD(kp=1.0, kd=1.0).to_dict()["type"] == "pd"  # the built-in keeps its short type


def test_meta_may_not_overwrite_the_recorded_inputs() -> None:
    with pytest.raises(sr.ConfigError, match=r"^meta key\(s\) \['environment'\] are the ones simulate\(\) records"):
        sr.simulate(ROBOT, sr.PD.default(ROBOT), q0=[0.0, 0.0, 0.0], t_final=0.01, meta={"environment": {}})
    ok = sr.simulate(ROBOT, sr.PD.default(ROBOT), q0=[0.0, 0.0, 0.0], t_final=0.01, meta={"mine": 1})
    assert sr.replay_inputs(ok)["meta"] == {"mine": 1}  # the caller's own keys are replayed


def test_replayed_defaults_are_derived_again_and_given_ones_kept() -> None:
    res = sr.simulate(ROBOT, sr.PD.default(ROBOT), q0=[0.2, 0.1, 0.1], t_final=0.2, dt=1e-3)
    inputs = sr.replay_inputs(res)
    assert "record_dt" not in inputs and "dt_min" not in inputs  # left to their defaults, as in the call
    inputs["method"] = "dopri5"
    assert sr.simulate(**inputs).meta["settings"]["dt_min"] == 1e-12 * 1.0  # derived for dopri5, not rk4's
    given = sr.simulate(ROBOT, sr.PD.default(ROBOT), q0=[0.2, 0.1, 0.1], t_final=0.2, dt=1e-3, record_dt=0.01)
    assert sr.replay_inputs(given)["record_dt"] == 0.01  # the negative control: a given value is kept
