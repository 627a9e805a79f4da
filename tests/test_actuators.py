"""The actuator chain v -> DeadZone -> Saturation -> tau (reconstruction.md section 3) and its validation."""

from __future__ import annotations

import numpy as np
import pytest

from spacerobot import Actuator, ConfigError, DeadZone, Saturation
from spacerobot.actuators import actuate_into, dead_zone_inverse_into

ASYM = DeadZone(b_right=[5.0, 2.0, 0.5], b_left=[-5.0, -7.0, -0.1], h_right=[1.0, 0.5, 3.0],
                h_left=[1.0, 2.0, 0.25])


def _dead_zones() -> list[DeadZone]:
    return [DeadZone.paper(), ASYM, DeadZone.none(), DeadZone(3.0, 1.0, 2.0, 0.5), DeadZone(-1.0, -4.0)]


def _kernel_actuate(act: Actuator, v: np.ndarray) -> np.ndarray:
    ap = act.pack(v.shape[0])
    tau = np.empty_like(v)
    actuate_into(ap, v, tau)
    return tau


def _kernel_inverse(dz: DeadZone, u: np.ndarray) -> np.ndarray:
    ap = Actuator(dead_zone=dz).pack(u.shape[0])
    v = np.empty_like(u)
    dead_zone_inverse_into(ap, u, v)
    return v


# -- the dead zone and its inverse -------------------------------------------------------------------------

@pytest.mark.parametrize("dz", _dead_zones(), ids=lambda d: str(d.to_dict()))
def test_dead_zone_of_its_inverse_is_the_identity(dz: DeadZone) -> None:
    # measured max|DZ(DZinv(u)) - u| / max(1, |u|) = 9e-16 (a few roundings in u/h + b - b, times h);
    # tolerance 1e-14. u = 0 is included (v must land inside the band, even when the band excludes 0).
    rng = np.random.default_rng(1)
    u = np.vstack([rng.normal(0.0, 20.0, (2000, 3)), np.zeros((1, 3)), [[1e-300, -1e-300, 0.0]]])
    v = dz.inverse(u)
    np.testing.assert_allclose(dz(v), u, rtol=1e-14, atol=1e-14)
    for row in u[:50]:
        np.testing.assert_array_equal(_kernel_inverse(dz, row), dz.inverse(row))


def test_dead_zone_inverse_is_checked_against_a_wrong_inverse() -> None:
    # negative control: the naive inverse u + b (ignoring the slopes) fails the identity check for h != 1
    dz = DeadZone(2.0, -1.0, 0.5, 2.0)
    u = np.array([[1.0, -1.0, 3.0]])
    naive = np.where(u > 0, u + 2.0, u - 1.0)
    assert np.max(np.abs(dz(naive) - u)) > 0.1


def test_dead_zone_is_piecewise_linear_with_asymmetric_breakpoints_and_slopes() -> None:
    br, bl = np.array([5.0, 2.0, 0.5]), np.array([-5.0, -7.0, -0.1])
    hr, hl = np.array([1.0, 0.5, 3.0]), np.array([1.0, 2.0, 0.25])
    for x in (0.1, 1.0, 10.0):
        np.testing.assert_allclose(ASYM(br + x), hr * x, rtol=1e-14)
        np.testing.assert_allclose(ASYM(bl - x), -hl * x, rtol=1e-14)
    np.testing.assert_array_equal(ASYM(0.5 * (br + bl)), 0.0)  # inside the band
    np.testing.assert_array_equal(ASYM(br), 0.0)  # continuous at the breakpoints
    np.testing.assert_array_equal(ASYM(bl), 0.0)
    np.testing.assert_array_equal(ASYM(np.nextafter(br, np.inf)) >= 0, True)


def test_dead_zone_error_delta_u_is_bounded_by_the_largest_breakpoint_for_unit_slopes() -> None:
    # |Delta_u| = |DZ(v) - v| <= max(b+, |b-|) for every v when h_r = h_l = 1 (reconstruction.md 3)
    dz = DeadZone(b_right=[5.0, 2.0, 0.5], b_left=[-5.0, -7.0, -0.1])
    bound = np.maximum(dz.b_right, np.abs(dz.b_left))
    v = np.random.default_rng(2).uniform(-1e3, 1e3, (20000, 3))
    v[:3] = np.stack([dz.b_right, dz.b_left, np.zeros(3)])
    assert np.all(np.abs(dz(v) - v) <= bound * (1 + 1e-15))
    # the bound is attained (at the breakpoints), so it is tight
    np.testing.assert_allclose(np.max(np.abs(dz(v) - v), axis=0), bound, rtol=1e-12)


def test_delta_u_bound_fails_without_unit_slopes() -> None:
    # negative control: with h_r = 2 the dead-zone error grows without bound
    dz = DeadZone(5.0, -5.0, 2.0, 1.0)
    assert abs(float(dz(100.0)[0]) - 100.0) > 5.0


# -- saturation and composition -----------------------------------------------------------------------------

def test_saturation_clips_to_per_joint_limits() -> None:
    sat = Saturation(upper=[10.0, 20.0, 30.0], lower=[-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(sat([100.0, -100.0, 5.0]), [10.0, -2.0, 5.0])
    np.testing.assert_array_equal(Saturation(50.0)([60.0, -60.0, 1.0]), [50.0, -50.0, 1.0])


@pytest.mark.parametrize("with_dead_zone", [True, False])
@pytest.mark.parametrize("with_saturation", [True, False])
def test_actuator_composes_dead_zone_then_saturation_and_kernel_agrees(with_dead_zone, with_saturation):
    dz = ASYM if with_dead_zone else None
    sat = Saturation(upper=[4.0, 3.0, 2.0], lower=[-3.0, -2.0, -1.0]) if with_saturation else None
    act = Actuator(dead_zone=dz, saturation=sat)
    v = np.random.default_rng(3).uniform(-20.0, 20.0, (500, 3))
    expected = v
    if dz is not None:
        expected = dz(expected)
    if sat is not None:
        expected = sat(expected)
    np.testing.assert_array_equal(act(v), expected)
    for row in v:
        np.testing.assert_array_equal(_kernel_actuate(act, row), act(row))


def test_saturation_applies_after_the_dead_zone_not_before() -> None:
    # negative control of the order: clipping first would pass 4 through a +-5 dead zone as 0
    act = Actuator(dead_zone=DeadZone.paper(), saturation=Saturation(4.0))
    assert float(act(np.array([20.0]))[0]) == 4.0
    assert float(DeadZone.paper()(Saturation(4.0)(np.array([20.0])))[0]) == 0.0


def test_paper_actuator_is_the_five_newton_metre_dead_zone_without_limits() -> None:
    act = Actuator.paper()
    assert act.saturation is None
    np.testing.assert_array_equal(act(np.array([7.0, -7.0, 3.0])), [2.0, -2.0, 0.0])


def test_scalar_dead_zone_parameters_broadcast_in_the_kernel() -> None:
    v = np.array([6.0, -8.0, 1.0, 9.0])
    np.testing.assert_array_equal(_kernel_actuate(Actuator.paper(), v), [1.0, -3.0, 0.0, 4.0])


# -- validation ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"b_right": 1.0, "b_left": 2.0}, "b_left"),
        ({"b_right": [5.0, 1.0, 5.0], "b_left": [-5.0, 2.0, -5.0]}, "b_left"),
        ({"h_right": 0.0}, "h_right"),
        ({"h_left": -1.0}, "h_left"),
        ({"h_right": [1.0, 0.0, 1.0]}, "h_right"),
        ({"b_right": [1.0, 2.0], "b_left": [-1.0, -2.0, -3.0]}, "b_right"),
        ({"b_right": np.nan}, "b_right"),
        ({"b_left": -np.inf}, "b_left"),
        ({"h_left": np.inf}, "h_left"),
        ({"h_right": "steep"}, "h_right"),
        ({"b_right": [[1.0, 2.0]]}, "b_right"),
    ],
)
def test_bad_dead_zone_raises_config_error_naming_the_parameter(kwargs, name) -> None:
    with pytest.raises(ConfigError, match=name):
        DeadZone(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"upper": 1.0, "lower": 2.0}, "lower"),
        ({"upper": -1.0}, "upper"),
        ({"upper": [1.0, 2.0], "lower": [0.0, 0.0, 0.0]}, "lower"),
        ({"upper": np.nan}, "upper"),
        ({"upper": 1.0, "lower": np.nan}, "lower"),
    ],
)
def test_bad_saturation_raises_config_error_naming_the_parameter(kwargs, name) -> None:
    with pytest.raises(ConfigError, match=name):
        Saturation(**kwargs)


def test_actuator_rejects_wrong_types_and_wrong_sizes() -> None:
    with pytest.raises(ConfigError, match="dead_zone"):
        Actuator(dead_zone=5.0)
    with pytest.raises(ConfigError, match="saturation"):
        Actuator(saturation=(1.0, 2.0))
    with pytest.raises(ConfigError, match="dead zone"):
        Actuator(dead_zone=DeadZone([5.0, 5.0], [-5.0, -5.0])).pack(3)
    with pytest.raises(ConfigError, match="saturation"):
        Actuator(saturation=Saturation([1.0, 2.0])).pack(3)
    with pytest.raises(ConfigError, match="dead zone"):
        DeadZone([5.0, 5.0], [-5.0, -5.0])(np.zeros(3))


def test_dead_zone_parameters_are_read_only() -> None:
    dz = DeadZone.paper()
    with pytest.raises(ValueError, match="read-only"):
        dz.b_right[0] = 1.0
    with pytest.raises(AttributeError):
        dz.b_right = np.array([1.0])  # type: ignore[misc]


def test_a_bad_entry_is_named_by_its_coordinate_the_base_first() -> None:
    """Coordinate 0 is the base attitude: the messages called it "joint 0" while every other message says base."""
    with pytest.raises(ConfigError, match=r"^dead zone of the base: left breakpoint b_left = 6.0"):
        DeadZone(b_right=[5.0, 5.0, 5.0], b_left=[6.0, -5.0, -5.0])
    with pytest.raises(ConfigError, match=r"^dead zone of joint 2: left breakpoint"):
        DeadZone(b_right=[5.0, 5.0, 5.0], b_left=[-5.0, -5.0, 6.0])
    with pytest.raises(ConfigError, match=r"^dead zone: left breakpoint"):  # one number for every coordinate
        DeadZone(b_right=1.0, b_left=2.0)
    with pytest.raises(ConfigError, match=r"^torque limits of the base: lower = 2.0 must be below upper = 1.0"):
        Saturation(upper=[1.0, 2.0, 3.0], lower=[2.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match=r"^upper = -1.0 \(the base\) must be > 0"):
        Saturation(upper=[-1.0, 2.0, 3.0])
