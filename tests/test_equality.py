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


HEAVY = ROBOT.replace(masses=[60.0, 5.0, 4.0], inertias=[25.0, 2.0, 2.0])
ARM4 = sr.Robot(masses=[40.0, 4.0, 3.0, 2.0, 1.0], inertias=[16.67, 1.5, 1.5, 1.0, 0.5],
                lengths=[1.0, 1.0, 1.0, 1.0, 1.0], com_offsets=[0.5, 0.5, 0.5, 0.5, 0.5])


@pytest.mark.parametrize(("ctl", "names", "other"), [(sr.SMC.default(ROBOT), ["ks"], HEAVY),
                                                     (sr.MBFT.paper(), ["K3", "K4"], ARM4),
                                                     (sr.PNN.default(ROBOT), ["kd"], HEAVY)],
                         ids=lambda x: type(x).__name__)
def test_a_round_trip_keeps_derived_gains_derived_so_replace_behaves_alike(ctl, names, other):
    """to_dict writes the derived gains' values (what ran) and lists them as derived; from_dict derives them again.
    Before, a rebuilt SMC kept gains from its old nominal robot under replace(nominal=...), and a rebuilt MBFT
    refused a robot of another size (its K3, K4 kept 3 entries)."""
    d = ctl.to_dict()
    assert d["derived"] == names and all(n in d for n in names)
    back = type(ctl).from_dict(d)
    assert back == ctl and back.replace(nominal=other) == ctl.replace(nominal=other)
    moved = back.replace(nominal=other)
    for n in names:  # derived again from the other robot
        assert not np.array_equal(getattr(moved, n), getattr(ctl, n))
    # negative control: the same values given (not derived) are a different configuration, which keeps them
    given = type(ctl).from_dict({k: v for k, v in d.items() if k != "derived"})
    assert given != ctl
    if other is HEAVY:
        assert all(np.array_equal(getattr(given.replace(nominal=other), n), getattr(ctl, n)) for n in names)
    else:
        with pytest.raises(sr.ConfigError, match="K3 has 3 entries"):
            given.replace(nominal=other)


@pytest.mark.parametrize(("d", "words"), [
    ([1, 2], "SMC.from_dict needs a dict (as to_dict writes), got list"),
    ({"type": "smc"}, "SMC: missing 1 required positional argument: 'nominal'"),
    ({"type": "smc", "nominal": {"masses": [1, 2, 3], "bogus": 1}}, "nominal: Robot: unknown keyword(s) ['bogus']"),
    ({"type": "smc", "nominal": ROBOT.to_dict(), "kss": 1}, "unknown SMC parameter(s) ['kss']"),
    ({"type": "smc", "nominal": ROBOT.to_dict(), "derived": ["lam"]},
     "SMC: derived must list parameters SMC derives (some of ['ks'])"),
    ({"type": "mbft"}, "not a description of SMC: type = 'mbft'"),
])
def test_a_damaged_description_is_one_line(d, words):
    with pytest.raises(sr.ConfigError) as info:
        sr.SMC.from_dict(d)
    assert words in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(sr.ConfigError, match=r"^PD: missing 1 required positional argument: 'kp'$"):
        sr.PD.from_dict({"type": "pd", "kd": 1.0})
