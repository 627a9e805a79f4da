"""The manifest of a resumable output folder (a campaign, a tuning run): written atomically, read back with
one-line errors, and checked before a run resumes into the folder."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ._files import atomic_write
from ._user_code import changed_code
from .errors import ConfigError

__all__ = ["check_resumable", "check_user_code", "is_skeleton", "job_lock", "package_version", "read_manifest",
           "write_failure", "write_json"]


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


@contextlib.contextmanager
def job_lock(out: Path, what: str) -> Iterator[None]:
    """Hold an exclusive advisory lock for a job writing into the folder ``out`` (a campaign, a tuning run), or
    refuse with a one-line ConfigError while another process holds it: two jobs in one folder would both run
    every chunk, and their manifests' checks race. The lock is the file ``.NAME.lock`` beside the folder (never
    inside: the folder may still be refused as the user's), an ``fcntl.flock`` that ends with the process, even
    after a ``kill -9``; the file is removed when the job ends. Where ``fcntl`` is missing (Windows), or the file
    system refuses locks, nothing is locked."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    real = Path(os.path.realpath(out))  # "." and a symlinked alias lock the one real folder's lock
    parent = real.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)  # the job makes them anyway; without it a second job slipped in
    except OSError:  # nothing may be made there: the job's own check says so in one line
        yield
        return
    path = parent / f".{real.name}.lock"
    while True:
        try:
            fh = open(path, "a+")  # noqa: SIM115 - held open for the whole job
        except OSError:  # nothing may be written there: the job's own check says so in one line
            yield
            return
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise ConfigError(f"--out {out}: another {what} is running in it (process {holder}); wait for it to "
                              "end, or use another folder") from None
        except OSError:  # a file system without flock: run unlocked, as before
            fh.close()
            yield
            return
        try:
            same = os.fstat(fh.fileno()).st_ino == os.stat(path).st_ino
        except OSError:
            same = False
        if same:
            break
        fh.close()  # the holder removed the file as we opened it: lock the new one
    with fh:
        try:
            with contextlib.suppress(OSError):  # the holder's pid, for the refusal's message (a full disk: none)
                fh.seek(0)
                fh.truncate()
                fh.write(str(os.getpid()))
                fh.flush()
            yield
        finally:
            with contextlib.suppress(OSError):
                path.unlink()


def write_failure(exc: OSError, out: Path, kept: str) -> ConfigError:
    """A resumable job's write that failed (a full disk, a folder made read-only), as a one-line ConfigError:
    the file, what is kept (``kept``, e.g. "4 of 10 chunks are finished and kept in runs/", once the folder has
    its manifest; else that nothing was written) and how to go on."""
    where = f" writing {exc.filename}" if exc.filename else ""
    said = kept if (out / "manifest.json").is_file() else f"nothing was written into {out}"
    return ConfigError(f"cannot go on{where}: {exc.strerror or exc}; {said}; make room (or make it writable) and "
                       "run the same command again to resume")
