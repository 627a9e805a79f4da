"""Configuration objects compare and hash by value (_equality.ByValue): equal values are equal objects, one
changed value makes them unequal (the negative control), and a to_dict/from_dict round trip compares equal."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr

ROBOT = sr.Robot.paper()


def _pairs():
    """(a, an equal copy built independently, one with a value changed)."""
    dz = sr.DeadZone.paper()
    return [
        (sr.PD(kp=1.0, kd=1.0), sr.PD(kp=[1.0], kd=1.0), sr.PD(kp=1.0, kd=2.0)),
        (sr.MBFT.paper(), sr.MBFT.paper(), sr.MBFT.paper(K1=3.0)),
        (sr.NNFT.strong(), sr.NNFT.strong(), sr.NNFT.strong(gamma=7.0)),
        (sr.SMC.default(ROBOT), sr.SMC.default(ROBOT), sr.SMC.default(ROBOT.replace(masses=[41.0, 4.0, 3.0]))),
        (sr.PNN.default(ROBOT), sr.PNN.default(ROBOT), sr.PNN.default(ROBOT).replace(kd=1.0)),
        (sr.Funnel.paper(), sr.Funnel.paper(), sr.Funnel(Ts=10.0)),
        (sr.RBFNetwork.paper(), sr.RBFNetwork(centres=[-1.0, -0.5, 0.0, 0.5, 1.0]), sr.RBFNetwork(width=4.0)),
        (dz, sr.DeadZone.paper(), sr.DeadZone.none()),
        (sr.Saturation(upper=100.0), sr.Saturation(upper=[100.0]), sr.Saturation(upper=90.0)),
        (sr.Actuator.paper(), sr.Actuator(dead_zone=sr.DeadZone.paper()), sr.Actuator(dead_zone=dz, free_base=True)),
        (sr.MeasurementNoise(sigma_q=1e-3, seed=1), sr.MeasurementNoise(sigma_q=1e-3, seed=1),
         sr.MeasurementNoise(sigma_q=1e-3, seed=2)),
        (sr.Environment(delay_samples=2), sr.Environment(delay_samples=2), sr.Environment(delay_samples=3)),
        (sr.SumOfSines.paper(), sr.SumOfSines(amplitude=1.0, frequency=1.0),
         sr.SumOfSines(amplitude=1.0, frequency=2.0)),
    ]


@pytest.mark.parametrize(("a", "same", "other"), _pairs(), ids=lambda x: type(x).__name__)
def test_equal_values_are_equal_objects_and_one_changed_value_is_not(a, same, other):
    assert a is not same
    assert a == same and hash(a) == hash(same)
    assert a != other
    assert len({a, same, other}) == 2


@pytest.mark.parametrize("ctl", [sr.PD.default(ROBOT), sr.MBFT.paper(), sr.NNFT.paper(), sr.NNFT.strong(),
                                 sr.SMC.default(ROBOT), sr.PNN.default(ROBOT), sr.OpenLoop.zero()],
                         ids=lambda c: type(c).__name__)
def test_a_controller_round_trip_compares_equal(ctl):
    back = sr.controller_from_dict(ctl.to_dict())
    assert back == ctl and hash(back) == hash(ctl)


def test_arrays_are_compared_entry_by_entry_and_classes_must_match():
    assert sr.PD(kp=[1.0, 2.0, 3.0], kd=1.0) != sr.PD(kp=[1.0, 2.0, 3.5], kd=1.0)
    assert sr.PD(kp=[1.0, 2.0, 3.0], kd=1.0) != sr.PD(kp=[1.0, 2.0], kd=1.0)
    assert sr.DeadZone.none() != sr.Saturation(upper=1.0)
    assert (sr.PD(kp=1.0, kd=1.0) == "PD") is False
    a = np.array([1.0, 2.0])
    assert sr.PD(kp=a, kd=1.0) == sr.PD(kp=a.copy(), kd=1.0)
