"""The operating environment: disturbance torques, measurement noise and quantisation, a sampled controller with
input delay. Each part off leaves runs bit for bit unchanged, and each has a test of its own effect against an
independent computation, with a negative control."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from scipy.linalg import expm

import spacerobot as sr
from spacerobot.environment import Disturbance, Environment, MeasurementNoise

ROBOT = sr.Robot.paper()
PD = sr.PD.default(ROBOT)
HOLD = sr.SumOfSines(0.0, 0.0, offset=[0.3, 0.2, -0.1])  # a constant q_d [rad]
Q0 = [0.35, 0.15, -0.05]


def _run(env=None, **kw):
    base = {"q0": Q0, "t_final": 6.0, "dt": 1e-3, "record_dt": 1e-2}
    base.update(kw)
    return sr.simulate(ROBOT, PD, HOLD, environment=env, **base)


def test_every_part_off_is_bit_for_bit_the_plain_run() -> None:
    plain = sr.simulate(ROBOT, PD, q0=[1.5, 1.0, 1.0], t_final=1.0, dt=1e-3, actuator=sr.Actuator.paper())
    off = sr.simulate(ROBOT, PD, q0=[1.5, 1.0, 1.0], t_final=1.0, dt=1e-3, actuator=sr.Actuator.paper(),
                      environment=Environment())
    np.testing.assert_array_equal(plain.q, off.q)
    zoh = sr.simulate(ROBOT, PD, q0=[1.5, 1.0, 1.0], t_final=1.0, dt=1e-3, sample_period=5e-3)
    zoh0 = sr.simulate(ROBOT, PD, q0=[1.5, 1.0, 1.0], t_final=1.0, dt=1e-3, sample_period=5e-3,
                       environment=Environment(noise=MeasurementNoise(), delay_samples=0))
    np.testing.assert_array_equal(zoh.q, zoh0.q)
    np.testing.assert_array_equal(zoh.tau, zoh0.tau)


def test_disturbance_kernel_equals_its_formula_and_band_limited_has_the_rms_and_band() -> None:
    d = Disturbance([[1.0, 0.5], [2.0, 0.0], [0.0, 0.1]], [[1.0, 3.0], [0.5, 0.0], [2.0, 7.0]],
                    [[0.1, 0.2], [0.3, 0.0], [0.0, 1.0]], offset=[0.5, -1.0, 0.0])
    t = np.linspace(0.0, 5.0, 101)
    want = d.offset[None, :] + np.einsum("ik,tik->ti", d.amplitude, np.sin(d.frequency[None] * t[:, None, None]
                                                                           + d.phase[None]))
    np.testing.assert_allclose(d.evaluate(t, 3), want, rtol=0, atol=1e-12)
    bl = Disturbance.band_limited(rms=[2.0, 1.0, 0.5], bandwidth=2.0, seed=7)
    ts = np.arange(0.0, 2000.0, 0.05)
    x = bl.evaluate(ts, 3)
    np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=0)), [2.0, 1.0, 0.5], rtol=0.05)
    spec = np.abs(np.fft.rfft(x[:, 0])) ** 2
    f = np.fft.rfftfreq(ts.size, 0.05)
    assert spec[f > 2.1].sum() < 1e-3 * spec.sum()  # no content above the band
    wide = Disturbance.band_limited(rms=2.0, bandwidth=6.0, seed=7).evaluate(ts, 1)[:, 0]  # negative control
    spec_w = np.abs(np.fft.rfft(wide)) ** 2
    assert spec_w[f > 2.1].sum() > 0.3 * spec_w.sum()
    np.testing.assert_array_equal(bl.evaluate(ts[:50], 3),
                                  Disturbance.band_limited(rms=[2.0, 1.0, 0.5], bandwidth=2.0, seed=7).evaluate(
                                      ts[:50], 3))


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_constant_disturbance_gives_pd_the_steady_state_error_kp_inverse_d(method: str) -> None:
    d = np.array([20.0, -8.0, 3.0])  # N m
    res = _run(Environment(disturbance=Disturbance.constant(d)), method=method, t_final=8.0)
    assert res.ok
    np.testing.assert_allclose(res.e[-1], d / PD.kp, rtol=1e-6)
    assert np.max(np.abs(res.tau[-1] + d)) < 1e-6 * np.max(np.abs(d))  # the actuators cancel d; tau is theirs
    np.testing.assert_allclose(_run(method=method, t_final=8.0).e[-1], 0.0, atol=1e-7)  # negative control


def test_measurement_noise_spread_scales_with_sigma_and_is_reproducible_from_the_seed() -> None:
    def spread(sigma: float, seed: int = 3) -> tuple[np.ndarray, sr.SimulationResult]:
        env = Environment(noise=MeasurementNoise(sigma_q=sigma, sigma_dq=10 * sigma, seed=seed))
        res = _run(env, sample_period=1e-3, q0=[0.3, 0.2, -0.1])  # at rest on q_d: every error is the noise's
        return np.std(res.e[res.t > 1.0], axis=0), res

    s1, r1 = spread(1e-4)
    s2, _ = spread(2e-4)
    assert np.all(s1 > 1e-6)
    np.testing.assert_allclose(s2 / s1, 2.0, rtol=0.02)
    np.testing.assert_array_equal(spread(1e-4)[1].q, r1.q)  # same seed: the same run
    assert np.max(np.abs(spread(1e-4, seed=4)[1].q - r1.q)) > 1e-7  # another seed: another run
    s0, _ = spread(0.0)
    assert np.all(s0 < 1e-3 * s1)  # negative control: no noise, no spread


def test_encoder_quantisation_stops_pd_within_half_a_quantum() -> None:
    r = 0.01
    res = _run(Environment(noise=MeasurementNoise(resolution=r)), sample_period=1e-3, q0=[0.3437, 0.2261, -0.0688],
               t_final=8.0)
    e = res.e[-1]
    assert np.all(np.abs(e) <= r / 2 + 1e-9)
    assert np.max(np.abs(e)) > 1e-4  # it really stops somewhere in the band, not at e = 0
    plain = _run(sample_period=1e-3, q0=[0.3437, 0.2261, -0.0688], t_final=8.0)  # negative control
    assert np.max(np.abs(plain.e[-1])) < 1e-6


def _critical_delay(T: float) -> tuple[int, list[float]]:
    """Largest input delay k (whole samples of T) for which PD on the linearised robot (D(0) qdd = u, ZOH) stays
    stable, from the spectral radius of the sampled closed loop with its delay line; and the radii."""
    m = ROBOT.n_dof
    D0 = ROBOT.mass_matrix(np.zeros(m))
    A = np.zeros((2 * m, 2 * m))
    A[:m, m:] = np.eye(m)
    B = np.vstack([np.zeros((m, m)), np.linalg.inv(D0)])
    M = expm(np.block([[A, B], [np.zeros((m, 2 * m)), np.zeros((m, m))]]) * T)
    Phi, Gam = M[: 2 * m, : 2 * m], M[: 2 * m, 2 * m :]
    K = np.hstack([np.diag(PD.kp), np.diag(PD.kd)])
    radii = []
    for k in range(0, 40):
        n = 2 * m + k * m
        F = np.zeros((n, n))
        if k == 0:
            F[:, :] = Phi - Gam @ K
        else:  # state [x_j, u_{j-1}, ..., u_{j-k}]
            F[: 2 * m, : 2 * m] = Phi
            F[: 2 * m, n - m :] = Gam
            F[2 * m : 3 * m, : 2 * m] = -K
            for i in range(1, k):
                F[2 * m + i * m : 3 * m + i * m, 2 * m + (i - 1) * m : 3 * m + (i - 1) * m] = np.eye(m)
        radii.append(float(np.max(np.abs(np.linalg.eigvals(F)))))
    k_crit = max(k for k, rho in enumerate(radii) if rho < 1.0)
    assert radii[k_crit + 1] > 1.0
    return k_crit, radii


def test_input_delay_destabilises_pd_beyond_the_delay_the_sampled_linear_model_predicts() -> None:
    T = 0.01
    k_crit, radii = _critical_delay(T)
    assert 1 <= k_crit <= 30, (k_crit, radii[:k_crit + 2])
    e0 = 1e-3

    def final_error(k: int, t_final: float) -> float:
        res = sr.simulate(ROBOT, PD, sr.SumOfSines(0.0, 0.0), q0=[e0, -e0, e0], t_final=t_final, dt=1e-3,
                          record_dt=1e-2, sample_period=T, environment=Environment(delay_samples=k))
        return np.inf if not res.ok else float(np.max(np.abs(res.e[-1])))

    # run long enough that the linear model's growth/decay per sample is a factor >= 20 over the run
    n = int(np.ceil(np.log(20.0) / min(abs(np.log(radii[k_crit])), abs(np.log(radii[k_crit + 1])))))
    t_final = round(max(5.0, n * T) / T) * T
    assert final_error(k_crit, t_final) < 0.2 * e0
    assert final_error(k_crit + 1, t_final) > 5 * e0
    assert final_error(0, 5.0) < 1e-6  # no delay: converges


def test_noise_or_delay_without_a_sampled_controller_is_a_clear_error() -> None:
    with pytest.raises(sr.ConfigError, match="sample_period"):
        _run(Environment(delay_samples=2))
    with pytest.raises(sr.ConfigError, match="delay_samples"):
        Environment(delay_samples=-1)
    with pytest.raises(sr.ConfigError, match="sigma_q"):
        MeasurementNoise(sigma_q=-1.0)
    with pytest.raises(sr.ConfigError, match="bandwidth"):
        Disturbance.band_limited(rms=1.0, bandwidth=0.0, seed=1)


def test_random_parts_are_reproducible_in_batches() -> None:
    envs = [Environment(disturbance=Disturbance.band_limited(rms=5.0, bandwidth=1.0, seed=s, n_coordinates=3),
                        noise=MeasurementNoise(sigma_q=1e-4, seed=s)) for s in (1, 2)]
    batch = sr.simulate_batch([{"environment": e} for e in envs], robot=ROBOT, controller=PD, reference=HOLD,
                              q0=Q0, t_final=2.0, dt=1e-3, record_dt=1e-2, sample_period=2e-3)
    for i, e in enumerate(envs):
        single = sr.simulate(ROBOT, PD, HOLD, q0=Q0, t_final=2.0, dt=1e-3, record_dt=1e-2, sample_period=2e-3,
                             environment=e)
        np.testing.assert_array_equal(batch.q[i], single.q)
    assert np.max(np.abs(batch.q[0] - batch.q[1])) > 1e-6


def test_a_disturbance_description_always_describes_its_terms_and_is_read_only() -> None:
    """to_dict writes the description in place of the terms, so a free-form one lost the torque: a 20 N m
    sinusoid described as {"note": ...} was recorded as no disturbance at all."""
    from spacerobot.environment import Disturbance

    with pytest.raises(sr.ConfigError, match=r"^description must be a dict with kind one of"):
        Disturbance(amplitude=20.0, frequency=3.0, description={"note": "my gust"})
    with pytest.raises(sr.ConfigError, match=r"does not make this disturbance's terms"):
        Disturbance(amplitude=20.0, frequency=3.0, description={"kind": "constant", "torque": [0.0]})
    made = [Disturbance.constant([1.0, 2.0, 3.0]), Disturbance.sinusoid(2.0, 3.0), Disturbance(20.0, 3.0),
            Disturbance.band_limited(1.0, 2.0, seed=5, n_coordinates=3)]
    for d in made:
        back = Disturbance.from_dict(d.to_dict())
        assert back == d and np.array_equal(back.evaluate(np.linspace(0, 2, 9), 3), d.evaluate(np.linspace(0, 2, 9), 3))
        assert pickle.loads(pickle.dumps(d)) == d  # a campaign's workers get it by pickle
        with pytest.raises(TypeError):
            d.description["kind"] = "constant"  # type: ignore[index]
    # a true description given by hand is kept (the negative control: the check accepts what is right)
    c = Disturbance(offset=2.0, description={"kind": "constant", "torque": [2.0]})
    assert c == Disturbance.constant(2.0) and c.to_dict() == {"kind": "constant", "torque": [2.0]}


def test_a_band_limited_torque_is_independent_between_coordinates_in_python_as_in_a_scenario_file() -> None:
    """One rms for every coordinate was drawn once and applied to all (correlation 1) in Python, while a scenario
    file broadcast it first and drew each coordinate independently."""
    from spacerobot import scenarios

    ts = np.arange(0.0, 200.0, 0.05)
    d = Disturbance.band_limited(rms=3.0, bandwidth=1.0, seed=4, n_coordinates=3)
    assert d == Disturbance.band_limited(rms=[3.0, 3.0, 3.0], bandwidth=1.0, seed=4)
    x = d.evaluate(ts, 3)
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.2
    sc = scenarios.loads(scenarios.shipped_text("pd") + '\n[environment.disturbance]\nkind = "band_limited"\n'
                         'rms = 3.0\nbandwidth = 1.0\nseed = 4\n')
    assert sc.environment.disturbance == d  # the same torque from the file
    one = Disturbance.band_limited(rms=3.0, bandwidth=1.0, seed=4)  # drawn for one coordinate
    assert one.evaluate(ts, 1).shape == (ts.shape[0], 1)
    with pytest.raises(sr.ConfigError, match=r"^this band-limited disturbance was drawn for one coordinate \(rms "
                                             r"= 3\), the robot has 3: give rms one entry per coordinate or "
                                             r"n_coordinates = 3"):
        one.evaluate(ts, 3)
    with pytest.raises(sr.ConfigError, match=r"^rms has 2 entries; with n_coordinates = 3"):
        Disturbance.band_limited(rms=[1.0, 2.0], bandwidth=1.0, seed=4, n_coordinates=3)


def test_a_noisy_sampled_funnel_stop_says_the_true_error_may_be_inside() -> None:
    """MBFT sampled with noise: the measured error crosses a barrier while the true one is inside the funnel."""
    mbft = sr.MBFT.paper()
    env = Environment(noise=MeasurementNoise(sigma_q=0.02, seed=1))
    res = sr.simulate(ROBOT, mbft, q0=[1.5, 1.0, 1.0], t_final=12.0, dt=2e-4, sample_period=2e-4, record_dt=2e-4,
                      environment=env, actuator=sr.Actuator.paper())
    assert res.status == "left the funnel" and res.status_time > 1.0
    assert np.all(mbft.funnel.contains(res.t[-1:], res.e[-1:]))  # the true error was inside at the stop
    assert res.message.endswith("it saw the measured state, with noise or quantisation: the true error (res.e) "
                                "may still be inside the funnel")
    clean = sr.simulate(ROBOT, mbft, q0=[1.5, 1.0, 1.0], t_final=0.2, dt=2e-4, sample_period=2e-4,
                        actuator=sr.Actuator.paper())
    assert clean.ok and clean.message == ""  # the negative control: no noise, no such note


def test_the_disturbance_torque_of_a_result_is_what_changed_its_angular_momentum() -> None:
    """res.disturbance_torque() (rebuilt from meta) against an independent check: on a zero-command robot only
    the base component of d changes the total angular momentum, L(t) = L(0) + int_0^t d_0."""
    A, w, p = 3.0, 2.0, 0.4
    d = Disturbance.sinusoid([A, 2.0, -1.0], [w, w, w], [p, 0.0, 0.0])
    res = sr.simulate(ROBOT, sr.OpenLoop.zero(), q0=[0.1, 0.2, 0.3], t_final=3.0, dt=1e-3,
                      environment=Environment(disturbance=d))
    dt_ = res.disturbance_torque()
    assert dt_.shape == res.tau.shape and np.array_equal(dt_, d.evaluate(res.t, 3))
    L = np.array([ROBOT.angular_momentum(a, b) for a, b in zip(res.q, res.dq, strict=True)])
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (dt_[1:, 0] + dt_[:-1, 0]) * np.diff(res.t))])
    assert np.max(np.abs(L - L[0] - integral)) < 1e-5 * A / w
    # the negative control: the joint components alone would not give that momentum
    joints_only = np.concatenate([[0.0], np.cumsum(0.5 * (dt_[1:, 1] + dt_[:-1, 1]) * np.diff(res.t))])
    assert np.max(np.abs(L - L[0] - joints_only)) > 0.1
    quiet = sr.simulate(ROBOT, sr.OpenLoop.zero(), q0=[0.1, 0.2, 0.3], t_final=0.1, dt=1e-3)
    assert np.all(quiet.disturbance_torque() == 0.0)


def test_a_disturbance_rk4_cannot_resolve_warns_and_one_it_can_does_not() -> None:
    """A zero-mean 1000 Hz sinusoid at rk4 dt = 1 ms acts as a constant torque (it is sampled, not followed)."""
    fast = Environment(disturbance=Disturbance.sinusoid(3.0, 2 * np.pi * 1000.0, np.pi / 2))  # 3 cos(w t) N m
    with pytest.warns(sr.ResolutionWarning, match=r"^the disturbance has a term at 6283.19 rad/s \(1000 Hz\), faster "
                                                  r"than rk4's step dt = 0.001 s resolves"):
        res = sr.simulate(ROBOT, sr.OpenLoop.zero(), q0=[0.1, 0.2, 0.3], t_final=0.5, dt=1e-3, environment=fast)
    # what the warning is about: the base's angular momentum drifts as under a constant torque, though d has mean 0
    L = np.array([ROBOT.angular_momentum(a, b) for a, b in zip(res.q, res.dq, strict=True)])
    assert abs(L[-1] - L[0]) > 0.05
    slow = Environment(disturbance=Disturbance.sinusoid(3.0, 100.0))  # 0.1 rad per step: resolved
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.ResolutionWarning)
        sr.simulate(ROBOT, sr.OpenLoop.zero(), q0=[0.1, 0.2, 0.3], t_final=0.05, dt=1e-3, environment=slow)
        sr.simulate(ROBOT, sr.OpenLoop.zero(), q0=[0.1, 0.2, 0.3], t_final=0.05, dt=1e-3, environment=fast,
                    method="dopri5", rtol=1e-6, atol=1e-8)  # dopri5's error control follows it


def test_a_sample_period_as_long_as_the_run_warns() -> None:
    with pytest.warns(sr.ResolutionWarning, match=r"^sample_period = 0.2 s is at least as long as the run \(t_final "
                                                  r"= 0.2 s\): the controller samples once"):
        res = sr.simulate(ROBOT, PD, HOLD, q0=Q0, t_final=0.2, dt=1e-3, sample_period=0.2)
    assert np.all(res.v[:-1] == res.v[0])  # one command, held
    with warnings.catch_warnings():
        warnings.simplefilter("error", sr.ResolutionWarning)
        sr.simulate(ROBOT, PD, HOLD, q0=Q0, t_final=0.2, dt=1e-3, sample_period=0.1)  # two samples: no warning
        with sr.errors.warm_up_run():
            sr.simulate(ROBOT, PD, HOLD, q0=Q0, t_final=1e-3, dt=1e-3, sample_period=2e-3)  # a warm-up is silent


def test_a_reference_faster_than_the_rk4_step_warns_as_a_disturbance_does() -> None:
    """A sum-of-sines disturbance faster than rk4's step warned (it aliases); a reference at the same frequency ran
    without a word (found by a user probe). Both warn now. Negative controls: a slow reference, and the fast one
    under dopri5, which follows it."""
    import warnings

    from spacerobot.errors import ResolutionWarning

    fast = sr.SumOfSines(amplitude=0.1, frequency=2000.0)
    with pytest.warns(ResolutionWarning, match=r"the reference has a term at 2000 rad/s .* it aliases"):
        sr.simulate(ROBOT, PD, fast, q0=np.zeros(3), t_final=0.01, dt=1e-3)
    with pytest.warns(ResolutionWarning, match=r"the disturbance has a term at 2000 rad/s"):
        sr.simulate(ROBOT, PD, q0=np.zeros(3), t_final=0.01, dt=1e-3,
                    environment=sr.Environment(disturbance=sr.Disturbance.sinusoid([1.0, 0.0, 0.0], 2000.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResolutionWarning)
        sr.simulate(ROBOT, PD, sr.SumOfSines(amplitude=0.1, frequency=1.0), q0=np.zeros(3), t_final=0.01, dt=1e-3)
        sr.simulate(ROBOT, PD, fast, q0=np.zeros(3), t_final=0.001, method="dopri5", rtol=1e-6, atol=1e-8)
