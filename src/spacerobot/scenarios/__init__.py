"""Scenario files (TOML): load, validate and run; the scenarios shipped with the package.

>>> from spacerobot import scenarios
>>> sc = scenarios.load_shipped("mbft")          # doctest: +SKIP
>>> res = sc.simulate()                            # doctest: +SKIP

See :mod:`spacerobot.scenarios.schema` for the file format.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .._toml_files import shipped_file, shipped_stems
from .build import SolverSettings
from .load import Scenario, ScenarioSummary, from_dict, load, loads, summarize
from .notes import environment_summary, scenario_notes
from .paths import get_path, parse_override, set_path, set_paths
from .toml import dumps_toml

__all__ = [
    "Scenario",
    "ScenarioSummary",
    "SolverSettings",
    "dumps_toml",
    "environment_summary",
    "from_dict",
    "get_path",
    "load",
    "load_shipped",
    "loads",
    "parse_override",
    "scenario_notes",
    "set_path",
    "set_paths",
    "shipped_names",
    "shipped_path",
    "shipped_text",
    "summarize",
]


def shipped_names() -> list[str]:
    """Names of the scenarios shipped with the package (file stems, sorted)."""
    return shipped_stems(__package__)


def shipped_path(name: str) -> Path:
    """Path of a shipped scenario; an unknown name raises ConfigError listing the known ones."""
    return shipped_file(__package__, name, "scenario")


def shipped_text(name: str) -> str:
    """The TOML text of a shipped scenario (with its comments), to copy and edit."""
    return shipped_path(name).read_text(encoding="utf-8")


def load_shipped(name: str, *, overrides: Sequence[str] = ()) -> Scenario:
    """Load and validate a shipped scenario by name (``overrides``: ``PATH=VALUE`` strings, see :func:`load`)."""
    return load(shipped_path(name), overrides=overrides)
