"""SMC baseline: the law equals its equation, the sliding energy decreases on an exact model, and chattering
(total variation of the command) falls as the boundary layer widens."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control import gains
from spacerobot.control.smc import smc_law

NOMINAL = sr.Robot.paper()
PLANT = NOMINAL.replace(masses=[44, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
ACT = sr.Actuator.paper()
Q0 = [1.5, 1.0, 1.0]


@pytest.mark.parametrize("switching", ["sign", "saturation", "tanh"])
def test_compiled_law_equals_the_smc_equation(switching) -> None:
    ctl = sr.SMC.default(NOMINAL, switching=switching, boundary=0.3)
    cp = ctl.pack(3)
    rng = np.random.default_rng(1)
    lam = 5.0
    for _ in range(50):
        q, dq, qd, dqd, ddqd = rng.normal(size=(5, 3))
        v = np.zeros(3)
        assert smc_law(0.0, q, dq, np.zeros(0), qd, dqd, ddqd, cp, v, np.zeros(0), np.zeros(1024)) == 0
        e, de = q - qd, dq - dqd
        s = de + lam * e
        sw = {"sign": np.sign(s), "saturation": np.clip(s / 0.3, -1, 1), "tanh": np.tanh(s / 0.3)}[switching]
        ref = (NOMINAL.mass_matrix(q) @ (ddqd - lam * de) + NOMINAL.coriolis_matrix(q, dq) @ (dqd - lam * e)
               - ctl.ks * s - 10.0 * sw)
        assert np.allclose(v, ref, rtol=1e-13, atol=1e-12)


def _sliding_energy(plant: sr.Robot, ctl: sr.SMC, actuator: sr.Actuator) -> np.ndarray:
    res = sr.simulate(plant, ctl, q0=Q0, t_final=3.0, dt=1e-4, actuator=actuator)
    s = res.de + 5.0 * res.e
    return np.array([0.5 * x @ plant.mass_matrix(q) @ x for q, x in zip(res.q, s, strict=True)])


def test_sliding_energy_never_increases_on_an_exact_model() -> None:
    """Plant = nominal, no dead zone, smooth switch: d/dt (s'Ds/2) = -s'Ks s - k_sw s.tanh(s/phi) <= 0."""
    V = _sliding_energy(NOMINAL, sr.SMC.default(NOMINAL, switching="tanh"), sr.Actuator())
    rel = np.diff(V) / V[:-1]
    # measured: strictly decreasing, every 1 ms record falls by >= 0.6 % (max rel change -6.2e-3); V(3 s)/V(0) = 1e-20
    assert rel[V[:-1] > 1e-20].max() < 1e-8
    assert V[-1] < 1e-6 * V[0]


def test_sliding_energy_check_detects_the_uncompensated_dead_zone() -> None:
    """Negative control: the paper's dead zone in the plant (SMC does not invert it) makes s'Ds/2 rise (+2.3 %)."""
    V = _sliding_energy(NOMINAL, sr.SMC.default(NOMINAL, switching="tanh"), ACT)
    assert (np.diff(V) / V[:-1])[V[:-1] > 1e-20].max() > 1e-3


def _tv(ctl: sr.SMC) -> tuple[float, float]:
    """Total variation of v per second on joint 2 and max |e| on joint 2, over 2..5 s (after reaching)."""
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=5.0, dt=1e-4, actuator=ACT)
    m = res.t >= 2.0
    return float(np.abs(np.diff(res.v[m, 2])).sum() / 3.0), float(np.abs(res.e[m, 2]).max())


@pytest.mark.parametrize("switching", ["saturation", "tanh"])
def test_chattering_falls_as_the_boundary_layer_widens(switching) -> None:
    """Measured (joint 2, N m/s): sign 2.6e3; phi = 1e-5: 2.3e3 (sat) / 1.3e3 (tanh); 1e-4: 318 / 34;
    1e-3: 14; 1e-2: 11 (the smooth computed-torque part). The price is tracking: max |e| grows with phi."""
    tv_sign, _ = _tv(sr.SMC.default(NOMINAL))
    tvs, errs = [], []
    for phi in (1e-5, 1e-4, 1e-3, 1e-2):
        tv, err = _tv(sr.SMC.default(NOMINAL, switching=switching, boundary=phi))
        tvs.append(tv)
        errs.append(err)
    assert tv_sign > tvs[0] > tvs[1] > tvs[2] > tvs[3]
    assert tv_sign > 50 * tvs[3]
    assert errs[3] > errs[1]


def test_chattering_check_is_insensitive_when_there_is_no_switching_term() -> None:
    """Negative control: with k_sw ~ 0 the boundary layer has nothing to smooth; TV changes < 0.1 %."""
    tvs = [_tv(sr.SMC.default(NOMINAL, switching="tanh", boundary=phi, k_sw=1e-6))[0] for phi in (1e-5, 1e-2)]
    assert abs(tvs[0] - tvs[1]) < 1e-3 * tvs[1]


def test_default_gains_are_the_documented_choices() -> None:
    ctl = sr.SMC.default(NOMINAL)
    d0 = np.diag(NOMINAL.mass_matrix(np.zeros(3)))
    assert np.allclose(ctl.ks, gains.SMC_LAMBDA * d0) and np.allclose(d0, [33.542, 9.851, 2.202], atol=1e-3)
    assert ctl.k_sw.tolist() == [10.0] and ctl.switching == "sign" and ctl.lam.tolist() == [5.0]
    d = ctl.to_dict()
    assert d["type"] == "smc" and sr.SMC.from_dict(d).to_dict() == d
    with pytest.raises(sr.ConfigError, match="switching"):
        sr.SMC(NOMINAL, switching="relay")
    with pytest.raises(sr.ConfigError, match="boundary"):
        sr.SMC(NOMINAL, boundary=0.0)
    with pytest.raises(sr.ConfigError, match="positive definite"):
        sr.SMC(NOMINAL, ks=[1.0, -1.0, 1.0])


def test_replace_derives_ks_again_unless_it_was_given() -> None:
    """ks left at None is Lam diag D^(0): replace() derives it again from the new nominal robot or Lam (it used to
    keep the old robot's value); a ks that was given stays as given (the negative control)."""
    heavy = NOMINAL.replace(masses=[80.0, 8.0, 6.0])
    d_heavy = np.diag(heavy.mass_matrix(np.zeros(3)))
    ctl = sr.SMC.default(NOMINAL)
    np.testing.assert_allclose(ctl.replace(nominal=heavy).ks, gains.SMC_LAMBDA * d_heavy, rtol=1e-14)
    np.testing.assert_allclose(ctl.replace(lam=2.0).ks, 2.0 * np.diag(NOMINAL.mass_matrix(np.zeros(3))), rtol=1e-14)
    np.testing.assert_allclose(ctl.replace(lam=2.0).replace(nominal=heavy).ks, 2.0 * d_heavy, rtol=1e-14)
    given = sr.SMC(NOMINAL, ks=[1.0, 2.0, 3.0])
    assert given.replace(nominal=heavy, lam=2.0).ks.tolist() == [1.0, 2.0, 3.0]
