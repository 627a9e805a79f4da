"""Reading the package's TOML inputs (scenarios, campaigns, tuning specs) and finding the shipped ones.

One place for the file checks and their one-line errors, so every kind of input reports a missing, unreadable,
non-UTF-8, empty or malformed file in the same words.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = ["parse_toml", "read_text", "shipped_dir", "shipped_file", "shipped_stems"]


def parse_toml(text: str, source: str, what: str) -> dict[str, Any]:
    """The TOML table of ``text``; ConfigError ``"<source>: ..."`` if it is blank or not TOML (``what``: e.g.
    "a scenario", used in the message for an empty file)."""
    prefix = f"{source}: " if source else ""
    if not text.strip():
        raise ConfigError(f"{prefix}the file is empty (expected {what} in TOML)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{prefix}not valid TOML: {exc}") from None


def read_text(path: str | Path) -> str:
    """The UTF-8 text of the file at ``path``; ConfigError if it is missing, not a file, unreadable or not UTF-8."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: no such file")
    if not p.is_file():
        raise ConfigError(f"{p}: not a file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        return data.decode("utf-8-sig")  # a byte-order mark (some Windows editors write one) is not TOML: dropped
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not valid TOML: the file is not UTF-8 text") from None


def shipped_dir(package: str) -> Path:
    """The ``data`` folder of ``package`` (e.g. "spacerobot.campaigns"), where its shipped TOML files live."""
    return Path(str(resources.files(package).joinpath("data")))


def shipped_stems(package: str) -> list[str]:
    """Names (file stems, sorted) of the TOML files shipped in ``package``'s data folder."""
    return sorted(p.stem for p in shipped_dir(package).glob("*.toml"))


def shipped_file(package: str, name: str, what: str) -> Path:
    """Path of the shipped file ``name``; an unknown name raises ConfigError listing the known ones (``what``:
    e.g. "campaign")."""
    p = shipped_dir(package) / f"{name}.toml"
    if not name or "/" in name or "\\" in name or not p.is_file():
        raise ConfigError(f"no shipped {what} named {name!r}; known: {', '.join(shipped_stems(package))}")
    return p
