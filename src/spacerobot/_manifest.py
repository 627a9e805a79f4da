"""The manifest of a resumable output folder (a campaign, a tuning run): written atomically, read back with
one-line errors, and checked before a run resumes into the folder."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ._files import atomic_write
from ._user_code import changed_code
from .errors import ConfigError

__all__ = ["check_resumable", "check_user_code", "is_skeleton", "package_version", "read_manifest", "write_json"]


def package_version() -> str:
    """The installed spacerobot version (recorded in every manifest)."""
    from ._version import __version__

    return __version__


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` atomically (a reader sees the old file or the new one, never half)."""
    text = json.dumps(data, indent=1, allow_nan=False)
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def read_manifest(out: str | os.PathLike[str], name: str, fmt: str, what: str) -> dict[str, Any]:
    """The manifest ``out/name`` of format ``fmt``; a one-line ConfigError if there is none (``what``: e.g.
    "campaign", in "not a campaign folder"), it is damaged or of another format."""
    p = Path(out) / name
    if not p.is_file():
        raise ConfigError(f"{out}: not a {what} folder (no {name})")
    try:
        m = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{p}: damaged ({exc})") from None
    if not isinstance(m, dict) or m.get("format") != fmt:
        found = m.get("format") if isinstance(m, dict) else None
        raise ConfigError(f"{p}: format {found!r}, expected {fmt!r}")
    return m


def check_resumable(out: Path, manifest: dict[str, Any], spec_hash: str, what: str) -> None:
    """Refuse, with a one-line ConfigError, to resume into ``out`` when its manifest holds another spec or was
    written by another package version (``what``: e.g. "campaign", in "holds campaign 'x'")."""
    if manifest.get("spec_hash") != spec_hash:
        raise ConfigError(f"--out {out}: holds {what} {manifest.get('name')!r} with a different spec (hash "
                          f"{str(manifest.get('spec_hash'))[:12]}, this one {spec_hash[:12]}); use another folder, "
                          "or delete it to start over")
    if manifest.get("package_version") != package_version():
        raise ConfigError(f"--out {out}: was started by spacerobot {manifest.get('package_version')}, this is "
                          f"{package_version()}; finish it with that version or start a new folder")


def check_user_code(where: str, manifest: dict[str, Any], now: dict[str, str], what: str) -> None:
    """Refuse, with a one-line ConfigError, to resume into ``out`` when the user's own code behind the spec (a
    controller or reference class named by import path: :func:`spacerobot._user_code.user_code`) is not the code
    the folder's rows were made with: its table would mix two laws under one name. ``where`` begins the message
    (e.g. ``"out folder runs/"``). A manifest without the record (written before it existed) is not checked."""
    recorded = manifest.get("user_code")
    if not isinstance(recorded, dict):
        return
    changed = changed_code(recorded, now)
    if changed:
        raise ConfigError(f"{where}: its {what} was made with other code in {', '.join(changed)} (the source "
                          "changed since; its rows would mix two versions of the law); use another folder, "
                          "restore that code to resume, or delete the folder to start over")


def is_skeleton(d: Path, subfolders: tuple[str, ...]) -> bool:
    """True if ``d`` holds nothing but empty ``subfolders`` (and leftover ``.tmp-*`` files): what a creation
    that stopped before its manifest was written leaves (a full disk, a kill). Such a folder is free again."""
    for p in d.iterdir():
        if p.name.startswith(".tmp-") and p.is_file():
            continue
        if not (p.name in subfolders and p.is_dir() and not p.is_symlink()):
            return False
        if any(not (q.name.startswith(".tmp-") and q.is_file()) for q in p.iterdir()):
            return False
    return True
