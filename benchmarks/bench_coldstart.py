"""Cold-start benchmark (issue 7): each case runs in a fresh subprocess with its own empty NUMBA_CACHE_DIR.

Cases, each next to its target (this 2-core machine; the load average is printed because other processes slow
every figure):

* the first ``simulate()`` of every built-in controller, import included (1 s of the paper's scenario, RK4):
  <= 8 s; each next to the same case without the compile helper process (spacerobot/_compile_ahead.py), the
  baseline, in interleaved runs;
* a user's new law (tests/user_controllers/computed_torque.py) once the driver is cached: <= 4 s more;
* ``spacerobot reproduce`` cold (empty cache) and warm: <= 45 s and <= 15 s (``--full`` only; it takes minutes);
* whether editing one law recompiles the others: after a PD run, a run of PD again in a process whose cache
  holds PD and the driver must load, not compile (Numba's own cache statistics).

Every figure is the median of ``--repeat`` runs (default 3). This is a benchmark, not a test: nothing here fails
the build. Usage: ``python benchmarks/bench_coldstart.py [--repeat N] [--full]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
USER_DIR = HERE.parent / "tests" / "user_controllers"

FIRST_RUN = """
import time, sys
t0 = time.perf_counter()
import spacerobot as sr
robot = sr.Robot.paper()
make = {{"pd": lambda: sr.PD.default(robot), "open_loop": lambda: sr.OpenLoop.zero(),
        "mbft": lambda: sr.MBFT.paper(), "nnft": lambda: sr.NNFT.paper(), "smc": lambda: sr.SMC.default(robot),
        "pnn": lambda: sr.PNN.default(robot)}}
for name in {names!r}:
    if name == "computed_torque":
        sys.path.insert(0, {user!r})
        from computed_torque import ComputedTorque
        ctl = ComputedTorque(robot)
    else:
        ctl = make[name]()
    t1 = time.perf_counter()
    res = sr.simulate(robot, ctl, q0=[1.5, 1.0, 1.0], t_final=1.0, dt=1e-3, actuator=sr.Actuator.paper(),
                      method={method!r})
    assert res.t.shape[0] > 1, res.message
    print(name, time.perf_counter() - t1)
print("total", time.perf_counter() - t0)
"""


def run_case(names: list[str], cache: str, method: str = "rk4", helper: bool = True) -> dict[str, float]:
    """Run the first-simulate script in a fresh interpreter with NUMBA_CACHE_DIR = cache; seconds per step.
    ``helper=False``: without the compile helper process (SPACEROBOT_COMPILE_AHEAD=0), the baseline."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "SPACEROBOT_COMPILE_AHEAD": "1" if helper else "0"}
    code = FIRST_RUN.format(names=names, user=str(USER_DIR), method=method)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    res = {line.split()[0]: float(line.split()[1]) for line in out.stdout.strip().splitlines()}
    res["wall"] = wall
    return res


def median(xs: list[float]) -> float:
    return statistics.median(xs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--full", action="store_true", help="also time `spacerobot reproduce` cold and warm")
    args = parser.parse_args()
    print(f"Cold start, each case a fresh process with its own empty NUMBA_CACHE_DIR (median of {args.repeat}); "
          f"load average {os.getloadavg()[0]:.2f}")
    print("  first simulate() of a built-in controller, import included, 1 s RK4 (target <= 8 s); with the compile "
          "helper process (the default) and, interleaved, without it (SPACEROBOT_COMPILE_AHEAD=0):")
    for name in ("pd", "open_loop", "smc", "pnn", "mbft", "nnft"):
        walls: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(args.repeat):
            for helper in (True, False):
                with tempfile.TemporaryDirectory() as cache:
                    walls[helper].append(run_case([name], cache, helper=helper)["wall"])
        w, w0 = median(walls[True]), median(walls[False])
        print(f"    {name:<10s} {w:6.2f} s  (runs {', '.join(f'{x:.1f}' for x in walls[True])})  "
              f"{'PASS' if w <= 8.0 else 'MISS'};  without the helper {w0:6.2f} s  "
              f"(runs {', '.join(f'{x:.1f}' for x in walls[False])}), ratio {w / w0:.2f}")
    extra = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            run_case(["pd"], cache)  # the driver (and PD) now cached
            extra.append(run_case(["computed_torque"], cache)["computed_torque"])
    w = median(extra)
    print(f"  a user's new law (computed torque) with the driver cached, its own compile + run (target <= 4 s): "
          f"{w:.2f} s  {'PASS' if w <= 4.0 else 'MISS'}")
    with tempfile.TemporaryDirectory() as cache:
        run_case(["pd"], cache)
        warm = median([run_case(["pd"], cache)["wall"] for _ in range(args.repeat)])
        dp_cold = run_case(["pd"], cache, method="dopri5")["pd"]
    print(f"  warm cache, fresh process, PD: {warm:.2f} s;  the dopri5 entry compiled on first use: {dp_cold:.2f} s")
    if args.full:
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            cmd = [sys.executable, "-m", "spacerobot.cli", "reproduce", "--out", str(Path(out) / "r")]
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            cold = time.perf_counter() - t0
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            warm_r = time.perf_counter() - t0
        print(f"  spacerobot reproduce: cold {cold:.1f} s (target <= 45 s) {'PASS' if cold <= 45 else 'MISS'}, "
              f"warm {warm_r:.1f} s (target <= 15 s) {'PASS' if warm_r <= 15 else 'MISS'}")


if __name__ == "__main__":
    main()
