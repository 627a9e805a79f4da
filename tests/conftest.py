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


# --- one quick reproduction per test session, shared by every xdist worker --------------------------------------

import fcntl  # noqa: E402  (after the NUMBA_CACHE_DIR set-up above, which must come first)
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import pytest  # noqa: E402


@dataclass(frozen=True)
class QuickReproduction:
    """``spacerobot reproduce --quick --out <out>`` run once through the CLI: its exit code, output and folder."""

    returncode: int
    stdout: str
    stderr: str
    out: Path  #: the results folder (its parent holds nothing else)


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory) -> QuickReproduction:
    """The quick reproduction, run by whichever worker asks first; the others wait on a lock and read its record.

    test_cli's end-to-end check and the headless-browser report checks both need one, and it is the suite's most
    expensive step (about a minute), so it is made once. Tests must treat ``out`` as read-only.
    """
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # xdist: every worker's common parent
    home = shared / "quick-reproduction"
    home.mkdir(exist_ok=True)
    record = home / "record.json"
    out = home / "folder" / "results"
    with open(home / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.exists():
            out.parent.mkdir(exist_ok=True)
            exe = Path(sys.executable).with_name("spacerobot")
            env = {**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}
            p = subprocess.run([str(exe), "reproduce", "--quick", "--out", str(out)], capture_output=True,
                               text=True, timeout=900, env=env, check=False)
            tmp = record.with_suffix(".tmp")
            tmp.write_text(json.dumps({"returncode": p.returncode, "stdout": p.stdout, "stderr": p.stderr}))
            tmp.replace(record)
    r = json.loads(record.read_text())
    return QuickReproduction(r["returncode"], r["stdout"], r["stderr"], out)
