"""Reference trajectories: exact first and second derivatives, boundary conditions, interpolation, validation.

Derivatives are checked against 6th-order central differences of the compiled kernel's own q_d (and of its
dq_d for the second derivative), evaluated through :meth:`Reference.evaluate`.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from spacerobot import ConfigError, Quintic, Sampled, Sinusoid, SumOfSines

M = 3
H = 4e-3  # difference step [s]: truncation ~ h^6 w^7 (w up to 3 rad/s) against rounding ~ 1e-16 / h
# 6th-order central first-derivative stencil at offsets -3h..3h
_C6 = np.array([-1.0, 9.0, -45.0, 0.0, 45.0, -9.0, 1.0]) / 60.0
_OFFSETS = np.arange(-3, 4)


def central_derivative(f, ts: np.ndarray, h: float = H) -> np.ndarray:
    """6th-order central difference of f(t) (shape (len(t), m)) at every t in ts."""
    vals = np.stack([f(ts + k * h) for k in _OFFSETS])  # (7, T, m)
    return np.tensordot(_C6, vals, axes=1) / h


def derivative_mismatch(ref, ts: np.ndarray, shift: float = 0.0) -> tuple[float, float]:
    """max |dq_d - d/dt q_d| and max |ddq_d - d/dt dq_d| (relative to max(1, |value|)) over ts.

    ``shift`` evaluates the kernel's derivatives at t + shift (used by the negative control).
    """
    _, dqd, ddqd = ref.evaluate(ts + shift, M)
    fd1 = central_derivative(lambda t: ref.evaluate(t, M)[0], ts)
    fd2 = central_derivative(lambda t: ref.evaluate(t, M)[1], ts)
    e1 = np.max(np.abs(dqd - fd1) / np.maximum(1.0, np.abs(dqd)))
    e2 = np.max(np.abs(ddqd - fd2) / np.maximum(1.0, np.abs(ddqd)))
    return float(e1), float(e2)


SINES = {
    "paper_sin_t": SumOfSines.paper(),
    "sinusoid_per_joint": Sinusoid(amplitude=[1.0, 0.5, -0.3], frequency=[1.0, 2.5, 0.7],
                                   phase=[0.0, 1.0, -2.0], offset=[0.1, -0.2, 0.3]),
    "sum_of_sines": SumOfSines(amplitude=[[1.0, 0.2], [0.5, 0.1], [0.3, -0.4]],
                               frequency=[[1.0, 3.0], [2.0, 0.5], [0.7, 1.9]], phase=[[0.0, 0.3], [1.0, 0.0],
                                                                                      [0.2, -1.0]]),
}


# -- sums of sinusoids ---------------------------------------------------------------------------------------

def test_paper_reference_is_sin_t_with_exact_derivatives() -> None:
    ts = np.linspace(0.0, 30.0, 3001)
    qd, dqd, ddqd = SumOfSines.paper().evaluate(ts, M)
    for j in range(M):
        np.testing.assert_allclose(qd[:, j], np.sin(ts), rtol=0, atol=1e-15)
        np.testing.assert_allclose(dqd[:, j], np.cos(ts), rtol=0, atol=1e-15)
        np.testing.assert_allclose(ddqd[:, j], -np.sin(ts), rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", sorted(SINES))
def test_sum_of_sines_derivatives_match_central_differences(name: str) -> None:
    # measured floor (h = 4e-3, 6th order): up to 9e-13 (first) and 1.4e-12 (second); tolerance 5e-11
    ts = np.linspace(0.05, 20.0, 400)
    e1, e2 = derivative_mismatch(SINES[name], ts)
    assert e1 < 5e-11 and e2 < 5e-11


def test_derivative_check_detects_a_microsecond_time_shift() -> None:
    # negative control: derivatives evaluated 1e-6 s late differ from the differences by 2e-6 >> 5e-11
    e1, e2 = derivative_mismatch(SINES["sum_of_sines"], np.linspace(0.05, 20.0, 400), shift=1e-6)
    assert e1 > 1e-8 and e2 > 1e-8


def test_sum_of_sines_matches_its_closed_form() -> None:
    ref = SINES["sum_of_sines"]
    ts = np.linspace(0.0, 10.0, 101)
    qd, _, _ = ref.evaluate(ts, M)
    expected = np.einsum("ik,tik->ti", ref.amplitude,
                         np.sin(ref.frequency[None] * ts[:, None, None] + ref.phase[None]))
    np.testing.assert_allclose(qd, expected, rtol=0, atol=1e-14)


# -- quintic -------------------------------------------------------------------------------------------------

QUINTIC = Quintic(start=[0.0, 1.0, -0.5], goal=[1.0, -1.0, 0.5], t_end=4.0, t_start=1.0)


def test_quintic_meets_its_rest_to_rest_boundary_conditions() -> None:
    qd, dqd, ddqd = QUINTIC.evaluate(np.array([0.0, 1.0, 2.5, 4.0, 9.0]), M)
    np.testing.assert_allclose(qd[0], QUINTIC.start, atol=1e-15)  # held before the move
    np.testing.assert_allclose(qd[1], QUINTIC.start, atol=1e-15)
    np.testing.assert_allclose(qd[2], 0.5 * (QUINTIC.start + QUINTIC.goal), atol=1e-15)  # symmetric midpoint
    np.testing.assert_allclose(qd[3], QUINTIC.goal, atol=1e-15)
    np.testing.assert_allclose(qd[4], QUINTIC.goal, atol=1e-15)  # held after
    for k in (0, 1, 3, 4):
        np.testing.assert_allclose(dqd[k], 0.0, atol=1e-15)
        np.testing.assert_allclose(ddqd[k], 0.0, atol=1e-15)
    # the peak speed of the 10-15-6 quintic is 15/8 (goal - start)/T at the midpoint
    np.testing.assert_allclose(dqd[2], 15.0 / 8.0 * (QUINTIC.goal - QUINTIC.start) / 3.0, rtol=1e-14)


def test_quintic_is_c2_across_its_end_points() -> None:
    # position, velocity and acceleration are continuous at t_start and t_end (jerk is not)
    for tb in (QUINTIC.t_start, QUINTIC.t_end):
        before = QUINTIC.evaluate(np.array([tb - 1e-7]), M)
        after = QUINTIC.evaluate(np.array([tb + 1e-7]), M)
        for b, a, tol in zip(before, after, (1e-12, 1e-9, 1e-5), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=tol)


def test_quintic_derivatives_match_central_differences_inside_and_outside_the_move() -> None:
    # stencils (half-width 3h = 0.012 s) kept off the end points, where the 3rd derivative jumps.
    # measured floor: 8e-13 (first), 2e-13 (second); tolerance 1e-10
    ts = np.concatenate([np.linspace(0.0, 0.95, 20), np.linspace(1.05, 3.95, 60), np.linspace(4.05, 6.0, 20)])
    e1, e2 = derivative_mismatch(QUINTIC, ts)
    assert e1 < 1e-10 and e2 < 1e-10


# -- sampled table -------------------------------------------------------------------------------------------

def _table(n: int = 21) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    times = np.cumsum(rng.uniform(0.2, 0.6, n)) - 0.3
    times[0] = 0.0
    values = np.stack([np.sin(times), np.cos(2 * times), 0.3 * times**2], axis=1)
    values += 0.01 * rng.normal(size=(n, 3))
    return times, values


@pytest.mark.parametrize("bc_type", ["not-a-knot", "clamped", "natural"])
def test_sampled_spline_interpolates_its_samples_and_equals_scipy(bc_type: str) -> None:
    times, values = _table()
    ref = Sampled(times, values, bc_type=bc_type)
    qd, dqd, ddqd = ref.evaluate(times, M)
    np.testing.assert_allclose(qd, values, rtol=0, atol=1e-13)
    cs = CubicSpline(times, values, bc_type=bc_type, axis=0)
    ts = np.linspace(times[0], times[-1], 777)
    qd, dqd, ddqd = ref.evaluate(ts, M)
    np.testing.assert_allclose(qd, cs(ts), rtol=0, atol=1e-13)
    np.testing.assert_allclose(dqd, cs(ts, 1), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ddqd, cs(ts, 2), rtol=0, atol=1e-11)
    if bc_type == "clamped":
        np.testing.assert_allclose(dqd[[0, -1]], 0.0, atol=1e-12)
    if bc_type == "natural":
        np.testing.assert_allclose(ddqd[[0, -1]], 0.0, atol=1e-11)


def test_sampled_spline_derivatives_match_central_differences_between_knots() -> None:
    # a cubic is differenced exactly, so only rounding remains: measured 2.4e-13 / 2.4e-13; tolerance 1e-10.
    # Stencils must not straddle a knot (the third derivative jumps there).
    times, values = _table()
    ref = Sampled(times, values)
    mids = []
    for a, b in itertools.pairwise(times):
        if b - a > 8 * H:
            mids.append(np.linspace(a + 3.5 * H, b - 3.5 * H, 4))
    e1, e2 = derivative_mismatch(ref, np.concatenate(mids))
    assert e1 < 1e-10 and e2 < 1e-10


def test_single_column_table_broadcasts_to_every_coordinate() -> None:
    times, values = _table()
    ref = Sampled(times, values[:, 0])
    qd, _, _ = ref.evaluate(times, M)
    np.testing.assert_allclose(qd, np.repeat(values[:, :1], M, axis=1), atol=1e-13)
    assert ref.duration_limit() == times[-1]


# -- validation ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("make", "pattern"),
    [
        (lambda: SumOfSines(1.0, -1.0), "frequency"),
        (lambda: SumOfSines(np.nan, 1.0), "amplitude"),
        (lambda: SumOfSines(1.0, 1.0, phase=np.inf), "phase"),
        (lambda: SumOfSines(1.0, 1.0, offset=[0.0, np.nan]), "offset"),
        (lambda: SumOfSines(np.ones((2, 2, 2)), 1.0), "amplitude"),
        (lambda: SumOfSines([[1.0, 2.0]], [[1.0, 2.0, 3.0]]), "broadcastable"),
        (lambda: SumOfSines("large", 1.0), "amplitude"),
        (lambda: SumOfSines(1.0, [1.0, "fast"]), "frequency"),
        (lambda: SumOfSines(np.ones((2, 1)), 1.0).pack(3), "amplitude"),
        (lambda: SumOfSines(1.0, 1.0, offset=[0.0, 1.0]).pack(3), "offset"),
        (lambda: Quintic([0.0], [1.0], t_end=1.0, t_start=2.0), "t_end"),
        (lambda: Quintic([0.0], [1.0], t_end=1.0, t_start=-1.0), "t_start"),
        (lambda: Quintic([0.0, np.nan], [1.0, 1.0], t_end=1.0), "start"),
        (lambda: Quintic([0.0, 1.0], [1.0, 1.0], t_end=1.0).pack(3), "start"),
        (lambda: Sampled([0.0, 1.0, 2.0], [0.0, 1.0, 2.0]), "4 samples"),
        (lambda: Sampled([0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 2.0, 3.0]), "increasing"),
        (lambda: Sampled([0.0, 1.0, 2.0, 3.0], [0.0, np.nan, 2.0, 3.0]), "values"),
        (lambda: Sampled([0.0, 1.0, 2.0, np.inf], [0.0, 1.0, 2.0, 3.0]), "times"),
        (lambda: Sampled([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0]), "values"),
        (lambda: Sampled([1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 0.0, 1.0]), "start at or before t = 0"),
        (lambda: Sampled([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0], bc_type="periodic"), "bc_type"),
        (lambda: Sampled([0.0, 1.0, 2.0, 3.0], np.zeros((4, 2))).pack(3), "values"),
    ],
)
def test_bad_reference_raises_config_error_naming_the_parameter(make, pattern) -> None:
    with pytest.raises(ConfigError, match=pattern):
        make()


def test_a_sampled_table_whose_spline_swings_far_outside_it_warns_and_one_too_dense_is_refused() -> None:
    """A step in the table (samples 1 ms apart among 1 s ones) made the not-a-knot spline through values in [0, 1]
    reach 74,332 rad with the run "ok"; samples 1e-300 s apart gave a NaN reference blamed on the controller's
    command (found by a user probe). Negative control: an evenly spaced smooth table (the spline stays within
    10 % of its samples' range) gives no warning."""
    import warnings

    import spacerobot as sr

    step = sr.Sampled(times=[0.0, 0.999, 1.0, 1.001, 2.0], values=[0.0, 0.0, 1.0, 1.0, 1.0])
    with pytest.warns(UserWarning, match=r"spline leaves the samples. range \[0, 1\] of coordinate 0 by 7\.43e\+04"):
        step.pack(3)
    t = np.linspace(0.0, 2.0, 21)
    smooth = sr.Sampled(times=t, values=np.sin(t))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        smooth.pack(3)
    with pytest.raises(sr.ConfigError, match=r"spline through the samples is not finite \(samples 1e-300 s apart\)"):
        sr.Sampled(times=[0.0, 1e-300, 2e-300, 2.0, 3.0], values=[0.0, 1.0, 0.0, 0.0, 0.0]).pack(3)
