"""The built-in pool's workers exit when the campaign process dies without a chance to stop them (``kill -9``,
an out-of-memory kill). Before the fix they were re-parented and stayed alive, blocked, forever.

Also when the parent dies while a spawned worker is still importing the package (the first ~1.5 s): the worker
read its parent's pid only then, got 1, and so never saw a change (a user probe left workers alive for 11 min).
The pid is now passed in. And the reproduction's pool (fork) has the same guard.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

_PARENT = """
import time
from spacerobot.campaigns.engines import engine

if __name__ == "__main__":
    eng = engine(None, 2, None, 10.0)
    futures = [eng.executor.submit(time.sleep, 0.5) for _ in range(2)]
    for f in futures:
        f.result()
    print(" ".join(str(p) for p in eng.executor._processes), flush=True)
    time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has exited (only its parent's reaping is left)


_EARLY = """
import time
from spacerobot.campaigns.engines import engine

if __name__ == "__main__":
    eng = engine(None, 2, None, 10.0)
    futures = [eng.executor.submit(time.sleep, 0.5) for _ in range(2)]  # spawns the workers, which now import
    print(" ".join(str(p) for p in eng.executor._processes), flush=True)
    time.sleep(600)
"""

_REPRODUCTION = """
import time
from spacerobot.experiments import _pool

if __name__ == "__main__":
    pool = _pool(2)
    futures = [pool.submit(time.sleep, 0.5) for _ in range(2)]
    for f in futures:
        f.result()
    print(" ".join(str(p) for p in pool._processes), flush=True)
    time.sleep(600)
"""


def _outlive(tmp_path: Path, code: str) -> list[int]:
    """Start ``code`` (which prints its pool's worker pids), kill -9 it, and return the workers still alive
    after 10 s (killed then, so that a failing check leaves nothing behind)."""
    script = tmp_path / "parent.py"
    script.write_text(code, encoding="utf-8")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        workers = [int(p) for p in line.split()]
        assert len(workers) == 2, line
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    left = [p for p in workers if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_their_parent_dies_while_they_import(tmp_path: Path) -> None:
    assert not _outlive(tmp_path, _EARLY), "workers outlived a parent killed while they were starting"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_reproductions_workers_exit_when_their_parent_is_killed(tmp_path: Path) -> None:
    assert not _outlive(tmp_path, _REPRODUCTION), "the reproduction's workers outlived their parent"


def test_exit_with_parent_exits_at_once_for_a_dead_parent_and_not_for_a_live_one() -> None:
    code = ("import os, time\nfrom spacerobot._workers import exit_with_parent\nexit_with_parent({})\n"
            "time.sleep(0.3)\nprint('alive')")
    gone = subprocess.run([sys.executable, "-c", code.format("os.getppid() + 10**7")], capture_output=True,
                          text=True, timeout=60)
    assert gone.returncode == 1 and "alive" not in gone.stdout
    kept = subprocess.run([sys.executable, "-c", code.format("os.getppid()")], capture_output=True, text=True,
                          timeout=60)  # negative control: the parent is alive
    assert kept.returncode == 0 and kept.stdout.strip() == "alive"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_exit_when_their_parent_is_killed(tmp_path: Path) -> None:
    assert not _outlive(tmp_path, _PARENT), "workers outlived their parent"
