"""An animation spacerobot writes into a spacerobot output folder is spacerobot's file there: the next
``spacerobot run --out`` into the folder replaces it with the folder (it was refused as "a file spacerobot did not
write"), while a file the user put there still blocks the replacement. Writes stay atomic: a failed animation
changes neither the folder's files nor its list."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from spacerobot import Robot, SimulationResult
from spacerobot import animation as an
from spacerobot._files import FILE_LIST, check_replaceable, commit_folder, record_written, tmp_sibling
from spacerobot.cli import main as cli_main
from spacerobot.errors import ConfigError


def motion() -> SimulationResult:
    robot = Robot.paper()
    t = np.arange(0.0, 1.0 + 1e-12, 0.05)
    q = 0.3 * np.sin(t[:, None] + np.arange(robot.n_dof))
    dq = 0.3 * np.cos(t[:, None] + np.arange(robot.n_dof))
    zeros = np.zeros_like(q)
    return SimulationResult(t=t, q=q, dq=dq, z=np.zeros((t.size, 0)), qd=q, dqd=dq, ddqd=zeros, v=zeros,
                            tau=zeros, meta={"robot": robot.to_dict(), "controller": {"type": "pd"}})


def run_folder(out: Path, version: str = "1") -> Path:
    """A folder as ``spacerobot run`` writes it (result.npz, run.json, a figure; its file list)."""
    tmp = tmp_sibling(out)
    motion().save(tmp / "result.npz")
    (tmp / "run.json").write_text(f'{{"version": {version}}}')
    (tmp / "figures").mkdir()
    (tmp / "figures" / "errors.png").write_bytes(b"png")
    commit_folder(tmp, out)
    return out


def rerun(out: Path) -> None:
    """Replace ``out`` as the next ``spacerobot run --out`` would (refused, or done whole)."""
    tmp = tmp_sibling(out)
    (tmp / "run.json").write_text('{"version": 2}')
    try:
        commit_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp)
        raise


def listed(out: Path) -> list[str]:
    return (out / FILE_LIST).read_text(encoding="utf-8").splitlines()


@pytest.mark.parametrize("where", ["result.gif", "figures/clip.gif", "clips/new/clip.gif"])
def test_an_animation_written_into_a_run_folder_is_replaced_with_it(tmp_path, where):
    out = run_folder(tmp_path / "results-pd")
    path = an.animate(motion(), out / where, fps=5)
    assert path.is_file() and where in listed(out)
    check_replaceable(out)  # was: "refusing to replace ...: it holds files spacerobot did not write there"
    rerun(out)
    assert (out / "run.json").read_text() == '{"version": 2}' and not (out / where).exists()


def test_a_file_the_user_put_there_still_blocks_the_replacement(tmp_path):
    """Negative control: a copy of the very same animation, made by the user, is not spacerobot's."""
    out = run_folder(tmp_path / "results-pd")
    an.animate(motion(), out / "result.gif", fps=5)
    shutil.copy(out / "result.gif", out / "mine.gif")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"holds files spacerobot did not write there \(mine.gif, notes.txt\);"):
        rerun(out)
    assert (out / "mine.gif").is_file() and (out / "notes.txt").read_text() == "mine"
    assert (out / "run.json").read_text() == '{"version": 1}'  # untouched


def test_an_animation_outside_an_output_folder_lists_nothing(tmp_path):
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / FILE_LIST).write_text("")  # a list without run.json / manifest.json: not an output folder
    an.animate(motion(), plain / "a.gif", fps=5)
    assert (plain / FILE_LIST).read_text() == ""
    an.animate(motion(), tmp_path / "b.gif", fps=5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.gif", "plain"]


def test_an_output_folder_inside_another_is_listed_in_both(tmp_path):
    outer = run_folder(tmp_path / "outer")
    inner = outer / "runs" / "one"
    (outer / "runs").mkdir()
    run_folder(inner)
    assert record_written(inner / "clip.mp4") == [inner, outer]
    assert "clip.mp4" in listed(inner) and "runs/one/clip.mp4" in listed(outer)
    assert record_written(inner / "clip.mp4") == [inner, outer]  # listed once
    assert listed(inner).count("clip.mp4") == 1


def test_a_failed_animation_changes_neither_the_files_nor_the_list(tmp_path):
    out = run_folder(tmp_path / "results-pd")
    an.animate(motion(), out / "result.gif", fps=5)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    def interrupt(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        an.animate(motion(), out / "result.gif", fps=30, progress=interrupt)
    with pytest.raises(KeyboardInterrupt):
        an.animate(motion(), out / "other.gif", fps=30, progress=interrupt)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    check_replaceable(out)


def test_cli_animate_then_run_again_into_the_same_folder(tmp_path, capsys):
    """The reported sequence: `spacerobot run pd`, `spacerobot animate results-pd` (MP4 beside result.npz by
    default), `spacerobot run pd` again: the second run replaces the folder (it exited 2 with a refusal)."""
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "results-pd"
    args = ["run", "pd", "--out", str(out), "--no-figures", "--set", "solver.t_final=0.5"]
    for step in (args, ["animate", str(out), "--fps", "4"], args):
        with pytest.raises(SystemExit) as ex:
            cli_main(step)
        assert ex.value.code == 0, capsys.readouterr().err
    assert not (out / "result.mp4").exists() and "result.mp4" not in listed(out)
    # negative control: the user's own file still makes the run exit 2 with one line
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    with pytest.raises(SystemExit) as ex:
        cli_main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert ex.value.code == 2 and len(err) == 1 and "did not write there (notes.txt)" in err[0]


def test_an_animation_never_overwrites_a_file_or_folder_it_did_not_write(tmp_path):
    """`spacerobot animate FOLDER` overwrote a result.gif/.mp4 the user had put there (and then listed it as its
    own, so the next run deleted it); `-o` over any other file replaced it; `-o` naming a folder ended in
    'internal error: Is a directory: .tmp-xxxx.mp4', exit 3. Each is now refused before rendering, the file or
    folder untouched. Negative controls: an animation spacerobot wrote, in a run folder or elsewhere, is replaced."""
    out = run_folder(tmp_path / "results-pd")
    (out / "result.gif").write_text("the user's clip")
    with pytest.raises(ConfigError, match=r"refusing to overwrite .*result.gif: spacerobot did not write it there"):
        an.animate(motion(), out / "result.gif", fps=5)
    assert (out / "result.gif").read_text() == "the user's clip" and "result.gif" not in listed(out)
    (out / "result.gif").unlink()
    first = an.animate(motion(), out / "result.gif", fps=5).read_bytes()
    assert an.animate(motion(), out / "result.gif", fps=4).read_bytes() != first  # its own: replaced
    elsewhere = tmp_path / "notes.gif"
    elsewhere.write_text("not a GIF")
    with pytest.raises(ConfigError, match=r"refusing to overwrite .*notes.gif: it is not an GIF file"):
        an.animate(motion(), elsewhere, fps=5)
    assert elsewhere.read_text() == "not a GIF"
    clip = tmp_path / "clip.gif"
    an.animate(motion(), clip, fps=5)
    an.animate(motion(), clip, fps=4)  # an earlier animation at that path: replaced
    (tmp_path / "folder.gif").mkdir()
    with pytest.raises(ConfigError, match=r"folder.gif is a folder: give the animation's file name"):
        an.animate(motion(), tmp_path / "folder.gif", fps=5)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")) == []
