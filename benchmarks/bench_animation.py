"""Speed benchmark of the animation writer (issue 11): 30 s of motion at 30 fps to MP4, target <= 5 s.

Motion: PD.from_inertia on the paper's robot, q_d = sin t, q0 = (1.5, 1, 1), 30 s recorded every 1 ms.
``spacerobot.animation.animate`` (blitted Agg frames piped to imageio-ffmpeg, H.264) is timed end to end (set-up,
drawing, encoding, the atomic rename) as the median of several runs; the frame count is read back from the file.
The baseline, in the same run, is Matplotlib's ``FuncAnimation.save`` with ``FFMpegWriter`` (the same figure and
artists, the same ffmpeg, libx264) on a shorter clip, extrapolated per frame to 901 frames: it redraws the whole
figure for every frame. This is a benchmark, not a test: nothing here fails the build.

Usage: ``python benchmarks/bench_animation.py [--runs 5] [--baseline-seconds 5] [--gif]``
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

import spacerobot as sr
from spacerobot import animation as an

T_FINAL = 30.0
FPS = 30
TARGET_TIME = 5.0  # s for 30 s of motion at 30 fps to MP4


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def baseline_funcanimation(res: sr.SimulationResult, seconds: float, path: Path) -> tuple[float, int]:
    """Seconds and frames for FuncAnimation.save of the first ``seconds`` of ``res`` (same figure and artists)."""
    import imageio_ffmpeg
    import matplotlib
    from matplotlib.animation import FFMpegWriter, FuncAnimation

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    t0 = time.perf_counter()
    rend = an.FrameRenderer(res, fps=FPS)
    n = min(rend.n_frames, round(seconds * FPS) + 1)
    clock = rend._clock.text  # a Text artist: what a FuncAnimation user would draw

    def update(k: int) -> list:
        clock.set_text(rend.set_frame(k))
        return [*rend.moving_artists, clock]

    anim = FuncAnimation(rend.figure, update, frames=n, blit=True, repeat=False)
    anim.save(str(path), writer=FFMpegWriter(fps=FPS, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]),
              dpi=rend.figure.dpi)
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs of the 30 s clip (median reported)")
    ap.add_argument("--baseline-seconds", type=float, default=5.0, help="clip length for FuncAnimation.save")
    ap.add_argument("--gif", action="store_true", help="also time a GIF of the same motion (15 fps)")
    args = ap.parse_args()
    import imageio_ffmpeg

    print(f"spacerobot animation benchmark - {platform.processor() or platform.machine()}, {os.cpu_count()} cores,"
          f" load {os.getloadavg()[0]:.2f}; imageio-ffmpeg {imageio_ffmpeg.__version__}")
    robot = sr.Robot.paper()
    t0 = time.perf_counter()
    res = sr.simulate(robot, sr.PD.from_inertia(robot), q0=[1.5, 1.0, 1.0], t_final=T_FINAL)
    print(f"motion: PD.from_inertia, paper robot, {T_FINAL:g} s recorded every 1 ms "
          f"(simulated in {time.perf_counter() - t0:.1f} s, JIT cache load or compile included)\n")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "motion.mp4"
        an.animate(res, out, fps=FPS)  # warm-up: fonts, imports, the ffmpeg binary in the page cache
        times, cpu_py, cpu_ff = [], [], []
        for _ in range(args.runs):
            ch0, c0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.process_time()
            t0 = time.perf_counter()
            an.animate(res, out, fps=FPS)
            times.append(time.perf_counter() - t0)
            ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu_py.append(time.process_time() - c0)
            cpu_ff.append(ch1.ru_utime + ch1.ru_stime - ch0.ru_utime - ch0.ru_stime)
        frames, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
        size = out.stat().st_size
        med = statistics.median(times)
        base_s, base_n = baseline_funcanimation(res, args.baseline_seconds, Path(tmp) / "baseline.mp4")
        per_frame = base_s / base_n
        base_full = per_frame * frames
        print(f"{'method':<44} {'frames':>6} {'time':>8} {'ms/frame':>9} {'size':>8}")
        print(f"{'animate() -> MP4 (median of ' + str(args.runs) + ')':<44} {frames:>6} {med:>7.2f}s "
              f"{1e3 * med / frames:>8.2f} {size / 1e6:>6.2f}MB   target <= {TARGET_TIME:g} s: "
              f"{verdict(med <= TARGET_TIME)}")
        print(f"{'':<44} {'':>6} runs: {', '.join(f'{t:.2f}' for t in times)} s; read back {frames} frames, "
              f"{secs:.2f} s")
        print(f"{'':<44} {'':>6} CPU (median): drawing (this process) {statistics.median(cpu_py):.2f} s, "
              f"encoding (ffmpeg) {statistics.median(cpu_ff):.2f} s; they run in parallel")
        print(f"{'FuncAnimation.save, FFMpegWriter (baseline)':<44} {base_n:>6} {base_s:>7.2f}s "
              f"{1e3 * per_frame:>8.2f} {'':>8}   extrapolated to {frames} frames: {base_full:.1f} s "
              f"({base_full / med:.1f}x slower)")
        if args.gif:
            gif = Path(tmp) / "motion.gif"
            t0 = time.perf_counter()
            an.animate(res, gif, fps=15)
            g = time.perf_counter() - t0
            from PIL import Image

            with Image.open(gif) as im:
                n = im.n_frames
            print(f"{'animate() -> GIF, 15 fps (one run)':<44} {n:>6} {g:>7.2f}s {1e3 * g / n:>8.2f} "
                  f"{gif.stat().st_size / 1e6:>6.2f}MB")
    print(f"\nload at the end {os.getloadavg()[0]:.2f} (2 cores: timings vary with other work on the machine)")


if __name__ == "__main__":
    main()
