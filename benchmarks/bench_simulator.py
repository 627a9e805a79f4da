"""Speed benchmark of the compiled simulator against a plain NumPy/SciPy baseline (issue 2), run by `make bench`.

The closed loop, in both implementations: the paper's robot, the paper's dead zone (+-5 N m), PD with
``PD.from_inertia`` gains, q_d = sin t, q0 = (1.5, 1, 1), dq0 = 0. Everything runs in this one process
(except the fresh-process measurement, which spawns a new interpreter on purpose).

Printed: right-hand-side evaluations per second, the time of a 30 s run at dt = 1e-3 and 1e-4, the per-call
overhead of simulate() (one 1 ms step), a batch of 1,000 such runs, and a fresh process's first run, each next to
its target with PASS/MISS (the overhead has no target). This is a benchmark,
not a test: nothing here fails the build.

Usage: ``python benchmarks/bench_simulator.py [--quick]`` (``--quick`` shortens the baseline runs).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))

from numpy_baseline import NumpyClosedLoop

import spacerobot as sr
from spacerobot.sim.driver import closed_loop_rhs

T_FINAL = 30.0
Q0 = np.array([1.5, 1.0, 1.0])
TARGETS = {
    "per_eval": 100.0,  # x the baseline's RHS evaluations per second
    "run_1e3": 0.050,  # s, 30 s at dt = 1e-3 after warm-up
    "fresh": 2.0,  # s, fresh process: import + first simulate, warm JIT cache
    "batch": 20.0,  # s, 1000 runs of 30 s at dt = 1e-3
}


def load() -> str:
    """The 1-minute load average, to judge how busy the machine was."""
    return f"{os.getloadavg()[0]:.2f}"


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def best_of(fn, repeat: int) -> tuple[float, object]:
    """Best wall time of ``repeat`` calls [s] and the last return value."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


@njit
def _rhs_loop(n, y, dy, m, rp, ap, ref, refp, law, cp, dist, vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau, ddq, dz, Dw, ws,
              ytmp, rec0) -> float:
    """Call the driver's closed_loop_rhs n times (t varies so nothing is hoisted); returns a checksum.

    The law and the reference reach it as first-class functions, as in the driver.
    """
    acc = 0.0
    hold = m < 0
    for k in range(n):
        closed_loop_rhs(1e-6 * k, y, dy, m, rp, ap, ref, refp, law, cp, dist, hold, vh, dzh, q, dq, z, qd, dqd, ddqd,
                        v, tau, ddq, dz, Dw, ws, ytmp, rec0)
        acc += dy[m]
    return acc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter baseline runs (extrapolated)")
    args = parser.parse_args()

    robot = sr.Robot.paper()
    pd = sr.PD.from_inertia(robot)
    ref = sr.SumOfSines.paper()
    act = sr.Actuator.paper()
    m = robot.n_dof
    base = NumpyClosedLoop(robot.masses, robot.inertias, robot.lengths, robot.com_offsets, pd.kp, pd.kd)
    y0 = np.concatenate([Q0, np.zeros(m)])

    def ours(dt: float, record_dt: float | None = None, method: str = "rk4"):
        return sr.simulate(robot, pd, ref, q0=Q0, t_final=T_FINAL, dt=dt, actuator=act, method=method,
                           record_dt=record_dt)

    print(f"spacerobot {sr.__version__} benchmark | Python {platform.python_version()}, NumPy {np.__version__}, "
          f"{os.cpu_count()} cores | closed loop: paper robot, +-5 N m dead zone, PD.from_inertia, "
          "q_d = sin t, q0 = (1.5, 1, 1)")
    print(f"load average at start {load()} (other processes on this machine slow every figure below)")
    print()

    # -- warm-up (JIT caches; first calls compile or load) --------------------------------------------
    t0 = time.perf_counter()
    ours(1e-3)
    warm = time.perf_counter() - t0

    # -- RHS evaluations per second -------------------------------------------------------------------
    rp = np.array(robot.packed)  # writable, as simulate() passes it (a read-only array is another type)
    ap = act.pack(m)
    refp = ref.pack(m)
    cp = np.ascontiguousarray(pd.pack(m), dtype=np.float64)
    law, refk = type(pd).law, type(ref).kernel
    dy = np.empty(2 * m)
    scratch = [np.zeros(m) for _ in range(10)]  # vh, dzh, q, dq, z, qd, dqd, ddqd, v, tau
    ddq, dz = np.zeros(m), np.zeros(1)
    Dw, ws = np.zeros((m, m)), np.zeros(max(pd.workspace_size(m), 1))
    ytmp, rec0 = np.zeros(y0.shape[0]), np.zeros(5 * m)
    loop_args = (y0, dy, m, rp, ap, refk, refp, law, cp, np.zeros(0), *scratch, ddq, dz, Dw, ws, ytmp, rec0)
    _rhs_loop(10, *loop_args)  # compile / load
    n_loop = 2_000_000
    t_loop, _ = best_of(lambda: _rhs_loop(n_loop, *loop_args), 3)
    ours_eval = n_loop / t_loop
    # check the compiled RHS against the baseline's at the same state
    closed_loop_rhs(0.3, y0, dy, m, rp, ap, refk, refp, law, cp, np.zeros(0), m < 0, *scratch, ddq, dz, Dw, ws, ytmp,
                    rec0)
    rhs_diff = float(np.max(np.abs(dy - base.rhs(0.3, y0))))

    n_base = 20_000
    t0 = time.perf_counter()
    for k in range(n_base):
        base.rhs(1e-6 * k, y0)
    base_eval = n_base / (time.perf_counter() - t0)

    t_run, res = best_of(lambda: ours(1e-3), 7)
    ours_eval_run = res.stats["n_rhs"] / t_run
    # judged on evaluations inside a real run (they include the stepping, checks and recording around them);
    # a bare compiled loop of the public closed_loop_rhs is slower, because each call crosses a function
    # boundary with ~26 array arguments, which the driver's single stage loop avoids
    ratio = ours_eval_run / base_eval
    print("Right-hand-side evaluations per second (reference -> PD -> dead zone -> forward dynamics)")
    print(f"  baseline, NumPy rhs() in a Python loop ({n_base} calls):   {base_eval:12.3g} /s")
    print(f"  ours, inside a 30 s RK4 run (stats n_rhs / wall time):   {ours_eval_run:12.3g} /s"
          f"   -> {ratio:6.0f}x  (target >= {TARGETS['per_eval']:.0f}x: {verdict(ratio >= TARGETS['per_eval'])};"
          " includes stepping, checks and 1 ms recording)")
    print(f"  ours, compiled loop of closed_loop_rhs ({n_loop} calls): {ours_eval:12.3g} /s"
          f"   -> {ours_eval / base_eval:6.0f}x  (one function call per evaluation, ~26 array arguments)")
    print(f"  same state, max |dy ours - dy baseline| = {rhs_diff:.1e}")
    print()

    # -- 30 s runs ------------------------------------------------------------------------------------
    print(f"One 30 s run (ours: compiled RK4 after warm-up, best of N; first call in this process {warm:.2f} s)")
    rows = []
    t_1e3 = t_run
    t_1e3_coarse, _ = best_of(lambda: ours(1e-3, record_dt=0.1), 7)
    t_1e4, res_1e4 = best_of(lambda: ours(1e-4), 3)
    t_dp, res_dp = best_of(lambda: ours(1e-3, record_dt=1e-3, method="dopri5"), 3)
    rows.append(("ours RK4 dt=1e-3, record 1 ms (N=7)", t_1e3, f"target <= 50 ms: {verdict(t_1e3 <= 0.05)}"))
    rows.append(("ours RK4 dt=1e-3, record 0.1 s (N=7)", t_1e3_coarse, ""))
    rows.append(("ours RK4 dt=1e-4, record 1 ms (N=3)", t_1e4, ""))
    rows.append((f"ours dopri5 rtol 1e-8 ({res_dp.stats['n_steps']} steps, N=3)", t_dp, ""))

    # baseline: solve_ivp RK45 at the same tolerances as our dopri5
    t_eval = res.t
    base.n_rhs = 0
    t0 = time.perf_counter()
    sol = base.solve_ivp(y0, T_FINAL, t_eval)
    t_ivp = time.perf_counter() - t0
    rows.append((f"baseline solve_ivp RK45 rtol 1e-8 ({base.n_rhs} rhs)", t_ivp,
                 f"ours RK4 1e-3 is {t_ivp / t_1e3:.0f}x faster"))
    # baseline: fixed-step RK4 in NumPy (apples to apples with ours)
    span = 3.0 if args.quick else T_FINAL
    t0 = time.perf_counter()
    tb, yb = base.rk4(y0, span, 1e-3, 1)
    t_rk4 = (time.perf_counter() - t0) * (T_FINAL / span)
    rows.append((f"baseline NumPy RK4 dt=1e-3{' (3 s, x10)' if args.quick else ''}", t_rk4,
                 f"ours is {t_rk4 / t_1e3:.0f}x faster"))
    span4 = 1.0 if args.quick else 3.0  # a fixed-step loop costs the same per step: timed on a span, scaled
    t0 = time.perf_counter()
    tb4, yb4 = base.rk4(y0, span4, 1e-4, 10)
    t_rk4_4 = (time.perf_counter() - t0) * (T_FINAL / span4)
    rows.append((f"baseline NumPy RK4 dt=1e-4 ({span4:.0f} s, x{T_FINAL / span4:.0f})", t_rk4_4,
                 f"ours is {t_rk4_4 / t_1e4:.0f}x faster"))
    for label, sec, note in rows:
        print(f"  {label:<52s} {sec * 1e3:10.1f} ms   {note}")

    # same loop? compare trajectories
    n_b = tb.size
    d_rk4 = float(np.max(np.abs(yb[:, m:] - res.dq[:n_b])))
    d_rk4_4 = float(np.max(np.abs(yb4[:, m:] - res_1e4.dq[: tb4.size])))
    d_ivp = float(np.max(np.abs(sol.y[m:].T - res.dq)))
    d_dp = float(np.max(np.abs(res_dp.dq - res_1e4.dq)))
    d_step = float(np.max(np.abs(res.dq - res_1e4.dq)))
    print("  same loop? max |dq difference| [rad/s]:")
    for label, val, note in (
        (f"ours RK4 1e-3 vs baseline NumPy RK4 1e-3 ({tb[-1]:.0f} s)", d_rk4, "(same algorithm: rounding only)"),
        (f"ours RK4 1e-4 vs baseline NumPy RK4 1e-4 ({tb4[-1]:.0f} s)", d_rk4_4, ""),
        ("ours RK4 1e-3 vs baseline solve_ivp RK45 (30 s)", d_ivp, ""),
        ("ours dopri5 vs ours RK4 1e-4 (30 s)", d_dp, ""),
        ("ours RK4 1e-3 vs ours RK4 1e-4 (30 s)", d_step, "(dead-zone kinks limit RK4's accuracy)"),
    ):
        print(f"    {label:<50s} {val:.1e}   {note}")
    print()

    # -- per-call overhead ----------------------------------------------------------------------------
    # simulate() of one 1 ms step: what a campaign or a tuning run pays besides its integration (validation,
    # packing, scratch, converting the law and helpers to function pointers); a median over 7 x 200 calls
    print("Per-call overhead: simulate() of one 1 ms step, median of 7 x 200 calls")
    for method in ("rk4", "dopri5"):
        def one_step(method=method):
            return sr.simulate(robot, pd, ref, q0=Q0, t_final=1e-3, dt=1e-3, record_dt=1e-3, actuator=act,
                               method=method)

        one_step()
        per = []
        for _ in range(7):
            t0 = time.perf_counter()
            for _ in range(200):
                one_step()
            per.append((time.perf_counter() - t0) / 200)
        print(f"  {method:<8s} {np.median(per) * 1e3:6.3f} ms per call")
    print()

    # -- batch ----------------------------------------------------------------------------------------
    rng = np.random.default_rng(0)
    n_runs = 1000
    variants = [{"q0": Q0 + rng.uniform(-0.5, 0.5, m)} for _ in range(n_runs)]
    common = {"robot": robot, "controller": pd, "reference": ref, "actuator": act, "dt": 1e-3, "record_dt": 0.1}
    sr.simulate_batch(variants[:2], t_final=0.2, **common)  # warm-up of the parallel driver
    t0 = time.perf_counter()
    batch = sr.simulate_batch(variants, t_final=T_FINAL, **common)
    t_batch = time.perf_counter() - t0
    n_ok = sum(s == "ok" for s in batch.status)
    print(f"Batch: {n_runs} runs x 30 s, RK4 dt=1e-3, record 0.1 s, q0 varied (simulate_batch, a thread per core "
          f"over {os.cpu_count()} cores, the driver releases the GIL)")
    print(f"  wall time {t_batch:.2f} s ({t_batch / n_runs * 1e3:.1f} ms per run, {n_ok}/{n_runs} ok)   "
          f"target <= 20 s: {verdict(t_batch <= TARGETS['batch'])}")
    print()

    # -- fresh process --------------------------------------------------------------------------------
    code = ("import time; t0 = time.perf_counter(); import spacerobot as sr; r = sr.Robot.paper(); "
            "res = sr.simulate(r, sr.PD.from_inertia(r), sr.SumOfSines.paper(), q0=[1.5, 1.0, 1.0], "
            "t_final=30.0, actuator=sr.Actuator.paper()); assert res.ok; "
            "print(time.perf_counter() - t0)")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # make sure the cache is warm
    walls, inner = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        inner.append(float(out.stdout.strip().splitlines()[-1]))
    print("Fresh process, warm JIT cache: `python -c 'import spacerobot; simulate(30 s)'` (best of 3)")
    print(f"  wall time incl. interpreter start {min(walls):.2f} s (import + first simulate {min(inner):.2f} s)   "
          f"target <= 2 s: {verdict(min(walls) <= TARGETS['fresh'])}")
    print()

    print(f"Summary (load average now {load()})")
    print(f"  per evaluation  {ratio:8.0f}x      (>= 100x)   {verdict(ratio >= TARGETS['per_eval'])}"
          "   (in-run n_rhs / wall time)")
    print(f"  30 s @ 1e-3     {t_1e3 * 1e3:8.1f} ms     (<= 50 ms)  {verdict(t_1e3 <= TARGETS['run_1e3'])}")
    print(f"  fresh process   {min(walls):8.2f} s      (<= 2 s)    {verdict(min(walls) <= TARGETS['fresh'])}")
    print(f"  1000 runs       {t_batch:8.2f} s      (<= 20 s)   {verdict(t_batch <= TARGETS['batch'])}")


if __name__ == "__main__":
    main()
