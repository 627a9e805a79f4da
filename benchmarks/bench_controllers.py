"""Speed benchmark of the paper's controllers (issue 3): MBFT and NNFT on the paper's scenario, compiled
against a plain per-call NumPy implementation of the same laws (benchmarks/numpy_controllers.py) in the same run.

Scenario: plant = Robot.paper() perturbed per spec section 8 (m = 44, 4.8, 3.6 kg; J = 18.337, 1.8, 1.8 kg m^2;
link CoM offsets 0.55 m), the paper's dead zone, q_d = sin t, q0 = (1.5, 1, 1), dq0 = 0, RK4, 30 s at dt = 1e-4.

The compiled time is the best of three 30 s runs after a warm-up run (JIT cache loaded). The NumPy version is
timed on a shorter run and extrapolated per step (it would take minutes for 30 s); the output says so. Both
implementations are also compared on a 0.2 s run (they must agree to ~1e-12). This is a benchmark, not a test:
nothing here fails the build.

Usage: ``python benchmarks/bench_controllers.py [--numpy-seconds 0.2]``
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy_controllers as nc

import spacerobot as sr

T_FINAL = 30.0
DT = 1e-4
Q0 = [1.5, 1.0, 1.0]
TARGET_TIME = 1.5  # s, compiled 30 s run at dt = 1e-4 after warm-up
TARGET_SPEEDUP = 50.0  # x the NumPy implementation


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numpy-seconds", type=float, default=0.2, help="simulated seconds for the NumPy timing")
    args = ap.parse_args()
    nominal = sr.Robot.paper()
    plant = nominal.replace(masses=[44.0, 4.8, 3.6], inertias=[18.337, 1.8, 1.8], com_offsets=[0.5, 0.55, 0.55])
    act = sr.Actuator.paper()
    print(f"spacerobot controllers benchmark - {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    print(f"scenario: perturbed paper plant, dead zone, q_d = sin t, RK4, {T_FINAL:g} s at dt = {DT:g} "
          f"({round(T_FINAL / DT)} steps)\n")
    rows = []
    for ctl in (sr.MBFT.paper(), sr.NNFT.paper(), sr.NNFT.strong()):
        name = {"MBFT": "MBFT.paper()"}.get(ctl.label, "NNFT.paper()" if ctl.K3[0] == 0.5 else "NNFT.strong()")
        t0 = time.perf_counter()
        sr.simulate(plant, ctl, q0=Q0, t_final=0.01, dt=DT, actuator=act)
        warm = time.perf_counter() - t0
        best = np.inf
        res = None
        for _ in range(3):
            t0 = time.perf_counter()
            res = sr.simulate(plant, ctl, q0=Q0, t_final=T_FINAL, dt=DT, actuator=act)
            best = min(best, time.perf_counter() - t0)
        ref = nc.numpy_from_controller(ctl)
        npl = nc.NumpyPlant.from_robot(plant)
        n_np = round(args.numpy_seconds / DT)
        t0 = time.perf_counter()
        nc.simulate_numpy(npl, ref, Q0, n_np * DT, DT, record_every=10)
        per_step = (time.perf_counter() - t0) / n_np
        np_full = per_step * round(T_FINAL / DT)
        # agreement on a short run (record every 1 ms)
        _, Y = nc.simulate_numpy(npl, ref, Q0, 0.2, 1e-3)
        short = sr.simulate(plant, ctl, q0=Q0, t_final=0.2, dt=1e-3, actuator=act)
        diff = float(np.abs(np.concatenate([short.q, short.dq, short.z], axis=1) - Y).max())
        rows.append((name, res.status, warm, best, per_step, np_full, np_full / best, diff))
    print(f"{'controller':<15} {'status':<7} {'first call':>10} {'30 s run':>9} {'target':>7}   "
          f"{'NumPy/step':>11} {'NumPy 30 s*':>11} {'speed-up':>9} {'target':>7}   {'max |diff|':>10}")
    for name, status, warm, best, per_step, np_full, ratio, diff in rows:
        print(f"{name:<15} {status:<7} {warm:>9.2f}s {best:>8.3f}s {verdict(best <= TARGET_TIME):>7}   "
              f"{per_step * 1e3:>9.3f}ms {np_full:>10.1f}s {ratio:>8.0f}x {verdict(ratio >= TARGET_SPEEDUP):>7}   "
              f"{diff:>10.1e}")
    n_np = round(args.numpy_seconds / DT)
    print(f"\n* NumPy extrapolated per step from a {args.numpy_seconds:g} s run ({n_np} steps);"
          " targets: 30 s run <= 1.5 s after warm-up, >= 50x NumPy. 'first call' includes loading (or compiling)"
          " the JIT cache. max |diff|: compiled vs NumPy state over a 0.2 s run at dt = 1e-3.")


if __name__ == "__main__":
    main()
