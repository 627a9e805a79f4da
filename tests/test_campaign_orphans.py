"""The built-in pool's workers exit when the campaign process dies without a chance to stop them (``kill -9``,
an out-of-memory kill). Before the fix they were re-parented and stayed alive, blocked, forever."""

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


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_exit_when_their_parent_is_killed(tmp_path: Path) -> None:
    script = tmp_path / "parent.py"
    script.write_text(_PARENT, encoding="utf-8")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        workers = [int(p) for p in line.split()]
        assert len(workers) == 2 and all(_alive(p) for p in workers), line
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    left = [p for p in workers if _alive(p)]
    for p in left:  # do not leave them behind if the check fails
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} outlived their parent"
