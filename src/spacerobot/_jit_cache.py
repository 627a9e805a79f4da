"""Keep Numba's on-disk cache consistent with the package's sources.

Numba invalidates a cached function only when *its own* source file changes. The driver (sim/driver.py) compiles
the controller laws, the dynamics kernels, the actuator and the references into itself, so after an edit to, say,
control/mbft.py a stale cache would keep running the old law. Before any kernel is imported, this module hashes
every source file of the package that holds compiled code and, when the hash differs from the one recorded
beside the cache, deletes the package's cached kernels (``__pycache__/*.nbi``, ``*.nbc``) so that they are
compiled again from the sources.

It costs about a millisecond at import. When ``NUMBA_CACHE_DIR`` points elsewhere, the user manages that cache.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
_STAMP = _ROOT / "__pycache__" / "numba-sources.sha256"


def sources_digest(root: Path = _ROOT) -> str:
    """SHA-256 over the relative paths and contents of every source file that defines compiled code.

    Files without Numba (report, CLI, scenarios) are left out, so editing them never forces a recompile.
    """
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        data = path.read_bytes()
        if b"numba" not in data:
            continue
        h.update(str(path.relative_to(root)).encode())
        h.update(data)
    return h.hexdigest()


def ensure_fresh_cache(root: Path = _ROOT, stamp: Path = _STAMP) -> bool:
    """Delete the package's Numba cache if the sources changed since it was written; True if it was cleared."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    digest = sources_digest(root)
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    for pattern in ("*.nbi", "*.nbc"):
        for f in root.rglob(f"__pycache__/{pattern}"):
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
