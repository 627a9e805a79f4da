"""PNN baseline: the law equals its equation, the gradient update conserves the weight/output energy balance,
and the preset's measured behaviour on the paper's scenario."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control import gains
from spacerobot.control.pnn import pnn_law

NOMINAL = sr.Robot.paper()
PLANT = NOMINAL.replace(masses=[44, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
ACT = sr.Actuator.paper()
Q0 = [1.5, 1.0, 1.0]


def test_compiled_law_equals_the_pnn_equations() -> None:
    ctl = sr.PNN.default(NOMINAL, Gamma=[10.0, 5.0, 2.0])
    cp = ctl.pack(3)
    rng = np.random.default_rng(2)
    kd_eff = ctl.kd + 1.0 / (2 * ctl.gamma_h**2)
    for _ in range(50):
        q, dq, qd, dqd, ddqd = rng.normal(size=(5, 3))
        z = rng.normal(size=15)
        v, dz = np.zeros(3), np.zeros(15)
        assert pnn_law(0.0, q, dq, z, qd, dqd, ddqd, cp, v, dz, np.zeros(1024)) == 0
        S = ctl.network.features(np.concatenate([q, dq, q - qd, dq - dqd]))
        W = z.reshape(5, 3)
        s = (dq - dqd) + 5.0 * (q - qd)
        assert np.allclose(v, W.T @ S - kd_eff * s, rtol=1e-13, atol=1e-12)
        assert np.allclose(dz.reshape(5, 3), -np.array([10.0, 5.0, 2.0]) * np.outer(S, s), rtol=1e-13, atol=1e-14)


def _energy_balance(ctl, res) -> tuple[float, float]:
    """(change of sum_i |W_i|^2/(2 Gamma_i), integral of -s.(W^T S)) over the run, for the PNN's s."""
    m = 3
    G = np.broadcast_to(ctl.Gamma if isinstance(ctl, sr.PNN) else ctl.gamma, m)
    W = res.z.reshape(-1, ctl.network.n_nodes, m)
    E = np.sum(np.sum(W * W, axis=1) / (2 * G), axis=1)
    S = sr.control.rbf.features_along(ctl.network, res.q, res.dq, res.qd, res.dqd, res.ddqd)
    s = res.de + 5.0 * res.e
    p = -np.sum(s * np.einsum("kjm,kj->km", W, S), axis=1)
    return float(E[-1] - E[0]), float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(res.t)))


def test_gradient_update_trades_weight_energy_for_output_power() -> None:
    """W_dot = -Gamma S s' gives d/dt sum |W_i|^2/(2 Gamma_i) = -s.(W^T S) exactly (the passivity of the
    update). Measured: balance holds to 2.6e-8 relative with 0.1 ms records (trapezoid error; 2.6e-6 at 1 ms)."""
    ctl = sr.PNN.default(NOMINAL)
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=5.0, dt=1e-4, actuator=ACT, record_dt=1e-4)
    dE, work = _energy_balance(ctl, res)
    assert dE > 1.0
    assert abs(dE - work) < 1e-6 * abs(dE)  # ~40x the floor


def test_energy_balance_check_fails_for_a_leaky_update() -> None:
    """Negative control: NNFT's cubic + sigma leakage drains weight energy, so the same balance fails."""
    ctl = sr.NNFT.strong()
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=5.0, dt=1e-4, actuator=ACT, record_dt=1e-4)
    # NNFT's update is driven by e2, not by the PNN's s: compare against its own drive
    W = res.z.reshape(-1, 5, 3)
    E = np.sum(W * W, axis=(1, 2)) / 2
    sig = ctl.internal_signals(res, PLANT)
    p = -np.sum(sig["e2"] * sig["nn_output"], axis=1)
    work = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(res.t)))
    assert abs((E[-1] - E[0]) - work) > 0.1 * abs(work)


def test_pnn_preset_behaviour_on_the_paper_scenario() -> None:
    """Measured (dt = 1e-4): no divergence; RMSE after Ts (0.054, 0.080, 0.082) rad; it leaves the paper's
    funnel (it is not a funnel controller; inside 69 % of the time after Ts); peak |v| 1.1e3 N m at the start
    (the paper's Fig. 22 remark); the weights keep growing (no leakage)."""
    ctl = sr.PNN.default(NOMINAL)
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=30.0, dt=1e-3, actuator=ACT)
    assert res.ok, res.message
    after = res.t >= 15.0
    rmse = np.sqrt((res.e[after] ** 2).mean(axis=0))
    assert np.all(rmse > 0.02) and np.all(rmse < 0.15)
    assert not sr.Funnel.paper().contains(res.t[after], res.e[after]).all()
    assert np.abs(res.v).max() > 500.0 and np.argmax(np.abs(res.v).max(axis=1)) < 1000  # peak in the first 1 s
    Wn = np.linalg.norm(res.z, axis=1)
    assert Wn[-1] > Wn[len(Wn) // 2] > Wn[len(Wn) // 10]


def test_default_gains_are_the_documented_choices() -> None:
    ctl = sr.PNN.default(NOMINAL)
    d0 = np.diag(NOMINAL.mass_matrix(np.zeros(3)))
    assert np.allclose(ctl.kd, gains.PNN_KD_FACTOR * d0)
    assert ctl.gamma_h == 1.0 and ctl.Gamma.tolist() == [10.0] and ctl.lam.tolist() == [5.0]
    assert ctl.state_size(3) == 15 and ctl.state_labels(3)[-1] == "W[4,2]"
    d = ctl.to_dict()
    assert d["type"] == "pnn" and sr.PNN.from_dict(d).to_dict() == d
    with pytest.raises(sr.ConfigError, match="Gamma"):
        sr.PNN(NOMINAL, Gamma=0.0)
    with pytest.raises(sr.ConfigError, match="positive definite"):
        sr.PNN(NOMINAL, kd=[[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 1.0]])


def test_replace_derives_kd_again_from_a_new_nominal_robot() -> None:
    heavy = NOMINAL.replace(masses=[80.0, 8.0, 6.0])
    ctl = sr.PNN.default(NOMINAL)
    np.testing.assert_allclose(ctl.replace(nominal=heavy).kd, gains.pnn_kd(heavy), rtol=1e-14)
    assert not np.allclose(ctl.replace(nominal=heavy).kd, ctl.kd)
    assert sr.PNN(NOMINAL, kd=2.0).replace(nominal=heavy).kd.tolist() == [2.0]  # given: kept
