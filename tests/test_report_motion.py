"""The report's robot-motion section (report/motion.py): a stroboscope PNG and an H.264 clip per run, embedded
in the page; the clip decodes back to the stated number of frames, and the embedded bytes are the file's."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.report.motion import CLIP_FPS, motion_section, write_motion_media

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("runs")
    robot = sr.Robot.paper()
    res = sr.simulate(robot, sr.PD.from_inertia(robot), q0=[1.5, 1.0, 1.0], t_final=3.0)
    res.save(d / "pd.npz")
    return d


def test_the_section_embeds_a_stroboscope_and_a_clip_that_decodes(runs: Path, tmp_path: Path) -> None:
    media = write_motion_media(runs, tmp_path / "motion", {"PD": "pd"}, quick=True)
    (m,) = media
    assert m.video is not None and m.strobe_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(m.video))
    assert frames == m.frames == 46  # 3 s at 15 fps, 1x speed: t = 0, 1/15, ..., 3
    assert secs == pytest.approx(m.frames / CLIP_FPS, abs=0.1)
    assert m.video.stat().st_size < 200_000
    page = motion_section(media)
    video = re.search(r'<video [^>]*src="data:video/mp4;base64,([^"]+)"', page)
    assert video and base64.b64decode(video.group(1)) == m.video.read_bytes()
    img = re.search(r'<img [^>]*src="data:image/png;base64,([^"]+)"', page)
    assert img and base64.b64decode(img.group(1)) == m.strobe_png.read_bytes()
    assert f"{m.video.stat().st_size / 1e3:.0f} kB" in page  # the page states the size
    assert "The clips are compressed H.264 videos embedded in this page" in page
    # the drawn motion is the run's: the first and last frames differ (the robot moved)
    reader = imageio_ffmpeg.read_frames(str(m.video))
    meta = next(reader)
    shots = [np.frombuffer(f, np.uint8) for f in reader]
    assert meta["size"] == (384, 320) and np.abs(shots[0].astype(int) - shots[-1]).mean() > 0.5


def test_without_ffmpeg_the_section_keeps_the_figure_and_says_why(runs: Path, tmp_path: Path, monkeypatch) -> None:
    from spacerobot import animation

    def missing() -> None:
        raise sr.ConfigError("MP4 output needs imageio-ffmpeg, which is not installed")

    monkeypatch.setattr(animation, "_ffmpeg", missing)
    (m,) = write_motion_media(runs, tmp_path / "motion", {"PD": "pd"}, quick=True)
    assert m.video is None and m.strobe_png.is_file()
    page = motion_section([m])
    assert "<video" not in page and "No animation: MP4 output needs imageio-ffmpeg" in page
    assert "embedded in this page" not in page and "There are no clips" in page  # it said clips were embedded
    assert motion_section([]) == ""
