"""The per-file cache guard: an edit invalidates the compiled code of the edited file and of the files that
depend on it, and nothing else; and the lock that makes Numba's cache files safe for concurrent processes."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import spacerobot
from spacerobot import _jit_cache

SRC = Path(spacerobot.__file__).resolve().parent


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "spacerobot"
    shutil.copytree(SRC, root, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return root


def _changed(root: Path, rel: str) -> set[str]:
    before = _jit_cache.source_digests(root)
    p = root / rel
    p.write_text(p.read_text() + "\n# an edit\n")
    after = _jit_cache.source_digests(root)
    return {k for k in after if after[k] != before.get(k)}


def test_editing_one_law_invalidates_only_that_law(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    assert _changed(root, "control/pd.py") == {"control/pd.py"}
    assert _changed(root, "control/smc.py") == {"control/smc.py"}


def test_editing_a_shared_kernel_invalidates_everything_that_compiles_it(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    changed = _changed(root, "model/kernels.py")
    assert {"model/kernels.py", "sim/driver.py", "control/mbft.py", "control/smc.py"} <= changed
    assert "control/pd.py" not in changed  # PD's law calls no model kernel


def test_editing_code_without_kernels_invalidates_nothing(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    assert _changed(root, "report/html.py") == set()  # negative control for the two tests above


def test_only_stale_cache_files_are_deleted(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    cache = tmp_path / "cache"
    assert _jit_cache.ensure_fresh_cache(root, str(cache))  # first run: everything is new
    control = _jit_cache._cache_folder(root, root / "control", str(cache))
    sim = _jit_cache._cache_folder(root, root / "sim", str(cache))
    control.mkdir(parents=True)
    sim.mkdir(parents=True)
    files = [control / "pd.pd_law-40.py311.nbi", control / "smc.smc_law-120.py311.nbi",
             sim / "driver.run_rk4-260.py311.nbi"]
    for f in files:
        f.write_text("x")
    assert _jit_cache.ensure_fresh_cache(root, str(cache)) == []  # fresh: nothing deleted
    assert all(f.exists() for f in files)
    p = root / "control" / "pd.py"
    p.write_text(p.read_text() + "\n# an edit\n")
    assert _jit_cache.ensure_fresh_cache(root, str(cache)) == ["control/pd.py"]
    assert [f.exists() for f in files] == [False, True, True]


# --- the cross-process lock on Numba's cache files (_jit_cache.lock_numba_cache) -----------------------------


def _two_writers(folder: Path, monkeypatch) -> dict:
    """Two writers save different specialisations of one function into one empty cache folder at the same time,
    each pausing between reading the index and writing it (as a compile in another process would); returns what
    a fresh reader then loads for each key. Threads stand in for processes: ``flock`` locks belong to open file
    descriptions, so two threads' separate opens exclude each other as two processes' do."""
    import threading
    import time

    from numba.core import caching

    cls = caching.IndexDataCacheFile
    original = cls._load_index
    writers = threading.Barrier(2)

    def slow_load_index(self):
        out = original(self)
        if threading.current_thread().name.startswith("writer"):
            time.sleep(0.3)  # the window between picking a data-file number and writing the index
        return out

    monkeypatch.setattr(cls, "_load_index", slow_load_index)
    stamp = ("source stamp", 1)

    def write(k: int) -> None:
        writers.wait()
        cls(str(folder), "f-1.py311", stamp).save(("signature", k), f"code of specialisation {k}")

    threads = [threading.Thread(target=write, args=(k,), name=f"writer{k}") for k in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    reader = cls(str(folder), "f-1.py311", stamp)
    return {k: reader.load(("signature", k)) for k in (1, 2)}


def test_concurrent_writers_of_one_cache_keep_every_specialisation(tmp_path: Path, monkeypatch) -> None:
    assert _jit_cache.lock_numba_cache()  # installed on import: idempotent
    folder = tmp_path / "locked"
    folder.mkdir()
    assert _two_writers(folder, monkeypatch) == {1: "code of specialisation 1", 2: "code of specialisation 2"}
    assert (folder / _jit_cache.LOCK_NAME).exists()


def test_without_the_lock_concurrent_writers_lose_or_mix_specialisations(tmp_path: Path, monkeypatch) -> None:
    """Negative control: Numba's own save, unlocked, loses one writer's entry (both claim data file 1)."""
    folder = tmp_path / "unlocked"
    folder.mkdir()
    _jit_cache.unlock_numba_cache()
    try:
        loaded = _two_writers(folder, monkeypatch)
    finally:
        assert _jit_cache.lock_numba_cache()
    assert loaded != {1: "code of specialisation 1", 2: "code of specialisation 2"}
    assert None in loaded.values()  # the index kept one key: the other writer's specialisation is gone


def test_the_lock_is_a_no_op_where_it_cannot_be_taken(tmp_path: Path) -> None:
    with _jit_cache.folder_lock(str(tmp_path / "not there yet"), exclusive=True):
        pass  # nothing to lock, nothing to read: no error
    assert not (tmp_path / "not there yet").exists()


_HOLD_LOCK = """
import sys, time
from spacerobot import _jit_cache
with _jit_cache.folder_lock(sys.argv[1], exclusive=True):
    print("held", flush=True)
    time.sleep(float(sys.argv[2]))
"""


@pytest.mark.parametrize("locked", [True, False])
def test_a_save_waits_while_another_process_holds_the_folder_lock(tmp_path: Path, locked: bool) -> None:
    """The lock works between processes, not only between threads: while another process holds the folder's
    lock, a save here waits for it; unlocked (the negative control), the save does not wait."""
    import subprocess
    import sys
    import time

    from numba.core import caching

    folder = tmp_path / "cache"
    folder.mkdir()
    hold = subprocess.Popen([sys.executable, "-c", _HOLD_LOCK, str(folder), "1.5"], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert hold.stdout.readline().strip() == "held"
        if not locked:
            _jit_cache.unlock_numba_cache()
        t0 = time.perf_counter()
        caching.IndexDataCacheFile(str(folder), "f-1.py311", ("stamp", 1)).save(("signature", 1), "code")
        waited = time.perf_counter() - t0
    finally:
        assert _jit_cache.lock_numba_cache()
        hold.wait(timeout=60)
    assert (waited > 0.5) if locked else (waited < 0.5), waited


def test_a_file_system_that_refuses_flock_leaves_the_cache_working(tmp_path: Path, monkeypatch) -> None:
    """Some network mounts answer flock with ENOLCK: the save then runs unlocked (as Numba alone) instead of
    failing the compile."""
    import errno
    import fcntl

    from numba.core import caching

    def refuse(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", refuse)
    folder = tmp_path / "cache"
    folder.mkdir()
    caching.IndexDataCacheFile(str(folder), "f-1.py311", ("stamp", 1)).save(("signature", 1), "code")
    assert caching.IndexDataCacheFile(str(folder), "f-1.py311", ("stamp", 1)).load(("signature", 1)) == "code"


def test_a_read_only_installs_user_wide_cache_is_kept_fresh_too(tmp_path: Path, monkeypatch) -> None:
    """An install whose folders cannot be written (site-packages a user may not write) makes Numba cache in its
    user-wide folder, ``~/.cache/numba/<folder>_<sha1>``. The guard looked only at ``__pycache__`` and
    NUMBA_CACHE_DIR, so after a dependency kernel changed the old compiled driver kept running (install probe:
    the run's end state stayed the old one). Now the user-wide folder is checked the same way (root ignores
    permissions, so the read-only install is simulated)."""
    root = _copy(tmp_path)
    user = tmp_path / "user-cache" / "numba"
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_jit_cache, "_in_tree_writable", lambda r: False)
    monkeypatch.setattr(_jit_cache, "user_wide_cache_dir", lambda: str(user))
    assert _jit_cache.ensure_fresh_cache(root)  # first run: everything is new
    stamp = _jit_cache._cache_folder(root, root, str(user)) / "numba-sources.json"
    assert stamp.is_file() and not (root / "__pycache__" / "numba-sources.json").exists()
    sim = _jit_cache._cache_folder(root, root / "sim", str(user))
    sim.mkdir(parents=True)
    driver = sim / "driver.run_rk4-260.py311.nbi"
    driver.write_text("x")
    assert _jit_cache.ensure_fresh_cache(root) == [] and driver.exists()  # negative control: fresh, kept
    p = root / "model" / "kernels.py"
    p.write_text(p.read_text() + "\n# an edit\n")
    assert "sim/driver.py" in _jit_cache.ensure_fresh_cache(root)
    assert not driver.exists()


def test_numbas_user_wide_folder_is_where_the_guard_looks() -> None:
    """The guard's idea of the user-wide folder is Numba's own (its UserWideCacheLocator)."""
    from numba.core.caching import UserWideCacheLocator

    def f() -> None:
        pass

    loc = UserWideCacheLocator(f, str(SRC / "sim" / "driver.py"))
    assert Path(loc.get_cache_path()) == _jit_cache._cache_folder(SRC, SRC / "sim", _jit_cache.user_wide_cache_dir())
