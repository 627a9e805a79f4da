"""Where Numba caches compiled code when the usual folders cannot be written (_jit_cache.ensure_cache_location).

Each case runs a copy of the package in a subprocess. Folders are made unwritable by putting a *file* where the
folder must go, which stops root too (CI may run as root, which ignores permission bits):
* nothing writable (every ``__pycache__`` of the copy a file, HOME a file): ``import spacerobot`` used to fail
  with Numba's "no locator available" traceback; now one CacheLocationWarning names a private temporary folder,
  and a kernel compiles and is cached there. The negative control is the same copy with writable folders: no
  warning, cached next to the sources;
* an unwritable ``NUMBA_CACHE_DIR``: Numba ignores it and caches next to the sources, so the stale-cache check
  must look there too. Now the variable is dropped with a warning, and the check's record sits beside the cache
  Numba writes;
* no folder at all (the temporary folder too): the import fails with one line that says what to set.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import spacerobot
from spacerobot import _jit_cache
from spacerobot.errors import CacheLocationWarning

_PROBE = """
import json, os, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    import spacerobot as sr
import numpy as np
sr.Robot.paper().mass_matrix(np.zeros(3))  # one kernel compiled and saved
print(json.dumps({"warnings": [f"{w.category.__name__}: {w.message}" for w in caught],
                  "cache_dir": os.environ.get("NUMBA_CACHE_DIR"), "file": sr.__file__}))
"""


def _copy_package(tmp: Path, writable: bool) -> Path:
    """A copy of the package's sources under tmp/src; with ``writable=False`` every ``__pycache__`` is a file."""
    src = tmp / "src"
    shutil.copytree(Path(spacerobot.__file__).parent, src / "spacerobot",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    if not writable:
        for folder in [p for p in (src / "spacerobot").rglob("*") if p.is_dir()] + [src / "spacerobot"]:
            (folder / "__pycache__").write_text("not a folder")
    return src


def _probe(src: Path, tmp: Path, **env: str) -> dict:
    blocked = tmp / "a-file"
    blocked.write_text("")
    full = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    full.update({"PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1", "HOME": str(blocked),
                 "XDG_CACHE_HOME": str(blocked / "cache"), "TMPDIR": str(tmp / "tmp"), **env})
    (tmp / "tmp").mkdir(exist_ok=True)
    out = subprocess.run([sys.executable, "-c", _PROBE], env=full, capture_output=True, text=True, cwd=tmp)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_with_no_writable_cache_folder_the_import_works_and_caches_in_a_private_temporary_folder(tmp_path) -> None:
    res = _probe(_copy_package(tmp_path / "ro", writable=False), tmp_path / "ro")
    assert res["file"].startswith(str(tmp_path / "ro"))  # the copy ran, not the installed package
    [w] = res["warnings"]
    folder = Path(res["cache_dir"])
    assert w.startswith("CacheLocationWarning:") and str(folder) in w and "NUMBA_CACHE_DIR" in w
    assert folder.parent == tmp_path / "ro" / "tmp" and oct(folder.stat().st_mode & 0o777) == "0o700"
    assert any(folder.rglob("kernels.mass_matrix_into-*.nbi"))  # compiled code was saved there
    # negative control: writable folders, no warning, the cache next to the sources
    res = _probe(_copy_package(tmp_path / "rw", writable=True), tmp_path / "rw")
    assert res["warnings"] == [] and res["cache_dir"] is None
    model_cache = tmp_path / "rw" / "src" / "spacerobot" / "model" / "__pycache__"
    assert any(model_cache.glob("kernels.mass_matrix_into-*.nbi"))


def test_an_unwritable_numba_cache_dir_is_dropped_with_a_warning_and_the_check_follows_numba(tmp_path) -> None:
    src = _copy_package(tmp_path, writable=True)
    asked = tmp_path / "a-file" / "cache"
    res = _probe(src, tmp_path, NUMBA_CACHE_DIR=str(asked))
    [w] = res["warnings"]
    assert f"NUMBA_CACHE_DIR={asked}" in w and "__pycache__" in w and res["cache_dir"] is None
    pycache = src / "spacerobot" / "__pycache__"
    assert any((src / "spacerobot" / "model" / "__pycache__").glob("kernels.mass_matrix_into-*.nbi"))
    assert (pycache / "numba-sources.json").is_file()  # the stale-cache check's record beside Numba's cache


def test_with_no_folder_at_all_the_import_is_one_line_that_says_what_to_set(monkeypatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_jit_cache, "_in_tree_writable", lambda root: False)
    monkeypatch.setattr(_jit_cache, "_writable", lambda folder: False)

    def no_temp() -> Path:
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(_jit_cache, "_private_temp_folder", no_temp)
    with pytest.raises(ImportError) as info:
        _jit_cache.ensure_cache_location()
    msg = str(info.value)
    assert "\n" not in msg and "set NUMBA_CACHE_DIR to a writable folder" in msg and "Read-only" in msg


def test_a_writable_cache_is_left_alone() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheLocationWarning)
        assert _jit_cache.ensure_cache_location() is None
