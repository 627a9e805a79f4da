"""Keep Numba's on-disk cache consistent with the package's sources, file by file.

Numba invalidates a cached function only when *its own* source file changes. A compiled function also contains
the kernels it calls from other files (e.g. the driver contains ``forward_dynamics_into`` from model/kernels.py),
so after an edit to such a dependency a stale cache would keep running the old code. Before any kernel is
imported, this module computes for every source file that holds compiled code a digest of its own text *and of
every package file it imports, transitively* (its relative imports). A file whose digest differs
from the one recorded beside the cache has its cached kernels (``<stem>.*.nbi``, ``*.nbc``) deleted, and only
those: editing control/mbft.py recompiles MBFT's law, not the driver or the other laws, because the driver
receives laws as first-class functions and imports none of them.

The cache is the package's ``__pycache__`` folders, or, when ``NUMBA_CACHE_DIR`` is set, the package's folders
inside it (Numba names each after its source folder and a hash of that folder's path), or, for an install whose
folders cannot be written, the same layout in Numba's user-wide folder (``~/.cache/numba``). It costs a few
milliseconds at import.

Numba's cache index is not safe against two processes *writing* new specialisations of one function at the same
time: ``IndexDataCacheFile.save`` reads the index, picks the first free data-file number, writes the index, then
the data, so two writers can claim the same number and a later load runs another specialisation's code (or a
reader sees the new index before its data file). :func:`lock_numba_cache`, installed on import, serialises those
steps across processes with an advisory lock (``fcntl.flock``) on one file per cache folder: an exclusive lock
around each save (and each stale-file deletion below), a shared one around each load. Processes that start on one
cold cache, such as pytest-xdist workers or two ``spacerobot run`` at once, then share it safely; a process that
needs a function another has already compiled loads it. The lock covers every Numba cache in the process (a
user's laws too). Where ``fcntl`` is missing (Windows) nothing is locked, and parallel users should compile first
and then start workers (as ``spacerobot reproduce`` and the campaigns do) or give each process its own
``NUMBA_CACHE_DIR``. ``flock`` is local to one machine: a cache folder on a network file system shared by
several hosts is not protected.

A user's law in a user's module is cached by Numba next to that module; it is invalidated when its own file
changes (Numba's rule). If it calls spacerobot kernels and spacerobot itself is upgraded, clear that cache.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import re
import stat
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

_ROOT = Path(__file__).resolve().parent
_STAMP_NAME = "numba-sources.json"
LOCK_NAME = ".numba-cache.lock"  #: the lock file in each cache folder (:func:`lock_numba_cache`)


def _compiled(data: bytes) -> bool:
    return b"numba" in data or b"import kernel" in data  # compiled code comes through _jit.kernel


def _module_of(root: Path, path: Path) -> tuple[str, ...]:
    rel = path.relative_to(root).with_suffix("")
    parts = rel.parts
    return parts[:-1] if parts[-1] == "__init__" else parts


_FROM = re.compile(rb"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(rb"^[ \t]*import[ \t]+([^\n]*)", re.M)


def _imports(root: Path, path: Path, text: bytes) -> set[Path]:
    """Package files that ``path`` imports (relative imports, and absolute ``spacerobot.`` ones), read with a
    regular expression over the source (an ``ast`` walk costs about 50 times more at every import)."""
    pkg = _module_of(root, path) if path.name == "__init__.py" else _module_of(root, path)[:-1]
    top = root.name
    out: set[Path] = set()
    mods: list[tuple[str, ...]] = []
    for dots, module, names in _FROM.findall(text):
        level = len(dots)
        mod_parts = tuple(module.decode().split(".")) if module else ()
        if level:
            base = pkg[: len(pkg) - level + 1] if level > 1 else pkg
            mod = (*base, *mod_parts)
        elif mod_parts and mod_parts[0] == top:
            mod = mod_parts[1:]
        else:
            continue
        mods.append(mod)
        for name in names.decode().strip("()").replace("\n", " ").split(","):
            word = name.strip().split(" ")[0]
            if word.isidentifier():
                mods.append((*mod, word))
    for line in _IMPORT.findall(text):
        for name in line.decode().split(","):
            parts = name.strip().split(" ")[0].split(".")
            if parts[0] == top:
                mods.append(tuple(parts[1:]))
    for parts in mods:  # package __init__ files only re-export: following them would link every module
        cand = root.joinpath(*parts).with_suffix(".py") if parts else None
        if cand is not None and cand.is_file():
            out.add(cand)
    return out


def source_digests(root: Path = _ROOT) -> dict[str, str]:
    """{relative path: digest} for every source file with compiled code; a digest covers the file and every
    package file it imports, transitively."""
    texts: dict[Path, bytes] = {}
    deps: dict[Path, set[Path]] = {}
    for path in sorted(root.rglob("*.py")):
        data = path.read_bytes()
        texts[path] = data
        deps[path] = _imports(root, path, data)
    out: dict[str, str] = {}
    for path, data in texts.items():
        if not _compiled(data):
            continue
        closure, todo = {path}, [path]
        while todo:
            for d in deps.get(todo.pop(), ()):
                if d not in closure and d in texts:
                    closure.add(d)
                    todo.append(d)
        h = hashlib.sha256()
        for p in sorted(closure):
            if _compiled(texts[p]) or p == path:  # files without compiled code cannot change compiled code
                h.update(str(p.relative_to(root)).encode())
                h.update(texts[p])
        out[str(path.relative_to(root))] = h.hexdigest()
    return out


def sources_digest(root: Path = _ROOT) -> str:
    """One digest over every compiled source (for reports and bug reports)."""
    return hashlib.sha256(json.dumps(source_digests(root), sort_keys=True).encode()).hexdigest()


def _cache_folder(root: Path, folder: Path, cache_dir: str | None) -> Path:
    if cache_dir:
        # Numba names a source folder's cache "<folder name>_<sha1 of its absolute path>" inside NUMBA_CACHE_DIR
        path = os.path.abspath(folder)
        return Path(cache_dir) / f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"
    return folder / "__pycache__"


def _cache_files(root: Path, rel: str, cache_dir: str | None) -> Iterator[Path]:
    src = root / rel
    folder = _cache_folder(root, src.parent, cache_dir)
    for pattern in (f"{src.stem}.*.nbi", f"{src.stem}.*.nbc"):
        yield from folder.glob(pattern)


def _writable(folder: Path) -> bool:
    """Whether ``folder`` can be created and written (Numba's own test: a temporary file in it)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def _in_tree_writable(root: Path) -> bool:
    """Whether Numba can cache next to the sources (its first choice: it tries the same way, a temporary file in
    ``__pycache__``). A read-only install (site-packages a user cannot write) makes it cache user-wide instead."""
    return _writable(root / "__pycache__")


def user_wide_cache_dir() -> str:
    """Where Numba caches when it cannot write next to the sources (``~/.cache/numba`` on Linux), laid out as
    ``NUMBA_CACHE_DIR`` is: one ``<folder>_<sha1 of its path>`` folder per source folder."""
    from numba.misc.appdirs import AppDirs

    return str(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def ensure_fresh_cache(root: Path = _ROOT, cache_dir: str | None = None) -> list[str]:
    """Delete the cached kernels of every source file whose digest changed since the cache was written; returns
    the relative paths whose cache was cleared (empty when everything is fresh).

    The cache is where Numba puts it: ``cache_dir`` (default ``NUMBA_CACHE_DIR``), else the ``__pycache__``
    folders when they can be written, else Numba's user-wide folder (:func:`user_wide_cache_dir`), whose record
    of the digests sits in the package folder's own cache folder there (one per installation)."""
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") if cache_dir is None else cache_dir
    if cache_dir:
        stamp = Path(cache_dir) / _STAMP_NAME
    elif _in_tree_writable(root):
        stamp = root / "__pycache__" / _STAMP_NAME
    else:  # a read-only install: before, its user-wide cache was never checked and ran stale kernels
        cache_dir = user_wide_cache_dir()
        stamp = _cache_folder(root, root, cache_dir) / _STAMP_NAME
    digests = source_digests(root)
    try:
        old = json.loads(stamp.read_text())
        if not isinstance(old, dict):
            old = {}
    except (OSError, ValueError):
        old = {}
    stale = sorted(rel for rel, d in digests.items() if old.get(rel) != d)
    if not stale:
        return []
    for rel in stale:
        files = list(_cache_files(root, rel, cache_dir))
        if not files:
            continue
        with folder_lock(str(files[0].parent), exclusive=True):  # no other process half-way through a load
            for f in files:
                with contextlib.suppress(OSError):
                    f.unlink()
    with contextlib.suppress(OSError):  # a read-only install: Numba then caches elsewhere by itself
        stamp.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=stamp.parent, prefix=".stamp-")
        with os.fdopen(fd, "w") as fh:
            json.dump(digests, fh, indent=0, sort_keys=True)
        os.replace(tmp, stamp)
    return stale


@contextlib.contextmanager
def folder_lock(folder: str, *, exclusive: bool) -> Iterator[None]:
    """Hold an advisory lock on ``folder``'s :data:`LOCK_NAME` (exclusive, or shared) for the ``with`` block.

    Does nothing where the lock cannot be taken: no ``fcntl`` (Windows), a folder that does not exist yet (nothing
    to read there), one this process may not write (a read-only install; Numba then caches elsewhere), or a file
    system that refuses ``flock`` (some network mounts). A cache operation never fails because of the lock.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    try:
        fd = os.open(os.path.join(folder, LOCK_NAME), os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        yield
        return
    try:
        with contextlib.suppress(OSError):  # a file system without flock (some network mounts): as Numba alone
            fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def lock_numba_cache() -> bool:
    """Make Numba's cache files safe for concurrent processes (module docstring): wraps
    ``numba.core.caching.IndexDataCacheFile``'s ``save`` and ``flush`` in an exclusive :func:`folder_lock` of
    the cache folder and ``load`` in a shared one. Idempotent; returns False (and changes nothing) if this Numba
    has no such class or methods (a newer layout: the cache is then as safe as Numba makes it)."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    cls = getattr(caching, "IndexDataCacheFile", None)
    if cls is None or not all(callable(getattr(cls, n, None)) for n in ("save", "load", "flush")):
        return False
    if getattr(cls, "_spacerobot_locked", False):
        return True

    def wrap(method: Any, exclusive: bool) -> Any:
        @functools.wraps(method)  # keeps Numba's name and docstring, and __wrapped__ for unlock_numba_cache
        def locked(self: Any, *args: Any) -> Any:
            with folder_lock(self._cache_path, exclusive=exclusive):
                return method(self, *args)

        return locked

    cls.save = wrap(cls.save, True)
    cls.flush = wrap(cls.flush, True)
    cls.load = wrap(cls.load, False)
    cls._spacerobot_locked = True
    return True


def unlock_numba_cache() -> None:
    """Undo :func:`lock_numba_cache` (for tests: the negative control of the lock)."""
    from numba.core import caching

    cls = caching.IndexDataCacheFile
    if getattr(cls, "_spacerobot_locked", False):
        for n in ("save", "load", "flush"):
            setattr(cls, n, getattr(cls, n).__wrapped__)
        cls._spacerobot_locked = False


def _private_temp_folder() -> Path:
    """``<tmp>/spacerobot-numba-cache-<uid>``, created mode 0o700, used only if it is a real folder that this
    user owns and nobody else can write (another user could otherwise plant compiled code in it); else a new
    ``mkdtemp`` folder. Raises OSError if the temporary folder cannot be written either."""
    getuid = getattr(os, "getuid", None)
    if getuid is not None:
        path = Path(tempfile.gettempdir()) / f"spacerobot-numba-cache-{getuid()}"
        with contextlib.suppress(FileExistsError):
            path.mkdir(mode=0o700)
        with contextlib.suppress(OSError):
            st = path.lstat()
            if stat.S_ISDIR(st.st_mode) and st.st_uid == getuid() and not st.st_mode & 0o022 and _writable(path):
                return path
    return Path(tempfile.mkdtemp(prefix="spacerobot-numba-cache-"))


def ensure_cache_location(root: Path = _ROOT) -> str | None:
    """Make the folder Numba caches compiled code in the one this module checks, and give Numba one if it has
    none; returns the folder when it is not the one asked for (None: Numba caches where the user or the default
    says).

    Numba tries ``NUMBA_CACHE_DIR``, then the package's ``__pycache__`` folders, then ``~/.cache/numba``, each
    only if it can be written. Two consequences were wrong:

    * a ``NUMBA_CACHE_DIR`` that cannot be written was passed over in silence, and :func:`ensure_fresh_cache`
      checked that folder while Numba cached in the package's folders, unchecked (stale kernels after an edit).
      Now the variable is dropped for this process, so both use the same folder, with a warning;
    * with none writable, decorating the first cached kernel raised ("no locator available"), so ``import
      spacerobot`` failed with a traceback in a read-only install run by a user whose home cannot be written (a
      locked-down cluster node or container). Now the cache goes to a private temporary folder
      (:func:`_private_temp_folder`), set as ``NUMBA_CACHE_DIR`` for this process and the processes it starts
      (compile helper, workers), with a warning that names it. If the temporary folder cannot be written either,
      the import fails with one line that says what to set.

    Each case warns once, with a :class:`~spacerobot.errors.CacheLocationWarning`.
    """
    from numba.core import config

    asked = os.environ.get("NUMBA_CACHE_DIR")
    if asked and _writable(Path(asked)):
        return None
    if asked:  # Numba ignores it: so does this process, and so do the processes it starts
        del os.environ["NUMBA_CACHE_DIR"]
        config.CACHE_DIR = ""
    if _in_tree_writable(root):
        folder = f"the package's __pycache__ folders under {root}"
    elif _writable(Path(user_wide_cache_dir())):
        folder = user_wide_cache_dir()
    else:
        try:
            folder = str(_private_temp_folder())
        except OSError as exc:
            raise ImportError(f"spacerobot: no writable folder for Numba's compiled code (NUMBA_CACHE_DIR, the "
                              f"package folder, ~/.cache/numba and the temporary folder: {exc.strerror or exc}); "
                              f"set NUMBA_CACHE_DIR to a writable folder") from None
        os.environ["NUMBA_CACHE_DIR"] = config.CACHE_DIR = folder
    if not asked and not os.environ.get("NUMBA_CACHE_DIR"):
        return None  # the default, and Numba can write it
    from .errors import CacheLocationWarning

    tried = f"NUMBA_CACHE_DIR={asked}" if asked else f"{root}, {user_wide_cache_dir()}"
    warnings.warn(f"Numba cannot write its compiled code to {tried}: it is kept in {folder} instead; set "
                  f"NUMBA_CACHE_DIR to a writable folder of your choice", CacheLocationWarning, stacklevel=2)
    return folder


lock_numba_cache()  # on import, before any kernel of the package is compiled or loaded
ensure_cache_location()  # before any kernel is decorated: Numba raises at decoration if it has nowhere to cache
ensure_fresh_cache()  # on import, i.e. before any kernel of the package is imported (see spacerobot/__init__.py)
