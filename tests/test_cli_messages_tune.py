"""``spacerobot tune``'s report runs the reproduction's SMC baseline on its own RK4 when the spec integrates with
dopri5 (SMC's sign switching made dopri5 crawl, stop at max_steps at 7.5 s of 30 s, and print a raw two-line
ChatterWarning), and says so in the report; and ``tune`` takes ``--connect-timeout`` as ``campaign`` does."""

from __future__ import annotations

import functools
import os
import re
import socket
import subprocess
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from cli_in_process import cli
from spacerobot.scenarios import load_shipped
from spacerobot.tuning import run as run_module
from spacerobot.tuning.report import _claims_section, claims_scenario, preset_values
from spacerobot.tuning.spec import loads, shipped_spec_text

DOPRI5 = {"method": "dopri5", "rtol": 1e-6, "atol": 1e-8, "record_dt": 0.001, "t_final": 0.5, "dt": 1e-4}


def _short_pd_spec_text() -> str:
    """The shipped PD spec (dopri5) on 0.5 s runs: a cost and no constraint that need the runs to pass Ts."""
    return (shipped_spec_text("pd_uncertain_100nm").replace("record_dt = 0.002", "record_dt = 0.002\nt_final = 0.5", 1)
            .replace("rmse_after_ts = 1.0", "rmse = 1.0", 1).replace("in_funnel_after_ts = true", "", 1))


def test_a_law_that_jumps_runs_on_its_own_rk4_and_says_why() -> None:
    sc, why = claims_scenario(dict(load_shipped("smc").raw), "smc", DOPRI5)
    assert sc.solver.method == "rk4" and sc.solver.dt == 1e-4
    assert sc.solver.t_final == 0.5 and sc.solver.record_dt == 0.001  # the spec's span and records
    assert why.startswith("rk4 at dt = 0.0001 s: SMC's switching = 'sign'"), why


def test_a_law_without_a_jump_keeps_the_specs_integrator() -> None:  # negative control
    sc, why = claims_scenario(dict(load_shipped("pd").raw), "pd", DOPRI5)
    assert sc.solver.method == "dopri5" and sc.solver.rtol == 1e-6 and why == ""


def test_the_claims_section_raises_no_chatter_warning_and_names_the_rk4_run() -> None:
    sp = loads(_short_pd_spec_text(), source="short.toml")
    assert sp.base.solver.method == "dopri5"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        html = _claims_section(sp, None, {"reproduction": preset_values(sp, "pd")})
    assert "(except <code>smc</code>, on its own rk4 at dt = 0.0001 s: SMC" in html, html[:2000]


@pytest.fixture()
def thread_executor(monkeypatch):
    """The searches of ``tune`` on a one-thread executor in this process."""
    with ThreadPoolExecutor(1) as ex:
        monkeypatch.setattr(run_module, "tune", functools.partial(run_module.tune, executor=ex))
        yield ex


def test_tune_with_its_report_prints_no_raw_warning(tmp_path: Path, thread_executor) -> None:
    spec = tmp_path / "short.toml"
    spec.write_text(_short_pd_spec_text(), encoding="utf-8")
    p = cli("tune", str(spec), "--out", str(tmp_path / "out"), "--budget", "2")  # warnings printed, as in a shell
    assert p.returncode in (0, 1), p.stderr
    assert "Warning" not in p.stderr and "return simulate(" not in p.stderr, p.stderr
    report = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert re.search(r"\(except <code>smc</code>, on its own rk4", report)


@pytest.fixture()
def silent_server():
    """A local socket that accepts connections (the kernel's backlog) and never answers."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    srv.close()


def test_tune_takes_connect_timeout_and_writes_nothing_when_the_scheduler_is_silent(tmp_path: Path,
                                                                                     silent_server: str) -> None:
    pytest.importorskip("distributed")
    spec = tmp_path / "short.toml"
    spec.write_text(_short_pd_spec_text(), encoding="utf-8")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "spacerobot.cli", "tune", str(spec), "--out", str(tmp_path / "o"),
                        "--scheduler", silent_server, "--connect-timeout", "1"], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}, check=False)
    wall = time.perf_counter() - t0
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr  # the error alone: no progress bar above it
    assert lines[0].startswith(f"spacerobot: error: --scheduler {silent_server}: cannot reach the Dask scheduler "
                               "(no Dask answer within 1 s"), lines[0]  # the option's value, not the default 10 s
    assert wall < 1 + 25, wall
    assert not (tmp_path / "o").exists()  # checked before the folder is written, as for a campaign


def test_tune_help_lists_connect_timeout_as_campaign_does() -> None:
    for group in ("tune", "campaign"):
        p = cli(group, "run", "--help")
        assert p.returncode == 0 and "--connect-timeout" in p.stdout, p.stdout
