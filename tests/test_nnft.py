"""NNFT (paper eq. 29-30): the weight update column by column, the cubic-leakage bound on the weights, the
RBF features, both presets' measured behaviour, and the corrected Theorem-2 bound."""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control.rbf import features_along

NOMINAL = sr.Robot.paper()
PLANT = NOMINAL.replace(masses=[44, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
ACT = sr.Actuator.paper()
Q0 = [1.5, 1.0, 1.0]


@pytest.fixture(scope="module")
def paper_run():
    ctl = sr.NNFT.paper()
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=10.0, dt=1e-3, actuator=ACT)
    assert res.ok, res.message
    return ctl, res, ctl.internal_signals(res, PLANT)


def test_compiled_features_match_the_numpy_definition() -> None:
    rng = np.random.default_rng(0)
    for net in (sr.RBFNetwork(), sr.RBFNetwork(width=[1.0, 2.0, 3.0], centres=[-1.0, 0.0, 2.0], inputs=("e", "de")),
                sr.RBFNetwork(centres=rng.normal(size=(4, 9)), inputs=("q", "qd", "ddqd"))):
        q, dq, qd, dqd, ddqd = rng.normal(size=(5, 50, 3))
        Z = {"q": q, "dq": dq, "e": q - qd, "de": dq - dqd, "qd": qd, "dqd": dqd, "ddqd": ddqd}
        ref = net.features(np.concatenate([Z[k] for k in net.inputs], axis=1))
        assert np.allclose(features_along(net, q, dq, qd, dqd, ddqd), ref, rtol=1e-14, atol=0)


def test_paper_network_has_five_diagonal_centres_and_width_five() -> None:
    net = sr.RBFNetwork.paper()
    C = net.centre_matrix(3)
    assert C.shape == (5, 12) and np.allclose(C[:, 0], [-1, -0.5, 0, 0.5, 1]) and np.all(C[:, :1] == C)
    assert net.features(np.zeros(12)).tolist() == pytest.approx(np.exp(-12 * np.array([1, .25, 0, .25, 1]) / 25))
    with pytest.raises(sr.ConfigError, match="columns"):
        sr.RBFNetwork(centres=np.zeros((5, 4))).pack(3)
    with pytest.raises(sr.ConfigError, match="unknown RBF input"):
        sr.RBFNetwork(inputs=("q", "torque"))
    with pytest.raises(sr.ConfigError, match="width"):
        sr.RBFNetwork(width=0.0)
    assert sr.RBFNetwork.from_dict(net.to_dict()).to_dict() == net.to_dict()


def test_weight_update_is_eq30_applied_column_by_column(paper_run) -> None:
    """Central differences of the integrated weights equal -Gamma_i (S e2_i + |W_i|^2 W_i + sigma W_i)."""
    _, res, sig = paper_run
    W, S, e2 = sig["W"], sig["S"], sig["e2"]
    fd = (W[2:] - W[:-2]) / (res.t[2:] - res.t[:-2])[:, None, None]
    col = -(S[:, :, None] * e2[:, None, :] + W * np.sum(W * W, axis=1)[:, None, :] + 0.5 * W)[1:-1]
    scale = np.abs(col).max()
    # measured floor 1.3e-4 of the largest rate (central difference over 2 ms); tolerance 5e-3
    assert np.abs(fd - col).max() < 5e-3 * scale
    # negative control: the full matrix product W W^T W of the printed eq. (30) is a different law (0.65)
    mat = -(S[:, :, None] * e2[:, None, :] + np.einsum("kjm,kim,kil->kjl", W, W, W) + 0.5 * W)[1:-1]
    assert np.abs(fd - mat).max() > 0.1 * scale


@pytest.mark.parametrize("gamma", [1.0, 20.0])
def test_weight_columns_never_exceed_the_cubic_leakage_bound(gamma) -> None:
    """d/dt |W_i|^2/2 < 0 whenever |W_i|^3 > |S||e2_i| (whatever Gamma is), and W(0) = 0, so
    |W_i(t)| <= max_{s <= t} (|S(s)||e2_i(s)|)^(1/3). Pointwise the bound lags (e2_i crosses 0, W cannot jump),
    so the pointwise form is checked against the sup over the last second once settled (t >= 2 s)."""
    ctl = sr.NNFT.paper(gamma=gamma)
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=10.0, dt=2e-4 if gamma > 1 else 1e-3, actuator=ACT)
    assert res.ok, res.message
    sig = ctl.internal_signals(res, PLANT)
    Wn = np.linalg.norm(sig["W"], axis=1)
    bound = (np.linalg.norm(sig["S"], axis=1)[:, None] * np.abs(sig["e2"])) ** (1 / 3)
    # measured max ratio 0.79-0.93 over 30 s for Gamma = 1 and 20 (and 0.52 for NNFT.strong)
    assert (Wn / np.maximum.accumulate(bound, axis=0)).max() < 1.0
    K = round(1.0 / (res.t[1] - res.t[0]))
    window = np.lib.stride_tricks.sliding_window_view(bound, K, axis=0).max(axis=-1)
    settled = res.t[K - 1 :] >= 2.0
    assert (Wn[K - 1 :][settled] / window[settled]).max() < 1.0
    # the network's output is then at most |S|^(4/3)|e2|^(1/3): below the 5 N m dead zone
    assert np.abs(sig["nn_output"]).max() < 5.0


def test_weight_bound_check_fails_for_a_law_without_cubic_leakage() -> None:
    """Negative control: PNN's pure gradient law (same network) exceeds the analogous bound by 5-13x."""
    ctl = sr.PNN.default(NOMINAL)
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=10.0, dt=1e-3, actuator=ACT)
    sig = ctl.internal_signals(res)
    Wn = np.linalg.norm(sig["W"], axis=1)
    bound = (np.linalg.norm(sig["S"], axis=1)[:, None] * np.abs(sig["s"])) ** (1 / 3)
    assert (Wn / np.maximum.accumulate(bound, axis=0)).max() > 2.0


@pytest.mark.parametrize("q0", [Q0, [1.2, 0.8, 0.8], [1.0, 0.5, 0.5]])
def test_strong_preset_tracks_inside_the_funnel_after_Ts(q0) -> None:
    """Measured for q0 = (1.5, 1, 1): RMSE after Ts (2.2, 2.0, 1.1)e-3 rad, max |e| 2.7e-3 rad, peak torque 3.0e3
    N m, identical at dt = 1e-3, 5e-4 and 1e-4 with no rejected step (the barrier never gets close)."""
    ctl = sr.NNFT.strong()
    res = sr.simulate(PLANT, ctl, q0=q0, t_final=30.0, dt=1e-3, actuator=ACT)
    assert res.ok, res.message
    after = res.t >= ctl.funnel.Ts
    assert ctl.funnel.contains(res.t[after], res.e[after]).all()
    assert np.abs(res.e[after]).max() < 5e-3  # spec section 11: NNFT-x20 max|e| after Ts < 5e-3
    assert res.stats["n_rejected"] == 0


def test_paper_preset_rides_the_funnel_boundary_with_large_torque_spikes() -> None:
    """NNFT.paper(): measured at dt = 1e-3 .. 5e-5 (docs/derivation.md 6.3): RMSE after Ts 0.074-0.076,
    0.063-0.065, 0.052-0.057 rad; max |e|/bound 0.98; peak |v| 5.7e3-1.0e4 N m. Checked with margins."""
    ctl = sr.NNFT.paper()
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=30.0, dt=5e-4, actuator=ACT)
    assert res.ok, res.message
    after = res.t >= ctl.funnel.Ts
    e = res.e[after]
    lo, up = ctl.funnel.bounds(res.t[after], 3)
    ratio = np.where(e > 0, e / up, -e / lo)
    assert ctl.funnel.contains(res.t[after], e).all()  # the barrier holds...
    assert ratio.max() > 0.95  # ...but the error is pressed against it
    rmse = np.sqrt((e**2).mean(axis=0))
    assert np.all(rmse > 0.04) and np.all(rmse < 0.1)
    assert np.abs(res.v).max() > 3000.0


def test_paper_preset_is_chaotic_in_its_barrier_phase_unlike_mbft() -> None:
    """A 1e-12 change of q0 grows to ~1e-9 at 15 s and 1e-3..0.1 rad by 25-30 s for NNFT.paper(); for MBFT
    (negative control: the same measurement on a non-chaotic loop) it stays at 1e-12."""
    def spread(ctl) -> float:
        a = sr.simulate(PLANT, ctl, q0=Q0, t_final=25.0, dt=5e-4, actuator=ACT, record_dt=0.01)
        b = sr.simulate(PLANT, ctl, q0=[Q0[0] + 1e-12, *Q0[1:]], t_final=25.0, dt=5e-4, actuator=ACT,
                        record_dt=0.01)
        return float(np.abs(a.q - b.q).max())

    assert spread(sr.NNFT.paper()) > 1e-6
    assert spread(sr.MBFT.paper()) < 1e-10


def test_fixed_time_bound_of_theorem_2_corrected() -> None:
    b = sr.NNFT.paper().fixed_time_bound(NOMINAL)
    lam = 39.74
    c4 = 1 - 9 / (4 * 2 ** (4 / 3)) - 1 / (4 * 2**4)
    assert b.chi["chi3"] == pytest.approx(min(2.5, 0.5 / np.sqrt(lam), 0.5), rel=1e-3)
    assert b.chi["chi4"] == pytest.approx(min(0.1, 2 / lam**2, c4), rel=1e-3)
    assert b.T_max == pytest.approx(1 / (0.5 * 4 * b.chi["chi4"] / 5) + np.sqrt(2) / b.chi["chi3"], rel=1e-12)
    assert b.T_max > 1000  # vacuous next to Ts = 15 s
    assert b.residual_V > 0
    assert b.T_max_paper < b.T_max
    with pytest.raises(sr.ConfigError, match="kappa"):
        sr.NNFT.paper().fixed_time_bound(NOMINAL, kappa1=1.0)
    with pytest.raises(sr.ConfigError, match="omega"):
        sr.NNFT.paper().fixed_time_bound(NOMINAL, omega=1.0)


def test_nnft_configuration_round_trips_and_labels_its_state() -> None:
    ctl = sr.NNFT.strong(gamma=[1.0, 2.0, 3.0], network=sr.RBFNetwork(n_nodes=3, width=2.0))
    d = ctl.to_dict()
    assert d["type"] == "nnft" and sr.NNFT.from_dict(d).to_dict() == d
    assert ctl.state_size(3) == 9 and ctl.state_labels(3)[:4] == ["W[0,0]", "W[0,1]", "W[0,2]", "W[1,0]"]
    assert np.array_equal(sr.NNFT.from_dict(d).pack(3), ctl.pack(3))
    assert ctl.initial_state(3).tolist() == [0.0] * 9
    with pytest.raises(sr.ConfigError, match="disagree"):
        sr.NNFT(K3=[1.0, 2.0], K4=[1.0, 2.0, 3.0])


def test_the_analysis_needs_the_simulated_plant() -> None:
    """internal_signals and fixed_time_bound used to assume Robot.paper() silently; the plant is now required, and
    V2 is computed with the inertia of the plant given (so the answer depends on it)."""
    ctl = sr.NNFT.strong()
    res = sr.simulate(PLANT, ctl, q0=Q0, t_final=0.2, dt=1e-3, actuator=ACT)
    with pytest.raises(sr.ConfigError, match=r"NNFT\.internal_signals needs the plant"):
        ctl.internal_signals(res)
    with pytest.raises(sr.ConfigError, match=r"NNFT\.fixed_time_bound needs the plant"):
        ctl.fixed_time_bound()
    with pytest.raises(sr.ConfigError, match="plant has 4 coordinates, the result has 3"):
        ctl.internal_signals(res, sr.Robot(masses=[40, 4, 3, 2], inertias=[16, 1, 1, 1], lengths=[1, 1, 1, 1],
                                           com_offsets=[0.5] * 4))
    with pytest.raises(sr.ConfigError, match=r"plant must be a spacerobot\.Robot"):
        ctl.internal_signals(res, "paper")
    V_plant = ctl.internal_signals(res, PLANT)["V2"]
    V_nominal = ctl.internal_signals(res, NOMINAL)["V2"]
    e2 = ctl.internal_signals(res, PLANT)["e2"]
    k = len(res.t) // 2
    want = 0.5 * np.sum(ctl.virtual_control(res.t, res.e, res.de, res.dqd, res.ddqd)["eta"][k] ** 2) \
        + 0.5 * e2[k] @ PLANT.mass_matrix(res.q[k]) @ e2[k]
    assert V_plant[k] == pytest.approx(want, rel=1e-12)
    assert abs(V_nominal[k] - V_plant[k]) > 1e-3 * V_plant[k]  # the plant argument matters
    assert ctl.fixed_time_bound(PLANT).lambda_max_D > ctl.fixed_time_bound(NOMINAL).lambda_max_D


def test_editing_one_funnel_law_does_not_recompile_the_other(tmp_path) -> None:
    """MBFT and NNFT share control/funnel_law.py; no compiled module imports mbft.py or nnft.py, so an edit of one
    law invalidates only its own cache. Negative control: an edit of the shared module invalidates both."""
    import shutil
    from pathlib import Path

    from spacerobot import _jit_cache

    root = tmp_path / "spacerobot"
    shutil.copytree(Path(sr.__file__).resolve().parent, root, ignore=shutil.ignore_patterns("__pycache__"))

    def changed(rel: str) -> set[str]:
        before = _jit_cache.source_digests(root)
        p = root / rel
        p.write_text(p.read_text() + "\n# an edit\n")
        after = _jit_cache.source_digests(root)
        return {k for k in after if after[k] != before.get(k)}

    assert changed("control/mbft.py") == {"control/mbft.py"}
    assert changed("control/nnft.py") == {"control/nnft.py"}
    shared = changed("control/funnel_law.py")
    assert {"control/funnel_law.py", "control/mbft.py", "control/nnft.py"} <= shared
    assert not shared & {"control/pd.py", "control/smc.py", "control/pnn.py", "sim/driver.py"}
    assert not changed("control/funnel.py") & {"control/smc.py", "control/pnn.py"}  # they use no funnel code
