"""The per-file cache guard: an edit invalidates the compiled code of the edited file and of the files that
depend on it, and nothing else."""

from __future__ import annotations

import shutil
from pathlib import Path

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
