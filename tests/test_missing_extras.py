"""Without the zarr extra (install probe): one line naming the extra where zarr is needed, and nothing asked of
it where it is not.

* ``read_trajectories`` was a bare ``ModuleNotFoundError: No module named 'zarr'``;
* ``campaign replay`` of a campaign that stored trajectories was refused ("storing trajectories needs zarr"),
  although a replay stores none;
* a campaign with ``[trajectories]`` is still refused before its folder is made.

``sys.modules["zarr"] = None`` makes ``import zarr`` fail as it does where the extra is not installed.
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from spacerobot import campaigns
from spacerobot.errors import ConfigError
from test_file_safety_probe import SPEC as TINY

SPEC = TINY + """[trajectories]
variables = ["e"]
stride = 10
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    home = tmp_path_factory.mktemp("traj")
    (home / "traj.toml").write_text(SPEC, encoding="utf-8")
    with ThreadPoolExecutor(1) as ex:  # with zarr: the folder holds trajectories
        campaigns.run_campaign(home / "traj.toml", home / "c", executor=ex, report=False)
    assert set(campaigns.read_trajectories(home / "c")) == {"t", "e"}
    return home


def test_without_zarr_each_need_is_one_line_and_replay_needs_none(folder: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "zarr", None)
    with pytest.raises(ConfigError, match=r"needs zarr: pip install 'spacerobot\[zarr\]'"):
        campaigns.read_trajectories(folder / "c")
    assert campaigns.replay(folder / "c", 1, folder / "r1.toml").reproduces
    with ThreadPoolExecutor(1) as ex, pytest.raises(ConfigError, match=r"spacerobot\[zarr\]"):
        campaigns.run_campaign(folder / "traj.toml", folder / "new", executor=ex, report=False)
    assert not (folder / "new").exists()
    monkeypatch.undo()  # negative control: with zarr the same reads work
    assert campaigns.read_trajectories(folder / "c")["e"].shape[0] == 2


def test_subpackages_are_reachable_from_the_package_without_importing_them() -> None:
    """``sr.campaigns.read_trajectories(...)`` as the docs write it raised "module 'spacerobot' has no attribute
    'campaigns'" unless the user imported spacerobot.campaigns first."""
    import subprocess

    code = "import spacerobot as sr; print(sr.campaigns.read_trajectories.__name__, sr.tuning.__name__)"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.split() == ["read_trajectories", "spacerobot.tuning"], p.stderr
    with pytest.raises(AttributeError, match="no attribute 'campaign'"):  # a typo is still an AttributeError
        import spacerobot as sr

        sr.campaign  # noqa: B018


def test_dir_lists_the_lazy_names_without_importing_them() -> None:
    """dir(sr) and tab completion hid run_campaign, tune and the lazy subpackages the docs use (found by a user
    probe); listing them imports nothing. Negative control: a name the package does not have is not listed."""
    import subprocess

    code = ("import sys, spacerobot as sr; d = dir(sr); print(all(n in d for n in ('run_campaign', 'tune', "
            "'campaigns', 'tuning', 'scenarios', 'simulate')), 'campaign' in d, 'spacerobot.campaigns' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.split() == ["True", "False", "False"], (p.stdout, p.stderr)


def test_without_dask_the_message_names_where_the_address_came_from(monkeypatch: pytest.MonkeyPatch) -> None:
    """With DASK_SCHEDULER_ADDRESS set and no --scheduler, the missing-extra line began with "--scheduler:"
    (install probe)."""
    from spacerobot.campaigns.engines import engine

    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")
    with pytest.raises(ConfigError, match=r"^DASK_SCHEDULER_ADDRESS: running on a Dask cluster needs the dask"):
        engine(None, None, None, 1.0)
    with pytest.raises(ConfigError, match=r"^--scheduler: running on a Dask cluster needs the dask"):
        engine(None, None, "tcp://127.0.0.1:2", 1.0)

