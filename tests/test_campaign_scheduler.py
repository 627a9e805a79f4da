"""``--scheduler`` pointing at something that is not a Dask scheduler (an HTTP server, a silent service) is the
documented one-line error with exit 2, within about ``--connect-timeout``, and nothing is printed at exit. Before
the fix: ``internal error (MemoryError: Unable to allocate 3.07 EiB)`` and a ``Client.__del__`` traceback, or a
hang far past the timeout. The servers are local sockets in this test (no network)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

ENV = {**os.environ, "COLUMNS": "160", "NO_COLOR": "1"}
SPEC = """
schema_version = 1
name = "sched"
title = "scheduler check"
scenario = "pd"
runs = 2
chunk_size = 1

[solver]
method = "rk4"
t_final = 0.1

[[parameter]]
path = "plant.masses[1]"
distribution = "uniform"
low = -0.1
high = 0.1
mode = "relative"
"""


def _http_at_once(conn: socket.socket) -> None:
    """Answers every connection with an HTTP error at once (a proxy, a dashboard port)."""
    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
    time.sleep(0.2)


def _silent(conn: socket.socket) -> None:
    """Accepts and never answers (as http.server does while it waits for a request line)."""
    time.sleep(30)


@pytest.fixture(params=[_http_at_once, _silent], ids=["http-reply", "silent"])
def server(request: pytest.FixtureRequest) -> Iterator[str]:
    handler: Callable[[socket.socket], None] = request.param
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    srv.settimeout(0.2)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except (TimeoutError, OSError):
                continue

            def one(c: socket.socket = conn) -> None:
                try:
                    handler(c)
                finally:
                    c.close()

            threading.Thread(target=one, daemon=True).start()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    stop.set()
    th.join(2)
    srv.close()


def test_a_service_that_is_not_a_dask_scheduler_is_one_line_within_the_timeout(server: str, tmp_path: Path) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC, encoding="utf-8")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "spacerobot.cli", "campaign", str(spec), "--out", str(tmp_path / "o"),
                        "--scheduler", server, "--connect-timeout", "2"], capture_output=True, text=True,
                       timeout=120, env=ENV, check=False)
    wall = time.perf_counter() - t0
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith(f"spacerobot: error: --scheduler {server}: cannot reach the Dask scheduler ("), lines[0]
    assert wall < 2 + 25, wall  # the timeout, a second of grace, and the command's start and spec load
    assert not (tmp_path / "o").exists()


def test_the_probe_itself_returns_within_the_timeout(server: str) -> None:
    from spacerobot.campaigns.engines import _probe_scheduler

    t0 = time.perf_counter()
    reason = _probe_scheduler(server, 1.0)
    assert reason is not None and time.perf_counter() - t0 < 1.0 + 1.5, reason


def test_a_cluster_without_workers_is_one_line_not_an_endless_wait(tmp_path, monkeypatch) -> None:
    """A Dask cluster whose workers all left (one that cannot import spacerobot leaves at its first task; all of
    them killed) kept the campaign at 0/N for ever, without a word. With no worker for NO_WORKERS_S while tasks
    wait it now stops with a WorkersLostError naming the cause and the resume (the CLI: one line, exit 3)."""
    distributed = pytest.importorskip("distributed")
    from spacerobot.campaigns import engines, run_campaign
    from spacerobot.errors import WorkersLostError

    monkeypatch.setattr(engines, "NO_WORKERS_S", 2.0)
    monkeypatch.setattr(engines, "_POLL_S", 0.25)
    spec = tmp_path / "c.toml"
    spec.write_text('schema_version = 1\nname = "c"\ntitle = "t"\nscenario = "pd"\nruns = 2\nchunk_size = 1\n'
                    'requirement = "ok"\n[solver]\nmethod = "rk4"\nt_final = 0.05\n'
                    '[[parameter]]\npath = "plant.masses[1]"\ndistribution = "uniform"\nlow = -0.1\nhigh = 0.1\n'
                    'mode = "relative"\n', encoding="utf-8")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        t0 = time.monotonic()
        with pytest.raises(WorkersLostError, match=r"has had no workers for 2 s with 2 tasks waiting: start workers"):
            run_campaign(spec, tmp_path / "o", scheduler=cluster.scheduler_address, report=False)
        assert time.monotonic() - t0 < 60
        cluster.scale(1)  # negative control: with a worker the same command resumes and finishes
        cluster.wait_for_workers(1)
        res = run_campaign(spec, tmp_path / "o", scheduler=cluster.scheduler_address, report=False)
        assert res.chunks_run == 2 and res.table["status"].tolist() == ["ok", "ok"]
