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
