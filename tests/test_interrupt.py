"""Ctrl-C (SIGINT) during `spacerobot run` or `spacerobot reproduce`, while Numba compiles the driver: the command
says it was interrupted, exits with status 130, leaves no temporary folder and leaves an existing output folder as
it was.

Each test gives the subprocess an empty NUMBA_CACHE_DIR, so compiling the driver takes tens of seconds, and sends
SIGINT shortly after the temporary output folder appears (the command creates it just before it compiles).
Before the fix the interrupted compilation surfaced as "internal error (RuntimeError): no compiled object yet for
<Library '_record' ...>" with status 3.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def _wait_for(pred, timeout: float, proc: subprocess.Popen) -> None:
    t0 = time.monotonic()
    while not pred():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the command ended (status {proc.returncode}) before it was interrupted: {err[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("the temporary output folder never appeared")
        time.sleep(0.05)


def _interrupt(tmp_path: Path, *args: str, delay: float = 1.5, cold: bool = True
               ) -> tuple[subprocess.CompletedProcess, Path, float]:
    """Run the command into ``out`` (an earlier spacerobot folder there), SIGINT ``delay`` s after its temporary
    folder appears (with an empty Numba cache: inside the compilation; ``cold=False``: the shared cache, inside
    the run); returns the finished process, ``out`` and the seconds from the signal to the exit."""
    from spacerobot._files import commit_folder, tmp_sibling

    out = tmp_path / "out"
    earlier = tmp_sibling(out)  # an earlier spacerobot output, as spacerobot writes it (with its list of files)
    (earlier / "run.json").write_text('{"earlier": true}', encoding="utf-8")
    (earlier / "keep.txt").write_text("earlier results", encoding="utf-8")
    commit_folder(earlier, out)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    if cold:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "empty-cache")
    proc = subprocess.Popen([sys.executable, "-m", "spacerobot.cli", *args, "--out", str(out)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for(lambda: any(p.name.startswith(".out.tmp-") for p in tmp_path.iterdir()), 300, proc)
    time.sleep(delay)  # inside the compilation of the driver (cold), or inside the run
    assert proc.poll() is None, "the command finished before it could be interrupted"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("the interrupted command did not exit")
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), out, time.monotonic() - sent


def _check(p: subprocess.CompletedProcess, tmp_path: Path, out: Path) -> None:
    assert p.returncode == 130, p.stderr[-3000:]
    assert "spacerobot: error: interrupted" in p.stderr, p.stderr[-3000:]
    assert "internal error" not in p.stderr and "Traceback" not in p.stderr, p.stderr[-3000:]
    leftovers = sorted(x.name for x in tmp_path.iterdir() if x.name.startswith(".out."))
    assert leftovers == [], leftovers
    assert sorted(x.name for x in out.iterdir()) == [".spacerobot-files", "keep.txt", "run.json"]  # untouched
    assert (out / "run.json").read_text(encoding="utf-8") == '{"earlier": true}'


def test_ctrl_c_while_run_compiles(tmp_path):
    p, out, _ = _interrupt(tmp_path, "run", "pd")
    _check(p, tmp_path, out)


def test_ctrl_c_during_a_long_compiled_run_exits_130_at_once(tmp_path):
    """Warm: the signal reaches the run itself (30,000 s of PD, ~40 s of compute); the compiled driver stops
    within a step (sim/interrupt.py) instead of the command waiting for t_final."""
    p, out, took = _interrupt(tmp_path, "run", "pd", "--set", "solver.t_final=30000", delay=3.0, cold=False)
    _check(p, tmp_path, out)
    assert took < 5.0, f"exited {took:.1f} s after SIGINT"


def test_ctrl_c_while_reproduce_compiles(tmp_path):
    p, out, _ = _interrupt(tmp_path, "reproduce", "--quick", "--jobs", "2")
    _check(p, tmp_path, out)


def test_the_handler_waits_until_the_main_thread_is_out_of_llvmlites_callbacks():
    """LLVM calls llvmlite's Python callbacks through ctypes; a KeyboardInterrupt raised in one is printed as a
    traceback and swallowed (seen with a warm cache: compilation went on for 20 s). The handler must not raise
    there, but retry (SIGALRM) and raise once the main thread is back in ordinary code."""
    from spacerobot.cli import _Interrupt

    ns: dict = {}
    exec(compile("def callback(handler, frame_of):\n    handler(signal.SIGINT, frame_of())\n",
                 f"{os.sep}site-packages{os.sep}llvmlite{os.sep}binding{os.sep}fake.py", "exec"), ns)
    ns["signal"] = signal
    previous = _Interrupt.install()
    try:
        ns["callback"](_Interrupt.handler, sys._getframe)  # inside "llvmlite": no exception escapes
        assert _Interrupt.received
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            time.sleep(5)  # the retry arrives here, in ordinary code
        assert time.monotonic() - t0 < 1.0
    finally:
        _Interrupt.uninstall(previous)
    # negative control: in ordinary code the handler raises at once
    with pytest.raises(KeyboardInterrupt):
        _Interrupt.handler(signal.SIGINT, sys._getframe())


def _early(cmd: list[str], tmp_path: Path, delay: float = 0.25) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(delay)  # the package is still importing (Numba, SciPy: over a second)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


def test_ctrl_c_while_the_command_is_still_starting_is_one_line(tmp_path):
    """A Ctrl-C in the first second or two, while the package imports, printed the import machinery's traceback
    and exited -2 (interruption probe): the handler of cli.main did not exist yet. spacerobot._start_guard sets
    one for that window when the process is the command. Imported as a library, a Ctrl-C is still Python's
    KeyboardInterrupt (the negative control)."""
    script = Path(sys.executable).parent / "spacerobot"
    commands = [[sys.executable, "-m", "spacerobot.cli", "run", "pd", "--no-figures", "--out", "o"]]
    if script.is_file():
        commands.append([str(script), "run", "pd", "--no-figures", "--out", "o"])
    for cmd in commands:
        p = _early(cmd, tmp_path)
        assert p.returncode == 130, (cmd, p.returncode, p.stderr[-2000:])
        assert "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr[-2000:]
        assert p.stderr.startswith("spacerobot: error: interrupted"), p.stderr
        assert not (tmp_path / "o").exists()
    lib = _early([sys.executable, "-c", "import spacerobot, time; time.sleep(30)"], tmp_path)
    assert lib.returncode != 130 and "KeyboardInterrupt" in lib.stderr


def _sigint_ignored(pid: int) -> bool:
    """Whether process ``pid`` ignores SIGINT (the SigIgn mask of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    raise AssertionError("no SigIgn line")


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads /proc/PID/status")
def test_a_command_started_with_sigint_ignored_keeps_it_ignored_as_python_does(tmp_path):
    """A POSIX shell starts a script's background commands with SIGINT ignored, so that a Ctrl-C meant for the
    script's foreground command does not stop them; Python then sets no KeyboardInterrupt handler. The command
    used to set its own handler regardless, once it reached main(). Negative control: started normally, the same
    command has replaced the default action by its handler at the same point."""
    start_ignored = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                     "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    seen = {}
    for ignored in (True, False):
        out = tmp_path / f"out-{ignored}"
        cmd = [sys.executable, *(["-c", start_ignored] if ignored else []), "-m", "spacerobot.cli", "run", "pd",
               "--no-figures", "--set", "solver.t_final=120", "--out", str(out)]
        proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env)
        _wait_for(lambda o=out: any(p.name.startswith(f".{o.name}.tmp-") for p in tmp_path.iterdir()), 300, proc)
        seen[ignored] = _sigint_ignored(proc.pid)  # main() has set (or kept) its handler before the folder
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=300)
        if ignored:
            assert proc.returncode == 0, stderr[-2000:]
            assert (out / "run.json").is_file()
        else:
            assert proc.returncode == 130, stderr[-2000:]
            assert not out.exists()
    assert seen == {True: True, False: False}


_CHILD_PROBE = """
import multiprocessing as mp, os, signal, sys
sys.path.insert(0, {here!r})
import sigint_probe

if __name__ == "__main__":
    if sys.argv[1] == "command":
        os.environ["SPACEROBOT_COMMAND_PID"] = str(os.getpid())  # as the command sets it for what it starts
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=sigint_probe.report, args=(q,))
    p.start()
    print(q.get(timeout=120))
    p.join()
"""

_PROBE_MODULE = """
import signal
import spacerobot  # noqa: F401  (what a worker imports before its initializer runs)


def report(q):
    h = signal.getsignal(signal.SIGINT)
    q.put("ignored" if h is signal.SIG_IGN else "default" if h is signal.default_int_handler else repr(h))
"""


@pytest.mark.parametrize("parent", ["command", "negative-control-a-plain-script"])
def test_a_worker_the_command_spawns_ignores_sigint_from_its_first_import(tmp_path, parent):
    """A Ctrl-C while a spawned worker was still importing the package (1-2 s, before its initializer ignores
    SIGINT) printed the worker's KeyboardInterrupt traceback above the command's one line (3 of 14 tries of
    `spacerobot tune`; found by a user probe). The command marks the processes it starts, and the package's first
    import ignores SIGINT there. Negative control: a spawned child of a plain script keeps Python's handler."""
    (tmp_path / "sigint_probe.py").write_text(_PROBE_MODULE, encoding="utf-8")
    script = tmp_path / "parent.py"
    script.write_text(_CHILD_PROBE.format(here=str(tmp_path)), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "SPACEROBOT_COMMAND_PID"}
    env["PYTHONPATH"] = str(ROOT / "src")
    p = subprocess.run([sys.executable, str(script), parent.split("-")[0]], capture_output=True, text=True,
                       timeout=300, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip() == ("ignored" if parent == "command" else "default")


def test_sigterm_ends_a_campaign_as_ctrl_c_does_with_status_143_and_its_session_recorded(tmp_path):
    """SIGTERM (a batch scheduler's stop, `kill PID`) killed the command at once: exit 143 with nothing said, the
    session unrecorded, and the manifest read as if the last finished session were the whole story (found by a
    user probe). Now it ends as Ctrl-C does: one line saying what is kept, the session recorded as interrupted,
    status 143 (128 + 15). Negative control: the same command run again resumes and completes."""
    import json

    spec = tmp_path / "c.toml"
    spec.write_text("""schema_version = 1
name = "term"
title = "SIGTERM"
scenario = "pd"
overrides = ["solver.t_final=0.5"]
runs = 400
seed = 1
chunk_size = 4
requirement = "ok"
[solver]
method = "rk4"
[[parameter]]
path = "plant.masses[1]"
distribution = "uniform"
low = -0.1
high = 0.1
mode = "relative"
""", encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, "-m", "spacerobot", "campaign", str(spec), "--out", "out", "--workers", "1", "--no-report"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    shards = tmp_path / "out" / "runs"
    _wait_for(lambda: shards.is_dir() and len(list(shards.glob("chunk-*.parquet"))) >= 2, 300, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err[-2000:]
    said = [line for line in err.splitlines() if not line.startswith("runs ")]  # the progress bar's last state
    assert len(said) == 1 and "chunks are finished and kept in out; run the same command again" in said[0], err
    sessions = json.loads((tmp_path / "out" / "manifest.json").read_text(encoding="utf-8"))["sessions"]
    assert [s["outcome"] for s in sessions] == ["interrupted"]
    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    sessions = json.loads((tmp_path / "out" / "manifest.json").read_text(encoding="utf-8"))["sessions"]
    assert [s["outcome"] for s in sessions] == ["interrupted", "completed"]
