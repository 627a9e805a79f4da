"""Test-session set-up: every pytest-xdist worker, and every process a test starts, shares one Numba cache folder.

Numba's cache index alone is not safe against two processes writing new specialisations of one function at once
(both can claim the same data file, and a later load then runs another specialisation's code). spacerobot locks
the cache files on import (``spacerobot._jit_cache.lock_numba_cache``; tests/test_jit_cache.py checks it, with
an unlocked negative control), so the workers share one ``NUMBA_CACHE_DIR``, kept between runs under
.pytest_cache and cleared by spacerobot's source-hash check when a compiled source changes: a kernel one worker
has compiled, the other loads. It must be set before spacerobot, hence Numba, is imported (the imports
above import neither).
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import pytest

os.environ["NUMBA_CACHE_DIR"] = str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "numba" / "shared")

# A suite started as a background command without job control (`make test &` in a script, `(make test &)`)
# inherits SIGINT ignored, and so does every process it starts: the tests that send a command SIGINT
# (test_interrupt.py, test_campaigns.py, test_file_safety_probe.py) would then see it ignored, as the command
# rightly does (cli._Interrupt.install). Python's own handler here means the processes the tests start begin with
# SIGINT's default action, as from a terminal.
if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


# --- one quick reproduction per test session, shared by every xdist worker --------------------------------------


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
