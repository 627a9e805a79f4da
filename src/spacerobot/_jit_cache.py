"""Keep Numba's on-disk cache consistent with the package's sources.

Numba invalidates a cached function only when *its own* source file changes. The driver (sim/driver.py) compiles
the controller laws, the dynamics kernels, the actuator and the references into itself, so after an edit to, say,
control/mbft.py a stale cache would keep running the old law. Before any kernel is imported, this module hashes
every source file of the package that holds compiled code and, when the hash differs from the one recorded
beside the cache, deletes the package's cached kernels (``*.nbi``, ``*.nbc``) so that they are compiled again
from the sources.

The cache is the package's ``__pycache__`` folders, or, when ``NUMBA_CACHE_DIR`` is set, the package's folders
inside it (Numba names each after its source folder and a hash of that folder's path). It costs about a
millisecond at import.

Numba's cache index is not safe against two processes *writing* new specialisations of one function at the same
time (both may pick the same data file). Parallel users should therefore either compile first and fork (as
``spacerobot reproduce`` does) or give each process its own ``NUMBA_CACHE_DIR`` (as the test suite does).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
_STAMP_NAME = "numba-sources.sha256"


def sources_digest(root: Path = _ROOT) -> str:
    """SHA-256 over the relative paths and contents of every source file that defines compiled code.

    Files without Numba (report, CLI, scenarios) are left out, so editing them never forces a recompile.
    """
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        data = path.read_bytes()
        if b"numba" not in data and b"import kernel" not in data:  # compiled code comes through _jit.kernel
            continue
        h.update(str(path.relative_to(root)).encode())
        h.update(data)
    return h.hexdigest()


def _cache_files(root: Path, cache_dir: str | None) -> Iterator[Path]:
    if cache_dir:
        # Numba names a source folder's cache "<folder name>_<sha1 of its absolute path>" inside NUMBA_CACHE_DIR
        for folder in {p.parent for p in root.rglob("*.py")}:
            path = os.path.abspath(folder)
            sub = Path(cache_dir) / f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"
            yield from (f for pattern in ("*.nbi", "*.nbc") for f in sub.glob(pattern))
    else:
        yield from (f for pattern in ("*.nbi", "*.nbc") for f in root.rglob(f"__pycache__/{pattern}"))


def ensure_fresh_cache(root: Path = _ROOT, cache_dir: str | None = None) -> bool:
    """Delete the package's Numba cache if the sources changed since it was written; True if it was cleared."""
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") if cache_dir is None else cache_dir
    stamp = (Path(cache_dir) if cache_dir else root / "__pycache__") / _STAMP_NAME
    digest = sources_digest(root)
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    for f in list(_cache_files(root, cache_dir)):
        with contextlib.suppress(OSError):
            f.unlink()
    with contextlib.suppress(OSError):  # a read-only install: Numba then caches elsewhere by itself
        stamp.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=stamp.parent, prefix=".stamp-")
        with os.fdopen(fd, "w") as fh:
            fh.write(digest + "\n")
        os.replace(tmp, stamp)
    return True


ensure_fresh_cache()  # on import, i.e. before any kernel of the package is imported (see spacerobot/__init__.py)
