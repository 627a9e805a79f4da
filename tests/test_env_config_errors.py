"""Bad operating-environment and actuator configurations are one-line ConfigErrors naming the key, in Python and
through ``spacerobot run``: negative seeds, sinusoid parameters of different lengths, unknown keywords, a delay
as long as the run, and torque limits written as a negative ``upper``."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from cli_in_process import cli
from spacerobot import scenarios
from spacerobot.actuators import Actuator, DeadZone, Saturation
from spacerobot.environment import Disturbance, Environment, MeasurementNoise
from spacerobot.errors import ConfigError, UnknownKeywordError

ROBOT = sr.Robot.paper()
PD = sr.PD.default(ROBOT)


# -- seeds -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda s: MeasurementNoise(sigma_q=1e-3, seed=s),
                                  lambda s: Disturbance.band_limited(1.0, 2.0, s)], ids=["noise", "band_limited"])
@pytest.mark.parametrize("bad", [-1, -4, np.int64(-2)])
def test_a_negative_seed_is_refused_when_made_with_the_allowed_range(make, bad) -> None:
    with pytest.raises(ConfigError, match=r"^seed must be an integer >= 0 \(a random seed\), got -\d$"):
        make(bad)


@pytest.mark.parametrize("bad", [True, 1.0, "3", None])
def test_a_seed_that_is_no_integer_is_refused(bad) -> None:
    for make in (lambda: MeasurementNoise(seed=bad), lambda: Disturbance.band_limited(1.0, 2.0, bad)):
        with pytest.raises(ConfigError, match=r"^seed must be an integer >= 0, got "):
            make()


def test_valid_seeds_still_give_the_same_numbers() -> None:
    n = MeasurementNoise(sigma_q=1.0, seed=np.int64(5))
    assert n.seed == 5 and type(n.seed) is int
    np.testing.assert_array_equal(n.table(3, 1), MeasurementNoise(sigma_q=1.0, seed=5).table(3, 1))
    np.testing.assert_array_equal(n.table(3, 1)[:, :1], np.random.default_rng(5).standard_normal((3, 2))[:, :1])
    big = Disturbance.band_limited(1.0, 2.0, 2**70)  # NumPy takes seeds of any size
    assert big.description["seed"] == 2**70


PD_ENV = """
schema_version = 1
name = "pd_env"
title = "PD with an environment"
[robot]
masses = [40.0, 4.0, 3.0]
inertias = [16.67, 1.5, 1.5]
lengths = [1.0, 1.0, 1.0]
com_offsets = [0.5, 0.5, 0.5]
[actuator.dead_zone]
b_right = [5.0, 5.0, 5.0]
b_left = [-5.0, -5.0, -5.0]
h_right = [1.0, 1.0, 1.0]
h_left = [1.0, 1.0, 1.0]
[environment]
delay_samples = 2
[environment.noise]
sigma_q = 0.001
seed = 3
[controller]
type = "pd"
kp = [800.0, 250.0, 55.0]
kd = [330.0, 100.0, 22.0]
[reference]
type = "sum_of_sines"
amplitude = [[1.0]]
frequency = [[1.0]]
phase = [[0.0]]
offset = [0.0, 0.0, 0.0]
[initial_state]
q0 = [0.1, 0.1, 0.1]
dq0 = [0.0, 0.0, 0.0]
[solver]
method = "rk4"
t_final = 0.2
dt = 0.001
record_dt = 0.001
sample_period = 0.002
state_limit = 1000000.0
"""


@pytest.mark.parametrize(("override", "key"), [
    ("environment.noise.seed=-1", "environment.noise.seed"),
    ('environment.disturbance={kind="band_limited", rms=1.0, bandwidth=2.0, seed=-4}',
     "environment.disturbance.seed"),
])
def test_a_negative_seed_in_a_scenario_is_a_one_line_error_naming_the_key(tmp_path: Path, override, key) -> None:
    f = tmp_path / "pd_env.toml"
    f.write_text(PD_ENV, encoding="utf-8")
    r = cli("run", str(f), "--no-figures", "--out", str(tmp_path / "out"), "--set", override)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and key + ": must be an integer >= 0" in lines[0], r.stderr
    assert "internal error" not in r.stderr and not (tmp_path / "out").exists()


# -- sinusoid ----------------------------------------------------------------------------------------------------
def test_sinusoid_parameters_of_different_lengths_name_the_parameters_and_lengths() -> None:
    with pytest.raises(ConfigError, match="amplitude 2, frequency 3, phase 1"):
        Disturbance.sinusoid([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="amplitude 3, frequency 1, phase 2"):
        Disturbance.sinusoid([1.0, 2.0, 3.0], 1.0, [0.0, 0.1])
    d = Disturbance.sinusoid([1.0, 2.0, 3.0], 2.0, 0.5)  # one entry broadcasts to every coordinate
    np.testing.assert_array_equal(d.frequency[:, 0], [2.0, 2.0, 2.0])
    np.testing.assert_allclose(d.evaluate([0.3], 3)[0], np.array([1.0, 2.0, 3.0]) * np.sin(0.6 + 0.5), atol=1e-15)


def test_the_toml_sinusoid_still_reports_the_key() -> None:
    d = scenarios.loads(PD_ENV).raw
    d = {**d, "environment": {"disturbance": {"kind": "sinusoid", "amplitude": [1.0, 2.0],
                                              "frequency": [1.0, 2.0, 3.0]}}}
    with pytest.raises(ConfigError, match=r"environment\.disturbance\.amplitude"):
        scenarios.from_dict(d)


# -- unknown keywords --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("make", "word", "allowed"), [
    (lambda: Environment(delay=2), "delay", "delay_samples"),
    (lambda: Actuator(saturaton=Saturation(5.0)), "saturaton", "saturation"),
    (lambda: MeasurementNoise(sigma=1.0), "sigma", "sigma_q"),
    (lambda: Disturbance(amp=1.0), "amp", "amplitude"),
    (lambda: DeadZone(b_rigth=1.0), "b_rigth", "b_right"),
    (lambda: Saturation(5.0, low=-1.0), "low", "lower"),
])
def test_an_unknown_keyword_is_a_config_error_naming_it_and_the_allowed_ones(make, word, allowed) -> None:
    with pytest.raises(ConfigError) as info:
        make()
    msg = str(info.value)
    assert isinstance(info.value, UnknownKeywordError) and isinstance(info.value, TypeError)  # as Python's own
    assert f"unknown keyword(s) [{word!r}]" in msg and repr(allowed) in msg and "\n" not in msg


def test_known_keywords_and_positional_arguments_still_work() -> None:
    a = Actuator(dead_zone=DeadZone(b_right=4.0, b_left=-3.0), saturation=Saturation(upper=9.0), free_base=True)
    assert a.saturation.upper.tolist() == [9.0] and a.dead_zone.b_left.tolist() == [-3.0]
    assert Environment(None, MeasurementNoise(0.1, seed=2), 3).delay_samples == 3
    dz = DeadZone.paper()
    assert Actuator(dz) == Actuator(dead_zone=dz)  # Actuator keeps its dataclass equality


# -- delay against the run's length ------------------------------------------------------------------------------
def _delayed(k: int, t_final: float = 0.2):
    return sr.simulate(ROBOT, PD, sr.SumOfSines(0.0, 0.0, offset=[0.2, 0.1, 0.0]), q0=[0.0, 0.0, 0.0],
                       t_final=t_final, dt=1e-3, record_dt=1e-3, sample_period=2e-3,
                       environment=Environment(delay_samples=k))


@pytest.mark.parametrize("k", [10**6, 100, 101])
def test_a_scenario_delay_at_least_as_long_as_the_run_is_refused(k) -> None:
    # 0.2 s sampled every 2 ms: 100 sample periods; a delay of 100 would act first at t_final
    with pytest.raises(ConfigError, match=rf"environment\.delay_samples: {k} samples \({k * 0.002:g} s at "
                                          r"solver\.sample_period = 0\.002 s\) is at least as long as the run "
                                          r"\(solver\.t_final = 0\.2 s, 100 samples before it\).*use delay_samples "
                                          r"<= 99 or lengthen the run$"):
        scenarios.loads(PD_ENV, overrides=[f"environment.delay_samples={k}"])


def test_the_longest_allowed_delay_reaches_the_actuators_in_the_last_period() -> None:
    sc = scenarios.loads(PD_ENV, overrides=["environment.delay_samples=99"])
    assert sc.environment.delay_samples == 99
    res = _delayed(99)
    assert res.ok
    late = res.t >= 99 * 2e-3 - 1e-12
    assert np.all(res.tau[~late] == 0.0) and np.any(res.tau[late] != 0.0)
    # a one-step run of a delayed configuration (as `spacerobot run` warms up the compiled code) still runs, and
    # inside warm_up_run() says nothing of a delay or a sample period that outlast it
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with sr.errors.warm_up_run():
            assert _delayed(2, t_final=1e-3).ok


def test_python_simulate_warns_when_no_command_reaches_the_actuators_and_not_otherwise() -> None:
    with pytest.warns(sr.InputDelayWarning, match=r"^the input delay of 100 samples \(0\.2 s\) is at least as long "
                                                  r"as the run \(t_final = 0\.2 s\): no command reaches the "
                                                  r"actuators before t_final, and they apply zero torque until "
                                                  r"then$"):
        res = _delayed(100)
    assert res.ok and np.all(res.tau[res.t < 0.2 - 1e-12] == 0.0)  # what the warning says (it acts at t_final)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.InputDelayWarning)
        assert np.any(_delayed(99).tau != 0.0)  # the longest delay that acts: no warning
        with sr.errors.warm_up_run():  # the package's own one-step warm-ups are silent
            _delayed(2, t_final=1e-3)


def test_a_scenario_with_too_long_a_delay_is_a_one_line_error_and_a_valid_one_runs(tmp_path: Path) -> None:
    f = tmp_path / "pd_env.toml"
    f.write_text(PD_ENV, encoding="utf-8")
    r = cli("run", str(f), "--no-figures", "--out", str(tmp_path / "out"), "--set",
            "environment.delay_samples=1000000")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and "environment.delay_samples: 1000000 samples" in r.stderr
    assert not (tmp_path / "out").exists()
    ok = cli("run", str(f), "--no-figures", "--out", str(tmp_path / "ok"))  # delay_samples = 2: runs
    assert ok.returncode == 0, (ok.stdout, ok.stderr)


# -- saturation --------------------------------------------------------------------------------------------------
def test_a_negative_upper_without_lower_says_what_was_written_and_the_rule() -> None:
    with pytest.raises(ConfigError, match=r"^upper = -5.0 must be > 0 when lower is not given \(the limits are "
                                          r"then \+-upper\)"):
        Saturation(upper=-5)
    with pytest.raises(ConfigError, match=r"^upper = 0.0 \(joint 1\) must be > 0"):
        Saturation(upper=[5.0, 0.0, 2.0])
    with pytest.raises(ConfigError, match=r"^torque limits: lower = -3\.0 must be below upper = -5\.0"):
        Saturation(upper=-5, lower=-3)
    s = Saturation(upper=-1.0, lower=-4.0)  # limits below 0, written with both bounds
    assert s(np.array([0.0]))[0] == -1.0


def test_a_delay_that_acts_before_a_t_final_off_the_sample_grid_is_accepted_and_acts() -> None:
    """t_final = 0.7 s sampled every 0.3 s: samples at 0, 0.3, 0.6; a delay of 2 samples acts from 0.6 s. The check
    rounded 0.7/0.3 down to 2 periods and refused it, saying 0.6 s "is at least as long as" 0.7 s."""
    text = PD_ENV.replace("t_final = 0.2", "t_final = 0.7")
    sc = scenarios.loads(text, overrides=["solver.sample_period=0.3", "solver.dt=0.1", "solver.record_dt=0.1",
                                          "environment.delay_samples=2"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.InputDelayWarning)
        res = sc.simulate()
    acting = res.t >= 0.6 - 1e-12
    assert np.all(res.tau[~acting] == 0.0) and np.any(res.tau[acting] != 0.0)
    with pytest.raises(ConfigError, match=r"3 samples before it\): no command would ever reach the actuators; use "
                                          r"delay_samples <= 2"):
        scenarios.loads(text, overrides=["solver.sample_period=0.3", "solver.dt=0.1", "solver.record_dt=0.1",
                                         "environment.delay_samples=3"])


def test_a_huge_delay_in_python_warns_and_runs_without_allocating_it() -> None:
    with pytest.warns(sr.InputDelayWarning):
        res = _delayed(10**12)  # its buffer was (10**12 + 1) x 3 floats: a MemoryError
    assert res.ok and np.all(res.tau[res.t < 0.2 - 1e-12] == 0.0)
    with pytest.warns(sr.InputDelayWarning):
        same = _delayed(101)  # the run's samples are 0..100: a delay of 101 is the shortest after the last one
    assert np.all(res.tau == 0.0) and np.array_equal(res.tau, same.tau) and np.array_equal(res.q, same.q)


@pytest.mark.parametrize(("dist", "words"), [
    (Disturbance.constant([1.0, 2.0]), "the disturbance (constant) has 2 entries of torque, the robot has 3 "
                                       "coordinates: give 1 (for every coordinate) or 3"),
    (Disturbance.sinusoid([1.0, 2.0], 1.0), "the disturbance (sinusoid) has 2 entries of amplitude"),
    (Disturbance.band_limited([1.0, 2.0], 1.0, 1), "the disturbance (band_limited) has 2 entries of rms, the robot "
                                                   "has 3 coordinates: give 3 (or 1 with n_coordinates = 3)"),
    (Disturbance(amplitude=[[1.0], [2.0]], frequency=1.0), "the disturbance (sum_of_sines): amplitude has 2 rows"),
])
def test_a_disturbance_of_the_wrong_length_is_named_in_the_terms_it_was_made_with(dist, words) -> None:
    """They blamed 'offset' or 'amplitude rows', which a user of constant() or band_limited() never passed."""
    with pytest.raises(ConfigError) as info:
        sr.simulate(ROBOT, PD, q0=[0.1, 0.1, 0.1], t_final=0.01, environment=Environment(disturbance=dist))
    assert words in str(info.value) and "\n" not in str(info.value)
