"""Robots of any size from scenario files: the shipped 1-, 4- and 6-link examples load, run and keep the claims of
their descriptions; `spacerobot run` writes figures with one panel per coordinate and tables with one column per
coordinate; results round-trip for any n; scalar gains broadcast, per-coordinate gains of the wrong length are
one-line errors; presets and sampled references work from TOML."""

from __future__ import annotations

import copy
import json
import os
import re
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot import scenarios
from spacerobot.control import gains
from spacerobot.errors import ConfigError
from spacerobot.experiments import check_funnel, run_names
from spacerobot.metrics import compute_metrics
from spacerobot.plotting import Curve, error_figure, torque_figure, tracking_figure
from spacerobot.result import SimulationResult, coordinate_names

EXAMPLES = sorted(n for n in set(scenarios.shipped_names()) - set(run_names()) if n.startswith("arm"))  # robots
LINKS = {1: ("arm1_pd", "arm1_mbft", "arm1_nnft_strong"), 4: ("arm4_pd", "arm4_mbft", "arm4_nnft_strong"),
         6: ("arm6_pd", "arm6_mbft", "arm6_nnft_strong")}
ENV = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1"}


def raw(name: str) -> dict:
    return tomllib.loads(scenarios.shipped_text(name))


def cli_run(name: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """``python -m spacerobot.cli run NAME --out OUT``, as a user would type it."""
    return subprocess.run([sys.executable, "-m", "spacerobot.cli", "run", name, "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=600, env=ENV, check=False)


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", path
    return struct.unpack(">II", data[16:24])


# -- the shipped examples -----------------------------------------------------------------------------------------
def test_there_is_a_pd_mbft_and_nnft_example_for_1_4_and_6_links_and_an_environment_one():
    assert sorted(EXAMPLES) == sorted([*sum(LINKS.values(), ()), "arm4_environment"])
    for n, names in LINKS.items():
        for name in names:
            sc = scenarios.load_shipped(name)
            assert sc.robot.n_dof == n + 1 and sc.q0.shape == (n + 1,)
            assert "made-up but plausible" in sc.description  # the file says so
    assert not set(EXAMPLES) & set(run_names())  # the paper's reproduction does not run them


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_example_runs_and_keeps_the_claims_of_its_description(name):
    sc = scenarios.load_shipped(name)
    res = sc.simulate()
    assert res.ok, res.message
    m = sc.robot.n_dof
    assert res.names == coordinate_names(m) == ["base"] + [f"joint{i}" for i in range(1, m)]
    rm = compute_metrics(res, run=name, funnel=check_funnel(sc), t_final=sc.solver.t_final)
    inside = rm.values("in_funnel_after_ts").astype(bool)
    if sc.controller_type in ("mbft", "nnft"):  # "Measured: inside the funnel after Ts on every coordinate"
        assert inside.all(), (name, inside)
        assert rm.values("rmse_after_ts").max() < 5e-3
    else:  # PD, as its description says: the outer joints leave the paper's funnel (joint1 too on the 1-link arm)
        k = 1 if m == 2 else 2
        assert inside[:k].all() and not inside[k:].any(), (name, inside)


def test_the_pd_examples_use_the_inertia_scaled_preset_of_their_nominal_arm():
    for n in LINKS:
        sc = scenarios.load_shipped(f"arm{n}_pd")
        assert sc.raw["controller"]["preset"] == "default"
        nominal = sr.Robot(**sc.raw["controller"]["nominal"])
        kp, kd = gains.pd_gains(nominal)
        np.testing.assert_array_equal(sc.controller.kp, kp)
        np.testing.assert_array_equal(sc.controller.kd, kd)
        assert not np.allclose(kp, gains.pd_gains(sc.robot)[0])  # designed for the nominal arm, not the plant


def test_the_nnft_examples_are_nnft_strong_sized_to_their_nominal_arm():
    for n in LINKS:
        sc = scenarios.load_shipped(f"arm{n}_nnft_strong")
        c = sc.raw["controller"]
        assert c["preset"] == "strong" and not {"K1", "K2", "K3", "K4"} & set(c)
        nominal = sr.Robot(**c["nominal"])
        want = sr.NNFT.strong(nominal, funnel=sr.Funnel(**c["funnel"]), network=sr.RBFNetwork(**c["network"]))
        np.testing.assert_array_equal(sc.controller.pack(n + 1), want.pack(n + 1))
        b = np.asarray(sc.raw["actuator"]["dead_zone"]["b_right"])
        assert np.all(sc.controller.gains(n + 1)[2] > b)  # K3 above every actuator's dead zone, as stated


# -- the CLI: figures with n + 1 panels, tables with n + 1 columns ----------------------------------------------------
def _check_run_folder(out: Path, name: str, m: int, figures: bool = True) -> SimulationResult:
    res = SimulationResult.load(out / "result.npz")
    assert res.n_dof == m and res.names == coordinate_names(m)
    metrics = json.loads((out / "metrics.json").read_text())["runs"][name]
    assert list(metrics["joints"]) == coordinate_names(m)  # the table: one column per coordinate
    rows = (out / "metrics.csv").read_text().strip().splitlines()
    assert [r.split(",")[2] for r in rows[1:]] == coordinate_names(m)
    figs = out / "figures"
    if not figures:  # a run with --no-figures: the rest of the folder is the same, and no figure was drawn
        assert not figs.exists() and json.loads((out / "run.json").read_text())["figures"] == []
        return res
    panels = {"tracking": m, "torque": m, "errors": 2 * m}  # errors: each coordinate and its zoom on the funnel
    for stem, count in panels.items():
        svg = (figs / f"{stem}.svg").read_text()
        assert len(re.findall(r'<g id="axes_\d+">', svg)) == count, stem
        _, h = png_size(figs / f"{stem}.png")
        assert h == round((2.1 * m + 0.9) * 110), (stem, h)  # one 2.1-inch row per coordinate (plotting.py)
        assert (figs / f"{stem}.png").stat().st_size > 20_000
    # the same figure functions the CLI calls, on the saved result: one panel per coordinate, named
    curve = Curve(res, "run")
    fig = tracking_figure([curve])
    assert [a.get_ylabel() for a in fig.axes] == [f"{c} angle [rad]" for c in coordinate_names(m)]
    assert len(torque_figure(curve).axes) == m
    sc = scenarios.load(out / "scenario.toml")
    assert len(error_figure([curve], check_funnel(sc)).axes) == 2 * m
    return res


@pytest.mark.parametrize(("name", "m"), [("arm4_mbft", 5), ("arm6_nnft_strong", 7)])
def test_a_4_and_a_6_link_scenario_run_from_the_cli_with_n_plus_1_panels_and_columns(tmp_path, name, m):
    out = tmp_path / name
    p = cli_run(name, out)
    assert p.returncode == 0, p.stderr[-2000:]
    header = next(line for line in p.stdout.splitlines() if "metric" in line)
    assert re.findall(r"base|joint\d+", header) == coordinate_names(m)  # the printed table
    res = _check_run_folder(out, name, m)
    if name.startswith("arm6_nnft"):
        assert (out / "figures" / "weights.png").is_file() and res.weights().shape[2] == m


def test_the_4_link_run_with_disturbance_noise_and_a_sampled_controller_runs_from_the_cli(tmp_path):
    out = tmp_path / "env"
    p = cli_run("arm4_environment", out, "--no-figures")  # arm4_mbft checks a 4-link run's figures
    assert p.returncode == 0, p.stderr[-2000:]
    assert "environment: band_limited disturbance" in p.stdout and "input delay 1 sample" in p.stdout
    res = _check_run_folder(out, "arm4_environment", 5, figures=False)
    env = res.meta["environment"]
    assert env["delay_samples"] == 1 and env["noise"]["seed"] == 7 and env["disturbance"]["kind"] == "band_limited"
    assert res.meta["settings"]["sample_period"] == 0.002
    assert json.loads((out / "run.json").read_text())["environment"].startswith("band_limited disturbance")
    # the run folder's scenario.toml is the scenario as run: it loads and has the same environment
    again = scenarios.load(out / "scenario.toml")
    assert again.environment is not None and again.environment.to_dict() == env
    show = subprocess.run([sys.executable, "-m", "spacerobot.cli", "show", "arm4_environment"], capture_output=True,
                          text=True, env=ENV, check=False, timeout=120)
    assert "[environment.disturbance]" in show.stdout and "[environment.noise]" in show.stdout


# -- results round-trip for any n ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["arm1_nnft_strong", "arm4_environment", "arm6_mbft"])
def test_simulation_result_files_round_trip_for_any_number_of_links(tmp_path, name):
    sc = scenarios.load_shipped(name)
    m = sc.robot.n_dof
    res = sc.simulate(t_final=0.5)
    back = SimulationResult.load(res.save(tmp_path / "r.npz"))
    assert back.names == res.names == coordinate_names(m)
    for key in ("t", "q", "dq", "qd", "dqd", "ddqd", "v", "tau", "z"):
        a, b = getattr(res, key), getattr(back, key)
        assert a.shape == b.shape and a.shape[0] == res.t.shape[0], key
        np.testing.assert_array_equal(a, b, err_msg=key)
    assert back.q.shape[1] == m and back.z.shape[1] == res.z.shape[1]
    assert (back.status, back.status_time, back.stats, back.state_labels) == (res.status, res.status_time,
                                                                                 res.stats, res.state_labels)
    assert json.dumps(back.meta, sort_keys=True) == json.dumps(res.meta, sort_keys=True)
    assert sr.Robot(**back.meta["robot"]) == sc.robot
    assert [c for c in back.to_dataframe().columns if c.startswith("q_")] == [f"q_{c}" for c in coordinate_names(m)]
    if sc.controller_type == "nnft":
        assert back.weights().shape == (res.t.shape[0], 5, m)
    # negative control: the comparison sees a changed sample
    q = back.q.copy()
    q[-1, -1] += 1e-12
    assert not np.array_equal(q, res.q)


# -- scalar gains ----------------------------------------------------------------------------------------------------
#: every built-in controller type: a shipped scenario and its per-coordinate gains
GAIN_KEYS = {"pd": ("pd", ("kp", "kd")), "smc": ("smc", ("lam", "ks", "k_sw")),
             "mbft": ("mbft", ("K1", "K2", "K3", "K4")), "nnft": ("nnft_strong_case1", ("K1", "K2", "K3", "K4",
                                                                                     "gamma")),
             "pnn": ("pnn", ("kd", "lam"))}


@pytest.mark.parametrize("ctype", list(GAIN_KEYS))
def test_a_scalar_gain_is_broadcast_to_every_coordinate_for_every_controller_type(ctype):
    name, keys = GAIN_KEYS[ctype]
    for key in keys:
        d = raw(name)
        as_list = copy.deepcopy(d)
        as_list["controller"][key] = [3.5, 3.5, 3.5]
        scalar = copy.deepcopy(d)
        scalar["controller"][key] = 3.5
        a, b = scenarios.from_dict(as_list), scenarios.from_dict(scalar)
        np.testing.assert_array_equal(a.controller.pack(3), b.controller.pack(3))  # the same controller
        assert b.raw["controller"][key] == 3.5 and "= 3.5\n" in b.to_toml()  # the writer keeps the scalar
        assert scenarios.loads(b.to_toml()).raw == b.raw
        other = copy.deepcopy(d)
        other["controller"][key] = 4.5  # negative control: another number, another controller
        assert not np.array_equal(scenarios.from_dict(other).controller.pack(3), b.controller.pack(3))


def test_a_scalar_gain_runs_bit_for_bit_like_the_written_out_vector():
    d = raw("arm4_mbft")
    full = copy.deepcopy(d)
    full["controller"]["K3"] = [1.0] * 5
    a = scenarios.from_dict(full).simulate(t_final=0.3)
    b = scenarios.load_shipped("arm4_mbft").simulate(t_final=0.3)  # K3 = 1.0 in the file
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)


@pytest.mark.parametrize("ctype", list(GAIN_KEYS))
def test_a_per_coordinate_gain_of_the_wrong_length_is_one_line_naming_the_key_and_both_lengths(ctype):
    name, keys = GAIN_KEYS[ctype]
    for key in keys:
        d = raw(name)
        d["controller"][key] = [1.0, 2.0]
        with pytest.raises(ConfigError) as info:
            scenarios.from_dict(d, source=f"{name}.toml")
        msg = str(info.value)
        assert msg == (f"{name}.toml: controller.{key}: must have 3 entries (one per coordinate: base, joint1, "
                       "joint2) or be one number for every coordinate, got 2 entries")


@pytest.mark.parametrize(("key", "value", "fragment"), [
    ("robot.inertias", [1.0, 1.0], "robot.inertias: must have 5 entries (one per body, base first, like "
                                   "robot.masses), got 2"),
    ("controller.nominal.lengths", [1.0] * 4, "controller.nominal.lengths: must have 5 entries"),
    ("controller.K4", [1.0] * 7, "controller.K4: must have 5 entries (one per coordinate: base, joint1, joint2, "
                                 "joint3, joint4) or be one number for every coordinate, got 7 entries"),
    ("controller.funnel.Ts", [5.0] * 3, "controller.funnel.Ts: must have 5 entries"),
    ("actuator.dead_zone.b_right", [2.0] * 4, "actuator.dead_zone.b_right: must have 5 entries"),
    ("initial_state.q0", [0.3] * 6, "initial_state.q0: must have 5 entries"),
    ("reference.offset", [0.0] * 2, "reference.offset: must have 5 entries"),
    ("reference.amplitude", [[0.5]] * 3, "reference.amplitude: must have 1 row (shared) or 5 rows"),
])
def test_every_length_check_of_a_4_link_file_names_the_key_and_both_lengths(key, value, fragment):
    d = raw("arm4_mbft")
    node = d
    *head, last = key.split(".")
    for part in head:
        node = node[part]
    node[last] = value
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(d, source="f.toml")
    msg = str(info.value)
    assert fragment in msg and "\n" not in msg, msg
    assert re.search(r"got \d+", msg)


def test_scalar_gains_can_be_indexed_by_set_which_expands_them():
    sc = scenarios.load_shipped("arm4_mbft", overrides=["controller.K3[4]=2.0"])
    assert sc.raw["controller"]["K3"] == [1.0, 1.0, 1.0, 1.0, 2.0]
    assert sc.controller.K3.tolist() == [1.0, 1.0, 1.0, 1.0, 2.0]
    with pytest.raises(ConfigError, match=r"index \[5\] is out of range, controller\.K3 has 5 entries"):
        scenarios.load_shipped("arm4_mbft", overrides=["controller.K3[5]=2.0"])
    with pytest.raises(ConfigError, match=r"solver\.t_final is a number"):  # negative control: not a broadcast key
        scenarios.load_shipped("arm4_mbft", overrides=["solver.t_final[0]=2.0"])


# -- presets -----------------------------------------------------------------------------------------------------------
def _pd_preset(**keys) -> dict:
    d = raw("arm4_pd")
    d["controller"] = {"type": "pd", "preset": "default", **keys}
    return d


def test_a_pd_preset_is_pd_default_of_its_design_robot_with_its_parameters():
    d = raw("arm4_pd")
    nominal = sr.Robot(**d["controller"]["nominal"])
    plant = sr.Robot(**d["robot"])
    sc = scenarios.from_dict(_pd_preset(nominal=d["controller"]["nominal"], wn=4.0, zeta=0.7))
    want = sr.PD.default(nominal, wn=4.0, zeta=0.7)
    np.testing.assert_array_equal(sc.controller.pack(5), want.pack(5))
    kp, kd = np.diag(nominal.mass_matrix(np.zeros(5))) * 16.0, np.diag(nominal.mass_matrix(np.zeros(5))) * 5.6
    np.testing.assert_allclose(sc.controller.kp, kp, rtol=1e-14)  # wn^2 diag D(0), 2 zeta wn diag D(0)
    np.testing.assert_allclose(sc.controller.kd, kd, rtol=1e-14)
    assert scenarios.scenario_notes(sc) == []
    # no [controller.nominal]: designed for the plant itself, and the notes say so
    own = scenarios.from_dict(_pd_preset())
    np.testing.assert_array_equal(own.controller.kp, gains.pd_gains(plant)[0])
    assert any("designs the pd gains for the plant [robot] itself" in n for n in scenarios.scenario_notes(own))
    assert scenarios.loads(own.to_toml()).raw == own.raw  # the preset, as written, round-trips


def test_explicit_gains_next_to_a_preset_override_the_presets_values():
    d = raw("arm4_pd")
    sc = scenarios.from_dict(_pd_preset(nominal=d["controller"]["nominal"], kd=3.0))
    nominal = sr.Robot(**d["controller"]["nominal"])
    np.testing.assert_array_equal(sc.controller.kp, gains.pd_gains(nominal)[0])  # from the preset
    assert sc.controller.kd.tolist() == [3.0] * 5  # overridden, broadcast
    # the strong NNFT preset with K3 given; a partial funnel changes only the keys it gives
    n = raw("nnft_strong_case1")
    n["controller"] = {"type": "nnft", "preset": "strong", "K3": 15.0, "funnel": {"Ts": 10.0}}
    ctrl = scenarios.from_dict(n).controller
    want = sr.NNFT.strong(K3=[15.0] * 3, funnel=sr.Funnel(Ts=10.0))
    np.testing.assert_array_equal(ctrl.pack(3), want.pack(3))
    assert ctrl.K4.tolist() == list(gains.STRONG_K4)


def test_presets_of_the_paper_reproduce_the_shipped_paper_scenarios():
    m = raw("mbft")
    m["controller"] = {"type": "mbft", "preset": "paper", "nominal": m["controller"]["nominal"]}
    np.testing.assert_array_equal(scenarios.from_dict(m).controller.pack(3),
                                  scenarios.load_shipped("mbft").controller.pack(3))
    n = raw("nnft_strong_case1")
    n["controller"] = {"type": "nnft", "preset": "strong"}
    np.testing.assert_array_equal(scenarios.from_dict(n).controller.pack(3),
                                  scenarios.load_shipped("nnft_strong_case1").controller.pack(3))
    s = raw("smc")
    s["controller"] = {"type": "smc", "preset": "default", "nominal": s["controller"]["nominal"], "lam": 3.0}
    smc = scenarios.from_dict(s).controller  # a changed lam re-derives ks, as SMC.default(nominal, lam=3) does
    np.testing.assert_allclose(smc.ks, gains.smc_ks(sr.Robot.paper(), 3.0), rtol=1e-15)


def test_a_preset_sized_for_another_robot_is_one_line_on_controller_preset_or_fits():
    n = raw("arm4_nnft_strong")
    n["controller"] = {"type": "nnft", "preset": "strong"}
    try:
        ctrl = scenarios.from_dict(n, source="f.toml").controller
    except ConfigError as exc:  # the preset's three-entry K3 on a 5-coordinate robot
        assert re.match(r"f\.toml: controller\.preset: NNFT\.strong: .*K\d has 3 entries, the robot has 5 "
                        r"coordinates", str(exc)), str(exc)
        n["controller"].update(K3=5.0, K4=20.0)  # giving the gains fixes it
        ctrl = scenarios.from_dict(n).controller
    ctrl.check_compatible(5)


@pytest.mark.parametrize(("controller", "fragment"), [
    ({"type": "pd", "preset": "fancy"}, "controller.preset: 'fancy' is not a preset of pd; choose one of default"),
    ({"type": "pd", "preset": 3}, "controller.preset: must be a string (one of default), got 3 (an integer)"),
    ({"type": "pd", "preset": "default", "wx": 1.0}, "controller.wx: unknown key (allowed here: type, preset, kp, "
                                                     "kd, nominal, wn, zeta)"),
    ({"type": "pd", "preset": "default", "wn": "fast"}, "controller.wn: must be a number or a list of numbers"),
    ({"type": "pd", "preset": "default", "kd": [1.0, 2.0]}, "controller.kd: must have 5 entries"),
    ({"type": "pd", "preset": "default", "zeta": -1.0}, "controller.zeta: must be a finite number > 0, got -1.0"),
    ({"type": "mbft", "preset": "paper"}, "controller.nominal: missing (required)"),
    ({"type": "pd", "kp": 1.0, "kd": 1.0, "nominal": {}}, "controller.nominal: unknown key"),  # only with a preset
])
def test_a_bad_preset_table_is_one_line_naming_the_key(controller, fragment):
    d = raw("arm4_pd")
    d["controller"] = controller
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(d, source="f.toml")
    msg = str(info.value)
    assert fragment in msg and "\n" not in msg, msg


# -- sampled references ----------------------------------------------------------------------------------------------
def _sampled(**reference) -> dict:
    d = raw("arm4_pd")
    d["reference"] = {"type": "sampled", **reference}
    return d


def test_a_sampled_reference_passes_through_its_table_and_broadcasts_a_flat_column():
    sc = scenarios.load_shipped("arm4_environment")
    ref = sc.reference
    r = sc.raw["reference"]
    want = sr.Sampled(r["times"], r["values"], bc_type="clamped")
    np.testing.assert_array_equal(ref.pack(5), want.pack(5))
    qd, dqd, _ = ref.evaluate(np.array(r["times"]), 5)
    np.testing.assert_allclose(qd, r["values"], atol=1e-12)  # the spline interpolates the table
    np.testing.assert_allclose(dqd[0], 0.0, atol=1e-12)  # clamped: starts at rest
    t = [0.0, 5.0, 10.0, 15.0, 20.0]
    flat = scenarios.from_dict(_sampled(times=t, values=[0.0, 0.2, 0.4, 0.2, 0.0])).reference
    qd, dqd, _ = flat.evaluate(np.array([7.5]), 5)
    assert np.all(qd == qd[0, 0]) and qd[0, 0] > 0.2  # the same on every coordinate
    natural = scenarios.from_dict(_sampled(times=t, values=[0.0, 0.2, 0.4, 0.2, 0.0], bc_type="natural"))
    assert abs(natural.reference.evaluate(np.array([0.0]), 5)[1][0, 0]) > 1e-3  # negative control: not at rest


@pytest.mark.parametrize(("reference", "fragment"), [
    ({"times": [0.0, 5.0, 10.0, 20.0], "values": [0.0, 0.1, 0.2]},
     "reference.values: must have one row per entry of reference.times (4), got 3 rows"),
    ({"times": [0.0, 5.0, 10.0, 20.0], "values": [[0.0, 0.0]] * 4},
     "reference.values[0]: must have 5 entries (one per coordinate: base, joint1, joint2, joint3, joint4) or 1"),
    ({"times": [0.0, 5.0, 10.0, 15.0], "values": [0.0] * 4},
     "reference: runs past the end of the reference: it ends at 15 s, solver.t_final = 20 s"),
    ({"times": [0.0, 10.0, 20.0], "values": [0.0] * 3}, "reference: a sampled reference needs at least 4 samples"),
    ({"times": [0.0, 10.0, 5.0, 20.0], "values": [0.0] * 4}, "reference.times: must be strictly increasing"),
    ({"times": [1.0, 5.0, 10.0, 20.0], "values": [0.0] * 4}, "reference.times: must start at or before t = 0 s"),
    ({"times": [0.0, 5.0, 10.0, 20.0], "values": [0.0] * 4, "bc_type": "periodic"}, "reference.bc_type: must be "
                                                                                      "one of"),
    ({"times": [0.0, 5.0, 10.0, 20.0]}, "reference.values: missing (required)"),
    ({"times": "0 to 20", "values": [0.0] * 4}, "reference.times: must be a list of numbers"),
])
def test_a_bad_sampled_reference_is_one_line_naming_the_key(reference, fragment):
    with pytest.raises(ConfigError) as info:
        scenarios.from_dict(_sampled(**reference), source="f.toml")
    msg = str(info.value)
    assert fragment in msg and "\n" not in msg, msg
