"""See the robot move: MP4/GIF animations and stroboscopic figures of a :class:`SimulationResult`.

A frame shows, in the inertial frame with the fixed system centre of mass at the origin (the ``+``):

* the base (body 0) as a rectangle spanning its length ``l_0`` along its axis, from its far end to joint 1, and
  ``base_width`` [m] across;
* the links as segments from joint to joint, the joints as white circles, the end effector as a black dot;
* the end effector's trail (the whole path so far, or the last ``trail`` seconds);
* optionally the desired configuration ``q_d(t)`` as a grey ghost, and a panel of the errors ``q - q_d``;
* a clock.

Time resampling: frame k shows the state at ``t_k = t_0 + k * speed / fps`` [s], for every such time within the
record (so the clip lasts ``n_frames / fps`` seconds and its last frame is at or just before the last record).
Positions between records are **interpolated** with the cubic Hermite polynomial through the recorded ``q`` and
``dq`` of the two neighbouring records (exact at record times, error ~ h^4 with h the record interval); the
geometry is then :meth:`Robot.body_positions` of the interpolated ``q``. The reference ghost is interpolated the
same way from ``q_d``, ``dq_d``.

Frames are drawn on a Matplotlib Agg canvas (never pyplot, never a backend switch) in a blitted loop: the static
part is rendered once, then each frame restores it and draws only the moving artists, and the pixels are piped
to ffmpeg (imageio-ffmpeg's ``write_frames``, H.264 in MP4, the optional extra ``spacerobot[animation]``) or, for
``.gif``, to Pillow. This is about 12 times faster than ``FuncAnimation.save`` (benchmarks/bench_animation.py).

Why ~650 lines: the frame renderer, its blitting (background, trail, clock cells) and both writers (MP4, GIF)
share private state; splitting them would expose that state across modules.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ._files import FILE_LIST, current_umask, output_folders_holding, record_written, written_here
from ._validate import check_call_keywords, number_check
from .control.base import controller_label
from .errors import ConfigError
from .model import Robot

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .result import SimulationResult

__all__ = ["FrameGeometry", "FrameRenderer", "animate", "frame_geometry", "frame_times", "interpolate",
           "stroboscope"]

FORMATS = (".mp4", ".gif")
#: the longest a GIF frame can last [ms]: its delay is a 16-bit count of hundredths of a second (GIF89a,
#: Graphic Control Extension), 65535 cs = 655.35 s
GIF_MAX_DELAY_MS = 655_350
#: the lowest frame rate a GIF can play [frames/s]: one frame per 655.35 s
GIF_MIN_FPS = 1000.0 / GIF_MAX_DELAY_MS
FFMPEG_HINT = "install it with: pip install 'spacerobot[animation]' (or write a .gif, which needs only Pillow)"

_BASE_FACE, _BASE_EDGE = "#b8c9e0", "#1f3b63"
_LINK, _TRAIL, _GHOST = "#222222", "tab:orange", "#9a9a9a"


# -- geometry and time ---------------------------------------------------------------------------------------


class FrameGeometry(NamedTuple):
    """What a frame draws [m, relative to the system CoM]; leading axes follow those of ``q``."""

    base: np.ndarray  #: (..., 4, 2) corners of the base rectangle (far end first, then the joint-1 end)
    arm: np.ndarray  #: (..., n+1, 2) polyline of the links: joint 1, ..., joint n, end effector
    joints: np.ndarray  #: (..., n, 2) joints 1..n
    end_effector: np.ndarray  #: (..., 2)


def _controller_title(result: Any) -> str:
    """The default title: the run's controller label, as tables and plots show it (its class's ``label``, e.g.
    "MBFT", "my PID-I"; else its class name), or "" if the result does not say."""
    meta = result.meta if isinstance(result.meta, dict) else {}
    controller = meta.get("controller")
    name = str(controller.get("type", "")) if isinstance(controller, dict) else ""
    return controller_label(name) if name else ""


def default_base_width(robot: Robot) -> float:
    """The drawn width of the base [m]: 0.7 of its length."""
    return 0.7 * float(robot.lengths[0])


@check_call_keywords
def frame_geometry(robot: Robot, q: Any, base_width: float | None = None) -> FrameGeometry:
    """The drawn geometry for configuration(s) ``q`` (..., n+1) [rad], from :meth:`Robot.body_positions`.

    The base rectangle runs along the base axis ``e_0`` from its far end (``com_0 - d_0 e_0``) to joint 1
    (``com_0 + (l_0 - d_0) e_0``) and is ``base_width`` [m] wide, centred on that axis.
    """
    pos = robot.body_positions(q)
    w = default_base_width(robot) if base_width is None else float(base_width)
    joint1 = pos.joints[..., 0, :]
    e0 = _axis(q)
    far = joint1 - robot.lengths[0] * e0
    side = 0.5 * w * np.stack([-e0[..., 1], e0[..., 0]], axis=-1)
    base = np.stack([far - side, far + side, joint1 + side, joint1 - side], axis=-2)
    arm = np.concatenate([pos.joints, pos.end_effector[..., None, :]], axis=-2)
    return FrameGeometry(base=base, arm=arm, joints=pos.joints, end_effector=pos.end_effector)


def _axis(q: Any) -> np.ndarray:
    """The base axis e_0 = (cos q_0, sin q_0)."""
    q0 = np.asarray(q, dtype=np.float64)[..., 0]
    return np.stack([np.cos(q0), np.sin(q0)], axis=-1)


@check_call_keywords
def frame_times(t_start: float, t_end: float, fps: float, speed: float) -> np.ndarray:
    """``t_k = t_start + k * speed / fps`` [s] for every k with ``t_k <= t_end`` (1e-9 frame of slack)."""
    step = speed / fps
    count = math.floor((t_end - t_start) / step + 1e-9) + 1
    return t_start + step * np.arange(max(count, 1))


@check_call_keywords
def interpolate(t_rec: np.ndarray, x: np.ndarray, dx: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of records ``x`` (N, m) with derivatives ``dx`` at times ``t`` (K,).

    Exact at the record times; times outside the record are clamped to its ends.
    """
    t_rec = np.asarray(t_rec, dtype=np.float64)
    t = np.clip(np.asarray(t, dtype=np.float64), t_rec[0], t_rec[-1])
    if t_rec.shape[0] == 1:
        return np.repeat(x[:1], t.shape[0], axis=0)
    i = np.clip(np.searchsorted(t_rec, t, side="right") - 1, 0, t_rec.shape[0] - 2)
    h = (t_rec[i + 1] - t_rec[i])[:, None]
    s = (t[:, None] - t_rec[i][:, None]) / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    return h00 * x[i] + h10 * h * dx[i] + h01 * x[i + 1] + h11 * h * dx[i + 1]


def robot_of(result: SimulationResult, robot: Robot | None = None) -> Robot:
    """The robot to draw: ``robot`` if given, else ``Robot(**result.meta["robot"])``; checked against the result."""
    if robot is None:
        params = result.meta.get("robot") if isinstance(result.meta, dict) else None
        if not isinstance(params, dict):
            raise ConfigError("result.meta has no 'robot' entry: pass robot=Robot(...) to draw this result")
        try:
            robot = Robot(**params)
        except TypeError as exc:
            raise ConfigError(f"result.meta['robot'] is not a valid Robot description ({exc})") from None
    if not isinstance(robot, Robot):
        raise ConfigError(f"robot must be a spacerobot.Robot, got {type(robot).__name__}")
    if robot.n_dof != result.q.shape[1]:
        raise ConfigError(f"robot has {robot.n_dof} coordinates but the result records {result.q.shape[1]}")
    return robot


def _positive(name: str, value: Any) -> float:
    number_check(name, value, "a positive number")  # "30" or True is not a number, as elsewhere
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
    return x


def _check_result(result: Any) -> None:
    # checked by its fields, not isinstance: importing result here would close a cycle (result.animate imports us)
    if not all(isinstance(getattr(result, k, None), np.ndarray) for k in ("t", "q", "qd")) \
            or not isinstance(getattr(result, "meta", None), dict):
        raise ConfigError(f"result must be a spacerobot.SimulationResult, got {type(result).__name__}")
    if result.t.shape[0] == 0:
        raise ConfigError("the result holds no records to draw")


def _limits(points: np.ndarray, margin: float = 0.08) -> tuple[tuple[float, float], tuple[float, float]]:
    lo = points.min(axis=0)
    hi = points.max(axis=0)
    pad = margin * float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-3))
    return (float(lo[0] - pad), float(hi[0] + pad)), (float(lo[1] - pad), float(hi[1] + pad))


def _fit_aspect(xlim: tuple[float, float], ylim: tuple[float, float], ratio: float
                ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Widen one of the limits (about its centre) so that height/width of the data box equals ``ratio``."""
    w, h = xlim[1] - xlim[0], ylim[1] - ylim[0]
    if h / w < ratio:
        c, h = 0.5 * (ylim[0] + ylim[1]), w * ratio
        return xlim, (c - 0.5 * h, c + 0.5 * h)
    c, w = 0.5 * (xlim[0] + xlim[1]), h / ratio
    return (c - 0.5 * w, c + 0.5 * w), ylim


def _even_pixels(size: Sequence[float], dpi: float) -> tuple[int, int]:
    if len(size) != 2:
        raise ConfigError(f"size must be (width, height) in inches, got {size!r}")
    w, h = (_positive("size", s) for s in size)
    W, H = 2 * max(8, round(w * dpi / 2)), 2 * max(8, round(h * dpi / 2))
    return int(W), int(H)


# -- the frame renderer --------------------------------------------------------------------------------------


class FrameRenderer:
    """Draws the frames of one result on an Agg canvas with blitting; :func:`animate` writes them to a file.

    ``draw(k)`` renders frame k and returns its pixels, (height, width, 4) uint8 RGBA, row 0 at the top (a view of
    the canvas buffer, overwritten by the next draw). ``artist_data()`` returns the coordinates the moving
    artists were last drawn with, and ``to_pixel(xy)`` maps data coordinates [m] to (column, row) of that image.

    Args:
        result: the run; its ``meta["robot"]`` gives the robot unless ``robot`` is passed.
        fps: frames per second of the clip; speed: simulated seconds per second of clip.
        trail: draw the end effector's path (True: from the start; a number: the last ``trail`` seconds).
        ghost: draw the desired configuration q_d as a grey ghost.
        errors_inset: add a panel of the errors q - q_d with a time cursor below the robot.
        size: figure size in inches (rounded to an even number of pixels); dpi: pixels per inch.
        base_width: drawn width of the base [m] (default 0.7 l_0). title: text above the plot (default: the
            controller's label, as in tables and plots: "MBFT", or a user class's ``label`` or class name).
    """

    def __init__(self, result: SimulationResult, *, robot: Robot | None = None, fps: float = 30.0,
                 speed: float = 1.0, trail: bool | float = True, ghost: bool = False, errors_inset: bool = False,
                 size: Sequence[float] | None = None, dpi: float = 100.0, base_width: float | None = None,
                 title: str | None = None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        _check_result(result)
        self.robot = robot_of(result, robot)
        self.fps = _positive("fps", fps)
        self.speed = _positive("speed", speed)
        dpi = _positive("dpi", dpi)
        if not isinstance(trail, bool):
            trail = _positive("trail", trail)
        self.trail = trail
        self.ghost = bool(ghost)
        if base_width is not None:
            base_width = _positive("base_width", base_width)
        t_rec = result.t
        self.times = frame_times(float(t_rec[0]), float(t_rec[-1]), self.fps, self.speed)
        self.q = interpolate(t_rec, result.q, result.dq, self.times)
        self.geometry = frame_geometry(self.robot, self.q, base_width)
        # the trail is sampled four times per frame interval, so it stays smooth at high speed-ups
        self._trail_t = frame_times(float(t_rec[0]), float(t_rec[-1]), 4 * self.fps, self.speed)
        self._trail_xy = self.robot.body_positions(interpolate(t_rec, result.q, result.dq, self._trail_t)
                                                   ).end_effector
        points = [self.geometry.base.reshape(-1, 2), self.geometry.arm.reshape(-1, 2), np.zeros((1, 2))]
        if self.ghost:
            self.q_ghost = interpolate(t_rec, result.qd, result.dqd, self.times)
            self.ghost_geometry = frame_geometry(self.robot, self.q_ghost, base_width)
            points += [self.ghost_geometry.base.reshape(-1, 2), self.ghost_geometry.arm.reshape(-1, 2)]
        xlim, ylim = _limits(np.concatenate(points))

        if size is None:
            size = (6.4, 7.2) if errors_inset else (6.4, 5.6)
        W, H = _even_pixels(size, dpi)
        self.width, self.height = W, H
        fig = Figure(figsize=(W / dpi, H / dpi), dpi=dpi)
        self.figure = fig
        self.canvas = FigureCanvasAgg(fig)
        if errors_inset:
            gs = fig.add_gridspec(2, 1, height_ratios=[3.2, 1.0], left=0.12, right=0.97, bottom=0.07, top=0.93,
                                  hspace=0.22)
            ax = fig.add_subplot(gs[0])
            axe = fig.add_subplot(gs[1])
        else:
            ax = fig.add_axes((0.12, 0.09, 0.85, 0.84))
            axe = None
        self.ax = ax
        box = ax.get_position()
        xlim, ylim = _fit_aspect(xlim, ylim, box.height * H / (box.width * W))
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.25)
        label = title if title is not None else _controller_title(result)
        suffix = f"  ({self.speed:g}x speed)" if self.speed != 1.0 else ""
        ax.set_title((label + suffix).strip(), fontsize="medium")

        from matplotlib.patches import Polygon

        def line(**kw: Any) -> Any:
            (ln,) = ax.plot([], [], animated=True, **kw)
            return ln

        self._artists: list[Any] = []
        if self.ghost:
            self._ghost_base = Polygon(np.zeros((4, 2)), closed=True, fc="none", ec=_GHOST, lw=1.0, ls="--",
                                       animated=True)
            ax.add_patch(self._ghost_base)
            self._ghost_arm = line(color=_GHOST, lw=2.0, ls="--", marker="o", ms=4, mfc="white", mec=_GHOST)
            self._artists += [self._ghost_base, self._ghost_arm]
        if self.trail is not False:
            self._trail = line(color=_TRAIL, lw=1.3, solid_capstyle="round")
            self._artists.append(self._trail)
            # the whole trail only grows: it is drawn piece by piece into a copy of the background ("baked")
            self._trail_piece = line(color=_TRAIL, lw=1.3, solid_capstyle="round")
        self._base = Polygon(np.zeros((4, 2)), closed=True, fc=_BASE_FACE, ec=_BASE_EDGE, lw=1.5, animated=True)
        ax.add_patch(self._base)
        self._arm = line(color=_LINK, lw=3.0, solid_capstyle="round")
        self._joints = line(color=_LINK, ls="none", marker="o", ms=7, mfc="white", mec=_LINK, mew=1.5)
        self._ee = line(color="black", ls="none", marker="o", ms=7, mfc="black", mec="black")
        com = line(color="k", ls="none", marker="+", ms=10, mew=1.5)  # on top: the base often covers the CoM
        com.set_data([0.0], [0.0])
        self._artists += [self._base, self._arm, self._joints, self._ee, com]
        self.errors_ax = axe
        if axe is not None:
            e = result.q - result.qd
            for j, name in enumerate(["base"] + [f"joint {i}" for i in range(1, result.q.shape[1])]):
                axe.plot(result.t, e[:, j], lw=0.9, label=name)
            axe.set_xlim(float(result.t[0]), float(result.t[-1]) if result.t[-1] > result.t[0] else 1.0)
            axe.set_xlabel("t [s]")
            axe.set_ylabel("q - q_d [rad]")
            axe.grid(alpha=0.25)
            axe.legend(loc="upper right", fontsize="x-small", ncol=min(4, result.q.shape[1]))
            self._cursor = axe.axvline(float(result.t[0]), color="k", lw=1.0, animated=True)
            self._artists.append(self._cursor)
        self.canvas.draw()
        # the Agg renderer, kept: Figure.draw_artist asks the canvas for it (and checks its size) at every call
        self._renderer = self.canvas.get_renderer()
        self._background = self.canvas.copy_from_bbox(fig.bbox)
        # the hot loop restores and keeps backgrounds as plain array copies (cheaper than restore_region)
        self._buffer = np.asarray(self.canvas.buffer_rgba())
        self._static = self._buffer.copy()
        self._trail_background, self._baked = self._static.copy(), 0
        self._clock = _Clock(self, x_px=8, y_px=8, fontsize=11.0)
        self._frame = -1

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def background(self) -> np.ndarray:
        """The static part of every frame (a copy), (height, width, 4) uint8 RGBA."""
        return self._static.copy()

    def draw(self, k: int) -> np.ndarray:
        """Render frame ``k`` (0 <= k < n_frames) and return its RGBA pixels (a view of the canvas buffer)."""
        clock = self.set_frame(k)
        if self.trail is True:
            self._bake_trail(4 * k + 1)
            artists = [a for a in self._artists if a is not self._trail]
        else:
            np.copyto(self._buffer, self._static)
            artists = self._artists
        for a in artists:
            a.draw(self._renderer)
        self._clock.draw(clock, self._buffer)
        return self._buffer

    def _bake_trail(self, stop: int) -> None:
        """Put on the canvas the background with the trail's first ``stop`` points drawn in.

        Drawing a growing trail whole every frame costs ~40 % of a frame at the end of a 30 s clip; drawing only
        the new piece onto the previous frame's trail background, and keeping a copy, costs a small constant.
        A seek backwards redraws the trail from the static background.
        """
        if stop == self._baked:
            np.copyto(self._buffer, self._trail_background)
            return
        if stop < self._baked:
            np.copyto(self._buffer, self._static)
            start = 0
        else:
            np.copyto(self._buffer, self._trail_background)
            start = max(0, self._baked - 1)  # overlap one point so the pieces join
        piece = self._trail_xy[start:stop]
        self._trail_piece.set_data(piece[:, 0], piece[:, 1])
        self._trail_piece.draw(self._renderer)
        if start == 0:
            np.copyto(self._trail_background, self._buffer)
        else:  # only the piece's pixels changed: keep just its box (a full-frame copy was ~15 % of a frame)
            rows, cols = self._piece_box(piece)
            self._trail_background[rows, cols] = self._buffer[rows, cols]
        self._baked = stop

    def _piece_box(self, piece: np.ndarray) -> tuple[slice, slice]:
        """The buffer rows and columns a trail piece (data coordinates [m]) can touch when drawn: its pixel box
        grown by the line's half-width and two pixels of antialiasing on every side, clipped to the frame."""
        px = self.ax.transData.transform(piece)
        pad = int(np.ceil(self._trail_piece.get_linewidth() * self.figure.dpi / 72.0 / 2.0)) + 2
        x0, x1 = np.floor(px[:, 0].min()) - pad, np.ceil(px[:, 0].max()) + pad
        y0, y1 = np.floor(px[:, 1].min()) - pad, np.ceil(px[:, 1].max()) + pad
        H, W = self._buffer.shape[:2]
        r0, r1 = max(0, int(H - y1)), min(H, int(H - y0) + 1)  # pixel y grows upwards, buffer rows downwards
        c0, c1 = max(0, int(x0)), min(W, int(x1) + 1)
        return slice(r0, r1), slice(c0, c1)

    def set_frame(self, k: int) -> str:
        """Give the moving artists frame ``k``'s data without drawing; returns the clock's text."""
        if not 0 <= k < self.n_frames:
            raise ConfigError(f"frame index must lie in [0, {self.n_frames}), got {k}")
        g = self.geometry
        if self.ghost:
            self._ghost_base.set_xy(self.ghost_geometry.base[k])
            self._ghost_arm.set_data(self.ghost_geometry.arm[k, :, 0], self.ghost_geometry.arm[k, :, 1])
        if self.trail is not False:
            stop = 4 * k + 1
            start = 0 if self.trail is True else max(0, stop - 1 - round(4 * self.fps * self.trail / self.speed))
            self._trail.set_data(self._trail_xy[start:stop, 0], self._trail_xy[start:stop, 1])
        self._base.set_xy(g.base[k])
        self._arm.set_data(g.arm[k, :, 0], g.arm[k, :, 1])
        self._joints.set_data(g.joints[k, :, 0], g.joints[k, :, 1])
        self._ee.set_data(g.end_effector[k, :1], g.end_effector[k, 1:])
        if self.errors_ax is not None:
            self._cursor.set_xdata([self.times[k], self.times[k]])
        self._frame = k
        self._clock.last = _Clock.format(self.times[k])
        return self._clock.last

    @property
    def moving_artists(self) -> list[Any]:
        """The artists :meth:`set_frame` updates (drawn in this order; the clock is pasted after them)."""
        return list(self._artists)

    def frames(self) -> Iterator[np.ndarray]:
        """Every frame in order (each a view of the canvas buffer, valid until the next one is drawn)."""
        for k in range(self.n_frames):
            yield self.draw(k)

    def artist_data(self) -> dict[str, Any]:
        """The coordinates [m] the moving artists were last drawn with (``draw`` must have been called)."""
        if self._frame < 0:
            raise ConfigError("no frame drawn yet: call draw(k) first")
        out: dict[str, Any] = {
            "frame": self._frame,
            "t": float(self.times[self._frame]),
            "base": np.array(self._base.get_xy())[:4],
            "arm": np.column_stack(self._arm.get_data()),
            "joints": np.column_stack(self._joints.get_data()),
            "end_effector": np.column_stack(self._ee.get_data())[0],
            "clock": self._clock.last,
        }
        if self.trail is not False:
            out["trail"] = np.column_stack(self._trail.get_data())
        if self.ghost:
            out["ghost_arm"] = np.column_stack(self._ghost_arm.get_data())
            out["ghost_base"] = np.array(self._ghost_base.get_xy())[:4]
        return out

    def to_pixel(self, xy: Any) -> np.ndarray:
        """(column, row) [px] in the image :meth:`draw` returns of data point(s) ``xy`` [m] (row 0 at the top)."""
        disp = self.ax.transData.transform(np.atleast_2d(np.asarray(xy, dtype=np.float64)))
        col = disp[:, 0]
        row = self.height - disp[:, 1]
        out = np.column_stack([col, row])
        return out[0] if np.ndim(xy) == 1 else out


class _Clock:
    """The clock ``t = 12.34 s`` in the figure's bottom-left margin, pasted from pre-rendered character cells.

    Laying out and rasterising a Text costs several milliseconds a frame in Matplotlib, more than all the other
    artists together; a monospace character rendered once at a whole-pixel origin and pasted at whole-pixel
    offsets costs microseconds. If the margin is not plain background (a long title, a big font), the clock falls
    back to a Text artist drawn every frame.
    """

    ALPHABET = " 0123456789.-+tse="

    @staticmethod
    def format(t: float) -> str:
        return f"t = {t:7.2f} s"

    def __init__(self, owner: FrameRenderer, *, x_px: int, y_px: int, fontsize: float) -> None:
        from matplotlib.transforms import IdentityTransform

        fig, canvas = owner.figure, owner.canvas
        self.last = ""
        self._canvas, self._figure, self._background = canvas, fig, owner._background
        self.text = fig.text(x_px, y_px, "", transform=IdentityTransform(), fontsize=fontsize, family="monospace",
                             ha="left", va="baseline", animated=True)
        renderer = canvas.get_renderer()
        self.text.set_text("0" * 20)
        pitch = math.ceil(self.text.get_window_extent(renderer).width / 20)
        self.text.set_text(self.ALPHABET)
        bb = self.text.get_window_extent(renderer)
        H = owner.height
        r0, r1 = max(0, H - math.ceil(bb.y1) - 2), min(H, H - math.floor(bb.y0) + 2)
        n = len(self.format(0.0))
        c0 = x_px
        self._rows, self._c0, self._pitch, self._n = slice(r0, r1), c0, pitch, n
        canvas.restore_region(self._background)
        region = np.array(canvas.buffer_rgba())[r0:r1, c0 : c0 + n * pitch]
        self.fast = region.size > 0 and c0 + n * pitch <= owner.width and bool(np.all(region == region[0, 0]))
        self._cells: dict[str, np.ndarray] = {}
        if self.fast:
            for ch in self.ALPHABET:
                canvas.restore_region(self._background)
                self.text.set_text(ch)
                fig.draw_artist(self.text)
                self._cells[ch] = np.array(canvas.buffer_rgba())[r0:r1, c0 : c0 + pitch]
            canvas.restore_region(self._background)

    def draw(self, s: str, buf: np.ndarray) -> None:
        """Draw ``s`` on the canvas whose RGBA buffer is ``buf`` (after the moving artists)."""
        self.last = s
        if not self.fast or len(s) > self._n or any(ch not in self._cells for ch in s):
            self.text.set_text(s)
            self._figure.draw_artist(self.text)
            return
        p, c = self._pitch, self._c0
        for i, ch in enumerate(s):
            buf[self._rows, c + i * p : c + (i + 1) * p] = self._cells[ch]


# -- writing files -------------------------------------------------------------------------------------------


def _ffmpeg() -> Any:
    """imageio_ffmpeg with a working ffmpeg executable, or a ConfigError saying how to get one."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ConfigError("MP4 output needs imageio-ffmpeg, which is not installed; " + FFMPEG_HINT) from None
    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as exc:
        raise ConfigError(f"MP4 output needs an ffmpeg executable ({exc}); " + FFMPEG_HINT) from None
    return imageio_ffmpeg


def _frames(renderer: FrameRenderer, progress: Callable[[int, int], None] | None) -> Iterator[np.ndarray]:
    total = renderer.n_frames
    for k, frame in enumerate(renderer.frames()):
        yield frame
        if progress is not None and ((k + 1) % 30 == 0 or k + 1 == total):
            progress(k + 1, total)


X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")


def _write_mp4(renderer: FrameRenderer, path: str, quality: float, preset: str,
               progress: Callable[[int, int], None] | None) -> None:
    ffmpeg = _ffmpeg()
    from fractions import Fraction

    from ._yuv import rgba_to_yuv420p

    # Frames go to ffmpeg already in yuv420p (_yuv.py: ffmpeg's own RGBA conversion cost ~20 % of the encode).
    # x264 gets one core fewer than the machine has (at most 4): this process draws on the other one, and it is
    # the slower of the two beyond ~3 cores; on 2 cores one x264 thread made the 30 s clip 15 % faster than
    # x264's default of 3 threads competing with the drawing (benchmarks/bench_animation.py).
    # No B-frames ("-bf 0"): on the 30 s benchmark clip (mostly static background, smooth motion) they saved 1.3 %
    # of the file at the same PSNR (44.8 dB) for 15-18 % of x264's time, the slower half of the pipeline.
    threads = max(1, min(4, (os.cpu_count() or 2) - 1))
    writer = ffmpeg.write_frames(path, (renderer.width, renderer.height), pix_fmt_in="yuv420p", fps=Fraction(
        renderer.fps).limit_denominator(1001), codec="libx264", quality=quality, macro_block_size=2,
        output_params=["-preset", preset, "-bf", "0", "-threads", str(threads), "-movflags", "+faststart"])
    writer.send(None)
    yuv = np.empty(renderer.width * renderer.height * 3 // 2, dtype=np.uint8)
    try:
        for frame in _frames(renderer, progress):
            writer.send(rgba_to_yuv420p(frame, yuv))
    finally:
        writer.close()


def gif_durations(n_frames: int, fps: float) -> list[int]:
    """Per-frame GIF delays [ms], multiples of 10 ms (GIF's unit) whose running sum tracks ``k / fps``.

    Each is at most :data:`GIF_MAX_DELAY_MS` (at ``fps`` = :data:`GIF_MIN_FPS` a rounding of the running sum could
    ask for 10 ms more than the format holds).
    """
    ends = [10 * round(100 * (k + 1) / fps) for k in range(n_frames)]
    return [min(GIF_MAX_DELAY_MS, max(10, b - a)) for a, b in zip([0, *ends[:-1]], ends, strict=True)]


def _write_gif(renderer: FrameRenderer, path: str, colors: int,
               progress: Callable[[int, int], None] | None) -> None:
    from PIL import Image

    palette_source = Image.fromarray(renderer.draw(renderer.n_frames - 1)).convert("RGB")
    palette = palette_source.quantize(colors=colors, method=Image.Quantize.MEDIANCUT)

    def frames() -> Iterator[Image.Image]:
        for frame in _frames(renderer, progress):
            yield Image.fromarray(frame).convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE)

    it = frames()
    first = next(it)
    try:
        first.save(path, format="GIF", save_all=True, append_images=it,
                   duration=gif_durations(renderer.n_frames, renderer.fps), loop=0, optimize=False, disposal=1)
    except OverflowError:  # Pillow merged identical frames into one longer than the format's delay field holds
        raise ConfigError(f"the GIF would show one still picture for more than {GIF_MAX_DELAY_MS / 1000:g} s "
                          f"(Pillow merges identical consecutive frames, and a GIF frame lasts at most "
                          f"{GIF_MAX_DELAY_MS / 1000:g} s): raise speed (now {renderer.speed:g}) or fps, or write an "
                          ".mp4") from None


@check_call_keywords
def animate(result: SimulationResult, path: str | os.PathLike[str], fps: float = 30.0, speed: float = 1.0,
            trail: bool | float = True, ghost: bool = False, errors_inset: bool = False, *,
            robot: Robot | None = None, size: Sequence[float] | None = None, dpi: float = 100.0,
            base_width: float | None = None, title: str | None = None, quality: float = 5.0,
            preset: str = "veryfast", gif_colors: int = 64, progress: Callable[[int, int], None] | None = None) -> Path:
    """Write an animation of ``result`` to ``path`` (``.mp4``: H.264 through imageio-ffmpeg; ``.gif``: Pillow).

    Frame k shows the state at ``t_k = t_0 + k * speed / fps`` [s] (every such time within the record), with the
    positions interpolated between records by cubic Hermite polynomials through the recorded q and dq; see the
    module docstring and :class:`FrameRenderer` for what a frame shows and for the other options.
    ``quality`` (1..10) sets the MP4's compression (5: crf 25) and ``preset`` the x264 speed/size trade-off
    ("superfast": ~25 % less encoding time, files ~2.3 times larger; "medium": smaller, slower);
    ``gif_colors`` the GIF palette size (2..256); a GIF needs ``fps >= GIF_MIN_FPS`` (0.0015259: a GIF frame lasts
    at most 655.35 s).
    MP4 frames are streamed to ffmpeg; Pillow keeps a GIF's frames in memory until it writes the file (about
    0.36 MB a frame at the default size), and GIFs are 5-6 times larger than MP4s: prefer MP4 for long clips.
    ``progress(done, total)`` is called every 30 frames and after the last. The file is written beside ``path``
    and renamed into place, so an existing file is never left half-written. Written into a spacerobot output
    folder (e.g. beside the ``result.npz`` of ``spacerobot run``, the command line's default), the animation is
    added to the folder's list of spacerobot's files (``.spacerobot-files``), so the next ``spacerobot run --out``
    into that folder replaces it with the rest of the folder. Returns the path written.

    Raises ConfigError for a bad option, an unknown extension, or an MP4 without imageio-ffmpeg installed.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in FORMATS:
        raise ConfigError(f"path must end in {' or '.join(FORMATS)}, got {str(path)!r}")
    q = _positive("quality", quality)
    if not 1 <= q <= 10:
        raise ConfigError(f"quality must lie in [1, 10], got {quality!r}")
    if preset not in X264_PRESETS:
        raise ConfigError(f"preset must be one of {X264_PRESETS}, got {preset!r}")
    if isinstance(gif_colors, bool) or not isinstance(gif_colors, int) or not 2 <= gif_colors <= 256:
        raise ConfigError(f"gif_colors must be an integer in [2, 256], got {gif_colors!r}")
    if ext == ".gif" and _positive("fps", fps) < GIF_MIN_FPS:
        raise ConfigError(f"fps = {fps:g} is too low for a GIF: a GIF frame lasts at most "
                          f"{GIF_MAX_DELAY_MS / 1000:g} s (its delay is a 16-bit count of 1/100 s), so fps must be "
                          f">= {GIF_MIN_FPS:.6g} (1/{GIF_MAX_DELAY_MS / 1000:g}); write an .mp4 for a slower clip")
    _check_overwrite(p, ext)
    if ext == ".mp4":
        _ffmpeg()  # fail before rendering
    renderer = FrameRenderer(result, robot=robot, fps=fps, speed=speed, trail=trail, ghost=ghost,
                             errors_inset=errors_inset, size=size, dpi=dpi, base_width=base_width, title=title)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=ext, dir=p.parent)
    os.close(fd)
    try:
        if ext == ".mp4":
            _write_mp4(renderer, tmp, q, preset, progress)
        else:
            _write_gif(renderer, tmp, gif_colors, progress)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _list_in_output_folder(p)
    return p


#: how each format's file starts (MP4: an ``ftyp`` box at byte 4; GIF: its signature)
_SIGNATURES = {".mp4": lambda head: head[4:8] == b"ftyp", ".gif": lambda head: head[:6] in (b"GIF87a", b"GIF89a")}


def _check_overwrite(p: Path, ext: str) -> None:
    """Refuse, before rendering, to write over a folder, or over a file that is not a previous animation: in a
    spacerobot output folder only a file on its list (spacerobot's own) is replaced; elsewhere only a file of
    the same format (an earlier animation at that path)."""
    if p.is_dir():
        raise ConfigError(f"{p} is a folder: give the animation's file name (ending in {' or '.join(FORMATS)})")
    if not p.exists():
        return
    if output_folders_holding(p):
        if written_here(p) is None:
            raise ConfigError(f"refusing to overwrite {p}: spacerobot did not write it there (it is not on its "
                              f"folder's {FILE_LIST}); move it, or give another -o")
        return
    try:
        with open(p, "rb") as fh:
            head = fh.read(12)
    except OSError as exc:
        raise ConfigError(f"cannot replace {p}: {exc.strerror or exc}") from None
    if not _SIGNATURES[ext](head):
        raise ConfigError(f"refusing to overwrite {p}: it is not an {ext[1:].upper()} file (an earlier animation "
                          "would be); give another -o, or remove it yourself")


def _list_in_output_folder(p: Path) -> None:
    """Put the animation ``p`` on the file list of the spacerobot output folder(s) it was written into."""
    try:
        record_written(p)
    except OSError as exc:
        import warnings

        warnings.warn(f"wrote {p}, but could not add it to its folder's {FILE_LIST} ({exc.strerror or exc}): "
                      "replacing that folder will be refused until you move the animation out", stacklevel=3)


# -- stroboscopic figure -------------------------------------------------------------------------------------


@check_call_keywords
def stroboscope(result: SimulationResult, times: Sequence[float] | None = None, *, count: int = 8,
                robot: Robot | None = None, ax: Axes | None = None, path: bool = True,
                base_width: float | None = None, title: str | None = None,
                size: Sequence[float] = (6.4, 5.2)) -> Figure:
    """Snapshots of the robot at ``times`` [s] on one plot, fading from faint (earliest) to solid (latest).

    ``times`` default: ``count`` instants evenly spread over the record. Positions between records are
    interpolated as in :func:`animate`. ``path`` draws the end effector's whole path. Draws on ``ax`` if given,
    else on a new Figure (not registered with pyplot). Returns the Figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    _check_result(result)
    rb = robot_of(result, robot)
    t_rec = result.t
    if times is None:
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ConfigError(f"count must be a positive integer, got {count!r}")
        ts = np.linspace(float(t_rec[0]), float(t_rec[-1]), count)
    else:
        ts = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if ts.ndim != 1 or ts.size == 0 or not np.all(np.isfinite(ts)):
            raise ConfigError(f"times must be a non-empty list of finite times [s], got {times!r}")
        span = (float(t_rec[0]), float(t_rec[-1]))
        bad = ts[(ts < span[0] - 1e-12) | (ts > span[1] + 1e-12)]
        if bad.size:
            raise ConfigError(f"times must lie within the record [{span[0]:g}, {span[1]:g}] s, got {bad[0]:g}")
        ts = np.sort(ts)
    if base_width is not None:
        base_width = _positive("base_width", base_width)
    geo = frame_geometry(rb, interpolate(t_rec, result.q, result.dq, ts), base_width)
    if ax is None:
        fig = Figure(figsize=tuple(size), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure  # type: ignore[assignment]
    if path:
        ee = rb.body_positions(result.q).end_effector
        ax.plot(ee[:, 0], ee[:, 1], color=_TRAIL, lw=1.0, label="end-effector path")
    alphas = np.linspace(0.18, 1.0, ts.size) if ts.size > 1 else np.ones(1)
    for k, a in enumerate(alphas):
        ax.add_patch(Polygon(geo.base[k], closed=True, fc=_BASE_FACE, ec=_BASE_EDGE, lw=1.0, alpha=float(a)))
        ax.plot(geo.arm[k, :, 0], geo.arm[k, :, 1], color=_LINK, lw=2.2, alpha=float(a), solid_capstyle="round")
        ax.plot(geo.joints[k, :, 0], geo.joints[k, :, 1], ls="none", marker="o", ms=5, mfc="white", mec=_LINK,
                alpha=float(a))
        ax.plot(geo.end_effector[k, 0], geo.end_effector[k, 1], ls="none", marker="o", ms=5, color="k",
                alpha=float(a))
    for k in {0, ts.size - 1}:
        ax.annotate(f"t = {ts[k]:g} s", geo.end_effector[k], textcoords="offset points", xytext=(6, 6),
                    fontsize="small")
    ax.plot([0.0], [0.0], marker="+", ms=10, mew=1.5, color="k", ls="none", label="system CoM")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.25)
    label = title if title is not None else _controller_title(result)
    times_txt = ", ".join(f"{t:g}" for t in ts) if ts.size <= 10 else f"{ts.size} instants, {ts[0]:g}..{ts[-1]:g}"
    ax.set_title(f"{label} snapshots at t = {times_txt} s (faint: earliest)".strip(), fontsize="small")
    ax.legend(loc="best", fontsize="x-small")
    return fig
