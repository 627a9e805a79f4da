"""A campaign's [solver] without ``method`` runs the campaign's default (dopri5): an error it causes says so."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cli_in_process import cli
from spacerobot.campaigns.spec import from_dict
from spacerobot.errors import ConfigError
from spacerobot.scenarios import shipped_text


def _campaign(solver: dict, overrides: list[str] | None = None) -> dict:
    d: dict = {"schema_version": 1, "name": "default_method", "title": "t", "scenario": "arm4_environment",
               "runs": 2, "solver": solver,
               "parameter": [{"path": "environment.noise.seed", "distribution": "seed"}]}
    if overrides:
        d["overrides"] = overrides
    return d


def test_a_sampled_rk4_scenario_under_the_default_dopri5_blames_the_missing_method() -> None:
    # arm4_environment says rk4 with a sample_period; the campaign's [solver] leaves method out
    with pytest.raises(ConfigError) as info:
        from_dict(_campaign({"t_final": 0.05}), source="c.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("c.toml: solver.method: missing, so the campaign runs its default method = \"dopri5\"")
    assert "not the scenario's \"rk4\"" in msg
    assert "sample_period" in msg  # the scenario's own words stay, as the detail
    assert msg.endswith("set method = \"rk4\" in the campaign's [solver]")


def test_the_same_campaign_with_method_rk4_loads() -> None:  # the fix the message names works
    sp = from_dict(_campaign({"t_final": 0.05, "method": "rk4"}), source="c.toml")
    assert sp.base.solver.method == "rk4"


def test_an_error_the_default_method_does_not_cause_keeps_the_scenarios_words() -> None:
    # negative control: a negative mass is invalid on rk4 too, so the message does not blame the method
    with pytest.raises(ConfigError) as info:
        from_dict(_campaign({"t_final": 0.05}, ["plant.masses[0]=-1.0"]), source="c.toml")
    msg = str(info.value)
    assert "default method" not in msg
    assert msg.startswith("c.toml: scenario 'arm4_environment' with the campaign's [solver] and overrides: ")


def test_an_explicit_dopri5_keeps_the_scenarios_words() -> None:
    # negative control: the user asked for dopri5, so nothing was replaced behind their back
    with pytest.raises(ConfigError) as info:
        from_dict(_campaign({"t_final": 0.05, "method": "dopri5"}), source="c.toml")
    assert "default method" not in str(info.value)
    assert "sample_period" in str(info.value)


def test_the_cli_says_it_in_one_line_with_exit_2(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text(shipped_text("arm4_environment"), encoding="utf-8")
    spec = tmp_path / "camp.toml"
    spec.write_text('schema_version = 1\nname = "camp"\ntitle = "t"\nscenario = "base.toml"\nruns = 2\n'
                    '[solver]\nt_final = 0.05\n[[parameter]]\npath = "environment.noise.seed"\n'
                    'distribution = "seed"\n', encoding="utf-8")
    p = cli("campaign", "run", str(spec), "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and "default method = \"dopri5\"" in lines[0], p.stderr
    assert "set method = \"rk4\" in the campaign's [solver]" in lines[0]
    assert not (tmp_path / "out").exists()


DOCS = Path(__file__).resolve().parents[1] / "docs"


def _campaign_cli(spec: Path, out: Path) -> subprocess.CompletedProcess:
    """``spacerobot campaign SPEC --out OUT --workers 1 --no-report`` in a fresh process."""
    return subprocess.run([sys.executable, "-m", "spacerobot.cli", "campaign", str(spec), "--out", str(out),
                           "--workers", "1", "--no-report"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}, check=False)


def test_a_campaign_whose_runs_all_fail_the_requirement_exits_0_as_documented(tmp_path: Path) -> None:
    spec = tmp_path / "never.toml"
    spec.write_text('schema_version = 1\nname = "never"\ntitle = "t"\nscenario = "pd"\nruns = 2\nchunk_size = 2\n'
                    'requirement = "max(rmse) <= 0"\n[solver]\nmethod = "rk4"\nt_final = 0.05\n'
                    '[[parameter]]\npath = "plant.masses[1]"\ndistribution = "uniform"\nlow = -0.1\nhigh = 0.1\n'
                    'mode = "relative"\n', encoding="utf-8")
    p = _campaign_cli(spec, tmp_path / "o")
    assert p.returncode == 0, p.stderr
    assert "never: 0 of 2 runs met 'max(rmse) <= 0'" in p.stdout, p.stdout
    text = " ".join((DOCS / "campaigns.md").read_text(encoding="utf-8").split())
    assert "A campaign that ran exits **0 whatever share of its runs meets the requirement**, none included" in text


def test_the_documented_column_names_are_the_tables() -> None:
    import tomllib

    from spacerobot.campaigns.spec import shipped_campaign_text

    raw = tomllib.loads(shipped_campaign_text("mbft_uncertain"))
    names = [c.name for c in from_dict(raw, source="m").columns]
    assert names[-3:] == ["dead_zone[0]", "dead_zone[1]", "dead_zone[2]"]
    del next(p for p in raw["parameter"] if p.get("name") == "dead_zone")["name"]
    assert [c.name for c in from_dict(raw, source="m").columns][-1] == "dead_zone.b_right[2]"
    text = " ".join((DOCS / "campaigns.md").read_text(encoding="utf-8").split())
    assert ("gives the columns `dead_zone[0]`, `dead_zone[1]` and `dead_zone[2]`; without `name` they would be "
            "`dead_zone.b_right[0]`") in text
    assert "optional `name`" in " ".join((DOCS / "tuning.md").read_text(encoding="utf-8").split())


def test_warnings_of_the_spec_and_of_the_workers_are_one_line_each_once(tmp_path: Path) -> None:
    """The funnel's order = 1 note (a plain UserWarning of a configuration check) was printed raw, with its
    source line, once by the command and once more by the pool's worker; a warning only a run raises (rk4 too
    coarse for the disturbance) came from the worker's stderr alone, raw, through the progress bar. The workers
    now return their warnings and the command prints each text once, as `spacerobot run` does."""
    spec = tmp_path / "warn.toml"
    spec.write_text(
        'schema_version = 1\nname = "warn"\ntitle = "t"\nscenario = "arm1_mbft"\nchunk_size = 2\n'
        'requirement = "ok"\noverrides = ["environment.disturbance.kind=\\"sinusoid\\"", '
        '"environment.disturbance.amplitude=0.1", "environment.disturbance.frequency=5000.0"]\n'
        '[solver]\nmethod = "rk4"\nt_final = 0.05\n'
        '[[grid]]\npath = "controller.funnel.order"\nmode = "absolute"\nvalues = [1, 2]\n', encoding="utf-8")
    p = _campaign_cli(spec, tmp_path / "o")
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and "━" not in ln]
    assert "UserWarning" not in p.stderr and "ResolutionWarning" not in p.stderr, p.stderr
    assert sum(ln.startswith("warning: Funnel order = 1") for ln in lines) == 1, p.stderr
    assert sum(ln.startswith("warning: the disturbance has a term at 5000 rad/s") for ln in lines) == 1, p.stderr


def test_a_worker_collects_its_warnings_and_the_parents_own_threads_do_not() -> None:
    import warnings

    from spacerobot.campaigns.engines import collecting_warnings, reissue
    from spacerobot.errors import ResolutionWarning

    def noisy(x: int) -> int:
        for _ in range(3):
            warnings.warn("coarse grid", ResolutionWarning, stacklevel=1)
        return x + 1

    assert collecting_warnings(-1, noisy, 1) == (2, ((ResolutionWarning, "coarse grid"),))  # another process
    with pytest.warns(ResolutionWarning, match="coarse grid"):  # this process: nothing collected, shown here
        assert collecting_warnings(os.getpid(), noisy, 1) == (2, ())
    with pytest.warns(ResolutionWarning, match="coarse grid"):
        reissue(((ResolutionWarning, "coarse grid"),))
