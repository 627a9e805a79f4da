"""The ``[environment]`` section of scenario files: off when absent, the same run as the Python objects it stands
for, its own effect (a constant disturbance gives PD the steady-state error Kp^-1 d), reproducible from its seeds,
validated with one-line errors naming the key."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.environment import Disturbance, Environment, MeasurementNoise
from spacerobot.errors import ConfigError


def raw(name: str) -> dict:
    return tomllib.loads(scenarios.shipped_text(name))


def short(name: str = "arm4_environment", t_final: float = 1.0) -> dict:
    d = raw(name)
    d["solver"]["t_final"] = t_final
    return d


def test_no_environment_section_is_every_part_off_bit_for_bit():
    sc = scenarios.from_dict(short("arm4_pd"))
    assert sc.environment is None
    plain = sc.simulate()
    off = sc.simulate(environment=Environment())
    np.testing.assert_array_equal(plain.q, off.q)
    assert "environment" not in plain.meta
    empty = short("arm4_pd")
    empty["environment"] = {}
    sc0 = scenarios.from_dict(empty)  # an empty section: every part off, the same run
    assert sc0.environment is not None and scenarios.environment_summary(sc0) == "every part off"
    np.testing.assert_array_equal(sc0.simulate().q, plain.q)


def test_the_section_is_the_environment_it_stands_for_and_the_run_is_the_python_run():
    sc = scenarios.from_dict(short())
    env = Environment(disturbance=Disturbance.band_limited(rms=[2.0, 1.0, 0.5, 0.2, 0.05], bandwidth=0.5, seed=11,
                                                           n_terms=64),
                      noise=MeasurementNoise(sigma_q=1e-4, sigma_dq=1e-3, resolution=1e-4, seed=7), delay_samples=1)
    assert sc.environment.to_dict() == env.to_dict()
    mine = sc.simulate()
    theirs = sr.simulate(sc.robot, sc.controller, sc.reference, q0=sc.q0, dq0=sc.dq0, actuator=sc.actuator,
                         environment=env, **sc.solver.simulate_kwargs())
    for key in ("q", "dq", "v", "tau"):
        np.testing.assert_array_equal(getattr(mine, key), getattr(theirs, key), err_msg=key)
    assert mine.meta["environment"] == env.to_dict()
    plain = sc.simulate(environment=Environment())  # negative control: the environment changes the run
    assert np.max(np.abs(plain.q - mine.q)) > 1e-6


def _hold(torque) -> dict:
    """The 4-link PD arm holding a constant q_d with no dead zone, under a constant disturbance ``torque``."""
    d = short("arm4_pd", t_final=20.0)
    d["actuator"]["dead_zone"].update(b_right=0.0, b_left=0.0)
    d["reference"] = {"type": "sum_of_sines", "amplitude": [[0.0]], "frequency": [[0.0]], "phase": [[0.0]],
                      "offset": [0.1, 0.3, -0.2, 0.2, -0.1]}
    d["initial_state"]["q0"] = [0.1, 0.3, -0.2, 0.2, -0.1]
    if torque is not None:
        d["environment"] = {"disturbance": {"kind": "constant", "torque": torque}}
    return d


def test_a_constant_disturbance_from_the_file_gives_pd_the_steady_state_error_kp_inverse_d():
    d = np.array([4.0, -2.0, 1.0, 0.5, -0.2])  # N m
    sc = scenarios.from_dict(_hold(d.tolist()))
    res = sc.simulate()
    assert res.ok
    np.testing.assert_allclose(res.e[-1], d / sc.controller.kp, rtol=1e-5)
    one = scenarios.from_dict(_hold(1.5))  # one number: the same torque on every coordinate
    np.testing.assert_allclose(one.simulate().e[-1], 1.5 / one.controller.kp, rtol=1e-5)
    calm = scenarios.from_dict(_hold(None)).simulate()  # negative control: no disturbance, no error
    np.testing.assert_allclose(calm.e[-1], 0.0, atol=1e-9)


def test_a_sinusoidal_disturbance_from_the_file_is_the_python_one():
    d = short("arm4_mbft")
    d["environment"] = {"disturbance": {"kind": "sinusoid", "amplitude": [1.0, 0.5, 0.2, 0.1, 0.05],
                                        "frequency": 2.0}}
    sc = scenarios.from_dict(d)
    want = Disturbance.sinusoid([1.0, 0.5, 0.2, 0.1, 0.05], [2.0] * 5, [0.0] * 5)
    t = np.linspace(0.0, 3.0, 31)
    np.testing.assert_array_equal(sc.environment.disturbance.evaluate(t, 5), want.evaluate(t, 5))
    np.testing.assert_allclose(sc.environment.disturbance.evaluate([np.pi / 4], 5)[0],
                               [1.0, 0.5, 0.2, 0.1, 0.05], rtol=1e-12)  # sin(2 t) = 1 at t = pi/4


def test_random_parts_are_reproducible_from_their_seeds_and_change_with_them():
    base = scenarios.from_dict(short()).simulate()
    np.testing.assert_array_equal(scenarios.from_dict(short()).simulate().q, base.q)
    for key in ("environment.noise.seed=8", "environment.disturbance.seed=12"):
        other = scenarios.from_dict(short(), overrides=[key]).simulate()
        assert np.max(np.abs(other.q - base.q)) > 1e-7, key


def test_overrides_reach_the_environment_and_expand_a_number_given_for_every_coordinate():
    sc = scenarios.from_dict(short(), overrides=["environment.delay_samples=0", "environment.noise.sigma_q[2]=2e-4"])
    assert sc.environment.delay_samples == 0
    assert sc.raw["environment"]["noise"]["sigma_q"] == [1e-4, 1e-4, 2e-4, 1e-4, 1e-4]
    assert sc.environment.noise.sigma_q.tolist() == [1e-4, 1e-4, 2e-4, 1e-4, 1e-4]
    back = scenarios.loads(sc.to_toml())
    assert back.raw == sc.raw and back.environment.to_dict() == sc.environment.to_dict()


def test_a_per_coordinate_encoder_resolution_runs():
    d = short(t_final=0.1)
    d["environment"]["noise"]["resolution"] = [1e-4] * 5
    scenarios.from_dict(d).simulate()


BAD = [
    # (change, message fragment)
    ({"environment": {"wind": 1.0}}, "environment.wind: unknown key (allowed here: delay_samples, disturbance, "
                                     "noise)"),
    ({"environment": "on"}, "environment: must be a table"),
    ({"environment": {"disturbance": {"kind": "gust", "torque": 1.0}}},
     "environment.disturbance.kind: 'gust' is not one of constant, sinusoid, band_limited"),
    ({"environment": {"disturbance": {"torque": 1.0}}},
     "environment.disturbance.kind: missing; choose one of constant, sinusoid, band_limited"),
    ({"environment": {"disturbance": {"kind": "constant", "torque": 1.0, "rms": 2.0}}},
     "environment.disturbance.rms: unknown key (allowed here: kind, torque)"),
    ({"environment": {"disturbance": {"kind": "constant"}}}, "environment.disturbance.torque: missing (required)"),
    ({"environment": {"disturbance": {"kind": "constant", "torque": "big"}}},
     "environment.disturbance.torque: must be a number or a list of numbers, got 'big' (a string)"),
    ({"environment": {"disturbance": {"kind": "constant", "torque": [1.0, 2.0]}}},
     "environment.disturbance.torque: must have 5 entries (one per coordinate: base, joint1, joint2, joint3, "
     "joint4) or be one number for every coordinate, got 2 entries"),
    ({"environment": {"disturbance": {"kind": "band_limited", "rms": 1.0, "bandwidth": 0.0, "seed": 1}}},
     "environment.disturbance.bandwidth: must be a positive number of Hz"),
    ({"environment": {"disturbance": {"kind": "band_limited", "rms": -1.0, "bandwidth": 1.0, "seed": 1}}},
     "environment.disturbance.rms: must be >= 0"),
    ({"environment": {"disturbance": {"kind": "band_limited", "rms": 1.0, "bandwidth": 1.0, "seed": 1.5}}},
     "environment.disturbance.seed: must be an integer, got 1.5"),
    ({"environment": {"disturbance": {"kind": "band_limited", "rms": 1.0, "bandwidth": 1.0, "seed": 1,
                                      "n_terms": 0}}}, "environment.disturbance.n_terms: must be a positive integer"),
    ({"environment": {"disturbance": {"kind": "sinusoid", "amplitude": 1.0}}},
     "environment.disturbance.frequency: missing (required)"),
    ({"environment": {"noise": {"sigma_q": -1e-3}}}, "environment.noise.sigma_q: must be >= 0"),
    ({"environment": {"noise": {"sigma": 1e-3}}}, "environment.noise.sigma: unknown key (allowed here: sigma_q, "
                                                  "sigma_dq, resolution, seed)"),
    ({"environment": {"noise": {"resolution": [1e-4] * 3}}}, "environment.noise.resolution: must have 5 entries"),
    ({"environment": {"delay_samples": -1}}, "environment.delay_samples: must be an integer >= 0, got -1"),
    ({"environment": {"delay_samples": 1.5}}, "environment.delay_samples: must be an integer, got 1.5"),
]


@pytest.mark.parametrize(("change", "fragment"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_a_bad_environment_is_one_line_naming_the_key(change, fragment):
    d = short()
    d.pop("environment")
    d.update(copy.deepcopy(change))
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(d, source="f.toml")
    msg = str(info.value)
    assert msg.startswith("f.toml: ") and fragment in msg and "\n" not in msg, msg


def test_noise_or_delay_without_a_sampled_controller_is_one_line_naming_both_keys():
    for part, key in (({"noise": {"sigma_q": 1e-4}}, "environment.noise"), ({"delay_samples": 2},
                                                                            "environment.delay_samples")):
        d = short("arm4_pd")
        d["environment"] = part
        with pytest.raises(ConfigError) as info:
            scenarios.from_dict(d, source="f.toml")
        msg = str(info.value)
        assert msg.startswith(f"f.toml: {key}: ") and "solver.sample_period" in msg and "\n" not in msg, msg
        d["solver"]["sample_period"] = 0.002  # negative control: with a sampled controller it is valid
        assert scenarios.from_dict(d).environment is not None
    d = short("arm4_pd")  # a disturbance alone needs no sampling, with either integrator
    d["environment"] = {"disturbance": {"kind": "constant", "torque": 1.0}}
    assert scenarios.from_dict(d).environment.disturbance is not None
    d = short("arm4_mbft")  # dopri5 has no zero-order hold: sample_period is refused there, as before
    d["solver"]["sample_period"] = 0.002
    d["environment"] = {"delay_samples": 1}
    with pytest.raises(ConfigError, match=r"^solver\.sample_period: the zero-order hold needs method = \"rk4\""):
        scenarios.from_dict(d, source="")
