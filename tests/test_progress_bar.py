"""The progress bars of reproduce, campaign and tune leave nothing on stderr when the command fails or showed no
task: a one-line error is one line, also where stderr is not a terminal (a pipe, a log). rich's ``Progress``
prints an empty line when it stops on such a stream, so these commands wrote an empty line before their error."""

from __future__ import annotations

import contextlib
import io

import pytest
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn

from cli_in_process import cli
from spacerobot._progress_bar import progress_bar, stop


def _stderr_of(block) -> str:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        block()
    return err.getvalue()


def test_the_bar_leaves_nothing_when_the_block_fails_or_adds_no_task():
    def fails():
        with pytest.raises(ValueError), progress_bar(TextColumn("x"), BarColumn()) as bar:
            bar.add_task("x", total=3)
            raise ValueError("boom")

    def no_task():
        with progress_bar(TextColumn("x"), BarColumn()):
            pass

    assert _stderr_of(fails) == ""
    assert _stderr_of(no_task) == ""


def test_the_bar_keeps_its_last_state_when_it_ends_or_is_stopped_before_an_interruption():
    def ends():
        with progress_bar(TextColumn("runs"), BarColumn()) as bar:
            bar.update(bar.add_task("runs", total=2), completed=2)

    def interrupted():
        with pytest.raises(KeyboardInterrupt), progress_bar(TextColumn("runs"), BarColumn()) as bar:
            bar.add_task("runs", total=2)
            stop(bar)
            raise KeyboardInterrupt

    for block in (ends, interrupted):
        text = _stderr_of(block)
        assert text.startswith("runs") and text.count("\n") == 1, repr(text)


def test_negative_control_riches_own_progress_writes_an_empty_line_on_a_stream():
    def plain():
        with Progress(TextColumn("x"), console=Console(stderr=True), transient=True):
            pass

    assert _stderr_of(plain) == "\n"


@pytest.mark.parametrize("args, start", [
    (("reproduce", "--quick"), "spacerobot: error: refusing to replace"),
    (("campaign", "run", "mbft_uncertain"), "spacerobot: error: out folder"),
    (("tune", "pd_uncertain_100nm"), "spacerobot: error: --out"),
])
def test_a_command_refusing_its_folder_writes_exactly_one_line(tmp_path, args, start):
    (tmp_path / "mine.txt").write_text("not spacerobot's", encoding="utf-8")
    p = cli(*args, "--out", str(tmp_path))
    assert p.returncode == 2
    assert p.stderr.startswith(start) and p.stderr.count("\n") == 1, repr(p.stderr)
