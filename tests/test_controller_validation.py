"""Cross-cutting checks of the controllers: bad configurations are clear errors, every shipped setting is finite
where the paper's formulas are singular, descriptions round-trip, the compiled laws equal an independent NumPy
implementation, the funnel check can fail (PD), and the driver's funnel guard reports a genuine exit."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control import controller_from_dict
from spacerobot.control.mbft import mbft_law
from spacerobot.control.nnft import nnft_law

NOMINAL = sr.Robot.paper()
PLANT = NOMINAL.replace(masses=[44, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
ACT = sr.Actuator.paper()
Q0S = ([1.5, 1.0, 1.0], [1.2, 0.8, 0.8], [1.0, 0.5, 0.5])
SHIPPED = {"MBFT.paper": sr.MBFT.paper(), "NNFT.paper": sr.NNFT.paper(), "NNFT.strong": sr.NNFT.strong()}


def _numpy_reference():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "numpy_controllers.py"
    spec = importlib.util.spec_from_file_location("numpy_controllers", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("numpy_controllers", mod)  # dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(sys.modules["numpy_controllers"])
    return sys.modules["numpy_controllers"]


# -- configuration errors -------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls", [sr.MBFT.paper, sr.NNFT.paper])
@pytest.mark.parametrize("name", ["c_eta", "c_e2"])
@pytest.mark.parametrize("value", [0.0, -1e-4, math.nan])
def test_regularisation_constant_must_be_positive_and_says_why(cls, name, value) -> None:
    with pytest.raises(sr.ConfigError, match=rf"{name}.*diverges"):
        cls(**{name: value})


@pytest.mark.parametrize("cls", [sr.MBFT.paper, sr.NNFT.paper])
@pytest.mark.parametrize(("name", "value"), [("K1", 0.0), ("K2", -0.1), ("K3", [0.5, 0.0, 0.5]),
                                              ("K4", [[6.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 2.0]]),
                                              ("K1", [[2.5, 0, 0], [0, -2.5, 0], [0, 0, 2.5]])])
def test_gains_must_be_diagonal_positive_definite(cls, name, value) -> None:
    with pytest.raises(sr.ConfigError, match=name):
        cls(**{name: value})


@pytest.mark.parametrize(("kw", "match"), [
    ({"Ts": 0.0}, "Ts"), ({"Ts": -15.0}, "Ts"), ({"sigma": 0.0}, "sigma"), ({"order": 0}, "order"),
    ({"order": 2.5}, "order"), ({"lower_offset": 0.02}, "lower bound must stay positive"),
    ({"upper_offset": -0.1}, "upper bound must stay positive"), ({"upper_amplitude": 0.1}, "upper bound"),
    ({"Ts": [10.0, 15.0], "sigma": [0.5, 0.5, 0.5]}, "common length"), ({"frequency": math.inf}, "finite"),
])
def test_funnel_rejects_nonpositive_times_and_bounds(kw, match) -> None:
    with pytest.raises(sr.ConfigError, match=match):
        sr.Funnel(**kw)


def test_other_configuration_errors_name_the_parameter() -> None:
    with pytest.raises(sr.ConfigError, match="nominal"):
        sr.MBFT("paper")
    with pytest.raises(sr.ConfigError, match="coordinates"):  # the default K3 is sized to it; a given one is not
        sr.MBFT(sr.Robot(masses=[1, 1], inertias=[1, 1], lengths=[1, 1], com_offsets=[0.5, 0.5]), K3=[0.5, 1, 0.5])
    with pytest.raises(sr.ConfigError, match="funnel"):
        sr.NNFT(funnel={"Ts": 15})
    with pytest.raises(sr.ConfigError, match="gamma"):
        sr.NNFT.paper(gamma=-1.0)
    with pytest.raises(sr.ConfigError, match="sigma_w"):
        sr.NNFT.paper(sigma_w=0.0)
    with pytest.raises(sr.ConfigError, match="lam"):
        sr.SMC(NOMINAL, lam=0.0)
    with pytest.raises(sr.ConfigError, match="gamma_h"):
        sr.PNN(NOMINAL, gamma_h=0.0)
    with pytest.raises(sr.ConfigError, match="dead_zone"):
        sr.MBFT.paper(dead_zone=5.0)
    with pytest.raises(sr.ConfigError, match="unknown controller type"):
        controller_from_dict({"type": "lqr"})


# -- descriptions ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("ctl", [
    sr.MBFT.paper(), sr.MBFT.paper(dead_zone=None, funnel=sr.Funnel(Ts=[10, 12, 14])), sr.NNFT.paper(),
    sr.NNFT.strong(network=sr.RBFNetwork(centres=np.ones((3, 12)))), sr.SMC.default(NOMINAL, switching="tanh"),
    sr.PNN.default(NOMINAL), sr.PD.from_inertia(NOMINAL),
], ids=lambda c: c.label)
def test_every_controller_rebuilds_from_its_json_description(ctl) -> None:
    d = json.loads(json.dumps(ctl.to_dict()))
    back = controller_from_dict(d)
    assert type(back) is type(ctl) and back.to_dict() == ctl.to_dict()
    assert np.array_equal(back.pack(3), ctl.pack(3))
    assert back.law is ctl.law and back.state_size(3) == ctl.state_size(3)


# -- singular points of the printed formulas --------------------------------------------------------------------

@pytest.mark.parametrize("name", list(SHIPPED))
def test_xi_eta_alpha_are_finite_at_t0_and_at_Ts_for_every_shipped_setting(name) -> None:
    ctl = SHIPPED[name]
    Ts = ctl.funnel.Ts
    cases = [(0.0, np.array(q0), -np.ones(3)) for q0 in Q0S]  # e1(0) = q0, e1_dot(0) = -1 (dq0 = 0, qd = sin t)
    cases += [(t, np.full(3, 0.01), np.full(3, 0.2)) for t in (Ts - 1e-9, Ts, Ts + 1e-9)]
    for t, e1, de1 in cases:
        sig = ctl.virtual_control([t], e1[None], de1[None], [[math.cos(t)] * 3], [[-math.sin(t)] * 3])
        for key in ("alpha", "alpha_dot", "eta", "rho", "xi", "g"):
            assert np.all(np.isfinite(sig[key])), (name, t, key)
        assert np.all(sig["g"] > 0)
    # and the compiled law's command at t = 0
    law = mbft_law if isinstance(ctl, sr.MBFT) else nnft_law
    v = np.zeros(3)
    dz = np.zeros(ctl.state_size(3))
    st = law(0.0, np.array(Q0S[0]), np.zeros(3), np.zeros(ctl.state_size(3)), np.zeros(3), np.ones(3), np.zeros(3),
             ctl.pack(3), v, dz, np.zeros(1024))
    assert st == 0 and np.all(np.isfinite(v)) and np.all(np.isfinite(dz))


# -- compiled law against an independent NumPy implementation ------------------------------------------------

@pytest.mark.parametrize("name", list(SHIPPED))
def test_compiled_laws_equal_an_independent_numpy_implementation(name) -> None:
    """The NumPy twin (benchmarks/numpy_controllers.py) uses generic complex steps through complex tan/exp/sin
    and dense D, C; the compiled law uses real jets, first-order complex extensions and a matrix-free D b + C a.
    Measured agreement: 2e-16 on 0.5 s closed-loop runs; 1e-13 relative on single evaluations."""
    nc = _numpy_reference()
    ctl = SHIPPED[name]
    ref = nc.numpy_from_controller(ctl)
    law = mbft_law if isinstance(ctl, sr.MBFT) else nnft_law
    cp = ctl.pack(3)
    nz = ctl.state_size(3)
    rng = np.random.default_rng(4)
    checked = 0
    for t in np.concatenate([[0.0, 15.0], rng.uniform(0, 20, 150)]):
        q, dq = rng.normal(size=3), rng.normal(size=3)
        qd = q - rng.uniform(-0.06, 0.06, 3)
        dqd, ddqd = rng.normal(size=3), rng.normal(size=3)
        z = rng.normal(size=nz)
        v, dz = np.zeros(3), np.zeros(nz)
        st = law(t, q, dq, z, qd, dqd, ddqd, cp, v, dz, np.zeros(1024))
        try:
            v_ref, dz_ref = ref.law(t, q, dq, z, qd, dqd, ddqd)
        except FloatingPointError:
            assert st == 1
            continue
        assert st == 0
        assert np.allclose(v, v_ref, rtol=1e-11, atol=1e-11 * np.abs(v_ref).max())
        assert np.allclose(dz, dz_ref, rtol=1e-11, atol=1e-12)
        checked += 1
    assert checked > 100
    _, Y = nc.simulate_numpy(nc.NumpyPlant.from_robot(PLANT), ref, Q0S[0], 0.3, 1e-3)
    res = sr.simulate(PLANT, ctl, q0=Q0S[0], t_final=0.3, dt=1e-3, actuator=ACT)
    assert np.abs(np.concatenate([res.q, res.dq, res.z], axis=1) - Y).max() < 1e-12


# -- the funnel check can fail, and the guard reports a genuine exit ---------------------------------------------

def test_pd_leaves_the_funnel_in_the_papers_scenario() -> None:
    """Negative control for every funnel-containment check: PD (no dead-zone compensation, gains from D(0))
    tracks with max |e| after Ts of (0.067, 0.13, 0.26) rad and is inside the funnel only 21 % of the time."""
    res = sr.simulate(PLANT, sr.PD.from_inertia(NOMINAL), q0=Q0S[0], t_final=30.0, dt=1e-3, actuator=ACT)
    assert res.ok
    after = res.t >= 15.0
    inside = sr.Funnel.paper().contains(res.t[after], res.e[after]).all(axis=1)
    assert not inside.all() and inside.mean() < 0.5


def test_a_run_that_genuinely_leaves_the_funnel_stops_with_status_and_time() -> None:
    """MBFT with its torque saturated at +-50 N m cannot bring the error in before xi rises: the barrier needs
    unbounded torque, the stage guard halves the step down to dt_min, then the run stops. Measured: t = 9.446 s,
    16 rejected steps, e1 = (1.32, -0.11, -0.02) rad with g = (7.6e-5, 9.8e-3, 9.9e-3) at the last record."""
    act = sr.Actuator(dead_zone=sr.DeadZone.paper(), saturation=sr.Saturation(50.0))
    res = sr.simulate(PLANT, sr.MBFT.paper(), q0=Q0S[0], t_final=12.0, dt=1e-3, actuator=act)
    assert res.status == "left the funnel"
    assert 9.0 < res.status_time < 10.0 and res.stats["n_rejected"] > 0
    assert "left the funnel at t = 9." in res.message
    g = sr.Funnel.paper().barrier(res.t, res.e).g
    assert np.all(g > 0)  # no recorded state was ever outside: the sign of eta never flipped silently
    assert res.t[-1] <= res.status_time
    with pytest.raises(sr.SimulationError, match="left the funnel"):
        sr.simulate(PLANT, sr.MBFT.paper(), q0=Q0S[0], t_final=12.0, dt=1e-3, actuator=act, raise_on_failure=True)


def test_step_halving_rescues_the_papers_nnft_at_dt_1e3() -> None:
    """The spec's observation (RK4 at dt = 1e-3 steps across the barrier with the paper's NNFT gains) is
    reproduced with halving disabled (dt_min = dt): the run stops at t = 11.389 s. With the default guard
    (dt_min = dt/1024) one step is halved and the run completes."""
    no_halving = sr.simulate(PLANT, sr.NNFT.paper(), q0=Q0S[0], t_final=14.0, dt=1e-3, actuator=ACT, dt_min=1e-3)
    assert no_halving.status == "left the funnel" and 11.0 < no_halving.status_time < 12.0
    guarded = sr.simulate(PLANT, sr.NNFT.paper(), q0=Q0S[0], t_final=14.0, dt=1e-3, actuator=ACT)
    assert guarded.ok and guarded.stats["n_rejected"] >= 1


# -- presets --------------------------------------------------------------------------------------------------

def test_presets_are_named_alike_take_the_robot_first_and_keep_the_old_names() -> None:
    """paper(...) for the paper's settings, default(robot) for the designed baselines; each takes the robot first,
    builds its class and packs for it; PD.from_inertia remains an alias of PD.default; every class is exported."""
    import spacerobot.control as control

    presets = {sr.MBFT: ("paper",), sr.NNFT: ("paper", "strong"), sr.PD: ("default",), sr.SMC: ("default",),
               sr.PNN: ("default",)}
    for cls, names in presets.items():
        for name in names:
            ctl = getattr(cls, name)(NOMINAL)
            assert type(ctl) is cls and ctl.pack(3).shape[0] > 0, (cls.__name__, name)
        assert getattr(sr, cls.__name__) is cls and cls.__name__ in control.__all__
    assert sr.PD.from_inertia.__func__ is sr.PD.default.__func__
    assert np.array_equal(sr.PD.from_inertia(NOMINAL).pack(3), sr.PD.default(NOMINAL).pack(3))
