"""Writing files and folders so that nothing a user saved is ever half-written: write beside, then rename into place.

* :func:`atomic_write`: one file;
* :func:`tmp_sibling`, :func:`commit_folder`, :func:`check_replaceable`: a whole output folder, replaced at the
  very end or not at all; temporary folders left by killed runs are removed by the next run
  (:func:`remove_stale_tmp`);
* :func:`record_written`: a file spacerobot wrote into an output folder afterwards (an animation) joins the
  folder's list of its own files, so that the next run may replace the folder with it.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from .errors import ConfigError


def current_umask() -> int:
    """The process's umask (read without changing it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it onto ``path``.

    The file gets the permissions ``open()`` would give it (mkstemp makes 0600); on any error the temporary file
    is removed and an existing ``path`` is left untouched.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# -- output folders: whole or nothing ------------------------------------------------------------------------------
OUTPUT_MARKERS = ("manifest.json", "run.json")  #: files that identify a folder this package wrote


def _host_tag() -> str:
    """This machine's name, letters and digits only (part of a temporary folder's name)."""
    return "".join(ch for ch in socket.gethostname() if ch.isalnum())[:32] or "host"


def _tmp_pattern(out: Path, kind: str = "tmp") -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(out.name)}\.{kind}-(\d+)-([A-Za-z0-9]*)-")


def _stale_siblings(out: Path, kind: str) -> list[tuple[Path, int]]:
    """The ``.NAME.<kind>-PID-HOST-*`` folders next to ``out`` made on this machine by processes that are gone,
    each with that pid."""
    pat, host, found = _tmp_pattern(out, kind), _host_tag(), []
    try:
        entries = list(out.parent.iterdir())
    except OSError:
        return found
    for p in entries:
        mt = pat.match(p.name)
        if mt is None or not p.is_dir() or p.is_symlink() or mt.group(2) != host:
            continue
        pid = int(mt.group(1))
        if pid == os.getpid() or _process_alive(pid):
            continue
        found.append((p, pid))
    return found


def restore_interrupted_commit(out: Path) -> Path | None:
    """Put back the previous ``out`` that :func:`commit_folder` had moved aside (``.NAME.old-PID-HOST-*``) when its
    process was killed before the new folder took its place: ``out`` had vanished, its old results hidden and
    never cleaned (found by a user probe). That case, and only it, leaves the dead process's new folder beside
    it too (``.NAME.tmp-PID-...``, not yet renamed); an aside folder without one is the remains of a removal the
    kill cut short after the new folder was in place (garbage, removed). Only where ``out`` is missing; returns
    the folder restored."""
    if out.exists():
        return None
    pending = {pid for _, pid in _stale_siblings(out, "tmp")}
    restored = None
    for old, pid in sorted(_stale_siblings(out, "old"), key=lambda op: op[0].stat().st_mtime, reverse=True):
        if restored is None and pid in pending and (old / FILE_LIST).is_file():
            try:
                os.replace(old, out)
                restored = out
                continue
            except OSError:  # another run restored it first
                pass
        shutil.rmtree(old, ignore_errors=True)
    return restored


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    except OverflowError:
        return False
    return True


def remove_stale_tmp(out: Path) -> list[Path]:
    """Remove the temporary siblings of ``out`` (``.NAME.tmp-PID-HOST-*``) left by runs that were killed.

    A folder is stale when it was made on this machine by a process that no longer exists (its pid and host are
    in its name). Folders of live processes (a run writing into the same destination right now) and folders
    made on other machines (a shared file system) are left alone. Returns the removed folders.
    """
    removed = [p for p, _ in _stale_siblings(out, "tmp")]
    for p in removed:
        shutil.rmtree(p, ignore_errors=True)
    return removed


def tmp_sibling(out: Path) -> Path:
    """A new empty folder next to ``out`` (same file system, so the final rename is atomic), mode 0777 & ~umask.

    Its name ``.NAME.tmp-PID-HOST-XXXX`` says which process made it, so the next run into the same destination
    removes it if that process was killed before it could clean up (:func:`remove_stale_tmp`).
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    restore_interrupted_commit(out)  # first: it tells a cut commit by the dead process's new folder beside it
    remove_stale_tmp(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-{_host_tag()}-", dir=out.parent))
    tmp.chmod(0o777 & ~current_umask())
    return tmp


#: the list of every file :func:`commit_folder` put into an output folder (relative paths, one per line)
FILE_LIST = ".spacerobot-files"


def _files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink())


def _folders_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_dir() and not p.is_symlink())


def _check_writable(out: Path) -> None:
    """A one-line ConfigError, before any work, if ``out`` cannot be written: a file where a parent folder must be,
    or a place where this process may not create anything (tried with a temporary folder, removed at once)."""
    anc = out.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"cannot write {out}: {anc} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{out.name}.probe-", dir=anc))
    except OSError as exc:
        raise ConfigError(f"cannot write {out}: {exc.strerror or exc} (in {anc})") from None


def check_folder_writable(out: Path) -> None:
    """A one-line ConfigError, before any work, if the folder ``out`` cannot be written into: it is a file, or
    this process may not create anything in it (an existing one: tried inside it), or where it would be made."""
    if out.is_dir():
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".probe-", dir=out))
        except OSError as exc:
            raise ConfigError(f"cannot write {out}: {exc.strerror or exc}") from None
        return
    if out.exists():
        raise ConfigError(f"cannot write {out}: exists and is not a folder")
    _check_writable(out)


#: what atomic_write and animate's mkstemp leave when a kill stops them mid-write: ``.tmp-`` and 8 random characters
_LEFTOVER = re.compile(r"^\.tmp-[a-z0-9_]{8}(\.[A-Za-z0-9]+)?$")


def _leftover(relative: str) -> bool:
    """True for a temporary file spacerobot's own interrupted write left (not the user's: replaced with the
    folder like the files it lists)."""
    return bool(_LEFTOVER.match(Path(relative).name))


def check_replaceable(out: Path) -> None:
    """Refuse to replace anything but a missing or empty folder, or one that spacerobot wrote and nobody added to.

    Replacing ``--out .`` or a home directory whole would destroy unrelated files, so a non-empty folder must
    hold one of :data:`OUTPUT_MARKERS` and the list of files :func:`commit_folder` wrote (:data:`FILE_LIST`);
    without the list (a campaign or tuning folder, which grows chunk by chunk; a user's folder that happens to
    hold a ``manifest.json``; a copy that lost the hidden list) nothing proves the rest is spacerobot's, and the
    replacement is refused. A file or folder added since (the user's notes, a figure saved beside the results, a
    file copied in, an empty folder made there) is never deleted by replacing the folder; the replacement is
    refused, naming them. A file spacerobot
    itself wrote there later (an animation: :func:`record_written`) is on the list, and is replaced with the
    folder, as is the temporary file of one of its own writes that a kill interrupted (``.tmp-xxxxxxxx.mp4``).
    """
    _check_writable(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError(f"{out} exists and is not a folder")
    if not any(out.iterdir()):
        return
    if not any((out / m).is_file() for m in OUTPUT_MARKERS):
        raise ConfigError(f"refusing to replace {out}: it is not empty and not a spacerobot output folder (it has "
                          f"no {' or '.join(OUTPUT_MARKERS)}); choose another --out or remove it yourself")
    listing = out / FILE_LIST
    if not listing.is_file():  # not written by commit_folder: a marker alone proves nothing about the rest
        raise ConfigError(f"refusing to replace {out}: it does not list the files spacerobot wrote there "
                          f"({FILE_LIST}), so it may hold files that are not spacerobot's (a campaign or tuning "
                          "folder, a folder of yours with a manifest.json, a run folder copied without its hidden "
                          "file); choose another --out or remove it yourself")
    written = set(listing.read_text(encoding="utf-8").splitlines())
    files = _files_under(out)
    added = [f for f in files if f not in written and f != FILE_LIST and not _leftover(f)]
    # a folder the user made (empty, or holding only other such folders) is theirs too
    mine = {str(q) for f in written for q in Path(f).parents}
    holding = {str(q) for f in files for q in Path(f).parents}  # a folder with a file in it: that file is named
    added += [d + "/" for d in _folders_under(out) if d not in mine and d not in holding]
    if added:
        more = f" and {len(added) - 3} more" if len(added) > 3 else ""
        raise ConfigError(f"refusing to replace {out}: it holds files spacerobot did not write there "
                          f"({', '.join(added[:3])}{more}); move them out, or choose another --out")


def commit_folder(tmp: Path, out: Path) -> None:
    """Move the finished ``tmp`` folder to ``out``, replacing an existing ``out`` whole (see
    :func:`check_replaceable`)."""
    check_replaceable(out)
    (tmp / FILE_LIST).write_text("".join(f + "\n" for f in _files_under(tmp)), encoding="utf-8")
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{os.getpid()}-{_host_tag()}-", dir=out.parent))
        old.rmdir()
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def output_folders_holding(path: Path) -> list[Path]:
    """The spacerobot output folders that ``path`` lies in (those of its ancestors that list their files in
    :data:`FILE_LIST` and hold one of :data:`OUTPUT_MARKERS`), nearest first."""
    p = Path(os.path.abspath(path))
    return [d for d in p.parents if (d / FILE_LIST).is_file() and any((d / m).is_file() for m in OUTPUT_MARKERS)]


def written_here(path: Path) -> Path | None:
    """The nearest output folder whose list of files (:data:`FILE_LIST`) names ``path``, or None: a file there
    that spacerobot wrote, which it may replace."""
    p = Path(os.path.abspath(path))
    for folder in output_folders_holding(p):
        if str(p.relative_to(folder)) in (folder / FILE_LIST).read_text(encoding="utf-8").splitlines():
            return folder
    return None


def record_written(path: Path) -> list[Path]:
    """Add ``path``, a file spacerobot has just written, to the list of every output folder it lies in.

    So an animation that ``spacerobot animate`` writes into a run folder (its default place) counts as
    spacerobot's own file there: the next ``spacerobot run --out`` into that folder replaces it with the folder,
    where a file the user put there still makes :func:`check_replaceable` refuse. Call it after ``path`` is in
    place: if the process dies in between, the file is merely unlisted (a replacement is refused, the safe side),
    never listed while it is still somebody else's. Each list is rewritten with :func:`atomic_write`. Returns the
    folders whose lists now name ``path``.
    """
    p = Path(os.path.abspath(path))
    done = []
    for folder in output_folders_holding(p):
        listing = folder / FILE_LIST
        names = listing.read_text(encoding="utf-8").splitlines()
        rel = str(p.relative_to(folder))
        if rel not in names:
            text = "".join(f + "\n" for f in sorted([*names, rel]))
            atomic_write(listing, lambda fh, text=text: fh.write(text.encode("utf-8")))
        done.append(folder)
    return done
