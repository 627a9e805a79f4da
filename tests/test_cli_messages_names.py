"""A mistyped shipped name given to ``run``, ``campaign`` or ``tune`` lists the shipped names, as ``show`` does."""

from __future__ import annotations

from pathlib import Path

import pytest

from cli_in_process import cli
from spacerobot import campaigns, tuning
from spacerobot.errors import ConfigError
from spacerobot.scenarios import shipped_names


def _one_line(p) -> str:
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("spacerobot: error: ")
    return lines[0]


@pytest.mark.parametrize(("args", "what", "close", "listed", "listing"), [
    (("run", "nnft_paper"), "scenario", "'nnft_paper_case1', 'nnft_paper_case2' or 'nnft_paper_case3'",
     shipped_names(), "(spacerobot list)"),
    (("run", "pdd"), "scenario", "'pd'", shipped_names(), "(spacerobot list)"),
    (("campaign", "mbft_uncertan", "--out", "x"), "campaign", "'mbft_uncertain'", campaigns.shipped_campaigns(),
     "(spacerobot campaign list)"),
    (("campaign", "run", "mbft_uncertan", "--out", "x"), "campaign", "'mbft_uncertain'",
     campaigns.shipped_campaigns(), "(spacerobot campaign list)"),
    (("tune", "nnft_uncertain", "--out", "x"), "tuning spec", "'nnft_uncertain_100nm'", tuning.shipped_specs(),
     "(spacerobot tune list)"),
])
def test_a_mistyped_name_lists_the_shipped_names_and_the_close_ones(tmp_path: Path, monkeypatch, args, what,
                                                                    close, listed, listing) -> None:
    monkeypatch.chdir(tmp_path)
    line = _one_line(cli(*args))
    name = args[1] if args[1] != "run" else args[2]
    assert f"{name}: no such file, and no shipped {what} is named {name!r} (did you mean {close}?)" in line, line
    assert line.endswith(f"; shipped {what}s: {', '.join(listed)} {listing}"), line
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(("args", "said"), [
    (("campaign", "mbft", "--out", "x"), "'mbft' is a shipped scenario: spacerobot run mbft"),
    (("tune", "pd", "--out", "x"), "'pd' is a shipped scenario: spacerobot run pd"),
    (("run", "mbft_uncertain"), "'mbft_uncertain' is a shipped campaign: spacerobot campaign mbft_uncertain"),
    (("run", "pd_uncertain_100nm"), "'pd_uncertain_100nm' is a shipped tuning spec: spacerobot tune "
                                    "pd_uncertain_100nm"),
])
def test_a_name_of_another_kind_says_which_command_takes_it(tmp_path: Path, monkeypatch, args, said) -> None:
    monkeypatch.chdir(tmp_path)
    assert said in _one_line(cli(*args))


def test_a_name_with_no_close_match_suggests_nothing_but_lists_the_names(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    line = _one_line(cli("tune", "zzzz", "--out", "x"))
    assert "did you mean" not in line and "is a shipped" not in line
    assert line.endswith(f"shipped tuning specs: {', '.join(tuning.shipped_specs())} (spacerobot tune list)")


def test_a_missing_file_path_stays_no_such_file(tmp_path: Path) -> None:
    # negative control: a path (a folder or a suffix) is a file the user meant, not a name to correct
    for args in (("run", str(tmp_path / "missing.toml")), ("campaign", str(tmp_path / "c.toml"), "--out", "x"),
                 ("tune", str(tmp_path / "t"), "--out", "x")):
        line = _one_line(cli(*args))
        assert line.endswith(f"{args[1]}: no such file"), line
        assert "shipped" not in line


def test_a_shipped_name_with_toml_says_it_is_named_without(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert _one_line(cli("run", "pd.toml")).endswith(
        "pd.toml: no such file (a shipped scenario is named without .toml: 'pd')")


def test_the_python_api_says_the_same(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=r"did you mean 'mbft_uncertain'\?\); shipped campaigns: "):
        campaigns.spec.resolve("mbft_uncertan")
    with pytest.raises(ConfigError, match=r"did you mean 'smc_uncertain_100nm'\?\); shipped tuning specs: "):
        tuning.spec.resolve("smc_uncertain")


def test_the_shipped_names_still_run_resolve(tmp_path: Path, monkeypatch) -> None:
    # negative control: an exact shipped name resolves as before
    monkeypatch.chdir(tmp_path)
    assert campaigns.spec.resolve("mbft_uncertain").name == "mbft_uncertain"
    assert tuning.spec.resolve("pd_uncertain_100nm").name == "pd_uncertain_100nm"
