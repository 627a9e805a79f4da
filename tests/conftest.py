"""Test-session set-up: each pytest-xdist worker gets its own Numba cache folder.

Numba's cache index is not safe against two processes writing new specialisations of one function at once (both
can claim the same data file, and a later load then runs another specialisation's code). Giving every worker its
own ``NUMBA_CACHE_DIR`` (kept between runs under .pytest_cache, and cleared by spacerobot's source-hash check when
a compiled source changes) makes that impossible. It must happen before spacerobot, hence Numba, is imported.
"""

from __future__ import annotations

import os
from pathlib import Path

_worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
os.environ["NUMBA_CACHE_DIR"] = str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "numba" / _worker)
