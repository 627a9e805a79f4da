"""The user-facing API: validation of Robot and simulate inputs, results (files, tables, plots), divergence
reporting, simulate_batch, and the geometry of Robot.body_positions."""

from __future__ import annotations

import dataclasses
import json
import tomllib

import matplotlib
import numpy as np
import pytest

import spacerobot as sr
from full_planar_model import random_robot_parameters
from spacerobot import (
    PD,
    Actuator,
    ConfigError,
    OpenLoop,
    Robot,
    Sampled,
    SimulationError,
    SimulationResult,
    SumOfSines,
    simulate,
    simulate_batch,
)

matplotlib.use("Agg")

ROBOT = Robot.paper()
PD_PAPER = PD.from_inertia(ROBOT)
Q0 = [1.5, 1.0, 1.0]
ROBOT_N3 = Robot(**random_robot_parameters(np.random.default_rng(1), 3))


def _run(**kw) -> SimulationResult:
    args = {"q0": Q0, "t_final": 0.5, "actuator": Actuator.paper()}
    args.update(kw)
    return simulate(ROBOT, PD_PAPER, SumOfSines.paper(), **args)


# -- Robot validation -----------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"masses": [0.0, 4.0, 3.0]}, "masses must be > 0"),
        ({"masses": [-40.0, 4.0, 3.0]}, "masses must be > 0"),
        ({"masses": [np.nan, 4.0, 3.0]}, "masses must be finite"),
        ({"inertias": [16.67, 0.0, 1.5]}, "inertias must be > 0"),
        ({"inertias": [16.67, np.inf, 1.5]}, "inertias must be finite"),
        ({"lengths": [1.0, -1.0, 1.0]}, "lengths must be > 0"),
        ({"lengths": [1.0, 1.0, np.nan]}, "lengths must be finite"),
        ({"com_offsets": [0.5, 1.5, 0.5]}, r"com_offsets\[1\].*exceeds lengths\[1\]"),
        ({"com_offsets": [-0.1, 0.5, 0.5]}, "com_offsets must be >= 0"),
        ({"inertias": [16.67, 1.5]}, "inertias must have 3 entries"),
        ({"lengths": [1.0, 1.0, 1.0, 1.0]}, "lengths must have 3 entries"),
        ({"com_offsets": [[0.5, 0.5, 0.5]]}, "com_offsets must be a vector"),
        ({"masses": "heavy"}, "masses must be a number"),
    ],
)
def test_bad_robot_parameters_raise_config_error_naming_the_parameter(change, pattern) -> None:
    params = ROBOT.to_dict()
    params.update(change)
    with pytest.raises(ConfigError, match=pattern):
        Robot(**params)


def test_robot_needs_a_base_and_a_link_and_rejects_unknown_parameters() -> None:
    with pytest.raises(ConfigError, match="masses must list the base and at least one link"):
        Robot(masses=[1.0], inertias=[1.0], lengths=[1.0], com_offsets=[0.5])
    with pytest.raises(ConfigError, match="unknown Robot parameter"):
        ROBOT.replace(mass=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="base_com_to_joint1"):
        Robot.paper(base_com_to_joint1="d0")
    with pytest.raises(TypeError):
        Robot(masses=[1.0, 1.0], inertias=[1.0, 1.0], lengths=[1.0, 1.0], com_offsets=[0.5, 0.5], gravity=9.8)
    with pytest.raises(ConfigError, match="q must have 3 entries"):
        ROBOT.mass_matrix([0.0, 0.0])
    with pytest.raises(ConfigError, match="energy_coefficients"):
        Robot(**random_robot_parameters(np.random.default_rng(0), 3)).energy_coefficients()


def test_robot_is_immutable_and_round_trips_through_its_dict() -> None:
    assert Robot(**ROBOT.to_dict()) == ROBOT
    assert hash(Robot(**ROBOT.to_dict())) == hash(ROBOT)
    assert ROBOT.replace(masses=[41.0, 4.0, 3.0]) != ROBOT
    with pytest.raises(ValueError, match="read-only"):
        ROBOT.masses[0] = 1.0
    with pytest.raises(AttributeError):
        ROBOT.masses = np.ones(3)  # type: ignore[misc]


# -- simulate validation --------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"dt": 0.0}, "dt must be a finite number > 0"),
        ({"dt": -1e-3}, "dt must be a finite number > 0"),
        ({"dt": np.nan}, "dt must be a finite number > 0"),
        ({"dt": 1.0}, "dt = 1.0 must not exceed t_final"),
        ({"t_final": 0.0}, "t_final must be a finite number > 0"),
        ({"t_final": np.inf}, "t_final must be a finite number > 0"),
        ({"t_final": 0.5005}, "t_final .* whole multiple of dt"),
        ({"method": "euler"}, "method must be one of"),
        ({"record_dt": 1.5e-3}, "record_dt .* whole multiple of dt"),
        ({"record_dt": 1.0}, "record_dt = 1.0 must not exceed t_final"),
        ({"record_dt": -0.1}, "record_dt must be a finite number > 0"),
        ({"q0": [1.0, 1.0]}, "q0 must have 3 entries"),
        ({"q0": [1.0, np.nan, 1.0]}, "q0 must be finite"),
        ({"dq0": [0.0, 0.0, 0.0, 0.0]}, "dq0 must have 3 entries"),
        ({"dq0": [np.inf, 0.0, 0.0]}, "dq0 must be finite"),
        ({"z0": [1.0]}, "z0 must have 0 entries"),
        ({"sample_period": 1.5e-3}, "sample_period .* whole multiple of dt"),
        ({"sample_period": 0.01, "method": "dopri5"}, "sample_period"),
        ({"sample_period": 0.0}, "sample_period must be a finite number > 0"),
        ({"rtol": 0.0, "method": "dopri5"}, "rtol must be a finite number > 0"),
        ({"atol": -1.0, "method": "dopri5"}, "atol must be a finite number > 0"),
        ({"state_limit": 0.0}, "state_limit must be a finite number > 0"),
        ({"dt_min": 0.0}, "dt_min must be a finite number > 0"),
        ({"max_steps": 0}, "max_steps must be a positive integer"),
        ({"max_steps": 2.5}, "max_steps must be a positive integer"),
        ({"actuator": "dead zone"}, "actuator must be a spacerobot.Actuator"),
    ],
)
def test_bad_simulate_arguments_raise_config_error_naming_the_parameter(change, pattern) -> None:
    with pytest.raises(ConfigError, match=pattern):
        _run(**change)


def test_simulate_rejects_wrong_object_types_and_incompatible_parts() -> None:
    with pytest.raises(ConfigError, match=r"robot must be a spacerobot\.Robot"):
        simulate("robot", PD_PAPER, q0=Q0, t_final=1.0)
    with pytest.raises(ConfigError, match="controller must be"):
        simulate(ROBOT, "PD", q0=Q0, t_final=1.0)
    with pytest.raises(ConfigError, match="reference must be"):
        simulate(ROBOT, PD_PAPER, "sin", q0=Q0, t_final=1.0)
    with pytest.raises(ConfigError, match="kp has 2 entries"):
        simulate(ROBOT, PD([1.0, 1.0], [1.0, 1.0]), q0=Q0, t_final=1.0)
    with pytest.raises(ConfigError, match=r"t_final .* past the end of the sampled reference"):
        simulate(ROBOT, PD_PAPER, Sampled([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 1.0]), q0=Q0, t_final=4.0)


def test_unknown_simulate_keyword_raises_type_error_naming_it() -> None:
    with pytest.raises(TypeError, match="dtt"):
        _run(dtt=1e-3)


# -- results: files, tables, plots ---------------------------------------------------------------------------

def _assert_same_result(a: SimulationResult, b: SimulationResult) -> None:
    for name in ("t", "q", "dq", "z", "qd", "dqd", "ddqd", "v", "tau"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.status, a.status_time, a.message, a.stats, a.state_labels) == (
        b.status, b.status_time, b.message, b.stats, b.state_labels)
    assert json.dumps(a.meta, sort_keys=True) == json.dumps(b.meta, sort_keys=True)


def test_save_and_load_round_trip_is_exact(tmp_path) -> None:
    res = _run(record_dt=1e-3)
    path = res.save(tmp_path / "run.npz")
    _assert_same_result(res, SimulationResult.load(path))
    # a name without the suffix gets one
    assert res.save(tmp_path / "run2").name == "run2.npz"
    # a diverged run keeps its status, time and message
    bad = _run(state_limit=1.2, t_final=0.5)
    assert bad.status == "diverged"
    _assert_same_result(bad, SimulationResult.load(bad.save(tmp_path / "bad.npz")))


def test_round_trip_check_detects_a_changed_value(tmp_path) -> None:
    # negative control of the equality helper
    res = _run()
    loaded = SimulationResult.load(res.save(tmp_path / "run.npz"))
    q = np.array(loaded.q)  # a result's arrays are read-only: change a copy
    q[3, 1] = np.nextafter(q[3, 1], np.inf)
    loaded = dataclasses.replace(loaded, q=q)
    with pytest.raises(AssertionError):
        _assert_same_result(res, loaded)


def test_loading_a_missing_corrupt_or_foreign_file_raises_config_error(tmp_path) -> None:
    good = _run().save(tmp_path / "good.npz")
    data = good.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.npz").write_bytes(b"not a result file" * 10)
    np.savez(tmp_path / "foreign.npz", t=np.zeros(3))
    with np.load(good) as d:
        arrays = {k: d[k] for k in d.files}
    header = json.loads(str(arrays["header"]))
    np.savez(tmp_path / "other_format.npz", **{**arrays, "header": np.array(json.dumps({**header, "format": "x"}))})
    del header["status"]
    np.savez(tmp_path / "damaged_header.npz", **{**arrays, "header": np.array(json.dumps(header))})
    for name in ("missing", "truncated", "garbage", "foreign", "other_format", "damaged_header"):
        with pytest.raises(ConfigError):
            SimulationResult.load(tmp_path / f"{name}.npz")


def test_to_dataframe_has_one_column_per_signal_and_coordinate() -> None:
    res = _run(record_dt=0.01)
    df = res.to_dataframe()
    names = ["base", "joint1", "joint2"]
    expected = ["t"] + [f"{k}_{n}" for k in ("q", "dq", "qd", "dqd", "ddqd", "e", "de", "v", "tau") for n in names]
    assert list(df.columns) == expected
    assert len(df) == res.t.size
    np.testing.assert_array_equal(df["tau_joint2"].to_numpy(), res.tau[:, 2])
    np.testing.assert_array_equal(df["e_base"].to_numpy(), res.q[:, 0] - res.qd[:, 0])
    assert df.attrs["status"] == "ok"


@pytest.mark.parametrize("kind", ["tracking", "errors", "command", "states"])
def test_plot_returns_a_figure_for_each_kind(kind: str) -> None:
    from matplotlib.figure import Figure
    from matplotlib.pyplot import close

    fig = _run(record_dt=0.01).plot(kind)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == (1 if kind == "states" else 3)
    close(fig)


def test_plot_rejects_an_unknown_kind() -> None:
    with pytest.raises(ConfigError, match="kind must be one of"):
        _run(record_dt=0.01).plot("phase portrait")


# -- divergence ----------------------------------------------------------------------------------------------

def test_unstable_run_is_reported_as_diverged_not_raised() -> None:
    # PD gains far too stiff for dt = 1e-2: explicit RK4 blows up within the first steps
    res = simulate(ROBOT, PD(1e8, 1e4), q0=Q0, t_final=2.0, dt=1e-2, record_dt=1e-2)
    assert res.status == "diverged" and not res.ok
    assert 0.0 < res.status_time < 2.0
    assert res.message.startswith("diverged at t =")
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.dq))  # no garbage rows are returned
    assert res.t[-1] <= res.status_time
    # without the state limit the same run is caught when the state turns non-finite
    res_nan = simulate(ROBOT, PD(1e8, 1e4), q0=Q0, t_final=2.0, dt=1e-2, record_dt=1e-2, state_limit=1e300)
    assert res_nan.status == "diverged" and "non-finite" in res_nan.message
    with pytest.raises(SimulationError, match="diverged"):
        simulate(ROBOT, PD(1e8, 1e4), q0=Q0, t_final=2.0, dt=1e-2, record_dt=1e-2, raise_on_failure=True)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_state_limit_stops_the_run_with_status_time_and_cause(method: str) -> None:
    res = _run(state_limit=1.2, method=method)
    assert res.status == "diverged"
    assert "state_limit" in res.message
    # q0 = 1.5 rad already exceeds the limit: the run is reported at t = 0, with the initial record kept
    assert res.status_time == 0.0
    assert res.t.shape == (1,)
    # a limit first crossed during the run is reported when it is crossed
    later = _run(state_limit=1.6, method=method)
    assert later.status == "diverged" and 0.0 < later.status_time < 1.0
    # negative control: the same run with the default limit completes
    assert _run(method=method).ok


# -- batches -------------------------------------------------------------------------------------------------

def test_simulate_batch_equals_individual_runs_exactly() -> None:
    rng = np.random.default_rng(9)
    other_robot = ROBOT.replace(masses=[44.0, 4.4, 3.3])
    variants = [{"q0": rng.uniform(-1.5, 1.5, 3)} for _ in range(3)]
    variants += [{"q0": Q0, "robot": other_robot}, {"q0": Q0, "controller": PD.from_inertia(ROBOT, wn=3.0)},
                 {"q0": Q0, "dq0": [0.1, -0.2, 0.3], "actuator": Actuator()}]
    common = {"robot": ROBOT, "controller": PD_PAPER, "reference": SumOfSines.paper(), "t_final": 0.5,
              "dt": 1e-3, "record_dt": 1e-2, "actuator": Actuator.paper()}
    batch = simulate_batch(variants, **common)
    assert len(batch) == len(variants)
    assert batch.q.shape == (len(variants), 51, 3)
    assert batch.status == ("ok",) * len(variants)
    for i, var in enumerate(variants):
        single = simulate(**{**common, **var})
        _assert_same_result(single, batch[i])
        np.testing.assert_array_equal(batch.q[i], single.q)
        np.testing.assert_array_equal(batch.tau[i], single.tau)
    np.testing.assert_array_equal(batch.t, batch[0].t)
    lean = simulate_batch(variants, keep_results=False, **common)
    np.testing.assert_array_equal(lean.q, batch.q)
    assert len(lean.results) == 0


def test_simulate_batch_reports_a_diverged_member_without_spoiling_the_others() -> None:
    common = {"robot": ROBOT, "controller": PD_PAPER, "t_final": 0.5, "record_dt": 1e-2}
    batch = simulate_batch([{"q0": Q0}, {"q0": Q0, "controller": PD(1e8, 1e4)}], dt=1e-2, **common)
    assert batch.status == ("ok", "diverged")
    assert batch.n_recorded[0] == 51 and batch.n_recorded[1] < 51
    np.testing.assert_array_equal(batch.q[0], simulate(q0=Q0, dt=1e-2, **common).q)


def test_batch_table_holds_only_recorded_rows_and_works_without_per_run_results() -> None:
    common = {"robot": ROBOT, "controller": PD_PAPER, "t_final": 0.5, "record_dt": 1e-2, "dt": 1e-2}
    variants = [{"q0": Q0}, {"q0": Q0, "controller": PD(1e8, 1e4)}]
    batch = simulate_batch(variants, keep_results=False, **common)
    assert len(batch) == 2
    df = batch.to_dataframe()
    assert len(df) == int(batch.n_recorded.sum())
    assert set(df["status"]) == {"ok", "diverged"}
    first = df[df["run"] == 0]
    np.testing.assert_array_equal(first["e_joint2"].to_numpy(), batch.e[0, :, 2])
    single = simulate(q0=Q0, **common).to_dataframe()  # the same columns as a single run's table, in order
    assert [c for c in df.columns if c not in ("run", "status")] == list(single.columns)
    np.testing.assert_array_equal(first["dq_base"].to_numpy(), single["dq_base"].to_numpy())
    with pytest.raises(ConfigError, match="keep_results=False"):
        batch[0]


@pytest.mark.parametrize(
    ("variants", "pattern"),
    [
        ([], "non-empty list"),
        ({"q0": Q0}, "non-empty list"),
        ([{"q0": Q0}, {"q0": Q0, "dt": 2e-3}], "variant 1 differs"),
        ([{"q0": Q0}, {"q0": Q0, "t_final": 0.4}], "variant 1 differs"),
        ([{"q0": Q0}, {"q0": Q0, "controller": OpenLoop.zero()}], "variant 1 differs"),
        ([{"q0": Q0}, {"q0": np.zeros(4), "robot": ROBOT_N3, "controller": PD.from_inertia(ROBOT_N3)}],
         "variant 1 differs"),
        ([{"q0": Q0}, {"q0": np.zeros(4), "robot": ROBOT_N3}], "kp has 3 entries, the robot has 4"),
        ([{"q0": Q0}, {"q00": Q0}], "variant 1: unknown argument"),
        ([{"q0": [1.0, 1.0]}], "q0 must have 3 entries"),
    ],
)
def test_simulate_batch_rejects_inconsistent_variants(variants, pattern) -> None:
    with pytest.raises(ConfigError, match=pattern):
        simulate_batch(variants, robot=ROBOT, controller=PD_PAPER, t_final=0.5, dt=1e-3, record_dt=1e-2)


def test_simulate_batch_rejects_unknown_or_missing_common_arguments() -> None:
    with pytest.raises(ConfigError, match="unknown simulate_batch argument"):
        simulate_batch([{"q0": Q0}], robot=ROBOT, controller=PD_PAPER, t_final=0.5, speed=2)
    with pytest.raises(ConfigError, match="robot is required"):
        simulate_batch([{"q0": Q0}], controller=PD_PAPER, t_final=0.5)


# -- body positions ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3])
def test_body_positions_put_the_system_com_at_the_origin_and_respect_link_lengths(n: int) -> None:
    # measured residuals <= 4e-16 m; tolerance 1e-13 m
    rng = np.random.default_rng(70 + n)
    robot = Robot.paper() if n == 2 else Robot(**random_robot_parameters(rng, n))
    qs = rng.uniform(-np.pi, np.pi, (40, robot.n_dof))
    pos = robot.body_positions(qs)  # a trajectory: leading axis kept
    assert pos.com.shape == (40, n + 1, 2) and pos.joints.shape == (40, n, 2) and pos.end_effector.shape == (40, 2)
    np.testing.assert_allclose(np.einsum("i,tia->ta", robot.masses, pos.com), 0.0, atol=1e-13)
    L, d = robot.lengths, robot.com_offsets
    # base CoM to joint 1: a0 = l0 - d0; joint i to joint i+1: l_i; last joint to end effector: l_n
    np.testing.assert_allclose(np.linalg.norm(pos.joints[:, 0] - pos.com[:, 0], axis=-1), L[0] - d[0], atol=1e-13)
    for i in range(1, n):
        np.testing.assert_allclose(np.linalg.norm(pos.joints[:, i] - pos.joints[:, i - 1], axis=-1), L[i],
                                   atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(pos.end_effector - pos.joints[:, -1], axis=-1), L[-1], atol=1e-13)
    # link i's CoM lies d_i from joint i, along the link (towards the next joint or the end effector)
    distal = np.concatenate([pos.joints[:, 1:], pos.end_effector[:, None]], axis=1)
    for i in range(1, n + 1):
        np.testing.assert_allclose(np.linalg.norm(pos.com[:, i] - pos.joints[:, i - 1], axis=-1), d[i], atol=1e-13)
        np.testing.assert_allclose(pos.joints[:, i - 1] + d[i] / L[i] * (distal[:, i - 1] - pos.joints[:, i - 1]),
                                   pos.com[:, i], atol=1e-13)
    # a single configuration gives the same as the first row of the trajectory
    one = robot.body_positions(qs[0])
    np.testing.assert_allclose(one.com, pos.com[0], atol=0)


def test_body_positions_reject_wrong_shapes_and_differ_for_the_other_base_geometry() -> None:
    with pytest.raises(ConfigError, match="q must have 3 entries"):
        ROBOT.body_positions(np.zeros((5, 2)))
    q = np.array([0.3, 0.2, -0.5])
    other = Robot.paper(base_com_to_joint1="l0").body_positions(q)
    # negative control: a0 = 1 m instead of 0.5 m moves joint 1 away from the base CoM
    a = np.linalg.norm(other.joints[0] - other.com[0])
    assert a == pytest.approx(1.0, abs=1e-13)
    assert np.linalg.norm(ROBOT.body_positions(q).joints[0] - ROBOT.body_positions(q).com[0]) == pytest.approx(0.5)


def test_package_exports_what_the_readme_example_uses() -> None:
    for name in ("Robot", "PD", "SumOfSines", "Actuator", "simulate", "simulate_batch", "ConfigError"):
        assert hasattr(sr, name)


# -- driver/simulate defects found by this suite, now fixed (kept as regressions) -------------------------

def test_rk4_run_reaches_t_final_when_record_dt_does_not_divide_it() -> None:
    res = simulate(ROBOT, PD_PAPER, q0=Q0, t_final=1.0, dt=1e-3, record_dt=0.3)
    np.testing.assert_allclose(res.t, [0.0, 0.3, 0.6, 0.9, 1.0], rtol=0, atol=1e-12)  # and a last record at t_final
    assert res.stats["n_steps"] == 1000


@pytest.mark.parametrize("override", [{"state_limit": 1.2}, {"max_steps": 3, "method": "dopri5"}])
def test_simulate_batch_honours_per_variant_solver_settings(override) -> None:
    common = {"robot": ROBOT, "controller": PD_PAPER, "t_final": 0.5, "record_dt": 1e-2}
    method = override.get("method", "rk4")
    variants = [{"q0": Q0, "method": method}, {"q0": Q0, **override}]
    batch = simulate_batch(variants, **common)
    assert batch.status[0] == "ok"
    single = simulate(q0=Q0, **{**common, **override})
    assert single.status != "ok"  # the override matters on its own
    assert batch.status[1] == single.status


def test_batch_rows_after_a_run_stopped_are_nan_not_perfect_tracking() -> None:
    common = {"robot": ROBOT, "controller": PD_PAPER, "t_final": 0.5, "record_dt": 1e-2, "dt": 1e-2}
    batch = simulate_batch([{"q0": Q0}, {"q0": Q0, "controller": PD(1e8, 1e4)}], keep_results=False, **common)
    k = int(batch.n_recorded[1])
    assert batch.status[1] == "diverged" and 0 < k < batch.t.shape[0]
    for arr in (batch.q, batch.dq, batch.qd, batch.v, batch.tau, batch.e):
        assert np.all(np.isnan(arr[1, k:])) and np.all(np.isfinite(arr[0]))  # stopped rows NaN, full run finite
    assert np.all(np.isfinite(batch.q[1, :k]))


@pytest.mark.parametrize("kw", [{"method": "rk4", "dt": 1e-3, "record_dt": 0.03},
                                {"method": "rk4", "dt": 0.01, "t_final": 0.07},
                                {"method": "dopri5", "record_dt": 0.03}, {"method": "dopri5"}])
def test_record_times_are_the_drivers_bit_for_bit(kw) -> None:
    res = simulate(ROBOT, PD_PAPER, q0=Q0, **{"t_final": 1.0, **kw})
    planned = sr.SolverOptions.from_keywords(**{"t_final": 1.0, **kw}).record_times()
    assert res.ok and np.array_equal(res.t, planned)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_the_batch_grid_is_the_planned_one_even_when_every_run_stopped_early(method) -> None:
    """Both runs diverge: the shared grid must still be every planned record time (it held zeros after the
    longest run's last record), and each run's recorded times are a prefix of it."""
    common = {"robot": ROBOT, "controller": OpenLoop(offset=[50.0, 0.0, 0.0]), "t_final": 2.0, "dt": 1e-3,
              "state_limit": 3.0, "method": method}
    batch = simulate_batch([{"q0": [0.0, 0.0, 0.0]}, {"q0": [1.0, 0.0, 0.0]}], **common)
    assert all(s == "diverged" for s in batch.status) and batch.n_recorded.max() < batch.t.shape[0]
    full = simulate(q0=[0.0, 0.0, 0.0], **{**common, "state_limit": 1e9})  # the same grid, run to the end
    assert full.ok and np.array_equal(batch.t, full.t)
    assert np.all(np.diff(batch.t) > 0) and batch.t[-1] == 2.0
    for r in range(2):
        k = int(batch.n_recorded[r])
        assert np.array_equal(batch[r].t, batch.t[:k])


def test_status_is_an_exported_string_enum_that_includes_internal_error() -> None:
    from spacerobot import Status

    res = simulate(ROBOT, PD_PAPER, q0=Q0, t_final=0.1)
    assert res.status is Status.OK and res.status == "ok" and isinstance(res.status, str)
    assert {s.value for s in Status} == {"ok", "diverged", "left the funnel", "step size too small",
                                         "too many steps", "internal error"}
    assert Status("internal error") is Status.INTERNAL


def test_open_loop_replace_changes_a_parameter_and_keeps_the_others() -> None:
    ol = OpenLoop(amplitude=[[1.0], [2.0], [0.0]], frequency=[[1.0], [2.0], [0.0]])
    ol2 = ol.replace(offset=[0.5, 0.0, 0.0])
    np.testing.assert_array_equal(ol2.amplitude, ol.amplitude)
    np.testing.assert_array_equal(ol2.offset, [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(ol2.profile.pack(3)[3:6], [0.5, 0.0, 0.0])
    with pytest.raises(ConfigError, match="unknown OpenLoop parameter"):
        ol.replace(gain=2.0)


def test_solver_options_replace_keeps_given_record_dt_and_dt_min_and_derives_defaults_again() -> None:
    given = sr.SolverOptions(t_final=10.0, dt=1e-3, record_dt=0.01, dt_min=1e-5)
    longer = given.replace(t_final=20.0)
    assert (longer.record_dt, longer.dt_min, longer.t_final) == (0.01, 1e-5, 20.0)
    assert given.replace(dt=2e-3).record_dt == 0.01
    derived = sr.SolverOptions(t_final=10.0, dt=1e-3)  # record_dt 1 ms, dt_min dt/1024: both derived
    coarse = derived.replace(dt=0.01)
    assert coarse.record_dt == 0.01 and coarse.dt_min == 0.01 / 1024  # derived again from the new dt
    assert derived.replace(method="dopri5").dt_min == 1e-12 * 10.0
    assert derived.replace(t_final=0.0005, dt=0.0005).record_dt == 0.0005  # capped at the new t_final
    assert coarse.replace(t_final=20.0).dt_min == 0.01 / 1024  # still derived after two replaces
    assert given == sr.SolverOptions(t_final=10.0, dt=1e-3, record_dt=0.01, dt_min=1e-5)  # equality by value


@pytest.mark.parametrize(("t_final", "dt"), [(1000.0, 1.0000004e-3), (50.0, 1.00000003e-5)])
def test_a_dt_that_divides_t_final_only_to_a_fraction_of_a_step_is_refused_for_long_runs(t_final, dt) -> None:
    """The check allowed 1e-6 steps per step: from 1e6 steps on, any dt passed, and a 1000 s run ended at
    1000.0004 s while its status_time said 1000 (found by a user probe). Negative control: the exact dt of the same
    length of run is accepted, from a scenario file too."""
    from spacerobot import scenarios

    with pytest.raises(sr.ConfigError, match=r"t_final = .* must be a whole multiple of dt"):
        sr.SolverOptions(t_final=t_final, dt=dt)
    with pytest.raises(sr.ConfigError, match=r"solver\.t_final: .* must be a whole multiple of solver\.dt"):
        scenarios.load_shipped("pd", overrides=[f"solver.t_final={t_final}", f"solver.dt={dt!r}"])
    assert sr.SolverOptions(t_final=3.0, dt=np.float32(1e-3)).dt == np.float32(1e-3)  # a float32 step's rounding
    exact = 1e-3 if dt > 1e-4 else 1e-5
    assert sr.SolverOptions(t_final=t_final, dt=exact).t_final == t_final
    scenarios.load_shipped("pd", overrides=[f"solver.t_final={t_final}", f"solver.dt={exact!r}"])


@pytest.mark.parametrize(("value", "why"), [
    (np.array([44.0 + 1j, 4.8, 3.6]), "a complex array"),
    ([np.complex128(44.0), 4.8, 3.6], "a complex number entry"),
    (np.ma.masked_array([44.0, 4.8, 3.6], mask=[False, True, False]), "a masked array with masked entries"),
    (np.array([44.0, 4.8, True], dtype=object), "a boolean entry"),
])
def test_complex_and_masked_numbers_are_refused_not_cut_to_their_real_or_raw_values(value, why) -> None:
    """NumPy turns a complex array into its real part (a ComplexWarning only) and ignores a mask: a robot, a gain,
    q0 or t_final took a value the user did not give (found by a user probe). Negative controls: a real array and
    a masked array without masked entries are taken as they are."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way
        with pytest.raises(sr.ConfigError, match=f"masses must be a number or a list of numbers, got .*\\({why}\\)"):
            ROBOT.replace(masses=value)
        with pytest.raises(sr.ConfigError, match=f"\\({why}\\)"):
            sr.PD(kp=value, kd=1.0)
        with pytest.raises(sr.ConfigError, match=f"q0 .*\\({why}\\)"):
            simulate(ROBOT, PD_PAPER, q0=value, t_final=0.01)
    with pytest.raises(sr.ConfigError, match=r"t_final must be a number, got .* \(a complex number\)"):
        simulate(ROBOT, PD_PAPER, q0=Q0, t_final=np.complex128(0.01))
    with pytest.raises(sr.ConfigError) as info:
        ROBOT.replace(masses=value)
    assert "\n" not in str(info.value)  # one line
    np.testing.assert_array_equal(ROBOT.replace(masses=np.array([44.0, 4.8, 3.6])).masses, [44.0, 4.8, 3.6])
    unmasked = np.ma.masked_array([44.0, 4.8, 3.6], mask=[False, False, False])
    np.testing.assert_array_equal(ROBOT.replace(masses=unmasked).masses, [44.0, 4.8, 3.6])


def test_a_run_or_a_campaign_too_big_for_the_memory_is_refused_before_it_starts(monkeypatch) -> None:
    """A 1e5 s run recorded every 1 ms needs 33 GiB: it failed with a bare MemoryError (CLI: internal error, exit 3)
    after allocating, and a campaign of 1e9 runs grew to 2 GB with no message and ignored Ctrl-C (found by a user
    probe). The sizes are known before any work, so they are refused in one line. The available memory is fixed
    here (1 GiB) so that the test does not depend on the machine; negative controls: a run and a campaign that
    fit, and no check where the system does not say (None)."""
    from spacerobot import _memory, campaigns

    monkeypatch.setattr(_memory, "available_bytes", lambda: 2**30)
    with pytest.raises(sr.ConfigError, match=r"recording 4,000,001 samples of 6 states \(t_final = 4000 s every "
                                             r"record_dt = 0\.001 s\) would need about 1\.31 GiB of memory, more "
                                             r"than the 1 GiB available on this machine; raise record_dt"):
        simulate(ROBOT, PD_PAPER, q0=Q0, t_final=4000.0, record_dt=1e-3)
    with pytest.raises(sr.ConfigError, match=r"for each of 120 runs would need about 1\.77 GiB"):  # results kept
        sr.simulate_batch([{"q0": Q0}] * 120, robot=ROBOT, controller=PD_PAPER, t_final=30.0, record_dt=1e-3)
    with pytest.raises(sr.ConfigError, match=r"for each of 120 runs would need about 1\.18 GiB"):
        sr.simulate_batch([{"q0": Q0}] * 120, robot=ROBOT, controller=PD_PAPER, t_final=30.0, record_dt=1e-3,
                          keep_results=False)
    assert simulate(ROBOT, PD_PAPER, q0=Q0, t_final=1.0).status == "ok"  # 0.35 MB
    raw = tomllib.loads(campaigns.shipped_campaign_text("mbft_uncertain"))
    with pytest.raises(sr.ConfigError, match=r"runs: 1,000,000,000 runs \(the table of their results\) would need"):
        campaigns.from_dict({**raw, "runs": 10**9})
    assert campaigns.from_dict({**raw, "runs": 1000}).runs == 1000
    monkeypatch.setattr(_memory, "available_bytes", lambda: None)
    assert campaigns.from_dict({**raw, "runs": 10**9}).runs == 10**9  # unknown: not checked


@pytest.mark.parametrize(("solver", "said"), [
    ({"method": "dopri5", "rtol": 0.5}, r"rtol = 0\.5 must be between 1e-13 .* and 0\.1"),
    ({"method": "dopri5", "rtol": 1e-200}, r"rtol = 1e-200 must be between"),
    ({"dt": 1e-320, "t_final": 1e-318}, r"dt = .* s is below 1e-12 s"),
    ({"dt": 1e-7, "t_final": 1e5}, r"t_final / dt = 1e\+12 rk4 steps, more than 1e\+11"),
    ({"dt": 1e-3, "dt_min": 1e-2}, r"dt_min = 0\.01 must not exceed dt = 0\.001"),
], ids=["rtol-0.5", "rtol-1e-200", "dt-denormal", "rk4-1e12-steps", "dt_min-above-dt"])
def test_solver_settings_that_cannot_give_a_meaningful_run_are_refused(solver, said) -> None:
    """rtol = 0.5 let a stable loop report "diverged", 1e-200 a non-finite derivative that does not exist; a
    denormal dt was an OverflowError (CLI: internal error); 1e12 rk4 steps was accepted silently; dt_min > dt was
    accepted from Python though a scenario file refuses it (found by a user probe)."""
    with pytest.raises(sr.ConfigError, match=said):
        simulate(ROBOT, PD_PAPER, q0=Q0, **{"t_final": 1.0, **solver})


def test_the_solver_bounds_themselves_are_accepted() -> None:
    """Negative control of the refusals above: the limits are inclusive and a typical tolerance runs."""
    for rtol in (1e-13, 0.1, 1e-6):
        sr.SolverOptions(t_final=1.0, method="dopri5", rtol=rtol)
    sr.SolverOptions(t_final=1.0, dt=1e-12, method="dopri5")
    sr.SolverOptions(t_final=100.0, dt=1e-9)  # 1e11 steps: planned, not run
    sr.SolverOptions(t_final=1.0, dt=1e-3, dt_min=1e-3)
    assert simulate(ROBOT, PD_PAPER, q0=Q0, t_final=0.2, method="dopri5", rtol=0.1, atol=1e-6).status == "ok"


def test_a_scenario_file_names_the_key_of_a_refused_rtol() -> None:
    from spacerobot import scenarios

    with pytest.raises(sr.ConfigError, match=r"solver\.rtol: 0\.5 must be between 1e-13 and 0\.1"):
        scenarios.load_shipped("pd", overrides=['solver.method="dopri5"', "solver.rtol=0.5", "solver.atol=1e-8"])
    scenarios.load_shipped("pd", overrides=['solver.method="dopri5"', "solver.rtol=0.1", "solver.atol=1e-8"])


def test_a_lost_positive_definiteness_says_whether_the_step_or_the_robot_is_to_blame() -> None:
    """A 50-link arm under MBFT at dt = 1e-4 ran its angles to 1e15 within one RK4 step, and the run said only "the
    mass matrix lost positive definiteness", though the arm's mass matrix is fine (found by a user probe). The
    message now says it is positive definite at the last record, so the step is to blame; the independent check
    is the mass matrix's smallest eigenvalue there (0.38 > 0)."""
    n = 50
    arm = sr.Robot(masses=[40.0] + [4.0] * n, inertias=[16.67] + [1.5] * n, lengths=[1.0] * (n + 1),
                   com_offsets=[0.5] * (n + 1))
    res = simulate(arm, sr.MBFT.paper(arm), q0=[0.1] * (n + 1), t_final=0.01, dt=1e-4, record_dt=1e-4)
    assert res.status == "diverged"
    assert "the mass matrix lost positive definiteness; it is positive definite at the last record (t = 0.0001 s)" \
        in res.message and "try a smaller dt" in res.message
    assert np.linalg.eigvalsh(arm.mass_matrix(res.q[-1])).min() > 0.1
    other = simulate(ROBOT, sr.PD(kp=1e8, kd=1e7), q0=[0.3, 0.2, 0.1], t_final=0.5, dt=1e-2, state_limit=1e300)
    assert other.status == "diverged" and "positive definite" not in other.message  # another cause: no hint
