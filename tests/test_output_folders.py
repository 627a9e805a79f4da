"""Replacing an output folder (``spacerobot run --out``, ``spacerobot reproduce --out``) never deletes a file
spacerobot did not write there (_files.check_replaceable)."""

from __future__ import annotations

import shutil

import pytest

from spacerobot._files import check_replaceable, commit_folder, tmp_sibling
from spacerobot.errors import ConfigError


def test_a_file_added_to_an_output_folder_is_never_deleted_by_replacing_it(tmp_path):
    """A file put into a run folder by hand (here an MP4 the user copied there), or the user's notes, make the next
    replacement a one-line refusal (the folder and the file untouched); without them the folder is replaced whole
    (negative control)."""
    out = tmp_path / "o"
    for added in (None, "result.mp4", "notes/today.txt"):
        tmp = tmp_sibling(out)
        (tmp / "run.json").write_text("{}")
        (tmp / "figures").mkdir()
        (tmp / "figures" / "errors.png").write_bytes(b"png")
        commit_folder(tmp, out)
        if added is None:
            continue
        (out / added).parent.mkdir(exist_ok=True)
        (out / added).write_text("mine")
        tmp = tmp_sibling(out)
        (tmp / "run.json").write_text('{"new": 1}')
        with pytest.raises(ConfigError, match=rf"holds files spacerobot did not write there \({added}\)"):
            commit_folder(tmp, out)
        assert (out / added).read_text() == "mine" and (out / "run.json").read_text() == "{}"
        shutil.rmtree(tmp)
        (out / added).unlink()


def test_an_output_folder_that_cannot_be_written_is_refused_before_any_work(tmp_path):
    """--out under a file (or where nothing may be created) was 'internal error', exit 3, after the whole run."""
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match=r"cannot write .*afile/sub: .*afile is a file, not a folder"):
        check_replaceable(tmp_path / "afile" / "sub")
    check_replaceable(tmp_path / "new" / "deeper")  # the negative control: a folder that can be created
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # the probe left nothing behind


@pytest.mark.parametrize("kind", ["campaign folder", "user folder with a manifest.json", "run folder without its list"])
def test_a_folder_that_does_not_list_its_files_is_never_replaced(tmp_path, kind):
    """A marker file alone (manifest.json, run.json) let `spacerobot run --out` replace a whole campaign folder
    (manifest.json, runs/*.parquet: its shards), or a user's data folder with a manifest.json of its own, or a run
    folder copied without its hidden list with a note added: all deleted without a word. Without the list nothing
    proves the rest is spacerobot's; the replacement is refused. Negative control: the listed run folder."""
    out = tmp_path / "o"
    out.mkdir()
    if kind == "campaign folder":
        (out / "manifest.json").write_text('{"spec_hash": "x"}')
        (out / "runs").mkdir()
        (out / "runs" / "chunk-00000.parquet").write_bytes(b"PAR1")
    elif kind == "user folder with a manifest.json":
        (out / "manifest.json").write_text('{"name": "my dataset"}')
        (out / "raw").mkdir()
        (out / "raw" / "data.csv").write_text("1,2,3")
    else:
        (out / "run.json").write_text("{}")
        (out / "notes.txt").write_text("mine")
    before = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text('{"new": 1}')
    with pytest.raises(ConfigError, match=r"refusing to replace .*: it does not list the files spacerobot wrote"):
        commit_folder(tmp, out)
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == before
    listed = tmp_path / "listed"  # negative control: a folder commit_folder wrote is replaced whole
    for value in ("{}", '{"new": 1}'):
        t = tmp_sibling(listed)
        (t / "run.json").write_text(value)
        commit_folder(t, listed)
    assert (listed / "run.json").read_text() == '{"new": 1}'


def test_an_empty_folder_made_in_an_output_folder_is_the_users(tmp_path):
    """An empty folder the user made in a run folder was deleted with it (only files were compared)."""
    out = tmp_path / "o"
    for _ in range(2):
        tmp = tmp_sibling(out)
        (tmp / "run.json").write_text("{}")
        (tmp / "figures").mkdir()
        (tmp / "figures" / "errors.png").write_bytes(b"png")
        commit_folder(tmp, out)  # the second time: replaced whole, figures/ being spacerobot's (negative control)
    (out / "mydata" / "later").mkdir(parents=True)
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text("{}")
    with pytest.raises(ConfigError, match=r"holds files spacerobot did not write there \(mydata/, mydata/later/\)"):
        commit_folder(tmp, out)
    assert (out / "mydata" / "later").is_dir()
