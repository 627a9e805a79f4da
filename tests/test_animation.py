"""Animations and stroboscopic figures (spacerobot.animation), checked against the model and the written files.

* the frame times, frame count and duration, read back from the MP4 (imageio-ffmpeg) and the GIF (Pillow);
* the drawn geometry of a frame (the artists' data) equals ``Robot.body_positions`` at that frame's time, both at
  record times and between records (cubic Hermite interpolation against a finer-recorded run; linear
  interpolation is the negative control), and the end effector's pixel is dark in the rendered frame while the
  background there is light;
* a clear one-line error when imageio-ffmpeg is missing and MP4 is asked for, while GIF still works;
* any number of links (1 and 4), the CLI command, the ``SimulationResult.animate`` method, atomic writes.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from spacerobot import PD, ConfigError, Robot, SimulationResult, simulate
from spacerobot import animation as an
from spacerobot.cli import main as cli_main

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    """PD.from_inertia on the paper's robot, 2 s from q0 = (1.5, 1, 1), recorded every 1 ms and every 10 ms."""
    robot = Robot.paper()
    kw = {"q0": [1.5, 1.0, 1.0], "t_final": 2.0, "dt": 1e-3}
    fine = simulate(robot, PD.from_inertia(robot), **kw)
    coarse = simulate(robot, PD.from_inertia(robot), **kw, record_dt=0.01)
    assert fine.ok and coarse.ok
    return {"fine": fine, "coarse": coarse}


def synthetic(n: int, t_final: float = 2.0, dt: float = 0.01) -> SimulationResult:
    """A smooth motion of a random n-link robot built from arrays (the dynamics do not matter for drawing)."""
    rng = np.random.default_rng(n)
    lengths = rng.uniform(0.5, 1.5, n + 1)
    robot = Robot(masses=rng.uniform(1, 20, n + 1), inertias=rng.uniform(0.2, 5, n + 1), lengths=lengths,
                  com_offsets=0.5 * lengths)
    t = np.arange(0.0, t_final + 1e-12, dt)
    a, w = rng.uniform(-1, 1, (2, n + 1))
    q = a + 0.5 * np.sin(2 * t[:, None] + w)
    dq = np.cos(2 * t[:, None] + w)
    z = np.zeros((t.size, 0))
    return SimulationResult(t=t, q=q, dq=dq, z=z, qd=q + 0.1, dqd=dq, ddqd=np.zeros_like(q), v=np.zeros_like(q),
                            tau=np.zeros_like(q), meta={"robot": robot.to_dict(), "controller": {"type": "test"}})


def arm_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    pos = robot.body_positions(q)
    return np.concatenate([pos.joints, pos.end_effector[None, :]])


# -- time resampling ------------------------------------------------------------------------------------------

def test_frame_times_are_k_speed_over_fps_within_the_record() -> None:
    t = an.frame_times(0.0, 3.0, 30.0, 1.0)
    assert t.size == 91
    np.testing.assert_allclose(t, np.arange(91) / 30.0, rtol=0, atol=1e-15)
    assert an.frame_times(0.0, 3.0, 20.0, 2.0).size == 31  # t_k = 0.1 k
    assert an.frame_times(0.0, 2.99, 10.0, 1.0)[-1] == pytest.approx(2.9)
    assert an.frame_times(1.0, 1.0, 30.0, 1.0).tolist() == [1.0]


def test_hermite_interpolation_is_exact_at_records_and_fourth_order_between(runs) -> None:
    fine, coarse = runs["fine"], runs["coarse"]
    np.testing.assert_array_equal(an.interpolate(coarse.t, coarse.q, coarse.dq, coarse.t), coarse.q)
    # fine-record times that fall between the coarse records
    idx = np.arange(5, fine.t.size - 5, 10)
    q_h = an.interpolate(coarse.t, coarse.q, coarse.dq, fine.t[idx])
    q_lin = np.column_stack([np.interp(fine.t[idx], coarse.t, coarse.q[:, j]) for j in range(3)])
    err_h = float(np.max(np.abs(q_h - fine.q[idx])))
    err_lin = float(np.max(np.abs(q_lin - fine.q[idx])))
    # h = 10 ms; measured 1.9e-6 rad in the first 50 ms (the PD transient from a 1.5 rad error, where the
    # fourth derivative is large), 4e-9 rad at t = 0.5 s; linear interpolation 4.7e-4 rad
    assert err_h < 5e-6
    assert err_lin > 100 * err_h  # negative control: linear interpolation is far worse


# -- geometry of a frame -------------------------------------------------------------------------------------

def test_drawn_geometry_equals_body_positions_at_record_times(runs) -> None:
    res = runs["fine"]
    robot = Robot(**res.meta["robot"])
    rend = an.FrameRenderer(res, fps=10)  # frames at t = 0.1 k s, which are record times
    assert rend.n_frames == 21
    for k in (0, 7, 20):
        rend.draw(k)
        data = rend.artist_data()
        i = int(np.argmin(np.abs(res.t - data["t"])))
        assert abs(res.t[i] - data["t"]) < 1e-9
        pos = robot.body_positions(res.q[i])
        np.testing.assert_allclose(data["arm"], arm_points(robot, res.q[i]), atol=1e-12)
        np.testing.assert_allclose(data["joints"], pos.joints, atol=1e-12)
        np.testing.assert_allclose(data["end_effector"], pos.end_effector, atol=1e-12)
        # the base rectangle: its joint-1 edge is centred on joint 1, its far edge l_0 back along e_0
        base = data["base"]
        e0 = np.array([np.cos(res.q[i, 0]), np.sin(res.q[i, 0])])
        np.testing.assert_allclose(0.5 * (base[2] + base[3]), pos.joints[0], atol=1e-12)
        np.testing.assert_allclose(0.5 * (base[0] + base[1]), pos.com[0] - robot.com_offsets[0] * e0, atol=1e-12)
        assert np.linalg.norm(base[1] - base[0]) == pytest.approx(an.default_base_width(robot))
        # the trail ends at the end effector; the clock shows the frame's time
        np.testing.assert_allclose(data["trail"][-1], pos.end_effector, atol=1e-12)
        assert data["clock"] == f"t = {data['t']:7.2f} s"


def test_drawn_geometry_between_records_equals_body_positions_of_the_finer_run(runs) -> None:
    fine, coarse = runs["fine"], runs["coarse"]
    robot = Robot(**coarse.meta["robot"])
    rend = an.FrameRenderer(coarse, fps=40)  # t_k = 25 ms k: every other frame lies between 10 ms records
    worst = 0.0
    for k in range(1, rend.n_frames, 2):
        rend.draw(k)
        data = rend.artist_data()
        i = int(np.argmin(np.abs(fine.t - data["t"])))
        assert abs(fine.t[i] - data["t"]) < 1e-9
        worst = max(worst, float(np.max(np.abs(data["arm"] - arm_points(robot, fine.q[i])))))
    assert worst < 3e-6  # metres; measured 3.4e-7 (at t = 25 ms, in the PD transient), 1e-10 at the end


def test_end_effector_pixel_is_dark_in_the_rendered_frame(runs) -> None:
    res = runs["fine"]
    rend = an.FrameRenderer(res, fps=10)
    background = rend.background()
    for k in (3, 15):
        img = rend.draw(k)
        assert img.shape == (rend.height, rend.width, 4) and img.dtype == np.uint8
        col, row = np.round(rend.to_pixel(rend.artist_data()["end_effector"])).astype(int)
        assert 0 <= row < rend.height and 0 <= col < rend.width
        assert int(img[row, col, :3].sum()) < 150  # the black end-effector dot
        assert int(background[row, col, :3].sum()) > 600  # nothing there in the static part
        # a point inside the base near its far end has the base's face colour
        base = rend.artist_data()["base"]
        inner = 0.8 * 0.5 * (base[0] + base[1]) + 0.2 * 0.5 * (base[2] + base[3])
        c2, r2 = np.round(rend.to_pixel(inner)).astype(int)
        face = np.array([0xB8, 0xC9, 0xE0])
        assert np.max(np.abs(img[r2, c2, :3].astype(int) - face)) < 8
    # negative control: the end effector of frame 15 is not drawn at frame 3's end-effector pixel
    img3 = rend.draw(3).copy()
    rend.draw(15)
    col, row = np.round(rend.to_pixel(rend.artist_data()["end_effector"])).astype(int)
    assert int(img3[row, col, :3].sum()) > 150


def test_clock_pixels_change_with_time_and_are_drawn(runs) -> None:
    rend = an.FrameRenderer(runs["fine"], fps=10)
    assert rend._clock.fast  # the pre-rendered clock is used with the default layout
    a = rend.draw(1).copy()
    b = rend.draw(12).copy()
    region = (slice(rend.height - 30, rend.height), slice(0, 160))
    assert np.any(a[region][..., :3] < 100)  # dark text pixels
    assert np.any(a[region] != b[region])


# -- files ----------------------------------------------------------------------------------------------------

def test_mp4_frame_count_duration_and_size_read_back(runs, tmp_path: Path) -> None:
    res = runs["fine"]
    path = an.animate(res, tmp_path / "run.mp4", fps=30)
    assert path == tmp_path / "run.mp4"
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 61  # t = 0, 1/30, ..., 2 s
    assert secs == pytest.approx(61 / 30, abs=0.02)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    reader.close()
    assert meta["fps"] == pytest.approx(30.0)
    assert tuple(meta["size"]) == (640, 560)
    assert meta["codec"].startswith("h264")
    assert not list(tmp_path.glob(".tmp-*"))


def test_mp4_decodes_to_the_drawn_colours(runs, tmp_path: Path) -> None:
    """The frames reach x264 through our own RGBA -> yuv420p conversion: decoded, they are the drawn pixels up to
    the codec's loss; the same frame with red and blue swapped is far off (negative control)."""
    res = runs["fine"]
    path = an.animate(res, tmp_path / "colours.mp4", fps=30, quality=10)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    W, H = meta["size"]
    decoded = [np.frombuffer(b, dtype=np.uint8).reshape(H, W, 3) for b in reader]
    drawn = an.FrameRenderer(res, fps=30)
    for k in (0, 30, 60):
        ref = drawn.draw(k)[..., :3].astype(np.int64)
        got = decoded[k].astype(np.int64)
        assert np.abs(got - ref).mean() < 1.5, k
        coloured = np.abs(ref[..., 0] - ref[..., 2]) > 40  # the base, the trail: where a swap shows
        assert coloured.sum() > 500
        err = np.abs(got - ref)[coloured].mean()
        assert err < 20.0, k  # ~10 here: chroma is subsampled 2 x 2 and the edges are antialiased
        assert np.abs(got - ref[..., ::-1])[coloured].mean() > 3 * err, k


def test_mp4_with_speed_ghost_and_errors(runs, tmp_path: Path) -> None:
    path = an.animate(runs["fine"], tmp_path / "fast.mp4", fps=20, speed=2.0, ghost=True, errors_inset=True,
                      preset="superfast")
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 21  # t_k = 0.1 k s, k = 0..20
    assert secs == pytest.approx(21 / 20, abs=0.02)


def test_gif_frame_count_and_duration_read_back(runs, tmp_path: Path) -> None:
    path = an.animate(runs["fine"], tmp_path / "run.gif", fps=15)
    with Image.open(path) as im:
        assert im.n_frames == 31
        total = 0
        for i in range(im.n_frames):
            im.seek(i)
            total += im.info["duration"]
        assert im.size == (640, 560)
    assert total == pytest.approx(1000 * 31 / 15, abs=10)


def test_gif_delays_are_multiples_of_10ms_that_track_the_frame_rate() -> None:
    d = an.gif_durations(90, 30.0)
    assert all(x % 10 == 0 and x >= 10 for x in d)
    assert sum(d) == 3000
    assert set(d) == {30, 40}


def test_mp4_without_imageio_ffmpeg_is_a_clear_error_and_gif_still_works(runs, tmp_path: Path, monkeypatch,
                                                                         capsys) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # makes `import imageio_ffmpeg` raise ImportError
    with pytest.raises(ConfigError, match=r"MP4 output needs imageio-ffmpeg.*pip install 'spacerobot\[animation\]'"):
        an.animate(runs["fine"], tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()
    path = an.animate(runs["fine"], tmp_path / "x.gif", fps=5)
    with Image.open(path) as im:
        assert im.n_frames == 11
    # the command line says the same in one line, exit status 2
    npz = runs["coarse"].save(tmp_path / "result.npz")
    with pytest.raises(SystemExit) as ex:
        cli_main(["animate", str(npz), "-o", str(tmp_path / "y.mp4")])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "MP4 output needs imageio-ffmpeg" in err[0]


def test_a_failed_write_leaves_an_existing_file_untouched(runs, tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "keep.mp4"
    old = b"\x00\x00\x00\x18ftypisom" + b"an earlier animation"  # an MP4's start: it may be replaced
    target.write_bytes(old)

    def boom(*args, **kwargs):
        raise RuntimeError("encoder died")

    monkeypatch.setattr(an, "_write_mp4", boom)
    with pytest.raises(RuntimeError, match="encoder died"):
        an.animate(runs["fine"], target)
    assert target.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.mp4"]


@pytest.mark.parametrize("n", [1, 4])
def test_any_number_of_links(n: int, tmp_path: Path) -> None:
    res = synthetic(n)
    robot = Robot(**res.meta["robot"])
    rend = an.FrameRenderer(res, fps=10, ghost=True)
    rend.draw(13)
    data = rend.artist_data()
    assert data["arm"].shape == (n + 1, 2) and data["joints"].shape == (n, 2)
    q = an.interpolate(res.t, res.q, res.dq, np.array([1.3]))[0]
    np.testing.assert_allclose(data["arm"], arm_points(robot, q), atol=1e-12)
    qd = an.interpolate(res.t, res.qd, res.dqd, np.array([1.3]))[0]
    np.testing.assert_allclose(data["ghost_arm"], arm_points(robot, qd), atol=1e-12)
    mp4 = an.animate(res, tmp_path / "a.mp4", fps=10, ghost=True, errors_inset=True)
    assert imageio_ffmpeg.count_frames_and_secs(str(mp4))[0] == 21
    gif = an.animate(res, tmp_path / "a.gif", fps=10, trail=0.5)
    with Image.open(gif) as im:
        assert im.n_frames == 21


def test_trail_window_keeps_the_last_seconds(runs) -> None:
    rend = an.FrameRenderer(runs["fine"], fps=10, trail=0.5)
    rend.draw(15)
    trail = rend.artist_data()["trail"]
    assert trail.shape[0] == 4 * 10 * 0.5 + 1  # four trail samples per frame interval, 0.5 s of them
    rend_full = an.FrameRenderer(runs["fine"], fps=10, trail=False)
    rend_full.draw(15)
    assert "trail" not in rend_full.artist_data()


def test_the_result_method_and_the_cli_write_animations(runs, tmp_path: Path, capsys) -> None:
    res = runs["coarse"]
    out = res.animate(tmp_path / "m.gif", fps=5)
    assert out.is_file()
    npz = res.save(tmp_path / "result.npz")
    with pytest.raises(SystemExit) as ex:
        cli_main(["animate", str(npz), "-o", str(tmp_path / "cli.mp4"), "--fps", "10", "--speed", "2", "--ghost"])
    assert ex.value.code == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "cli.mp4"))[0] == 11
    assert "wrote" in capsys.readouterr().out
    # the folder `spacerobot run` wrote works too; the default output is beside the result
    with pytest.raises(SystemExit) as ex:
        cli_main(["animate", str(tmp_path), "--fps", "4"])
    assert ex.value.code == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "result.mp4"))[0] == 9


@pytest.mark.parametrize("content", [None, b"not a result"])
def test_cli_animate_of_a_missing_or_invalid_file_exits_2_with_one_line(content, tmp_path: Path, capsys) -> None:
    path = tmp_path / "result.npz"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SystemExit) as ex:
        cli_main(["animate", str(path), "-o", str(tmp_path / "m.mp4")])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spacerobot: error: ") and "result" in err[0]
    assert not (tmp_path / "m.mp4").exists()


# -- validation -----------------------------------------------------------------------------------------------

def test_bad_options_raise_config_errors(runs, tmp_path: Path) -> None:
    res = runs["coarse"]
    with pytest.raises(ConfigError, match=r"path must end in \.mp4 or \.gif"):
        an.animate(res, tmp_path / "m.avi")
    with pytest.raises(ConfigError, match="fps must be a positive"):
        an.animate(res, tmp_path / "m.gif", fps=0)
    with pytest.raises(ConfigError, match="speed must be a positive"):
        an.animate(res, tmp_path / "m.gif", speed=-1)
    with pytest.raises(ConfigError, match="trail must be a positive"):
        an.animate(res, tmp_path / "m.gif", trail=-0.5)
    with pytest.raises(ConfigError, match=r"quality must lie in \[1, 10\]"):
        an.animate(res, tmp_path / "m.mp4", quality=11)
    with pytest.raises(ConfigError, match="preset must be one of"):
        an.animate(res, tmp_path / "m.mp4", preset="warp")
    with pytest.raises(ConfigError, match="robot has 2 coordinates"):
        an.FrameRenderer(res, robot=Robot(**synthetic(1).meta["robot"]))
    bare = SimulationResult(t=res.t, q=res.q, dq=res.dq, z=res.z, qd=res.qd, dqd=res.dqd, ddqd=res.ddqd, v=res.v,
                            tau=res.tau)
    with pytest.raises(ConfigError, match="pass robot="):
        an.FrameRenderer(bare)
    an.FrameRenderer(bare, robot=Robot.paper())  # fine with the robot given
    with pytest.raises(ConfigError, match=r"result must be a spacerobot\.SimulationResult"):
        an.animate("result.npz", tmp_path / "m.gif")  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())


# -- stroboscope ----------------------------------------------------------------------------------------------

def test_stroboscope_draws_the_links_at_the_chosen_times_fading(runs) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    res = runs["fine"]
    robot = Robot(**res.meta["robot"])
    before = plt.get_fignums()
    times = [0.0, 0.55, 1.2, 2.0]
    fig = an.stroboscope(res, times=times)
    assert isinstance(fig, Figure)
    assert plt.get_fignums() == before  # not registered with pyplot
    ax = fig.axes[0]
    arms = [ln for ln in ax.lines if ln.get_linewidth() == pytest.approx(2.2)]
    assert len(arms) == len(times)
    q = an.interpolate(res.t, res.q, res.dq, np.array(times))
    for ln, qk in zip(arms, q, strict=True):
        np.testing.assert_allclose(np.column_stack(ln.get_data()), arm_points(robot, qk), atol=1e-12)
    alphas = [ln.get_alpha() for ln in arms]
    assert alphas == sorted(alphas) and alphas[0] < 0.5 and alphas[-1] == 1.0
    assert len(ax.patches) == len(times)  # one base rectangle per snapshot
    fig.savefig(io.BytesIO(), format="png")  # it renders
    with pytest.raises(ConfigError, match="times must lie within the record"):
        an.stroboscope(res, times=[0.5, 3.0])
    default = an.stroboscope(res, count=5)
    assert len([ln for ln in default.axes[0].lines if ln.get_linewidth() == pytest.approx(2.2)]) == 5


def test_the_baked_trail_matches_a_whole_trail_redraw_and_survives_seeking_back(runs) -> None:
    res = runs["fine"]
    baked = an.FrameRenderer(res, fps=10)  # trail=True: drawn piece by piece into the background
    whole = an.FrameRenderer(res, fps=10, trail=1e6)  # a window longer than the clip: the whole trail every frame
    for k in range(baked.n_frames):
        a = baked.draw(k).astype(int)
    b = whole.draw(baked.n_frames - 1).astype(int)
    differ = np.abs(a - b).max(axis=-1) > 30
    assert differ.mean() < 0.005  # antialiasing at the joins of the pieces only (measured 0.012 % of pixels)
    # seek back: frame 3 must not show the trail drawn up to frame 20
    late = np.round(baked.to_pixel(baked._trail_xy[4 * 17])).astype(int)
    img3 = baked.draw(3)
    assert int(img3[late[1], late[0], :3].sum()) > 600
    np.testing.assert_array_equal(img3, whole.draw(3))  # one piece from the static background: identical


# -- the GIF format's longest frame ---------------------------------------------------------------------------
def test_a_gif_slower_than_the_format_allows_is_refused_with_the_smallest_fps(runs, tmp_path: Path) -> None:
    assert an.GIF_MAX_DELAY_MS == 10 * 0xFFFF  # GIF89a: a 16-bit delay in 1/100 s, at most 655.35 s a frame
    with pytest.raises(ConfigError, match=r"^fps = 0\.001 is too low for a GIF: a GIF frame lasts at most 655\.35 s "
                                          r".*fps must be >= 0\.0015259"):
        runs["coarse"].animate(tmp_path / "slow.gif", fps=1e-3)
    assert not list(tmp_path.iterdir())
    # the smallest allowed rate writes frames of exactly the longest delay the format holds
    path = an.animate(synthetic(2), tmp_path / "slowest.gif", fps=an.GIF_MIN_FPS, speed=0.003)
    with Image.open(path) as im:
        assert im.n_frames == 2
        delays = [(im.seek(i), im.info["duration"])[1] for i in range(im.n_frames)]
    assert delays == [an.GIF_MAX_DELAY_MS] * 2


def test_gif_delays_never_exceed_the_format_at_the_lowest_rate() -> None:
    for fps in (an.GIF_MIN_FPS, an.GIF_MIN_FPS * (1 + 1e-12), 0.0016, 0.01):
        d = an.gif_durations(50, fps)
        assert max(d) <= an.GIF_MAX_DELAY_MS and all(x % 10 == 0 for x in d)
        assert abs(sum(d) - 50_000 / fps) <= 10 * 50


def test_a_gif_whose_merged_still_frames_outlast_the_format_is_a_config_error(tmp_path: Path) -> None:
    robot = Robot.paper()
    t = np.arange(0.0, 0.0041, 0.001)
    q = np.tile([0.3, 0.2, 0.1], (t.size, 1))
    still = SimulationResult(t=t, q=q, dq=0 * q, z=np.zeros((t.size, 0)), qd=q, dqd=0 * q, ddqd=0 * q, v=0 * q,
                             tau=0 * q, meta={"robot": robot.to_dict()})
    # 3 frames of 500 s each showing the same picture (clock 0.00 s): Pillow merges them into one of 1500 s
    with pytest.raises(ConfigError, match=r"one still picture for more than 655\.35 s .*raise speed"):
        an.animate(still, tmp_path / "still.gif", fps=0.002, speed=4e-6)
    assert not list(tmp_path.iterdir())


def test_cli_animate_of_a_too_slow_gif_exits_2_with_one_line(runs, tmp_path: Path, capsys) -> None:
    npz = runs["coarse"].save(tmp_path / "result.npz")
    with pytest.raises(SystemExit) as ex:
        cli_main(["animate", str(npz), "-o", str(tmp_path / "slow.gif"), "--fps", "0.001"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fps must be >= 0.0015259" in err[0]
    assert not (tmp_path / "slow.gif").exists()


@pytest.mark.parametrize("fps", ["30", True])
def test_fps_must_be_a_number_not_text_or_a_boolean(runs, tmp_path: Path, fps) -> None:
    """fps="30" was accepted (float("30")), where simulate(t_final="1") and every constructor refuse text."""
    with pytest.raises(ConfigError, match=r"^fps must be a positive number, got "):
        an.animate(runs["fine"], tmp_path / "a.gif", fps=fps)
    assert not list(tmp_path.iterdir())
