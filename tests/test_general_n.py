"""Every controller drives chains of other sizes than the paper's (n = 3 links, four coordinates, and 1, 4, 6 links).

* the funnel controllers keep four errors inside the funnel after Ts, the baselines run and PD is the worst;
* the adaptive controllers' state z has the layout their laws index (``z[j m + i] = W[j, i]``, read back by
  ``NetworkWeights.weights``) and evolves by their update laws, computed here independently in NumPy (features by
  ``RBFNetwork.features``); a transposed layout fails both checks;
* every preset is sized to the robot (control/gains.py::sized_to): 1-, 4- and 6-link robots construct and
  simulate 2 s, the gains keep the paper's K/diag D(0) ratios by role, MBFT's V2 still never increases on an exact
  model, and the m = 3 presets are the printed gains.
"""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control.nnft import nnft_law
from spacerobot.control.pnn import pnn_law

ROBOT = sr.Robot(masses=[40.0, 4.0, 3.0, 2.0], inertias=[16.67, 1.5, 1.5, 1.0], lengths=[1.0, 1.0, 1.0, 1.0],
                 com_offsets=[0.5, 0.5, 0.5, 0.5])
PLANT = ROBOT.replace(masses=[44.0, 4.8, 3.6, 2.4])  # +10/+20/+20/+20 %: the controllers' model is off
FUNNEL = sr.Funnel(Ts=3.0)
Q0 = [0.5, 0.3, 0.3, 0.2]
T_FINAL = 6.0
M = 4

#: made-up but plausible arms on the paper's 40 kg base (lighter, shorter links towards the tip)
ARMS = {
    1: sr.Robot(masses=[40.0, 4.0], inertias=[16.67, 1.5], lengths=[1.0, 1.0], com_offsets=[0.5, 0.5]),
    4: sr.Robot(masses=[40.0, 4.0, 3.0, 2.0, 1.5], inertias=[16.67, 1.5, 1.2, 0.8, 0.5],
                lengths=[1.0, 1.0, 0.9, 0.8, 0.6], com_offsets=[0.5, 0.5, 0.45, 0.4, 0.3]),
    6: sr.Robot(masses=[40.0, 4.0, 3.5, 3.0, 2.0, 1.5, 1.0], inertias=[16.67, 1.5, 1.3, 1.0, 0.7, 0.5, 0.3],
                lengths=[1.0, 1.0, 0.9, 0.8, 0.7, 0.6, 0.5], com_offsets=[0.5, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25]),
}


def _run(controller, plant=PLANT, q0=Q0, t_final=T_FINAL):
    return sr.simulate(plant, controller, q0=q0, t_final=t_final, dt=1e-3, actuator=sr.Actuator.paper())


NNFT4 = sr.NNFT.paper(funnel=FUNNEL, K3=10.0, K4=60.0)
PNN4 = sr.PNN.default(ROBOT)


@pytest.fixture(scope="module")
def runs():
    return {name: _run(ctl) for name, ctl in (("NNFT", NNFT4), ("PNN", PNN4))}


def test_funnel_controllers_keep_four_errors_inside_the_funnel_after_Ts(runs) -> None:
    # measured max |e| after Ts: MBFT 2.4e-3 rad, NNFT (K3 = 10, K4 = 60) 5.3e-3 rad, against bounds >= 0.075
    for res in (_run(sr.MBFT.paper(nominal=ROBOT, funnel=FUNNEL, K3=0.5, K4=6.0)), runs["NNFT"]):
        assert res.ok, res.message
        after = res.t >= FUNNEL.Ts
        assert np.all(FUNNEL.contains(res.t[after], res.e[after]))


def test_baselines_run_on_four_coordinates_and_pd_is_the_worst(runs) -> None:
    # measured max |e| over the last second: SMC 3.7e-3, PNN 0.11, PD 0.27 rad
    worst = {}
    for name, res in (("PD", _run(sr.PD.default(ROBOT))), ("SMC", _run(sr.SMC.default(ROBOT))),
                      ("PNN", runs["PNN"])):
        assert res.ok, res.message
        worst[name] = float(np.abs(res.e[res.t >= T_FINAL - 1.0]).max())
    assert worst["SMC"] < worst["PNN"] and worst["SMC"] < worst["PD"]


# -- the weight state: layout and update law, independently of the compiled code ---------------------------------

def _features(net: sr.RBFNetwork, q, dq, qd, dqd) -> np.ndarray:
    Z = {"q": q, "dq": dq, "e": q - qd, "de": dq - dqd}
    return net.features(np.concatenate([Z[k] for k in net.inputs], axis=-1))


def _weight_rate(ctl, W, S, t, q, dq, qd, dqd, ddqd) -> np.ndarray:
    """dW/dt (K, N, m) by the update law, in NumPy: NNFT eq. (30) column by column, PNN's gradient law."""
    if isinstance(ctl, sr.NNFT):
        e2 = dq - ctl.virtual_control(t, q - qd, dq - dqd, dqd, ddqd)["alpha"]
        G, sg = ctl.gains(M)[4:]
        return -G * (S[:, :, None] * e2[:, None, :] + np.sum(W * W, axis=1)[:, None, :] * W + sg * W)
    s = (dq - dqd) + ctl.lam * (q - qd)
    return -ctl.Gamma * S[:, :, None] * s[:, None, :]


def _transposed(z: np.ndarray, N: int) -> np.ndarray:
    """The wrong layout z[i N + j] = W[j, i] (joint-major): negative control of every layout check."""
    return np.swapaxes(z.reshape(*z.shape[:-1], M, N), -1, -2)


@pytest.mark.parametrize(("ctl", "law"), [(NNFT4, nnft_law), (PNN4, pnn_law)], ids=["NNFT", "PNN"])
def test_the_law_indexes_z_as_networkweights_reads_it(ctl, law) -> None:
    """One evaluation of the compiled law at a random state with a random, non-symmetric W: dz read back by
    ``weights`` equals the NumPy update law with W = ``weights(z)`` (measured 7e-18 NNFT, 2e-16 PNN, relative);
    read transposed, it does not (measured 0.40 and 1.6)."""
    rng = np.random.default_rng(7)
    N = ctl.network.n_nodes
    t = 4.0
    qd, dqd, ddqd = np.sin(t) * np.ones(M), np.cos(t) * np.ones(M), -np.sin(t) * np.ones(M)
    q, dq = qd + rng.uniform(-0.01, 0.01, M), dqd + rng.normal(scale=0.3, size=M)
    z = rng.normal(size=N * M)
    v, dz = np.zeros(M), np.zeros(N * M)
    assert law(t, q, dq, z, qd, dqd, ddqd, ctl.pack(M), v, dz, np.zeros(ctl.workspace_size(M))) == 0
    S = _features(ctl.network, q, dq, qd, dqd)[None]
    args = ([t], q[None], dq[None], qd[None], dqd[None], ddqd[None])
    want = _weight_rate(ctl, ctl.weights(z, M)[None], S, *args)[0]
    got = ctl.weights(dz, M)
    assert np.abs(got - want).max() < 1e-12 * np.abs(want).max()
    wrong = _weight_rate(ctl, _transposed(z, N)[None], S, *args)[0]
    assert np.abs(_transposed(dz, N) - wrong).max() > 0.1 * np.abs(want).max()


@pytest.mark.parametrize("name", ["NNFT", "PNN"])
def test_the_integrated_weights_follow_the_update_law(runs, name) -> None:
    """Central differences of the recorded W(t) = weights(z(t)) equal the NumPy update law along the run (four
    coordinates, 1 ms records; measured 1.4e-3 (NNFT) and 4.5e-5 (PNN) of the largest rate); read transposed,
    they do not (measured 0.91 and 0.79)."""
    ctl = {"NNFT": NNFT4, "PNN": PNN4}[name]
    res = runs[name]
    N = ctl.network.n_nodes
    S = _features(ctl.network, res.q, res.dq, res.qd, res.dqd)
    sig = (res.t, res.q, res.dq, res.qd, res.dqd, res.ddqd)
    h = (res.t[2:] - res.t[:-2])[:, None, None]
    for layout, tol in ((lambda z: ctl.weights(z, M), 5e-3), (lambda z: _transposed(z, N), None)):
        W = layout(res.z)
        fd = (W[2:] - W[:-2]) / h
        rate = _weight_rate(ctl, W, S, *sig)[1:-1]
        err = np.abs(fd - rate).max() / np.abs(rate).max()
        if tol is not None:
            assert err < tol, err
        else:
            assert err > 0.1, err


# -- presets sized to the robot ------------------------------------------------------------------------------------

def _presets(arm: sr.Robot) -> dict[str, sr.Controller]:
    return {"MBFT(arm)": sr.MBFT(arm), "MBFT.paper": sr.MBFT.paper(nominal=arm), "NNFT.paper": sr.NNFT.paper(arm),
            "NNFT.strong": sr.NNFT.strong(arm), "SMC.default": sr.SMC.default(arm),
            "PNN.default": sr.PNN.default(arm), "PD.default": sr.PD.default(arm)}


@pytest.mark.parametrize("links", sorted(ARMS))
def test_every_preset_is_sized_to_the_robot_and_simulates(links) -> None:
    arm = ARMS[links]
    m = arm.n_dof
    q0 = np.linspace(0.4, 0.1, m)
    for name, ctl in _presets(arm).items():
        # dt = 0.5 ms: NNFT.strong on the 6-link arm is too stiff for RK4 at 1 ms (control/gains.py), and SMC's
        # sign switch rules out dopri5
        res = sr.simulate(arm, ctl, q0=q0, t_final=2.0, dt=5e-4, actuator=sr.Actuator.paper())
        assert res.ok, (links, name, res.message)
        assert res.v.shape[1] == m and np.all(np.isfinite(res.v)) and np.all(np.isfinite(res.q)), (links, name)
    # the documented transfer: K_i / diag D(0)_i equals the printed gain's ratio on the paper-robot coordinate of
    # the same role (base; last joint; any other joint: the paper's first joint)
    role = [0] + [1] * (m - 2) + [2]
    d_paper = np.diag(sr.Robot.paper().mass_matrix(np.zeros(3)))[role]
    d = np.diag(arm.mass_matrix(np.zeros(m)))
    for ctl, printed in ((sr.MBFT.paper(nominal=arm), ([0.5, 1.0, 0.5], [6.0, 2.0, 2.0])),
                         (sr.MBFT(arm), ([0.5, 1.0, 0.5], [6.0, 2.0, 2.0])),
                         (sr.NNFT.paper(arm), ([0.5, 1.0, 0.5], [6.0, 2.0, 2.0])),
                         (sr.NNFT.strong(arm), ([10.0, 20.0, 10.0], [120.0, 40.0, 40.0]))):
        for K, P in zip((ctl.K3, ctl.K4), printed, strict=True):
            np.testing.assert_allclose(K / d, np.asarray(P)[role] / d_paper, rtol=1e-13)


@pytest.mark.parametrize("links", [1, 6])
def test_sized_mbft_keeps_V2_decreasing_on_an_exact_model(links) -> None:
    """The sized preset is a genuine MBFT on another robot: with plant = nominal and the same dead zone, V2 never
    increases (as for the paper's robot, tests/test_mbft.py; measured: it falls by >= 2.7e-4 relative per 1 ms
    record; tolerance: no increase beyond 1e-8). Negative control: on a 20 % heavier 6-link plant it does
    increase (measured 5e-3 relative)."""
    arm = ARMS[links]
    ctl = sr.MBFT.paper(nominal=arm)
    q0 = np.linspace(0.4, 0.1, arm.n_dof)
    res = _run(ctl, plant=arm, q0=q0, t_final=2.0)
    V = ctl.internal_signals(res, arm)["V2"]
    assert (np.diff(V) / V[:-1]).max() < 1e-8
    assert V[-1] < 0.5 * V[0]  # measured 0.40 (1 link) and 0.26 (6 links)
    if links == 6:
        heavy = arm.replace(masses=arm.masses * 1.2)
        V = ctl.internal_signals(_run(ctl, plant=heavy, q0=q0, t_final=2.0), heavy)["V2"]
        assert (np.diff(V) / V[:-1]).max() > 1e-4


def test_three_coordinate_presets_are_the_printed_gains() -> None:
    """m = 3: the presets pack exactly what the paper prints, for the paper's robot and any other 3-coordinate
    robot; a 4-coordinate robot gets the sized gains, and an unsized NNFT is refused with the way out named."""
    paper = sr.Robot.paper()
    other = paper.replace(masses=[30.0, 2.0, 1.0])
    printed = {"K1": 2.5, "K2": 0.1, "K3": [0.5, 1.0, 0.5], "K4": [6.0, 2.0, 2.0]}
    for robot in (paper, other):
        assert np.array_equal(sr.MBFT.paper(nominal=robot).pack(3), sr.MBFT(robot, **printed).pack(3))
        assert np.array_equal(sr.NNFT.paper(robot).pack(3), sr.NNFT(**printed).pack(3))
        assert np.array_equal(sr.NNFT.strong(robot).pack(3), sr.NNFT(K3=[10.0, 20.0, 10.0],
                                                                     K4=[120.0, 40.0, 40.0]).pack(3))
    assert np.array_equal(sr.MBFT.paper().pack(3), sr.MBFT(paper, **printed).pack(3))
    assert np.array_equal(sr.NNFT.paper().pack(3), sr.NNFT(**printed).pack(3))
    assert not np.array_equal(sr.MBFT.paper(nominal=ROBOT).K3[[0, 2, 3]], printed["K3"])  # sized, not printed
    with pytest.raises(sr.ConfigError, match=r"K3 has 3 entries, the robot has 4 coordinates.*NNFT.paper\(robot\)"):
        _run(sr.NNFT.paper())
    with pytest.raises(sr.ConfigError, match="K3 has 3 entries, the robot has 4 coordinates"):
        sr.MBFT(ROBOT, K3=[0.5, 1.0, 0.5])


def test_replace_sizes_derived_gains_again_and_keeps_given_ones() -> None:
    arm = ARMS[4]
    sized = sr.MBFT.paper(nominal=arm)
    assert np.array_equal(sr.MBFT.paper().replace(nominal=arm).K3, sized.K3)
    assert np.array_equal(sr.MBFT.paper().replace(K1=3.0).replace(nominal=arm).K4, sized.K4)
    assert np.array_equal(sized.replace(nominal=sr.Robot.paper()).K3, [0.5, 1.0, 0.5])  # and back
    assert sr.MBFT.paper(K3=2.0).replace(nominal=arm).K3.tolist() == [2.0]  # given: stays as given
    with pytest.raises(sr.ConfigError, match="K4 has 3 entries"):
        sr.MBFT.paper(K4=[6.0, 2.0, 2.0]).replace(nominal=arm)
