"""A user's controller, defined outside src/ (tests/user_controllers), runs through the public mechanism exactly
like a built-in one; every built-in controller goes through the same mechanism."""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import sys
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control import builtin_names, controller_class
from spacerobot.control.base import Controller

sys.path.insert(0, str(Path(__file__).parent / "user_controllers"))
from computed_torque import ComputedTorque, ComputedTorqueNumPy

ROBOT = sr.Robot.paper()
Q0 = [0.2, -0.1, 0.1]


def test_computed_torque_tracks_sin_t_on_the_exact_nominal_plant() -> None:
    res = sr.simulate(ROBOT, ComputedTorque(ROBOT), q0=Q0, t_final=10.0, dt=1e-3)
    assert res.ok
    after = res.t >= 5.0
    rmse = float(np.sqrt(np.mean(res.e[after] ** 2)))
    assert rmse <= 1e-6, rmse
    # negative control: a 20 % wrong nominal mass leaves a visible tracking error
    wrong = ComputedTorque(ROBOT.replace(masses=[48.0, 4.8, 3.6]), kp=4.0, kd=2.0)
    res_w = sr.simulate(ROBOT, wrong, q0=Q0, t_final=10.0, dt=1e-3)
    assert float(np.sqrt(np.mean(res_w.e[res_w.t >= 5.0] ** 2))) > 1e-4


def test_numpy_twin_gives_the_same_trajectory_to_rounding() -> None:
    kw = {"q0": Q0, "t_final": 2.0, "dt": 1e-3, "actuator": sr.Actuator.paper()}
    fast = sr.simulate(ROBOT, ComputedTorque(ROBOT), **kw)
    slow = sr.simulate(ROBOT, ComputedTorqueNumPy(ROBOT), **kw)
    assert fast.ok and slow.ok and fast.t.shape == slow.t.shape
    assert np.max(np.abs(fast.q - slow.q)) <= 1e-12
    assert np.max(np.abs(fast.tau - slow.tau)) <= 1e-9 * max(1.0, np.max(np.abs(fast.tau)))
    # negative control: another gain moves the trajectory far beyond that tolerance
    other = sr.simulate(ROBOT, ComputedTorqueNumPy(ROBOT, kp=26.0), **kw)
    assert np.max(np.abs(other.q - fast.q)) > 1e-6


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_user_controller_works_with_every_simulator_feature(method: str, tmp_path: Path) -> None:
    ctl = ComputedTorque(ROBOT)
    kw = {"q0": Q0, "t_final": 1.0, "dt": 1e-3, "method": method}
    if method == "rk4":
        kw["sample_period"] = 5e-3  # zero-order hold
    res = sr.simulate(ROBOT, ctl, **kw)
    assert res.ok and res.meta["controller"]["type"] == "computed_torque:ComputedTorque"
    path = res.save(tmp_path / "ct.npz")
    back = sr.SimulationResult.load(path)
    np.testing.assert_array_equal(back.q, res.q)
    assert len(res.to_dataframe()) == res.t.shape[0]
    batch = sr.simulate_batch([{"q0": Q0}, {"q0": [0.0, 0.0, 0.0]}], robot=ROBOT, controller=ctl, t_final=1.0,
                              dt=1e-3, method=method)
    np.testing.assert_array_equal(batch.q[0], sr.simulate(ROBOT, ctl, q0=Q0, t_final=1.0, dt=1e-3,
                                                          method=method).q)
    # divergence detection: an absurd gain blows up and is reported, not returned as a good run
    bad = sr.simulate(ROBOT, ComputedTorque(ROBOT, kp=1e9, kd=1.0), q0=Q0, t_final=1.0, dt=1e-2)
    assert bad.status == "diverged" and bad.status_time < 1.0


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_a_users_internal_state_is_integrated_with_the_plant_and_equals_the_quadrature_of_its_derivative(
        method: str) -> None:
    """A user's PID (tests/user_controllers/pid.py): its state z, declared with state_size, initial_state and
    state_labels and written only as dz = e, is the integral of the recorded error from z0, to quadrature accuracy
    (composite Simpson on the 1 ms records, independent of the simulator). Negative control: the same check without
    z0 fails by z0."""
    from pid import PID, PIDNumPy
    from scipy.integrate import cumulative_simpson

    z0 = np.array([0.01, -0.02, 0.03])
    kw = {"q0": Q0, "t_final": 3.0, "dt": 1e-3, "record_dt": 1e-3, "method": method}
    res = sr.simulate(ROBOT, PID(z0=z0), **kw)
    assert res.ok and res.z.shape == (res.t.shape[0], 3)
    assert res.state_labels == ("integral_e0", "integral_e1", "integral_e2")
    np.testing.assert_array_equal(res.z[0], z0)
    quad = cumulative_simpson(res.e, x=res.t, axis=0, initial=0.0)
    assert np.abs(res.z - z0 - quad).max() <= 1e-8  # measured 5e-10 with either integrator (|z| up to 0.17)
    assert np.abs(res.z - quad).max() >= 0.9 * np.abs(z0).min()  # the negative control: z0 is seen
    assert [c for c in res.to_dataframe().columns if c.startswith("integral")] == list(res.state_labels)
    if method == "rk4":  # the NumPy twin, state included
        slow = sr.simulate(ROBOT, PIDNumPy(z0=z0), **{**kw, "t_final": 0.5})
        fast = sr.simulate(ROBOT, PID(z0=z0), **{**kw, "t_final": 0.5})
        assert np.abs(slow.z - fast.z).max() <= 1e-12 and np.abs(slow.q - fast.q).max() <= 1e-12


def test_a_law_with_the_wrong_signature_is_a_one_line_error() -> None:
    from numba import njit

    @njit
    def bad_law(t, q, dq):  # three arguments instead of eleven
        return 0

    @dataclasses.dataclass(frozen=True, eq=False)
    class Bad(Controller):
        law = staticmethod(bad_law)

        def pack(self, m: int) -> np.ndarray:
            return np.zeros(1)

    with pytest.raises(sr.ConfigError, match="does not compile for the law signature") as info:
        sr.simulate(ROBOT, Bad(), q0=Q0, t_final=0.1)
    assert "\n" not in str(info.value)

    @dataclasses.dataclass(frozen=True, eq=False)
    class NoLaw(Controller):
        def pack(self, m: int) -> np.ndarray:
            return np.zeros(1)

    with pytest.raises(sr.ConfigError, match="has no law"):
        sr.simulate(ROBOT, NoLaw(), q0=Q0, t_final=0.1)


def test_controller_class_resolves_import_paths_and_reports_failures_in_one_line() -> None:
    assert controller_class("computed_torque:ComputedTorque") is ComputedTorque
    for name, pattern in [("no_such_module_xyz:Foo", "cannot import module"),
                          ("computed_torque:Missing", "has no 'Missing'"),
                          ("computed_torque:LAYOUT", "not a spacerobot Controller"),
                          ("fancy", "unknown controller type 'fancy'")]:
        with pytest.raises(sr.ConfigError, match=pattern) as info:
            controller_class(name)
        assert "\n" not in str(info.value)
    d = ComputedTorque(ROBOT, kp=[20.0, 25.0, 30.0]).to_dict()
    back = sr.controller_from_dict(d)
    assert isinstance(back, ComputedTorque) and back.nominal == ROBOT
    np.testing.assert_array_equal(back.pack(3), ComputedTorque(ROBOT, kp=[20.0, 25.0, 30.0]).pack(3))


@pytest.mark.parametrize("code", ["0", "None", "3"])
def test_a_module_that_calls_sys_exit_at_import_is_a_one_line_error(tmp_path: Path, monkeypatch, code: str) -> None:
    """A controller module whose top level ran sys.exit(0) made `spacerobot run` exit 0, printing and writing
    nothing (found by a user probe): SystemExit is not an Exception. Negative control: the same module without the
    call resolves to its class."""
    name = f"exits_here_{'none' if code == 'None' else code}"  # its own name: classes register as they are defined
    (tmp_path / f"{name}.py").write_text("import sys\nimport spacerobot as sr\n\n\nclass C(sr.Controller):\n"
                                            f"    pass\n\n\nsys.exit({code})\n", encoding="utf-8")
    (tmp_path / "stays_here.py").write_text("import spacerobot as sr\n\n\nclass C(sr.Controller):\n    pass\n",
                                            encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(sr.ConfigError, match=rf"importing module '{name}' called sys.exit\({code}\)") as info:
        controller_class(f"{name}:C")
    assert "\n" not in str(info.value)
    assert controller_class("stays_here:C").__name__ == "C"


def _user_folder(tmp_path: Path) -> Path:
    """A user's folder: the controller module ``my_controllers.py``, a scenario ``ct.toml`` naming it (the shipped
    pd scenario with its [controller] table replaced, as docs/custom-controllers.md says) and a campaign on it."""
    import tomllib

    from spacerobot import scenarios
    from spacerobot.scenarios.schema import dumps_toml

    home = tmp_path / "user"
    home.mkdir()
    (home / "my_controllers.py").write_text((Path(__file__).parent / "user_controllers" / "computed_torque.py")
                                            .read_text(encoding="utf-8"), encoding="utf-8")
    raw = tomllib.loads(scenarios.shipped_text("pd"))
    raw["controller"] = {"type": "my_controllers:ComputedTorque", "kp": 25.0, "kd": 10.0,
                         "nominal": {"masses": [40.0, 4.0, 3.0], "inertias": [16.67, 1.5, 1.5],
                                     "lengths": [1.0, 1.0, 1.0], "com_offsets": [0.5, 0.5, 0.5]}}
    raw["solver"]["t_final"] = 1.0
    (home / "ct.toml").write_text(dumps_toml(raw), encoding="utf-8")
    (home / "camp.toml").write_text('''schema_version = 1
name = "ct_uncertain"
title = "computed torque under mass uncertainty"
scenario = "ct.toml"
runs = 4
seed = 3
chunk_size = 2

[[parameter]]
path = "plant.masses"
distribution = "uniform"
low = -0.2
high = 0.2
mode = "relative"
''', encoding="utf-8")
    return home


def test_a_scenario_naming_a_module_of_the_working_folder_runs_through_the_cli_and_a_campaign(tmp_path, monkeypatch
                                                                                              ) -> None:
    """The console script, run from the folder that holds the user's module (docs/custom-controllers.md: "on
    PYTHONPATH or in the folder you run from"), imports it for `spacerobot run` and for a campaign's spawned
    workers. Negative control: from another folder the same file is a one-line error (exit 2)."""
    import json
    import os
    import subprocess

    import pandas as pd

    from spacerobot import campaigns, scenarios

    home = _user_folder(tmp_path)
    exe = Path(sys.executable).with_name("spacerobot")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
        return subprocess.run([str(exe), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
                              check=False)

    p = cli("run", "ct.toml", "--out", "r", cwd=home)
    assert p.returncode == 0, p.stderr
    assert json.loads((home / "r" / "run.json").read_text())["figures"] == ["tracking", "errors", "torque"]
    monkeypatch.syspath_prepend(str(home))  # the same scenario in this process gives the same run, bit for bit
    res = scenarios.load(home / "ct.toml").simulate()
    np.testing.assert_array_equal(sr.SimulationResult.load(home / "r" / "result.npz").q, res.q)

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    p = cli("run", str(home / "ct.toml"), "--no-figures", "--out", "r", cwd=elsewhere)
    assert p.returncode == 2 and not (elsewhere / "r").exists()
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot import module 'my_controllers'" in lines[0], p.stderr

    p = cli("campaign", "camp.toml", "--out", "c", "--workers", "2", cwd=home)
    assert p.returncode == 0, p.stderr
    table = pd.read_parquet(home / "c" / "runs")
    assert table["status"].tolist() == ["ok"] * 4 and table["run_id"].tolist() == [0, 1, 2, 3]
    assert campaigns.replay(home / "c", 3).reproduces  # a worker's row, simulated again in this process


def test_workers_that_cannot_import_the_users_module_fail_the_chunk_not_the_draws(tmp_path, monkeypatch) -> None:
    """A worker without the user's module (a Dask worker on another host, here a spawned process whose search path
    lacks the folder) stops the campaign with one line naming the module and the fix, and writes no shard; with the
    module available the same call then runs every chunk. Negative control: without the worker's check, the same
    failure made every row ``invalid``, as if the draws were at fault (evaluate_raws below)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from worker_setup import forget

    from spacerobot import campaigns
    from spacerobot.campaigns.run import WorkerSetupError, evaluate_raws
    from spacerobot.campaigns.variants import VariantPool

    home = _user_folder(tmp_path)
    monkeypatch.syspath_prepend(str(home))
    out = tmp_path / "camp"
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn, initializer=forget, initargs=(str(home),)) as blind:
        with pytest.raises(sr.ConfigError) as info:
            campaigns.run_campaign(home / "camp.toml", out, executor=blind, report=False)
        msg = str(info.value)
        assert "\n" not in msg and msg.startswith("chunk ") and "a worker on " in msg, msg
        assert "cannot import module 'my_controllers'" in msg and "PYTHONPATH" in msg, msg
        assert not list((out / "runs").glob("*.parquet"))
        raw = campaigns.campaign_spec(out).base_raw
        with pytest.raises(WorkerSetupError, match="cannot import module 'my_controllers'"):
            VariantPool(executor=blind).evaluate([dict(raw)])
        # the negative control: what a worker without the check made of a type it cannot import, a row
        absent = {**raw, "controller": {**raw["controller"], "type": "no_such_user_module:ComputedTorque"}}
        rows = evaluate_raws([absent])
        assert rows[0]["status"] == "invalid" and "cannot import module" in rows[0]["message"]
    res = campaigns.run_campaign(home / "camp.toml", out, workers=1, report=False)  # resumes: every chunk runs
    assert res.chunks_run == 2 and res.table["status"].tolist() == ["ok"] * 4


def test_workers_that_run_other_code_fail_the_chunk(tmp_path, monkeypatch) -> None:
    """A worker that imported the user's module before it was edited (a Dask worker kept from the last campaign;
    here a spawned process reused), or that runs another spacerobot, gave its old law's rows without a word, and
    the folder recorded the new module's fingerprint. The worker now compares its code with the parent's and the
    chunk fails in one line. Negative controls: the same pool before the edit, and fresh workers after it."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from spacerobot import campaigns
    from spacerobot._user_code import PACKAGE_KEY, running_code
    from spacerobot.campaigns.run import WorkerSetupError, require_same_code

    home = _user_folder(tmp_path)
    # a module name of this test's own: other tests import my_controllers from their folders into this process
    (home / "my_controllers.py").rename(home / "my_stale_controllers.py")
    ct = home / "ct.toml"
    ct.write_text(ct.read_text(encoding="utf-8").replace("my_controllers:", "my_stale_controllers:"), encoding="utf-8")
    monkeypatch.syspath_prepend(str(home))
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn) as kept:
        first = campaigns.run_campaign(home / "camp.toml", tmp_path / "before", executor=kept, report=False)
        assert first.table["status"].tolist() == ["ok"] * 4  # the same code on both sides: runs
        module = home / "my_stale_controllers.py"
        module.write_text(module.read_text(encoding="utf-8") + "\n# edited after the workers imported it\n",
                          encoding="utf-8")
        with pytest.raises(sr.ConfigError) as info:
            campaigns.run_campaign(home / "camp.toml", tmp_path / "after", executor=kept, report=False)
        msg = str(info.value)
        assert "\n" not in msg and "runs other code than this process: its my_stale_controllers.py differs" in msg, msg
        assert not list((tmp_path / "after" / "runs").glob("*.parquet"))
    res = campaigns.run_campaign(home / "camp.toml", tmp_path / "after", workers=1, report=False)  # fresh workers
    assert res.chunks_run == 2
    sc = campaigns.campaign_spec(tmp_path / "after").base
    require_same_code(running_code(sc))  # this process against itself
    with pytest.raises(WorkerSetupError, match="its spacerobot differs"):
        require_same_code({**running_code(sc), PACKAGE_KEY: "0" * 64})


def _builtin_controller_classes() -> list[type[Controller]]:
    """Every Controller subclass defined in a module of spacerobot.control (found by walking the package, not
    from any list the package keeps)."""
    import spacerobot.control as pkg

    found = []
    for info in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"spacerobot.control.{info.name}")
        for obj in vars(mod).values():
            if isinstance(obj, type) and issubclass(obj, Controller) and obj is not Controller \
                    and obj.__module__ == mod.__name__:
                found.append(obj)
    return found


def _example(cls: type[Controller]) -> Controller:
    for name in ("paper", "default"):
        maker = getattr(cls, name, None)
        if maker is not None:
            try:
                return maker(ROBOT)
            except TypeError:
                return maker()
    return cls()


def test_every_builtin_controller_is_reachable_through_the_public_mechanism() -> None:
    classes = _builtin_controller_classes()
    assert {c.__name__ for c in classes} >= {"PD", "OpenLoop", "MBFT", "NNFT", "SMC", "PNN"}
    assert sorted(c.type_name for c in classes) == builtin_names()
    for cls in classes:
        assert controller_class(cls.type_name) is cls  # the scenario name finds it
        ctl = _example(cls)
        back = sr.controller_from_dict(ctl.to_dict())  # and its description rebuilds it
        assert type(back) is cls
        res = sr.simulate(ROBOT, back, q0=[1.5, 1.0, 1.0], t_final=0.05, dt=1e-3, actuator=sr.Actuator.paper())
        assert res.status in ("ok", "left the funnel"), (cls.__name__, res.message)
        assert res.t.shape[0] > 1


def test_builtin_check_can_fail() -> None:
    """Negative control: a Controller subclass with no law is found by the walk but cannot run."""

    @dataclasses.dataclass(frozen=True, eq=False)
    class Orphan(Controller):
        def pack(self, m: int) -> np.ndarray:
            return np.zeros(1)

    with pytest.raises(sr.ConfigError, match="has no law"):
        sr.simulate(ROBOT, Orphan(), q0=[1.5, 1.0, 1.0], t_final=0.05)
