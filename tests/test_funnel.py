"""The error funnel: switching function, bounds, barrier partials and the complex-step virtual control.

Every derivative the compiled laws use is checked against an independent derivative:
* the fast real jet (xi, xi', xi'') against complex-step derivatives of the generic complex-safe ``switching``;
* the barrier partials rho, phi, eps, varsigma against complex-step partials of eta;
* the first-order complex extensions inside ``funnel_point`` against a fully generic complex evaluation;
* alpha_dot against central differences of alpha along a trajectory.
Each check has a negative control that shows it can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control.funnel import (
    CS_STEP,
    FUNNEL_STRIDE,
    Funnel,
    barrier,
    bounds_at,
    funnel_point,
    switching,
    switching_jet,
)

H = CS_STEP
FUNNELS = [
    Funnel.paper(),
    Funnel(Ts=15.0, sigma=0.5, order=2),
    Funnel(Ts=5.0, sigma=0.2, order=4),
    Funnel(Ts=25.0, sigma=2.0, order=3, frequency=2.0),
]


def _jet_and_cs(f: Funnel, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows (xi, xi', xi'') of the fast jet and (xi, d xi/dt, d xi_dot/dt) by complex step of the generic code."""
    p = f.pack(1)
    jet = np.array([switching_jet(t, p[0], p[2], p[8], p[9]) for t in ts])
    cs = []
    for t in ts:
        x, dx = switching(complex(t, H), p[0], p[1], p[2])
        cs.append((x.real, x.imag / H, dx.imag / H))
    return jet, np.array(cs)


@pytest.mark.parametrize("f", FUNNELS, ids=lambda f: f"Ts{f.Ts}_s{f.sigma}_n{f.order}")
def test_switching_jet_matches_complex_step_of_generic_xi(f: Funnel) -> None:
    ts = np.linspace(0.0, 1.05 * f.Ts, 1501)
    jet, cs = _jet_and_cs(f, ts)
    # measured floor: 2e-16 (xi), 6e-16 (xi'), 1.8e-15 (xi'') relative to the largest value; tolerance ~100x
    assert np.max(np.abs(jet[:, 0] - cs[:, 0])) < 1e-14
    assert np.max(np.abs(jet[:, 1] - cs[:, 1])) < 1e-13 * np.max(np.abs(cs[:, 1]))
    assert np.max(np.abs(jet[:, 2] - cs[:, 2])) < 1e-13 * np.max(np.abs(cs[:, 2]))
    # and the generic code's own analytic xi_dot (Python API) against its complex step
    assert np.max(np.abs(f.xi_dot(ts) - cs[:, 1])) < 1e-13 * np.max(np.abs(cs[:, 1]))


def test_switching_jet_check_detects_a_wrong_derivative() -> None:
    """Negative control: the jet of a funnel with Ts 1 % off fails the same comparison by orders of magnitude."""
    ts = np.linspace(0.0, 16.0, 801)
    jet, _ = _jet_and_cs(Funnel(Ts=15.15), ts)
    _, cs = _jet_and_cs(Funnel.paper(), ts)
    assert np.max(np.abs(jet[:, 1] - cs[:, 1])) > 1e-3 * np.max(np.abs(cs[:, 1]))


def test_xi_rises_monotonically_from_exactly_zero_to_exactly_one() -> None:
    f = Funnel.paper()
    ts = np.concatenate([[0.0, 1e-300, 1e-12, 1e-6], np.linspace(0.0, 20.0, 4001), [15.0 - 1e-12, 15.0]])
    xi, dxi = f.xi(ts), f.xi_dot(ts)
    assert np.all(np.isfinite(xi)) and np.all(np.isfinite(dxi))
    assert xi[0] == 0.0 and xi[1] == 0.0 and dxi[0] == 0.0
    assert np.all(xi[ts >= 15.0] == 1.0) and np.all(dxi[ts >= 15.0] == 0.0)
    order = np.argsort(ts, kind="stable")
    assert np.all(np.diff(xi[order]) >= 0.0)
    assert np.all(dxi >= 0.0)
    # the complex path is finite at the same awkward points (tan(pi/2), inf * 0)
    for t in (0.0, 1e-300, 1e-9, 15.0 - 1e-12, 15.0):
        x, dx = switching(complex(t, H), 15.0, 0.5, 3.0)
        assert np.isfinite(x) and np.isfinite(dx)


def test_half_rise_time_formula_and_that_a_smaller_sigma_delays_the_rise() -> None:
    for sigma in (0.2, 0.5, 1.0, 2.0):
        f = Funnel(sigma=sigma)
        t_half = f.half_rise_time()[0]
        assert abs(f.xi([t_half])[0] - 0.5) < 1e-12
    assert Funnel.paper().half_rise_time()[0] == pytest.approx(10.36, abs=0.01)
    # Remark 1 of the paper claims the opposite
    halves = [Funnel(sigma=s).half_rise_time()[0] for s in (0.1, 0.5, 2.0)]
    assert halves[0] > halves[1] > halves[2]


def test_order_one_makes_xi_ddot_jump_at_Ts_and_order_three_does_not() -> None:
    with pytest.warns(UserWarning, match="order = 1"):
        f1 = Funnel(order=1)
    f3 = Funnel.paper()
    for f, jumps in ((f1, True), (f3, False)):
        p = f.pack(1)
        left = switching_jet(15.0 - 1e-7, p[0], p[2], p[8], p[9])[2]
        right = switching_jet(15.0, p[0], p[2], p[8], p[9])[2]
        # order 1: xi'' -> -2 k a^2 = -(pi/(2 Ts))^2 / sigma^2 = -0.044 from the left, 0 from the right
        assert (abs(left - right) > 1e-2) is jumps


def _feasible_points(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Yl = rng.uniform(0.05, 0.2, n)
    Yu = rng.uniform(0.05, 0.2, n)
    xi = rng.uniform(0.01, 1.0, n)
    kappa = rng.uniform(-0.98, 0.98, n) * np.where(rng.random(n) < 0.5, Yl, Yu)
    return np.stack([kappa / xi, xi, Yl, Yu], axis=1)


def _cs_partials(e: float, xi: float, Yl: float, Yu: float) -> np.ndarray:
    def eta(de: float = 0, dx: float = 0, dl: float = 0, du: float = 0) -> complex:
        return barrier(complex(e, de), complex(xi, dx), complex(Yl, dl), complex(Yu, du))[1]

    return np.array([eta(de=H).imag, eta(dx=H).imag, -eta(du=H).imag, eta(dl=H).imag]) / H


def test_barrier_partials_match_complex_step_derivatives_of_eta() -> None:
    worst = 0.0
    for e, xi, Yl, Yu in _feasible_points(400):
        _, _, rho, phi, eps, vs = barrier(complex(e, 0), complex(xi, 0), complex(Yl, 0), complex(Yu, 0))
        ref = _cs_partials(e, xi, Yl, Yu)
        got = np.array([rho.real, phi.real, eps.real, vs.real])
        worst = max(worst, float(np.max(np.abs(got - ref) / (np.abs(ref) + 1e-12 * np.max(np.abs(ref))))))
    # measured floor 3e-13 (cancellation in Yl - Yu + 2 kappa); tolerance ~30x
    assert worst < 1e-11


def test_barrier_partial_check_rejects_the_printed_phi() -> None:
    """Negative control: the paper's phi with the factor (Yu - Yl - 2 kappa) (a lost minus) fails."""
    bad = 0
    for e, xi, Yl, Yu in _feasible_points(50, seed=2):
        kappa = xi * e
        g = (Yl + kappa) * (Yu - kappa)
        phi_printed = Yl * Yu * e * e * (Yu - Yl - 2 * kappa) / g**2
        ref = _cs_partials(e, xi, Yl, Yu)[1]
        bad += abs(phi_printed - ref) > 1e-6 * abs(ref)
    assert bad == 50


def test_reading_A_barrier_is_the_identity_at_t0_and_diverges_at_the_bounds() -> None:
    f = Funnel.paper()
    e0 = np.array([[1.5, 1.0, 1.0]])
    b = f.barrier([0.0], e0)  # xi = 0: kappa = 0, every initial condition is feasible
    assert np.all(b.g > 0) and np.allclose(b.eta, e0) and np.allclose(b.rho, 1.0)
    t = 20.0
    Yl, Yu = f.bounds([t])
    eta_up = [f.barrier([t], [[Yu[0] * (1 - d)]]).eta[0, 0] for d in (1e-2, 1e-4, 1e-6)]
    eta_lo = [f.barrier([t], [[-Yl[0] * (1 - d)]]).eta[0, 0] for d in (1e-2, 1e-4, 1e-6)]
    assert eta_up[0] < eta_up[1] < eta_up[2] and eta_up[2] > 1e4
    assert eta_lo[0] > eta_lo[1] > eta_lo[2] and eta_lo[2] < -1e4
    assert f.barrier([t], [[Yu[0] * 1.001]]).g[0, 0] < 0  # outside: g changes sign


def _generic_point(f: Funnel, t: complex, e: complex) -> tuple[complex, complex, complex, complex]:
    """Fully generic complex evaluation (complex tan/exp/sin), independent of funnel_point's jets."""
    p = f.pack(1)
    xi, dxi = switching(t, p[0], p[1], p[2])
    Yl, Yu, dYl, dYu = bounds_at(p, 0, t)
    g, eta, rho, phi, eps, vs = barrier(e, xi, Yl, Yu)
    return g, eta, rho, -phi * dxi + eps * dYu - vs * dYl


@pytest.mark.parametrize("f", FUNNELS[:3], ids=lambda f: f"Ts{f.Ts}_n{f.order}")
def test_funnel_point_first_order_extensions_match_generic_complex_step(f: Funnel) -> None:
    p = f.pack(1)
    rng = np.random.default_rng(3)
    worst = 0.0
    for t in np.linspace(0.0, 1.3 * f.Ts, 301):
        e = rng.uniform(-0.05, 0.05)
        de = rng.uniform(-1, 1)
        got = funnel_point(p, 0, t, e, de)
        ref = _generic_point(f, complex(t, H), complex(e, H * de))
        for a, b in zip(got, ref, strict=True):
            scale = abs(b.real) + abs(b.imag) / H + 1e-300
            worst = max(worst, abs(a.real - b.real) / scale, abs(a.imag - b.imag) / H / scale)
    assert worst < 1e-12  # measured ~2e-16


def _trajectory(ts: np.ndarray, m: int = 3) -> tuple[np.ndarray, ...]:
    A = np.array([0.04, -0.03, 0.05])[:m]
    w = np.array([1.3, 0.7, 2.1])[:m]
    ph = np.array([0.2, 1.0, -0.5])[:m]
    e1 = A * np.cos(w * ts[:, None] + ph)
    de1 = -A * w * np.sin(w * ts[:, None] + ph)
    dqd = np.cos(ts)[:, None] * np.ones(m)
    ddqd = -np.sin(ts)[:, None] * np.ones(m)
    return e1, de1, dqd, ddqd


@pytest.mark.parametrize("ctl", [sr.MBFT.paper(), sr.NNFT.paper(), sr.NNFT.strong()], ids=["mbft", "nnft", "strong"])
def test_alpha_dot_matches_central_differences_of_alpha_along_a_trajectory(ctl) -> None:
    ts = np.concatenate([np.linspace(0.5, 5.0, 10), np.linspace(5.2, 14.9, 60), np.linspace(15.1, 20, 10)])
    d = 1e-5
    e1, de1, dqd, ddqd = _trajectory(ts)
    sig = ctl.virtual_control(ts, e1, de1, dqd, ddqd)
    plus = ctl.virtual_control(ts + d, *_trajectory(ts + d))["alpha"]
    minus = ctl.virtual_control(ts - d, *_trajectory(ts - d))["alpha"]
    fd = (plus - minus) / (2 * d)
    err = np.abs(sig["alpha_dot"] - fd) / (np.abs(fd) + 1.0)
    # measured floor ~1e-9 (central-difference truncation d^2 and rounding eps/d); tolerance 1e-7
    assert np.all(np.isfinite(sig["alpha_dot"]))
    assert err.max() < 1e-7
    # negative control: dropping the e1_dot direction (complex step along (1, 0)) is caught
    wrong = ctl.virtual_control(ts, e1, np.zeros_like(de1), dqd, ddqd)["alpha_dot"]
    assert (np.abs(wrong - fd) / (np.abs(fd) + 1.0)).max() > 1e-3


def test_bounds_contains_and_per_joint_parameters() -> None:
    f = Funnel.paper()
    ts = np.linspace(0, 10, 11)
    lo, up = f.bounds(ts)
    assert lo.shape == (11,) and np.allclose(lo, 0.1 + 0.025 * np.sin(ts)) and np.allclose(up, 0.1 + 0.02 * np.sin(ts))
    lo3, up3 = f.bounds(ts, 3)
    assert lo3.shape == (11, 3) and np.allclose(up3[:, 2], up)
    e = np.zeros((11, 3))
    e[3, 1] = up[3] * 1.01
    e[5, 2] = -lo[5] * 0.99
    inside = f.contains(ts, e)
    assert inside.shape == (11, 3) and not inside[3, 1] and inside[5, 2] and inside.sum() == 32
    g = Funnel(Ts=[10.0, 15.0, 20.0], upper_offset=[0.1, 0.2, 0.3], upper_amplitude=0.05)
    assert g.size == 3 and g.bounds(ts)[1].shape == (11, 3)
    assert np.allclose(g.bounds([0.0])[1], [[0.1, 0.2, 0.3]])
    assert g.xi([12.0]).shape == (1, 3) and g.xi([12.0])[0, 0] == 1.0
    assert g.xi([12.0])[0, 2] == Funnel(Ts=20.0).xi([12.0])[0]
    with pytest.raises(sr.ConfigError, match="coordinates"):
        g.pack(2)
    assert Funnel.from_dict(g.to_dict()).to_dict() == g.to_dict()
    assert FUNNEL_STRIDE == 10


def test_joints_with_other_time_parameters_get_their_own_funnel_in_the_compiled_law() -> None:
    """The law evaluates the funnel's t-only part (xi and its rates, sin/cos of the bounds) once for joints that
    share it (control/funnel.py same_time_part). Joints that differ must each get their own. With joint i alone in
    error, eta and the drift of the others vanish, so alpha_i depends on joint i's funnel only: it must equal
    alpha_i under a funnel whose every joint has joint i's parameters (where the shared evaluation is right)."""
    per_joint = {"Ts": [15.0, 10.0, 12.0], "sigma": [0.5, 0.8, 0.3], "order": [3, 2, 3], "frequency": [1.0, 2.0, 0.5]}
    mixed = Funnel(**per_joint)
    ts = np.linspace(0.5, 16.0, 40)
    for i in range(3):
        same = Funnel(**{k: v[i] for k, v in per_joint.items()})
        e1, de1, dqd, ddqd = _trajectory(ts)
        keep = np.zeros(3)
        keep[i] = 1.0
        e1, de1 = e1 * keep, de1 * keep
        got = sr.MBFT.paper(funnel=mixed).virtual_control(ts, e1, de1, dqd, ddqd)
        want = sr.MBFT.paper(funnel=same).virtual_control(ts, e1, de1, dqd, ddqd)
        for key in ("alpha", "alpha_dot"):
            assert np.array_equal(got[key][:, i], want[key][:, i]), (i, key)
        if i > 0:  # negative control: joint 0's funnel on joint i gives another alpha_i
            first = Funnel(**{k: v[0] for k, v in per_joint.items()})
            other = sr.MBFT.paper(funnel=first).virtual_control(ts, e1, de1, dqd, ddqd)
            assert not np.allclose(other["alpha_dot"][:, i], want["alpha_dot"][:, i], rtol=1e-6, atol=0)
