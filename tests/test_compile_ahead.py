"""The helper process that shares a cold cache's compile work (spacerobot/_compile_ahead.py).

Small kernels in a module written to a fresh folder stand for the driver's units, so each test starts from an
empty cache in a second or two; one test runs the real first ``simulate()`` on an empty cache and compares it,
bit for bit, with this process's own run."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from numba import types

from spacerobot import _compile_ahead as ca

SIG = types.float64(types.float64[::1])

KERNELS = """
import numpy as np
from numba import njit

@njit(cache=True)
def total(a):
    s = 0.0
    for x in a:
        s += x
    return s

@njit(cache=True)
def norm2(a):
    s = 0.0
    for x in a:
        s += x * x
    return np.sqrt(s)

@njit(cache=True)
def peak(a):
    s = 0.0
    for x in a:
        if abs(x) > s:
            s = abs(x)
    return s

@njit(cache=True)
def broken(a):
    return undefined_name + a[0]  # noqa: F821 - a typing error, on purpose
"""


@pytest.fixture
def kernels(tmp_path, monkeypatch):
    """A fresh module of four kernels (three good, one that does not compile), importable by name, with an empty
    cache; MIN_SECONDS 0 so that their little work still starts a helper."""
    name = f"ahead_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(KERNELS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(ca, "MIN_SECONDS", 0.0)
    monkeypatch.setattr(ca, "FARMED_PACKAGES", ("spacerobot", name))  # stands for a module of the package
    monkeypatch.delenv(ca.ENV, raising=False)
    mod = importlib.import_module(name)
    yield mod
    sys.modules.pop(name, None)


def good_units(mod):
    return [(mod.total, SIG), (mod.norm2, SIG), (mod.peak, SIG)]


def _wait_for_the_helper(monkeypatch, fn, ready=lambda folder: bool(list(folder.glob("*.done")))):
    """Make this process's compile of ``fn`` wait (up to 60 s) until ``ready(claim folder)``, by default until the
    helper has finished a unit: three small kernels otherwise all compile here before a loaded machine has
    started the helper."""
    folders = []
    real_mkdtemp = ca.tempfile.mkdtemp

    def mkdtemp(*a, **k):
        folders.append(real_mkdtemp(*a, **k))
        return folders[-1]

    real_compile = fn.compile

    def compile_after_the_helper(sig):
        t0 = time.monotonic()
        while folders and not ready(Path(folders[-1])) and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        folders.clear()  # once: a later compile (the ordinary path's) does not wait
        return real_compile(sig)

    monkeypatch.setattr(ca.tempfile, "mkdtemp", mkdtemp)
    monkeypatch.setattr(fn, "compile", compile_after_the_helper)


def test_helper_compiles_part_of_the_work_and_this_process_loads_it(kernels, monkeypatch):
    first = max(good_units(kernels), key=lambda u: ca.estimated_seconds(u[0]))[0]  # this process's first claim
    _wait_for_the_helper(monkeypatch, first)
    rep = ca.compile_ahead(good_units(kernels))
    assert rep.helper_started and len(rep.missing) == 3
    assert rep.by_helper, "the helper compiled nothing"
    for fn, sig in good_units(kernels):
        fn.compile(sig)  # the ordinary path: compiled here, or loaded from the helper's cache entry
    hits = {f"{kernels.__name__}.{fn.__name__}" for fn, sig in good_units(kernels) if fn.stats.cache_hits}
    assert hits == set(rep.by_helper)  # what the helper did, this process loaded instead of compiling
    a = np.array([3.0, -4.0])
    assert (kernels.total(a), kernels.norm2(a), kernels.peak(a)) == (-1.0, 5.0, 4.0)
    assert ca.last_report() == rep


def test_a_warm_cache_starts_no_helper(kernels):
    ca.compile_ahead(good_units(kernels))
    for fn, sig in good_units(kernels):
        fn.compile(sig)
    again = ca.compile_ahead(good_units(kernels))
    assert again.missing == () and not again.helper_started
    assert ca.last_report() == again


def test_turned_off_by_the_environment(kernels, monkeypatch):
    monkeypatch.setenv(ca.ENV, "0")
    rep = ca.compile_ahead(good_units(kernels))
    assert not rep.helper_started and rep.notes == (f"{ca.ENV}=0",) and len(rep.missing) == 3
    assert all(SIG.args not in fn.overloads for fn, _ in good_units(kernels))  # left to the ordinary path


def test_a_unit_that_does_not_compile_is_left_to_the_ordinary_path(kernels):
    units = [*good_units(kernels), (kernels.broken, SIG)]
    rep = ca.compile_ahead(units)  # raises nothing
    assert rep.helper_started and len(rep.missing) == 4
    assert f"{kernels.__name__}.broken" not in rep.by_helper
    assert rep.notes == (f"{kernels.__name__}.broken did not compile: the rest was left to the ordinary path",)
    assert SIG.args not in kernels.broken.overloads
    with pytest.raises(Exception, match="undefined_name"):
        kernels.broken.compile(SIG)  # the caller's own compile reports it


def test_a_unit_that_does_not_compile_ends_the_sharing_at_once(kernels, monkeypatch, tmp_path):
    # the largest unit (so this process's first) does not compile: no further unit is compiled here, the helper
    # is not waited for, and the report names it, so that the caller's own compile reports the error at once
    big = "\n".join(f"    s += a[{i % 2}] * {i}.0" for i in range(120))
    name = f"ahead_big_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef bad(a):\n"
                                         f"    s = 0.0\n{big}\n    return s + missing_name\n")
    monkeypatch.setattr(ca, "FARMED_PACKAGES", (*ca.FARMED_PACKAGES, name))
    bad = importlib.import_module(name).bad
    assert ca.estimated_seconds(bad) > max(ca.estimated_seconds(fn) for fn, _ in good_units(kernels))
    rep = ca.compile_ahead([(bad, SIG), *good_units(kernels)])
    sys.modules.pop(name, None)
    assert rep.helper_started and rep.notes == (f"{name}.bad did not compile: the rest was left to the ordinary "
                                                "path",)
    assert all(SIG.args not in fn.overloads for fn, _ in good_units(kernels))  # none compiled here after it


@pytest.mark.parametrize("executable", ["/nonexistent/python", "python-that-fails"])
def test_a_helper_that_cannot_start_or_dies_leaves_the_work_here(kernels, monkeypatch, tmp_path, executable):
    if executable == "python-that-fails":  # a "Python" that exits at once with an error
        if not Path("/bin/false").exists():
            pytest.skip("no /bin/false")
        executable = str(tmp_path / "python3")
        Path(executable).symlink_to("/bin/false")
    monkeypatch.setattr(ca.sys, "executable", executable)
    rep = ca.compile_ahead(good_units(kernels))
    assert rep.by_helper == ()
    if executable.endswith("python3"):  # started, exited at once: this process claimed and compiled every unit
        assert rep.helper_started
        assert all(SIG.args in fn.overloads for fn, _ in good_units(kernels))
    else:
        assert not rep.helper_started and rep.notes[0].startswith("no helper process")


def test_no_helper_from_an_embedded_interpreter(kernels, monkeypatch):
    # sys.executable of an interpreter embedded in an application names the application: never start it
    monkeypatch.setattr(ca.sys, "executable", "/opt/blender/blender")
    rep = ca.compile_ahead(good_units(kernels))
    assert not rep.helper_started and "not a Python interpreter" in rep.notes[0]
    assert ca._is_python("/usr/bin/python3.11") and ca._is_python(r"C:\Py\python.exe") and ca._is_python("pypy3")
    assert not ca._is_python("") and not ca._is_python("/usr/bin/false")


def test_only_the_packages_own_module_level_functions_go_to_the_helper(kernels, monkeypatch):
    from spacerobot.control.pd import pd_law

    assert ca._farmable(pd_law) and ca._farmable(kernels.norm2)  # the fixture's module stands for the package's
    monkeypatch.setattr(kernels.total.py_func, "__module__", "__main__")
    assert not ca._farmable(kernels.total)
    monkeypatch.setattr(ca, "FARMED_PACKAGES", ("spacerobot",))
    assert not ca._farmable(kernels.norm2)  # a user's module
    assert ca._farmable(pd_law)

    def local():
        from numba import njit

        @njit
        def f(a):
            return a[0]

        return f

    assert not ca._farmable(local())


GLOBALS = """
from numba import njit

GAIN = 1.0

@njit(cache=True)
def scaled(a):
    return GAIN * a[0]

@njit(cache=True)
def bigger(a):
    s = 0.0
    for x in a:
        s += x * x + 2.0 * x + 1.0
    for x in a:
        s -= x
    return s
"""


@pytest.mark.parametrize("farmed", [False, True])
def test_a_users_module_global_set_at_run_time_is_compiled_here(tmp_path, monkeypatch, farmed):
    # Numba freezes a module global when it compiles: a helper importing the user's module afresh would compile
    # GAIN = 1.0 from the file, not the 0.5 the script set. farmed=True is the negative control: the same module
    # treated as the package's gives the file's value (which is why a user's module stays in this process)
    name = f"user_globals_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(GLOBALS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(ca, "MIN_SECONDS", 0.0)
    monkeypatch.delenv(ca.ENV, raising=False)
    mod = importlib.import_module(name)
    mod.GAIN = 0.5
    if farmed:
        monkeypatch.setattr(ca, "FARMED_PACKAGES", ("spacerobot", name))
        _wait_for_the_helper(monkeypatch, mod.bigger)  # this process's first unit: the helper takes "scaled"
    rep = ca.compile_ahead([(mod.bigger, SIG), (mod.scaled, SIG)])
    mod.scaled.compile(SIG)
    sys.modules.pop(name, None)
    if farmed:
        assert rep.by_helper == (f"{name}.scaled",)
        assert mod.scaled(np.array([2.0])) == 2.0  # the file's GAIN: what the rule prevents
    else:
        assert not rep.helper_started and "user's own functions" in rep.notes[0]
        assert mod.scaled(np.array([2.0])) == 1.0  # the script's GAIN


STALLS = """
import os, time
from numba import njit

if os.environ.get("SPACEROBOT_COMPILE_AHEAD") == "0":  # only in the helper: it stalls after claiming this unit
    time.sleep(120)

@njit(cache=True)
def slow_to_import(a):
    return a[0] + 1.0
"""


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="Linux /proc")
def test_a_stalled_helper_is_stopped_and_its_unit_compiled_here(kernels, tmp_path, monkeypatch):
    name = f"ahead_stall_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(STALLS)
    monkeypatch.setattr(ca, "FARMED_PACKAGES", (*ca.FARMED_PACKAGES, name))
    monkeypatch.setattr(ca, "HELPER_WAIT_S", 1.0)
    stall = importlib.import_module(name).slow_to_import
    units = [*good_units(kernels), (stall, SIG)]
    order = sorted(units, key=lambda u: -ca.estimated_seconds(u[0]))
    assert order[1][0] is stall or ca.estimated_seconds(stall) < ca.estimated_seconds(order[0][0])
    # hold this process's first unit until the helper has claimed the stalling one
    idx = [u[0] for u in order].index(stall)
    _wait_for_the_helper(monkeypatch, order[0][0],
                         ready=lambda folder: all((folder / f"{i}.claim").exists() for i in range(idx + 1)))
    before = _children()
    t0 = time.monotonic()
    rep = ca.compile_ahead(units)
    wall = time.monotonic() - t0
    sys.modules.pop(name, None)
    assert rep.helper_started and f"{name}.slow_to_import" not in rep.by_helper
    assert wall < 30, f"waited {wall:.1f} s for a stalled helper"
    assert _children() <= before
    stall.compile(SIG)  # the ordinary path
    assert stall(np.array([1.0])) == 2.0


def test_claim_folders_of_dead_processes_are_swept(tmp_path, monkeypatch):
    monkeypatch.setattr(ca.tempfile, "tempdir", str(tmp_path))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True,
                          check=True).stdout.strip()
    for pid in (dead, str(os.getppid()), str(os.getpid())):
        (tmp_path / f"spacerobot-compile-{pid}-abcd").mkdir()
    (tmp_path / "spacerobot-compile-x-abcd").mkdir()
    (tmp_path / "other-123").mkdir()
    ca._sweep_stale_folders()
    left = sorted(p.name for p in tmp_path.iterdir())
    assert f"spacerobot-compile-{dead}-abcd" not in left
    assert {f"spacerobot-compile-{os.getppid()}-abcd", f"spacerobot-compile-{os.getpid()}-abcd",
            "spacerobot-compile-x-abcd", "other-123"} <= set(left)


def test_a_helper_whose_parent_died_removes_the_claim_folder(tmp_path):
    folder = tmp_path / "claims"
    folder.mkdir()
    code = ("import sys\nfrom spacerobot._workers import exit_with_parent\nimport shutil\n"
            f"exit_with_parent(-1, cleanup=lambda: shutil.rmtree({str(folder)!r}))\nprint('not reached')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 1 and "not reached" not in out.stdout
    assert not folder.exists()


def test_a_cgroup_cpu_quota_counts_as_cores(tmp_path, kernels, monkeypatch):
    v2 = tmp_path / "v2"
    v2.mkdir()
    (v2 / "cpu.max").write_text("max 100000\n")
    assert ca._cgroup_cpu_quota(str(v2)) is None
    (v2 / "cpu.max").write_text("150000 100000\n")
    assert ca._cgroup_cpu_quota(str(v2)) == 1.5
    v1 = tmp_path / "v1"
    (v1 / "cpu").mkdir(parents=True)
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")
    (v1 / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert ca._cgroup_cpu_quota(str(v1)) is None
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("300000\n")
    assert ca._cgroup_cpu_quota(str(v1)) == 3.0
    assert ca._cgroup_cpu_quota(str(tmp_path / "none")) is None
    monkeypatch.setattr(ca, "_cgroup_cpu_quota", lambda: 1.0)  # docker --cpus=1 on a 2-core host
    rep = ca.compile_ahead(good_units(kernels))
    assert not rep.helper_started and rep.notes == ("fewer than two usable cores",)


def _children() -> set[int]:
    out: set[int] = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        text = (task / "children").read_text().split()
        out.update(int(p) for p in text)
    return out


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="Linux /proc")
def test_an_interrupt_stops_the_helper_and_removes_the_claims(kernels, monkeypatch, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(ca.tempfile, "tempdir", str(tmp))
    before = _children()

    def interrupted(sig):
        raise KeyboardInterrupt

    monkeypatch.setattr(kernels.norm2, "compile", interrupted)  # this process's first unit (the order: by size)
    monkeypatch.setattr(kernels.total, "compile", interrupted)
    monkeypatch.setattr(kernels.peak, "compile", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ca.compile_ahead(good_units(kernels))
    assert _children() <= before, "the helper outlived the interrupt"
    assert list(tmp.iterdir()) == []


def test_the_cost_estimate_follows_the_code_size():
    from spacerobot.control.mbft import mbft_law
    from spacerobot.control.pd import pd_law
    from spacerobot.sim import driver

    assert ca.estimated_seconds(mbft_law) > 5 * ca.estimated_seconds(pd_law)
    assert ca.estimated_seconds(driver._rk_stages) > ca.estimated_seconds(driver._split_state)


FIRST_RUN = """
import json, sys
import spacerobot as sr
from spacerobot import _compile_ahead as ca
robot = sr.Robot.paper()
res = sr.simulate(robot, sr.PD.default(robot), q0=[1.5, 1.0, 1.0], t_final=0.5, dt=1e-3,
                  actuator=sr.Actuator.paper())
rep = ca.last_report()
print(json.dumps({"q": res.q.tolist(), "started": rep.helper_started, "missing": list(rep.missing),
                  "by_helper": list(rep.by_helper)}))
"""


def test_the_first_simulate_on_an_empty_cache_shares_its_compile_and_runs_the_same(tmp_path):
    import spacerobot as sr

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop(ca.ENV, None)
    out = subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout)
    assert got["started"] and got["by_helper"]
    assert "spacerobot.sim.driver.run_rk4" in got["missing"] and "spacerobot.control.pd.pd_law" in got["missing"]
    robot = sr.Robot.paper()
    here = sr.simulate(robot, sr.PD.default(robot), q0=[1.5, 1.0, 1.0], t_final=0.5, dt=1e-3,
                       actuator=sr.Actuator.paper())
    assert np.array_equal(np.array(got["q"]), here.q)  # bit for bit (JSON keeps every digit of a float64)
    warm = subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True)
    again = json.loads(warm.stdout)
    assert not again["started"] and again["missing"] == []


def test_the_helper_code_is_one_statement_line():
    # it runs as ``python -c``: a syntax error there would only ever show as "the helper compiled nothing"
    compile(ca._CHILD_CODE, "<helper>", "exec")
    assert textwrap.dedent(ca._CHILD_CODE) == ca._CHILD_CODE
