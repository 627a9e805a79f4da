"""docs/scenarios.md's --set examples run as written (switching rk4 to dopri5 takes the tolerances; the way back
needs the file edited), the --set help's quoting example works on any scenario, and the animate options it lists
are the command's."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from cli_in_process import cli
from spacerobot.errors import ConfigError
from spacerobot.scenarios import load_shipped, shipped_names

DOC = " ".join((Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text(encoding="utf-8").split())


def _sets(command: str) -> list[str]:
    words = shlex.split(command)
    return [words[i + 1] for i, w in enumerate(words) if w == "--set"]


def test_the_documented_switch_to_dopri5_loads_as_written() -> None:
    line = re.search(r"```\s*(spacerobot run pd --set [^`]*?)\s*```", DOC)
    assert line, "the example is gone"
    words = shlex.split(line.group(1))
    sc = load_shipped(words[2], overrides=_sets(line.group(1)))
    assert sc.solver.method == "dopri5" and sc.solver.rtol == 1e-6 and sc.solver.atol == 1e-8
    with pytest.raises(ConfigError, match=r'solver\.rtol: missing \(required for method = "dopri5"\)'):
        load_shipped("pd", overrides=['solver.method="dopri5"'])  # the old example alone: as the docs say


def test_the_way_back_is_refused_by_set_with_the_documented_words() -> None:
    assert 'refused with `solver.rtol: only used by method = "dopri5"; remove it for rk4`' in DOC
    with pytest.raises(ConfigError, match=r'solver\.rtol: only used by method = "dopri5"; remove it for rk4'):
        load_shipped("arm4_mbft", overrides=['solver.method="rk4"'])


def test_the_set_help_quoting_example_works_on_every_shipped_scenario() -> None:
    p = cli("run", "--help", columns=400)
    said = re.search(r"--set '([^']+)'", p.stdout)
    assert said and said.group(1) == 'name="pd_heavy"', p.stdout
    assert "--set 'name=\"pd_heavy\"'" in DOC
    for name in shipped_names():
        assert load_shipped(name, overrides=[said.group(1)]).name == "pd_heavy"


def test_the_documented_animate_options_are_the_commands() -> None:
    p = cli("animate", "--help", columns=400)
    for option in ("--fps", "--speed", "--ghost / --no-ghost", "--errors / --no-errors"):
        assert option in p.stdout, p.stdout
    assert "[--ghost/--no-ghost] [--errors/--no-errors]" in DOC and "errors_inset=True" in DOC
