"""The `spacerobot` command line: help, list, show, run (valid, invalid, failing runs), reproduce --quick, exit
statuses, one-line errors without tracebacks, and whole-or-nothing output folders.

Runs and reproductions go through the installed console script in subprocesses (``cli``). Help texts, listings
and input errors, which end before anything is simulated, call the same ``main`` in this process
(``cli_here``, tests/cli_in_process.py: a subprocess costs ~1 s of imports per call); one of each still goes
through the console script, so that the in-process shortcut cannot hide a difference."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cli_in_process import cli as cli_here
from spacerobot import scenarios
from spacerobot.errors import ConfigError
from spacerobot.experiments import EXAMPLES, FIGURES, SETTINGS, STEP_STUDY_DTS, roles, run_names, step_study_name
from spacerobot.scenarios.schema import dumps_toml

EXE = Path(sys.executable).with_name("spacerobot")
ENV = {**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}


def cli(*args: str, cwd: Path | None = None, timeout: float = 300, env: dict[str, str] | None = None
        ) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env={**ENV, **(env or {})}, check=False)


def imported_modules(p: subprocess.CompletedProcess) -> set[str]:
    """The modules a process run with PYTHONPROFILEIMPORTTIME=1 imported (from its import-time lines)."""
    return {line.rsplit("|", 1)[1].strip() for line in p.stderr.splitlines() if line.startswith("import time:")}


def one_error_line(p: subprocess.CompletedProcess) -> str:
    """stderr must be exactly one line 'spacerobot: error: ...' and carry no traceback."""
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("spacerobot: error: "), lines[0]
    return lines[0]


def short_scenario(tmp_path: Path, name: str = "pd", **changes) -> Path:
    """A shipped scenario shortened to 0.5 s (plus changes given as dotted keys), written to a file."""
    raw = tomllib.loads(scenarios.shipped_text(name))
    raw["solver"]["t_final"] = 0.5
    for key, value in changes.items():
        node = raw
        parts = key.split("__")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = value
    path = tmp_path / f"{name}_short.toml"
    path.write_text(dumps_toml(raw))
    return path


def test_exe_is_the_installed_entry_point():
    assert EXE.is_file(), f"{EXE} missing: install the package (pip install -e .)"


@pytest.mark.parametrize("args", [["--help"], ["reproduce", "--help"], ["run", "--help"], ["list", "--help"],
                                  ["show", "--help"], ["-h"]])
def test_every_command_has_help_and_exits_zero(args):
    p = cli_here(*args)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("Usage: spacerobot")
    assert not p.stderr


def test_top_level_help_lists_the_four_commands():
    out = cli_here("--help").stdout
    for cmd in ("reproduce", "run", "list", "show"):
        assert cmd in out


def test_the_console_script_prints_the_same_help_and_the_same_one_line_error_as_main():
    """The in-process calls above and below stand for the console script: the same streams and exit status."""
    for args in (["--help"], ["run", "--help"], ["show", "nosuch"], ["run", "pd", "--set", "solver.t_final"]):
        sub, here = cli(*args), cli_here(*args)
        assert (sub.returncode, sub.stdout, sub.stderr) == (here.returncode, here.stdout, here.stderr), args
    assert here.returncode == 2 and one_error_line(here)


@pytest.mark.parametrize(("args", "command"), [
    (["--bogus"], "spacerobot"),
    (["run", "pd", "--bogus"], "spacerobot run"),
    (["campaign", "replay", "somewhere", "abc"], "spacerobot campaign replay"),
    (["campaign", "spec.toml", "--out", "o", "--workers", "0"], "spacerobot campaign run"),
    (["tune", "spec.toml", "--bogus"], "spacerobot tune run"),
])
def test_a_usage_error_points_to_the_help_of_the_command_as_typed(args, command):
    """The hint names the whole command, subcommands included (it once said 'spacerobot run --help' for a
    campaign option and 'spacerobot replay --help' for campaign replay), and that help exists."""
    p = cli_here(*args)
    assert p.returncode == 2
    assert one_error_line(p).endswith(f"(see '{command} --help')")
    helped = cli_here(*command.split()[1:], "--help")
    assert helped.returncode == 0 and helped.stdout.startswith(f"Usage: {command}"), helped.stdout[:200]


def test_list_shows_every_shipped_scenario():
    p = cli_here("list")
    assert p.returncode == 0, p.stderr
    for name in scenarios.shipped_names():
        assert name in p.stdout


def test_show_prints_the_shipped_file_verbatim_and_it_loads():
    p = cli_here("show", "mbft")
    assert p.returncode == 0
    assert p.stdout == scenarios.shipped_text("mbft")
    assert scenarios.loads(p.stdout).name == "mbft"


def test_show_of_an_unknown_name_is_one_error_line_and_status_2():
    p = cli_here("show", "nosuch")
    assert p.returncode == 2
    assert "no shipped scenario named 'nosuch'" in one_error_line(p)


INVALID = {
    "unknown_key": ("[solver]\n", "[solver]\nfrobnicate = 1\n", "solver.frobnicate: unknown key"),
    "wrong_type": ("dt = 0.0001", 'dt = "small"', "solver.dt: must be a number, got 'small'"),
    "impossible_value": ("masses = [44.0, 4.8, 3.6]", "masses = [44.0, -4.8, 3.6]", "robot.masses: must be > 0"),
    "short_vector": ("q0 = [1.5, 1.0, 1.0]", "q0 = [1.5, 1.0]", "initial_state.q0: must have 3 entries"),
    "not_toml": ("[solver]", "[solver", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(INVALID))
def test_run_of_an_invalid_file_exits_2_with_one_line_naming_the_key(case, tmp_path):
    old, new, fragment = INVALID[case]
    text = scenarios.shipped_text("pd")
    assert old in text
    bad = tmp_path / f"{case}.toml"
    bad.write_text(text.replace(old, new, 1))
    out = tmp_path / "out"
    p = cli_here("run", str(bad), "--out", str(out))
    assert p.returncode == 2
    line = one_error_line(p)
    assert f"{case}.toml: " in line and fragment in line, line
    assert not out.exists()
    assert not list(tmp_path.glob(".out.tmp-*"))


def test_run_of_an_empty_or_missing_file_exits_2_with_one_line(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    p = cli_here("run", str(empty))
    assert p.returncode == 2 and "the file is empty" in one_error_line(p)
    p = cli_here("run", str(tmp_path / "missing.toml"))
    assert p.returncode == 2 and "no such file" in one_error_line(p)
    p = cli_here("run")  # a usage error is one line too
    assert p.returncode == 2 and "Missing argument" in one_error_line(p)


def test_run_of_a_valid_scenario_writes_result_metrics_and_figures(tmp_path):
    out = tmp_path / "res"
    p = cli("run", str(short_scenario(tmp_path)), "--out", str(out), env={"PYTHONPROFILEIMPORTTIME": "1"})
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    for f in ("result.npz", "metrics.csv", "metrics.json", "scenario.toml", "run.json", "figures/tracking.png",
              "figures/errors.svg", "figures/torque.png"):
        assert (out / f).is_file(), f
    payload = json.loads((out / "metrics.json").read_text())
    assert payload["runs"]["pd"]["status"] == "ok"
    assert len((out / "metrics.csv").read_text().strip().splitlines()) == 1 + 3
    assert scenarios.load(out / "scenario.toml").solver.t_final == 0.5
    drawn = json.loads((out / "run.json").read_text())["figures"]
    assert drawn == ["tracking", "errors", "torque"]
    files = sorted(f"{n}.{ext}" for n in drawn for ext in ("png", "svg"))
    assert sorted(f.name for f in (out / "figures").iterdir()) == files
    assert "matplotlib" in imported_modules(p)  # the negative control of the --no-figures check below

    # --no-figures: the same folder without figures/, and Matplotlib is never imported
    bare = tmp_path / "bare"
    q = cli("run", str(short_scenario(tmp_path)), "--no-figures", "--out", str(bare),
            env={"PYTHONPROFILEIMPORTTIME": "1"})
    assert q.returncode == 0, q.stderr
    assert "matplotlib" not in imported_modules(q)
    assert sorted(f.name for f in bare.iterdir()) == sorted(f.name for f in out.iterdir() if f.name != "figures")
    for f in ("metrics.csv", "metrics.json", "scenario.toml"):
        assert (bare / f).read_bytes() == (out / f).read_bytes(), f
    a, b = (json.loads((d / "run.json").read_text()) for d in (out, bare))
    assert b.pop("figures") == [] and a.pop("figures") == drawn
    timing = ("wall_s", "compile_load_s")
    assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}
    ra, rb = (np.load(d / "result.npz") for d in (out, bare))
    assert sorted(ra.files) == sorted(rb.files)
    for key in ra.files:
        np.testing.assert_array_equal(ra[key], rb[key], err_msg=key)


def test_run_that_diverges_exits_1_with_one_line_and_still_writes_its_results(tmp_path):
    # |q0| = 1.5 rad > state_limit = 1.2: the simulator flags the run as diverged at once
    path = short_scenario(tmp_path, solver__state_limit=1.2)
    out = tmp_path / "res"
    p = cli("run", str(path), "--out", str(out))
    assert p.returncode == 1
    line = one_error_line(p)
    assert "diverged at t =" in line
    assert json.loads((out / "run.json").read_text())["status"] == "diverged"


def test_run_with_overrides_changes_values_without_editing_the_file(tmp_path):
    out = tmp_path / "res"
    p = cli("run", "pd", "--set", "solver.t_final=0.5", "--set", "plant.masses[1]=5", "--no-figures", "--out",
            str(out))
    assert p.returncode == 0, p.stderr
    sc = scenarios.load(out / "scenario.toml")  # the scenario as run
    assert sc.solver.t_final == 0.5 and sc.robot.masses.tolist() == [44.0, 5.0, 3.6]
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["overrides"] == ["solver.t_final=0.5", "plant.masses[1]=5"]
    meta = json.loads((out / "metrics.json").read_text())["runs"]["pd"]
    assert meta["t_final"] == 0.5


@pytest.mark.parametrize(("args", "fragment"), [
    (["--set", "plant.masses[1]=-5"], "--set plant.masses[1]=-5: plant.masses: must be > 0"),
    (["--set", "plant.mass=5"], "--set plant.mass=5: plant.mass: unknown key (allowed here: masses"),
    (["--set", "solver.method=rk5"], "--set solver.method=rk5: 'rk5' is not a TOML value"),
    (["--set", "solver.t_final"], "--set solver.t_final: an override must be PATH=VALUE"),
])
def test_run_with_a_bad_override_exits_2_naming_it(args, fragment, tmp_path):
    out = tmp_path / "res"
    p = cli_here("run", "pd", *args, "--out", str(out))
    assert p.returncode == 2
    line = one_error_line(p)
    assert line == f"spacerobot: error: {fragment}" or line.startswith(f"spacerobot: error: {fragment}"), line
    assert not out.exists()


def test_run_shorter_than_ts_warns_and_reports_n_a_not_false(tmp_path):
    # PD has no funnel: it is checked against the paper's (Ts = 15 s); a 0.5 s run ends long before Ts
    out = tmp_path / "res"
    p = cli("run", str(short_scenario(tmp_path)), "--no-figures", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "warning: the reference funnel's Ts = 15 s is not before solver.t_final = 0.5 s" in p.stdout
    assert not p.stderr
    row = next(line for line in p.stdout.splitlines() if line.strip("│ ").startswith("in_funnel_after_ts"))
    assert row.count("n/a") == 3 and "False" not in row, row
    assert "n/a: Ts = 15 s >= t_final = 0.5 s (every joint)" in p.stdout
    joints = json.loads((out / "metrics.json").read_text())["runs"]["pd"]["joints"]
    assert [j["in_funnel_after_ts"] for j in joints.values()] == [None] * 3
    assert json.loads((out / "run.json").read_text())["notes"]
    # negative control: a run past Ts gets a real verdict and no warning
    out2 = tmp_path / "res2"
    p = cli("run", "pd", "--set", "solver.t_final=15.5", "--no-figures", "--out", str(out2))
    assert p.returncode == 0 and "warning" not in p.stdout + p.stderr, p.stdout
    joints = json.loads((out2 / "metrics.json").read_text())["runs"]["pd"]["joints"]
    assert all(isinstance(j["in_funnel_after_ts"], bool) for j in joints.values())


def test_run_reports_compile_load_and_simulation_time_separately(tmp_path):
    out = tmp_path / "res"
    p = cli("run", str(short_scenario(tmp_path)), "--no-figures", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "s of simulation," in p.stdout and "s to compile/load the compiled code" in p.stdout
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["compile_load_s"] >= 0.0 and run_json["wall_s"] > 0.0
    assert run_json["stats"]["n_steps"] == 5000  # the full run (0.5 s / 1e-4 s), not the one-step warm-up


def test_run_replaces_an_existing_output_folder_whole_or_leaves_it_untouched(tmp_path):
    from spacerobot.experiments import commit_folder, tmp_sibling

    out = tmp_path / "res"
    prev = tmp_sibling(out)  # a previous run's folder, as spacerobot writes it (with its list of files)
    (prev / "run.json").write_text("{}")
    (prev / "old_marker.txt").write_text("previous results")
    commit_folder(prev, out)
    bad = tmp_path / "bad.toml"
    bad.write_text(scenarios.shipped_text("pd").replace("dt = 0.0001", "dt = -1.0"))
    assert cli("run", str(bad), "--out", str(out)).returncode == 2
    assert (out / "old_marker.txt").read_text() == "previous results"  # failure: untouched
    assert cli("run", str(short_scenario(tmp_path)), "--no-figures", "--out", str(out)).returncode == 0
    assert not (out / "old_marker.txt").exists()  # success: replaced whole
    assert (out / "result.npz").is_file()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_reproduce_quick_end_to_end(quick_reproduction):
    p, out = quick_reproduction, quick_reproduction.out  # `spacerobot reproduce --quick`, run once (conftest.py)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    assert "wrote" in p.stdout and "report.html" in p.stdout
    html = (out / "report.html").read_text()
    assert "QUICK MODE" in html
    # the set-up states the paper's printed gains and the leakage reading (a reviewer found them nowhere)
    assert "printed gains (kept)</td><td>MBFT: K1 = (2.5, 2.5, 2.5), K2 = (0.1, 0.1, 0.1)" in html
    assert "leakage σ in the update law (eq. 30)</td><td>σ_W = (0.5" in html
    metrics = json.loads((out / "metrics.json").read_text())["runs"]
    study = [step_study_name(dt) for dt in STEP_STUDY_DTS]
    assert sorted(metrics) == sorted(run_names() + study)  # the paper's runs only, not the example robots
    assert len((out / "metrics.csv").read_text().strip().splitlines()) == 1 + 3 * len(metrics)
    assert sorted(p.stem for p in (out / "scenarios").glob("*.toml")) == sorted(metrics)
    assert scenarios.load(out / "scenarios" / "mbft.toml").solver.t_final == 3.0  # the quick inputs, as run
    claims_file = json.loads((out / "claims.json").read_text())
    claims = claims_file["claims"]
    assert {c["setting"] for c in claims} == {"paper", "strong"}
    _check_verdicts_follow_from_the_metrics(out, claims_file)
    pngs = sorted((out / "figures").glob("*.png"))
    svgs = sorted((out / "figures").glob("*.svg"))
    assert len(pngs) == len(svgs) == 30
    for n in range(5, 23):
        assert any(p.name.startswith(f"fig{n:02d}_") for p in pngs), n
    assert len(list((out / "runs").glob("*.npz"))) == len(metrics)
    # every example: the metrics of its runs and each of its figures (both NNFT settings where NNFT is drawn)
    for ex in EXAMPLES:
        for setting in SETTINGS:
            for role in ex.roles:
                assert roles(setting)[role] in metrics
        for spec in FIGURES:
            if spec.number in ex.figures:
                for setting in (SETTINGS if spec.uses_nnft else ("paper",)):
                    assert (out / "figures" / f"{spec.stem(setting)}.png").is_file(), spec.stem(setting)
                    assert (out / "figures" / f"{spec.stem(setting)}.svg").is_file(), spec.stem(setting)
    assert [p.name for p in out.parent.iterdir()] == ["results"]  # no temporary folder left beside it


def _check_verdicts_follow_from_the_metrics(out: Path, claims_file: dict) -> None:
    """The verdicts written are the ones the rules give on the metrics written (not merely allowed words)."""
    from spacerobot.metrics import read_metrics_json
    from spacerobot.report.claims import ReportParameters, evaluate

    claims = claims_file["claims"]
    params = ReportParameters(**claims_file["parameters"])
    by_run = {rm.run: rm for rm in read_metrics_json(out / "metrics.json")}

    def recompute(metrics) -> list[dict]:
        return [c.to_dict() for s in SETTINGS
                for c in evaluate({role: metrics[name] for role, name in roles(s).items()}, params, setting=s)]

    assert recompute(by_run) == claims
    # negative control: the comparison sees a changed metric (a diverged NNFT run supports none of its claims)
    nn = roles("paper")["nnft"]
    assert recompute({**by_run, nn: by_run[nn].with_status("diverged", 0.1)}) != claims
    # one rule re-derived by hand from its text (Example 1): per joint, settles by Ts, in the funnel after Ts,
    # RMSE after Ts <= small error; all hold -> reproduced, some -> partly, none -> not reproduced
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    for setting in SETTINGS:
        mb = runs[roles(setting)["mbft"]]
        holds = []
        for jm in mb["joints"].values():
            settle = math.inf if jm["settling_time"] is None else jm["settling_time"]
            holds += [settle <= mb["Ts"], jm["in_funnel_after_ts"] is True,
                      jm["rmse_after_ts"] is not None and jm["rmse_after_ts"] <= params.small_error]
        expected = ("not reproduced" if mb["status"] != "ok" else "reproduced" if all(holds) else
                    "partly" if any(holds) else "not reproduced")
        (written,) = [c for c in claims if c["id"] == "mbft_fixed_time" and c["setting"] == setting]
        assert written["verdict"] == expected, (setting, holds, written)


def test_reproduce_leaves_an_existing_folder_untouched_when_it_fails(tmp_path, monkeypatch):
    from spacerobot import experiments

    out = tmp_path / "results"
    prev = experiments.tmp_sibling(out)  # a previous reproduction, as spacerobot writes it (with its list of files)
    (prev / "manifest.json").write_text("{}")
    (prev / "keep.txt").write_text("old")
    experiments.commit_folder(prev, out)

    def boom(cls, d):
        raise RuntimeError("collecting a run failed on purpose")

    # fails in the parent while the runs come back, after the temporary folder has been filled in part
    monkeypatch.setattr(experiments.RunMetrics, "from_dict", classmethod(boom))
    with pytest.raises(RuntimeError, match="on purpose"):
        experiments.reproduce(out, quick=True, jobs=2)
    assert (out / "keep.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_reproduce_refuses_a_report_without_a_figure_whose_runs_never_ran(tmp_path, monkeypatch):
    """Figures are queued as their runs come back; one whose runs are not among the runs is an error, never a
    report without it (and the folder stays as it was)."""
    import dataclasses

    from spacerobot import experiments

    spec, setting = experiments.figure_jobs()[0]
    orphan = dataclasses.replace(spec, roles=("no_such_role",))
    monkeypatch.setattr(experiments, "figure_jobs", lambda: [(orphan, setting)])  # only it: a shorter test
    real_roles = experiments.roles
    monkeypatch.setattr(experiments, "roles", lambda s: {**real_roles(s), "no_such_role": "no_such_run"})
    out = tmp_path / "results"
    with pytest.raises(RuntimeError, match="no_such_run"):
        experiments.reproduce(out, quick=True, jobs=2)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_an_existing_folder_that_spacerobot_did_not_write_is_never_replaced(tmp_path):
    precious = tmp_path / "project"
    precious.mkdir()
    (precious / "thesis.tex").write_text("years of work")
    p = cli("run", str(short_scenario(tmp_path)), "--out", str(precious))
    assert p.returncode == 2
    assert "refusing to replace" in one_error_line(p)
    p = cli("reproduce", "--quick", "--out", str(precious))
    assert p.returncode == 2
    assert "refusing to replace" in one_error_line(p)
    assert [f.name for f in precious.iterdir()] == ["thesis.tex"]
    empty = tmp_path / "empty"
    empty.mkdir()  # negative control: an empty folder may be replaced
    assert cli("run", str(short_scenario(tmp_path)), "--no-figures", "--out", str(empty)).returncode == 0


def test_commit_folder_refuses_to_replace_a_file(tmp_path):
    from spacerobot.experiments import commit_folder, tmp_sibling

    target = tmp_path / "results"
    target.write_text("a file")
    tmp = tmp_sibling(target)
    with pytest.raises(ConfigError, match="not a folder"):
        commit_folder(tmp, target)
    assert target.read_text() == "a file"


def test_a_command_whose_reader_closes_stdout_early_does_its_work_and_ends_quietly_with_141(tmp_path):
    """`spacerobot list | head -3` ended with status 1 and nothing said (rich's or click's reaction to a closed
    pipe), and 1 is documented as a run that did not complete; `spacerobot run ... | head` died at its first note,
    before writing its folder. Negative control: the same commands into a pipe read whole."""
    import os
    import subprocess
    import sys

    run = ["run", str(short_scenario(tmp_path)), "--no-figures", "--out"]
    for args in (["list"], ["campaign", "list"], ["show", "mbft"], [*run, str(tmp_path / "cut")]):
        r, w = os.pipe()
        os.close(r)  # the reader is gone before the first line
        p = subprocess.run([sys.executable, "-m", "spacerobot.cli", *args], stdout=w, stderr=subprocess.PIPE,
                           text=True, timeout=120, check=False)
        os.close(w)
        assert p.returncode == 141 and p.stderr == "", (args, p.returncode, p.stderr)
        whole = subprocess.run([sys.executable, "-m", "spacerobot.cli", *args[:-1], str(tmp_path / "whole")]
                               if args[0] == "run" else [sys.executable, "-m", "spacerobot.cli", *args],
                               capture_output=True, text=True, timeout=120, check=False)
        assert whole.returncode == 0 and whole.stdout.strip()
    assert (tmp_path / "cut" / "result.npz").is_file() and (tmp_path / "cut" / "run.json").is_file()


def test_the_listings_never_cut_a_name_short():
    """At 120 columns or fewer (and in pipes) `spacerobot list` printed 'free_floating_pd_d…' and
    'task_space_mbft_li…', names that `show` and `run` cannot take. Each listing's names are now whole."""
    import subprocess
    import sys

    from spacerobot import campaigns, tuning
    from spacerobot.scenarios import shipped_names

    for args, names in ((["list"], shipped_names()), (["campaign", "list"], campaigns.shipped_campaigns()),
                        (["tune", "list"], tuning.shipped_specs())):
        p = subprocess.run([sys.executable, "-m", "spacerobot.cli", *args], capture_output=True, text=True,
                           timeout=120, check=False, env={**os.environ, "COLUMNS": "80", "NO_COLOR": "1"})
        assert p.returncode == 0, p.stderr
        first = [ln.split("│")[1].strip() for ln in p.stdout.splitlines() if ln.count("│") > 2]
        assert set(names) <= set(first), sorted(set(names) - set(first))


@pytest.mark.parametrize("value", ["0", "-1", "abc"])
def test_a_numba_thread_count_numba_cannot_use_is_one_line_with_exit_2(value, tmp_path):
    """NUMBA_NUM_THREADS=0 made every command, --version included, print Numba's 20-line import traceback and exit
    1 (found by a user probe). Negative control: a valid value runs the command."""
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src"), "NUMBA_NUM_THREADS": value}
    p = subprocess.run([sys.executable, "-m", "spacerobot", "--version"], env=env, capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)
    assert p.returncode == 2 and p.stdout == "", p.stderr
    assert p.stderr == (f"spacerobot: error: NUMBA_NUM_THREADS = {value!r}: must be a whole number >= 1 (Numba's "
                        f"threads per process; this machine has {os.cpu_count()} cores); unset it or set it to a "
                        "number of threads\n")
    ok = subprocess.run([sys.executable, "-m", "spacerobot", "--version"], env={**env, "NUMBA_NUM_THREADS": "1"},
                        capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert ok.returncode == 0 and ok.stdout.startswith("spacerobot "), ok.stderr
