"""spacerobot's own warnings reach the command line as one line each ("warning: ..."), never as Python's two lines
with a source line; other warnings are left to Python."""

from __future__ import annotations

import warnings
from pathlib import Path

from cli_in_process import cli


def test_a_warning_of_a_run_is_one_line_on_stderr(tmp_path: Path) -> None:
    r = cli("run", "pd", "--no-figures", "--out", str(tmp_path / "o"), "--set", "solver.t_final=0.01",
            "--set", "solver.sample_period=0.01")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "sample_period" in ln]
    assert lines == ["warning: sample_period = 0.01 s is at least as long as the run (t_final = 0.01 s): the "
                     "controller samples once, at t = 0, and holds that command throughout"], r.stderr
    assert "warnings.warn" not in r.stderr and "ResolutionWarning" not in r.stderr


def test_the_one_line_printer_leaves_other_warnings_and_is_removed_after_main() -> None:
    from spacerobot.cli import _one_line_warning

    seen = []
    show = _one_line_warning(lambda *a, **k: seen.append(a[1]))
    show(UserWarning("not ours"), UserWarning, "x.py", 1)
    assert seen == [UserWarning]  # passed on to the default printer
    before = warnings.showwarning
    cli("list")
    assert warnings.showwarning is before
