"""A boolean or a string given for a number is refused in the Python API, in one line naming the parameter, as
scenario files refuse it; NumPy scalars and arrays of numbers are numbers (the negative controls). Before, among
others, ``PD(kp=True)`` and ``PD(kp="40")`` were accepted as 1 and 40, ``Quintic(0, 1, t_end=[2, 5])`` silently
took 2, and ``PD(kp="abc")`` was a bare ValueError."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.environment import Disturbance

Z = np.zeros((3, 3))
T5 = np.linspace(0.0, 1.0, 5)

BAD = {
    "PD kp boolean": (lambda: sr.PD(kp=True, kd=1.0), "kp must be a number or a list of numbers, got True (a boolean)"),
    "PD kp string": (lambda: sr.PD(kp="40", kd=1.0), "kp must be a number or a list of numbers, got '40' (a string)"),
    "PD kp text": (lambda: sr.PD(kp="abc", kd=1.0), "kp must be a number"),
    # None became NaN in NumPy, and the message said "kp must be finite, got [nan]"
    "PD kp None": (lambda: sr.PD(kp=None, kd=1.0), "kp must be a number or a list of numbers, got None"),
    "validate_gain None entry": (lambda: sr.validate_gain("kp", [1.0, None]), "got [1.0, None] (a None entry)"),
    "MBFT c_eta string": (lambda: sr.MBFT.paper(c_eta="1e-4"), "c_eta must be a number, got '1e-4' (a string)"),
    "MBFT c_eta boolean": (lambda: sr.MBFT.paper(c_eta=True), "c_eta must be a number, got True (a boolean)"),
    "SumOfSines strings": (lambda: sr.SumOfSines("1", "1"), "amplitude must be a number or an array of numbers"),
    "Sinusoid string": (lambda: sr.Sinusoid("a"), "amplitude must be a number or an array of numbers"),
    "Sampled booleans": (lambda: sr.Sampled(T5, [True, False, True, False, True]), "(a boolean entry)"),
    "Quintic t_end list": (lambda: sr.Quintic(0.0, 1.0, t_end=[2.0, 5.0]), "t_end must be a number, got [2.0, 5.0]"),
    "QuinticHermite t0 list": (lambda: sr.QuinticHermite(t0=[0.0, 9.0], dt=0.1, q=Z, dq=Z, ddq=Z),
                               "t0 must be a number, got [0.0, 9.0]"),
    "QuinticHermite dt boolean": (lambda: sr.QuinticHermite(t0=0.0, dt=True, q=Z, dq=Z, ddq=Z),
                                  "dt must be a number, got True (a boolean)"),
    "band_limited bandwidth boolean": (lambda: Disturbance.band_limited(1.0, True, 1),
                                       "bandwidth must be a positive number of Hz, got True"),
    "Disturbance amplitude string": (lambda: Disturbance(amplitude="2"), "amplitude must be a number"),
    "OpenLoop amplitude string": (lambda: sr.OpenLoop(amplitude="5"), "amplitude must be a number"),
    "PD.default wn boolean": (lambda: sr.PD.default(sr.Robot.paper(), wn=True), "wn must be a number, got True"),
    "PD.default wn negative": (lambda: sr.PD.default(sr.Robot.paper(), wn=-5.0),
                               "wn must be a finite number > 0, got -5.0"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_a_boolean_or_a_string_is_not_a_number(case) -> None:
    make, words = BAD[case]
    with pytest.raises(sr.ConfigError) as info:
        make()
    assert words in str(info.value) and "\n" not in str(info.value)


def test_numpy_numbers_are_numbers_and_long_inputs_are_shortened_in_the_message() -> None:
    d = Disturbance.band_limited(1.0, np.float32(2.0), 1, n_terms=np.int64(8))  # both were refused
    assert d == Disturbance.band_limited(1.0, 2.0, 1, n_terms=8)
    assert sr.Quintic(0.0, 1.0, t_end=np.float64(2.0)).t_end == 2.0
    assert sr.PD(kp=np.array([1.0, 2.0, 3.0]), kd=2.0).kp.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(sr.ConfigError) as info:
        sr.Sampled(np.linspace(0.0, 1.0, 500), [1.0] * 499 + [True])
    assert len(str(info.value)) < 200  # not the 500 values
