"""The reproduction report's "robot motion" section: for MBFT and NNFT, a stroboscopic figure and a short animation.

Both are drawn from the runs the reproduction saved (``runs/NAME.npz``), after the metrics are computed, so they
change nothing else. The figure is :func:`spacerobot.animation.stroboscope` (8 snapshots over the run) as a PNG;
the animation is :func:`spacerobot.animation.animate` as a small H.264 MP4 (384 x 320 px, 15 frames per second,
the run at 2x speed, or 1x for the 3 s runs of ``--quick``), embedded in the page as a base64 ``<video>`` so the
report stays one self-contained file; its size is stated under it (about 0.1-0.2 MB each for the 30 s runs).
Without imageio-ffmpeg the section keeps the figures and says why the video is missing. The files are also written
beside the report (``figures/motion/``).
"""

from __future__ import annotations

import base64
import html
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..animation import animate, stroboscope
from ..errors import ConfigError
from ..result import SimulationResult

__all__ = ["CLIP_DPI", "CLIP_FPS", "CLIP_SIZE", "MotionMedia", "motion_media", "motion_section",
           "write_motion_media"]

CLIP_FPS = 15.0  #: frames per second of the embedded clips
CLIP_SIZE = (4.8, 4.0)  #: inches; at CLIP_DPI: 384 x 320 px
CLIP_DPI = 80.0


@dataclass(frozen=True)
class MotionMedia:
    """The stroboscope and clip of one run (paths beside the report; ``video`` None when it could not be made)."""

    label: str
    run: str
    strobe_png: Path
    video: Path | None
    frames: int
    speed: float
    seconds: float  #: write time of both [s]
    note: str = ""


def write_motion_media(runs_dir: Path, out_dir: Path, runs: Mapping[str, str], *, quick: bool
                       ) -> list[MotionMedia]:
    """Write ``NAME_strobe.png`` and ``NAME.mp4`` into ``out_dir`` for each ``label -> run name`` of ``runs``."""
    return [motion_media(runs_dir, out_dir, label, name, quick=quick) for label, name in runs.items()]


def motion_media(runs_dir: str | Path, out_dir: str | Path, label: str, name: str, *, quick: bool) -> MotionMedia:
    """Write ``NAME_strobe.png`` and ``NAME.mp4`` of the saved run ``runs_dir/NAME.npz`` into ``out_dir`` (one
    run: the reproduction draws each in its own worker, while the figures are drawn)."""
    from ..animation import frame_times

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    speed = 1.0 if quick else 2.0
    t0 = time.perf_counter()
    res = SimulationResult.load(Path(runs_dir) / f"{name}.npz")
    t_end = float(res.t[-1])
    times = np.minimum(np.round(np.linspace(float(res.t[0]), t_end, 8), 1), t_end)  # short labels
    fig = stroboscope(res, times, title=label, size=(6.0, 4.8))
    strobe = out_dir / f"{name}_strobe.png"
    fig.savefig(strobe, dpi=90)
    video: Path | None = out_dir / f"{name}.mp4"
    note = ""
    try:
        animate(res, video, fps=CLIP_FPS, speed=speed, size=CLIP_SIZE, dpi=CLIP_DPI, title=label,
                quality=4.0, preset="veryfast")
    except ConfigError as exc:  # no ffmpeg: keep the figure, say why the clip is missing
        video, note = None, str(exc)
    frames = int(frame_times(float(res.t[0]), float(res.t[-1]), CLIP_FPS, speed).shape[0])
    return MotionMedia(label=label, run=name, strobe_png=strobe, video=video, frames=frames, speed=speed,
                       seconds=time.perf_counter() - t0, note=note)


def _e(x: object) -> str:
    return html.escape(str(x), quote=True)


def motion_section(media: list[MotionMedia] | tuple[MotionMedia, ...]) -> str:
    """The HTML section (empty string when there is nothing to show)."""
    if not media:
        return ""
    cells = []
    for m in media:
        png = base64.b64encode(m.strobe_png.read_bytes()).decode("ascii")
        strobe = (f'<figure><img class="fig" alt="{_e(m.label)} snapshots" src="data:image/png;base64,{png}">'
                  f"<figcaption>{_e(m.label)} [{_e(m.run)}]: 8 snapshots over the run, faint to solid "
                  f'<span class="file">(figures/motion/{_e(m.strobe_png.name)})</span></figcaption></figure>')
        if m.video is not None:
            data = m.video.read_bytes()
            clip = (f'<figure><video controls muted loop playsinline preload="metadata" width="384" '
                    f'src="data:video/mp4;base64,{base64.b64encode(data).decode("ascii")}"></video>'
                    f"<figcaption>{_e(m.label)}: the run at {m.speed:g}x speed, {m.frames} frames at "
                    f"{CLIP_FPS:g} fps (H.264 MP4, {len(data) / 1e3:.0f} kB embedded; figures/motion/"
                    f"{_e(m.video.name)})</figcaption></figure>")
        else:
            clip = f"<p>No animation: {_e(m.note)}</p>"
        cells.append(f'<div class="col"><h5>{_e(m.label)}</h5>{strobe}{clip}</div>')
    return ('<section id="motion"><h2>Robot motion</h2><p>The robot as it moves, drawn from the saved runs in the '
            "inertial frame with the system's centre of mass at the origin (+): the base as a rectangle, the links "
            "and joints, the hand's path. "
            + ("The clips are compressed H.264 videos embedded in this page." if any(m.video is not None
                                                                                     for m in media)
               else "There are no clips: see below why.") + "</p>"
            f'<div class="pair">{"".join(cells)}</div></section>')
