"""MBFT (paper eq. 17 and 24, corrected): Lyapunov decrease on an exact model, funnel containment, the kernels
it relies on, RK4 order, and the corrected fixed-time bound."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.actuators import dead_zone_inverse_scalar
from spacerobot.model.kernels import inertial_product_py

NOMINAL = sr.Robot.paper()
PLANT = NOMINAL.replace(masses=[44, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
ACT = sr.Actuator.paper()
Q0S = ([1.5, 1.0, 1.0], [1.2, 0.8, 0.8], [1.0, 0.5, 0.5])


def test_matrix_free_inertial_product_equals_D_b_plus_C_a() -> None:
    rng = np.random.default_rng(0)
    four_links = sr.Robot(masses=[30, 3, 2, 1.5, 1], inertias=[10, 1, 0.8, 0.5, 0.3], lengths=[1.2, 1, 0.8, 0.7, 0.5],
                          com_offsets=[0.4, 0.5, 0.4, 0.3, 0.25])
    worst = 0.0
    for robot in (NOMINAL, PLANT, four_links):
        m = robot.n_dof
        for _ in range(60):
            q, dq, a, b = rng.normal(size=(4, m)) * [[3], [2], [2], [5]]
            ref = robot.mass_matrix(q) @ b + robot.coriolis_matrix(q, dq) @ a
            got = inertial_product_py(robot, q, dq, a, b)
            worst = max(worst, float(np.max(np.abs(got - ref)) / np.max(np.abs(ref))))
    assert worst < 1e-13  # measured floor ~1e-15


@pytest.mark.parametrize("dz", [
    sr.DeadZone(b_right=[5.0, 3.0, 1.0], b_left=[-5.0, -2.0, -4.0], h_right=[1.0, 0.5, 2.0], h_left=[1.0, 1.5, 0.7]),
    # bands that do not hold 0: at u = 0 exactly the inverse is the band's point nearest 0 (the law returned 0,
    # whose dead-zone output is b_left - 0 = -1 N m here, not 0)
    sr.DeadZone(b_right=[3.0, -1.0, 2.0], b_left=[1.0, -4.0, -2.0], h_right=[1.0, 0.5, 2.0], h_left=[1.0, 1.5, 0.7]),
], ids=["bands_holding_0", "bands_beside_0"])
def test_dead_zone_inverse_used_by_the_law_matches_the_actuator_model(dz) -> None:
    ap = sr.Actuator(dead_zone=dz).pack(3)
    u = np.linspace(-50, 50, 1001)  # holds u = 0 exactly
    for i in range(3):
        got = np.array([dead_zone_inverse_scalar(ap, 0, i, x) for x in u])
        U = np.zeros((u.size, 3))
        U[:, i] = u
        assert np.array_equal(got, dz.inverse(U)[:, i])
        assert np.allclose(dz(np.where(np.arange(3) == i, got[:, None], 0.0))[:, i], u, atol=1e-12)


def _v2(plant: sr.Robot, ctl: sr.MBFT, q0, t_final: float = 20.0):
    res = sr.simulate(plant, ctl, q0=q0, t_final=t_final, dt=1e-3, actuator=ACT)
    assert res.ok, res.message
    return res, ctl.internal_signals(res, plant)["V2"]


@pytest.mark.parametrize("q0", Q0S[::2])
def test_V2_never_increases_on_an_exact_model(q0) -> None:
    """Plant = nominal and the same dead zone in plant and inverse: V2_dot = -K1|eta|^2/|eta|_c - ... <= 0."""
    _, V = _v2(NOMINAL, sr.MBFT.paper(), q0)
    rel = np.diff(V) / V[:-1]
    # measured: V2 falls by at least 1.2e-4 relative per 1 ms record over the whole run (max rel change -1.26e-4);
    # integration error is ~5e-10. Tolerance: no increase beyond 1e-8 relative.
    assert rel.max() < 1e-8
    assert V[-1] < 0.05 * V[0]  # measured 0.011 and 0.022 of V2(0) at 20 s


@pytest.mark.parametrize("variant", ["perturbed plant", "no dead-zone inverse"])
def test_V2_check_detects_model_mismatch(variant) -> None:
    """Negative controls: with the spec-8 perturbed plant, or without the dead-zone inverse, V2 does increase
    (measured: thousands of 1 ms increases, up to 1e-2 relative)."""
    if variant == "perturbed plant":
        _, V = _v2(PLANT, sr.MBFT.paper(), Q0S[0])
    else:
        _, V = _v2(NOMINAL, sr.MBFT.paper(dead_zone=None), Q0S[0])
    assert (np.diff(V) / V[:-1]).max() > 1e-4


@pytest.mark.parametrize("plant", [NOMINAL, PLANT], ids=["exact", "perturbed"])
@pytest.mark.parametrize("q0", Q0S)
def test_error_enters_the_funnel_and_stays_inside_after_Ts(plant, q0) -> None:
    ctl = sr.MBFT.paper()
    res = sr.simulate(plant, ctl, q0=q0, t_final=30.0, dt=1e-3, actuator=ACT)
    assert res.ok, res.message
    after = res.t >= ctl.funnel.Ts
    assert ctl.funnel.contains(res.t[after], res.e[after]).all()
    # measured max |e| after Ts: 1.9e-3 rad (perturbed plant), well inside the ~0.075 rad funnel; spec: < 3e-3
    assert np.abs(res.e[after]).max() < 3e-3


def test_rk4_converges_at_fourth_order_on_the_mbft_loop() -> None:
    """Smooth closed loop (exact dead-zone inverse: the applied torque is continuous), so RK4 keeps order 4.
    Measured (perturbed plant, 3 s): 8.2e-6, 3.8e-7, 8.9e-9, 5.4e-10 at dt = 1e-2, 5e-3, 2e-3, 1e-3 (the spec's
    numbers exactly), observed orders 4.4, 4.1, 4.06."""
    ctl = sr.MBFT.paper()
    ref = sr.simulate(PLANT, ctl, q0=Q0S[0], t_final=3.0, dt=2.5e-4, actuator=ACT, record_dt=0.01)
    dts = (1e-2, 5e-3, 2e-3, 1e-3)
    errs = [np.abs(sr.simulate(PLANT, ctl, q0=Q0S[0], t_final=3.0, dt=dt, actuator=ACT, record_dt=0.01).q
                   - ref.q).max() for dt in dts]
    orders = np.log(np.array(errs[:-1]) / np.array(errs[1:])) / np.log(np.array(dts[:-1]) / np.array(dts[1:]))
    assert np.all(orders > 3.8) and np.all(orders < 4.8)
    assert errs[-1] < 2e-9


def test_fixed_time_bound_of_theorem_1_corrected_and_as_printed() -> None:
    b = sr.MBFT.paper().fixed_time_bound(NOMINAL)  # Theorem 1 assumes the exact model
    assert b.lambda_max_D == pytest.approx(39.74, abs=0.01)
    assert b.chi["chi1"] == pytest.approx(0.5 / np.sqrt(39.74), rel=1e-3)  # 0.0793
    assert b.chi["chi2"] == pytest.approx(2.0 / 39.74**2, rel=1e-3)  # 1.27e-3
    assert b.T_max == pytest.approx(413, abs=1)
    assert b.T_max_paper == pytest.approx(507, abs=1)
    assert b.T_max == pytest.approx(1 / (2 * b.chi["chi2"]) + np.sqrt(2) / b.chi["chi1"])
    # stronger gains shrink the bound; the perturbed (heavier) plant has a larger lambda_max(D)
    assert sr.MBFT.paper(K3=5.0, K4=60.0).fixed_time_bound(NOMINAL).T_max < b.T_max
    assert sr.MBFT.paper().fixed_time_bound(PLANT).lambda_max_D > b.lambda_max_D


def test_mbft_configuration_round_trips_and_packs() -> None:
    ctl = sr.MBFT.paper(K3=[1.0, 2.0, 3.0], c_eta=1e-3, dead_zone=sr.DeadZone(4.0, -3.0))
    d = ctl.to_dict()
    assert d["type"] == "mbft"
    back = sr.MBFT.from_dict(d)
    assert back.to_dict() == d
    assert np.array_equal(back.pack(3), ctl.pack(3))
    assert ctl.replace(K1=3.0).K1.tolist() == [3.0]
    assert ctl.state_size(3) == 0
    with pytest.raises(sr.ConfigError, match="coordinates"):
        ctl.pack(4)


def test_vanishing_regularisation_destabilises_the_loop_and_c_equal_zero_is_refused() -> None:
    """Why c > 0 is enforced: as c -> 0 the derivative of eta/|eta|_c grows like 1/|eta|. Measured at dt = 1e-3:
    c = 1e-4 runs (peak |v| 818 N m), c = 1e-6 runs (7.2e3 N m), c = 1e-8 diverges at 11.07 s, c = 1e-12 diverges at
    1.586 s with |v| ~ 8e11 N m (at dt = 1e-4 it leaves the funnel at 11.84 s instead)."""
    res = sr.simulate(PLANT, sr.MBFT.paper(c_eta=1e-12, c_e2=1e-12), q0=Q0S[0], t_final=3.0, dt=1e-3, actuator=ACT)
    assert res.status == "diverged" and res.status_time < 2.0
    assert np.abs(res.v).max() > 1e9
    # negative control: the default c on the same run is well behaved
    ok = sr.simulate(PLANT, sr.MBFT.paper(), q0=Q0S[0], t_final=3.0, dt=1e-3, actuator=ACT)
    assert ok.ok and np.abs(ok.v).max() < 1e3
    with pytest.raises(sr.ConfigError, match="diverges"):
        sr.MBFT.paper(c_eta=0.0)


def test_alpha_dot_matches_central_differences_of_alpha_along_the_simulated_trajectory() -> None:
    """alpha evaluated on the recorded states of an MBFT run (0.1 ms records, through the rise of xi and past Ts),
    differenced centrally, equals the complex-step alpha_dot the law used. Measured floor 6.9e-5 relative (at the
    fast arrival transient, t = 1.56 s; 2e-5 at the 99.9 % quantile); tolerance 1e-3. Dropping the e1_dot
    direction gives 15."""
    ctl = sr.MBFT.paper()
    dt = 1e-4
    res = sr.simulate(PLANT, ctl, q0=Q0S[0], t_final=16.0, dt=dt, actuator=ACT, record_dt=dt)
    sig = ctl.virtual_control(res.t, res.e, res.de, res.dqd, res.ddqd)
    fd = (sig["alpha"][2:] - sig["alpha"][:-2]) / (2 * dt)
    ad = sig["alpha_dot"][1:-1]
    assert (np.abs(fd - ad) / (np.abs(ad) + 1.0)).max() < 1e-3
    wrong = ctl.virtual_control(res.t, res.e, np.zeros_like(res.de), res.dqd, res.ddqd)["alpha_dot"][1:-1]
    assert (np.abs(fd - wrong) / (np.abs(wrong) + 1.0)).max() > 1.0


def test_the_analysis_takes_the_plant_and_refuses_none() -> None:
    """MBFT's analysis used to default to its nominal robot; like NNFT's, it now needs the plant (V2 and Theorem 1
    depend on it)."""
    ctl = sr.MBFT.paper()
    res = sr.simulate(PLANT, ctl, q0=Q0S[0], t_final=0.2, dt=1e-3, actuator=ACT)
    with pytest.raises(sr.ConfigError, match=r"MBFT\.internal_signals needs the plant"):
        ctl.internal_signals(res)
    with pytest.raises(sr.ConfigError, match=r"MBFT\.fixed_time_bound needs the plant"):
        ctl.fixed_time_bound()
    assert not np.array_equal(ctl.internal_signals(res, PLANT)["V2"], ctl.internal_signals(res, NOMINAL)["V2"])
