"""Campaign benchmarks (issue 9): throughput of MBFT and PD campaigns, scaling over workers, Dask against the
built-in pool, and peak memory. Each line prints its target and PASS/MISS; nothing here fails the build.

Campaigns (perturbed plants: masses and inertias uniform within ±20 % of the scenario's, each body independently;
the scenario's dead zone; dopri5, rtol 1e-6, atol 1e-8; metrics from 10 ms records; chunks of ``--chunk-size``):

- ``mbft``: the shipped ``mbft`` scenario (paper gains, 30 s); target 10,000 runs in <= 60 s on 2 cores;
- ``pd``: the shipped ``pd`` scenario (30 s); target 10,000 runs in <= 20 s;
- ``scaling``: the PD campaign (half the runs) on 1 worker against 2, in the order 2, 1, 1, 2 (ABBA, so that
  the host's drift cancels); target speed-up >= 1.8 (the ratio of the sums);
- ``dask``: the PD campaign (half the runs) on a Dask ``LocalCluster`` (2 worker processes x 1 thread,
  NUMBA_NUM_THREADS=1) against the built-in pool (2 workers), twice each in the order pool, Dask, Dask, pool, so
  that the host's drift cancels; target within 10 % (the sums compared; every time includes starting its
  workers);
- peak memory: the largest total resident memory of this process and its children (sampled every 0.1 s with
  psutil) over the mbft and pd campaigns; target <= 1 GB for 10,000 runs;
- ``breakdown``: where one run's time goes, in this process (CPU time, least of several repeats): the whole
  per-run path (building the variant, the run in metric mode, the row), the driver alone, its accepted and
  rejected steps, right-hand-side evaluations and records, and the cost of one law evaluation, one forward-dynamics
  evaluation and one record (law + dense output + accumulation) measured in compiled loops over the run's own
  recorded states.

The metrics are computed inside the compiled loop (metric mode, spacerobot.sim.streaming): a run stores no
trajectory. CPU time per run is printed besides wall times, being less sensitive to other load on the machine.

Times are wall times of ``run_campaign`` (pool start, worker imports and Numba cache loads included; the
one-off compile in this process is reported apart), with ``report=False``. ``--runs`` scales everything down;
the targets are then scaled in proportion (runs/s), which the output says.

Usage: ``python benchmarks/bench_campaigns.py [--runs 10000] [--only mbft,pd,scaling,dask,breakdown]
[--chunk-size 100]``
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import platform
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from spacerobot import campaigns
from spacerobot.actuators import actuate_into
from spacerobot.campaigns import run_campaign
from spacerobot.campaigns.run import compile_once
from spacerobot.model.kernels import forward_dynamics_into

TARGETS = {"mbft": 60.0, "pd": 20.0}  # s for 10,000 runs on 2 cores
TARGET_SCALING = 1.8
TARGET_DASK = 0.10
TARGET_MEMORY_GB = 1.0
FULL = 10_000


def spec(scenario: str, runs: int, chunk: int) -> campaigns.CampaignSpec:
    uncertain = [{"path": p, "distribution": "uniform", "mode": "relative", "low": -0.2, "high": 0.2}
                 for p in ("plant.masses", "plant.inertias")]
    return campaigns.from_dict({
        "schema_version": 1, "name": f"bench_{scenario}", "title": f"benchmark: {scenario}", "scenario": scenario,
        "runs": runs, "seed": 1, "chunk_size": chunk,
        "solver": {"method": "dopri5", "rtol": 1e-6, "atol": 1e-8, "record_dt": 0.01},
        "requirement": "ok and in_funnel_after_ts" if scenario == "mbft" else "ok",
        "parameter": uncertain}, source="bench")


class PeakMemory:
    """Peak total RSS [bytes] of this process and all its descendants, sampled in a thread."""

    def __init__(self, period: float = 0.1) -> None:
        try:
            import psutil
        except ImportError:  # psutil comes with the dask extra; without it: no sampling, a lower bound below
            psutil = None
        self._psutil = psutil
        self._proc = psutil.Process() if psutil is not None else None
        self.period = period
        self.peak = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _sample(self) -> int:
        if self._psutil is None:  # this process's own peak and the largest child's (Linux: kB)
            import resource

            return 1024 * (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss +
                           resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
        total = 0
        for p in [self._proc, *self._proc.children(recursive=True)]:
            with contextlib.suppress(self._psutil.Error):
                total += p.memory_info().rss
        return total

    def _run(self) -> None:
        while not self._stop.is_set():
            self.peak = max(self.peak, self._sample())
            self._stop.wait(self.period)

    def __enter__(self) -> PeakMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()


def cpu_seconds() -> float:
    """CPU time [s] of this process and its finished children (the pool's workers, once shut down)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(sp: campaigns.CampaignSpec, tmp: Path, label: str, **kw: Any) -> tuple[float, float, int]:
    """(wall s, compile s, peak bytes) of one campaign run into a fresh folder."""
    out = tmp / label
    shutil.rmtree(out, ignore_errors=True)
    with PeakMemory() as mem:
        c0 = cpu_seconds()
        t0 = time.perf_counter()
        res = run_campaign(sp, out, report=False, **kw)
        wall = time.perf_counter() - t0
        cpu = cpu_seconds() - c0
    assert len(res.table) == sp.runs
    bad = (res.table["status"] != "ok").sum()
    cpu_text = (f"CPU {cpu:.1f} s = {1e3 * cpu / sp.runs:.1f} ms/run with the workers' start" if "executor" not in kw
                else "CPU of the Dask workers not counted")
    print(f"  {label}: {sp.runs} runs in {wall:.1f} s ({sp.runs / wall:.0f} runs/s; compile/load here "
          f"{res.compile_s:.1f} s; {res.executor}); {cpu_text}; {bad} runs not ok; peak memory "
          f"{mem.peak / 2**20:.0f} MiB")
    return wall, res.compile_s, mem.peak


def least_cpu(fn: Any, repeat: int) -> tuple[float, Any]:
    """(least CPU time [s] of ``repeat`` calls, the last result)."""
    best, out = np.inf, None
    for _ in range(repeat):
        c0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
    return best, out


@njit
def _law_loop(n, law, T, Q, DQ, Z, QD, DQD, DDQD, cp, v, dz, ws) -> float:
    """n law evaluations, cycling over recorded states; returns a checksum."""
    acc = 0.0
    for k in range(n):
        i = k % T.shape[0]
        law(T[i], Q[i], DQ[i], Z[i], QD[i], DQD[i], DDQD[i], cp, v, dz, ws)
        acc += v[0]
    return acc


@njit
def _dynamics_loop(n, rp, Q, DQ, TAU, ddq, Dw) -> float:
    """n forward-dynamics evaluations, cycling over recorded states; returns a checksum."""
    acc = 0.0
    for k in range(n):
        i = k % Q.shape[0]
        forward_dynamics_into(rp, Q[i], DQ[i], TAU[i], ddq, Dw)
        acc += ddq[0]
    return acc


@njit
def _actuator_loop(n, ap, V, tau) -> float:
    acc = 0.0
    for k in range(n):
        actuate_into(ap, V[k % V.shape[0]], tau)
        acc += tau[0]
    return acc


def breakdown(scenario: str) -> list[str]:
    """Where one run of the campaign's first variant spends its time (see the module docstring)."""
    from spacerobot.campaigns.run import evaluate_raws
    from spacerobot.scenarios import from_dict

    sp = spec(scenario, 1, 1)
    raw = sp.variant_raw(0, sp.draws([0])[0])
    sc = from_dict(raw)
    evaluate_raws([raw])  # loads the compiled driver
    t_path, _ = least_cpu(lambda: evaluate_raws([raw]), 5)
    t_run, sm = least_cpu(lambda: sc.simulate(metrics=True), 5)
    t_build, _ = least_cpu(lambda: from_dict(raw), 5)
    few = sc.solver.t_final  # the same run with two records only: the records' share
    t_norec, sm2 = least_cpu(lambda: sc.simulate(metrics=True, record_dt=few), 5)
    res = sc.simulate()  # recorded (10 ms): the states the compiled loops below cycle over
    c = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    ctrl = sc.controller
    m = sc.robot.n_dof
    cp = c(ctrl.pack(m))
    v, dz = np.zeros(m), np.zeros(max(res.z.shape[1], 1))
    ws = np.zeros(max(ctrl.workspace_size(m), 1))
    Z = c(res.z if res.z.shape[1] else np.zeros((len(res.t), 1)))
    law_args = (type(ctrl).law, c(res.t), c(res.q), c(res.dq), Z, c(res.qd), c(res.dqd), c(res.ddqd), cp, v, dz, ws)
    n = 200_000
    _law_loop(10, *law_args)
    t_law, _ = least_cpu(lambda: _law_loop(n, *law_args), 3)
    rp, ddq, Dw = np.array(sc.robot.packed), np.zeros(m), np.zeros((m, m))
    _dynamics_loop(10, rp, c(res.q), c(res.dq), c(res.tau), ddq, Dw)
    t_dyn, _ = least_cpu(lambda: _dynamics_loop(n, rp, c(res.q), c(res.dq), c(res.tau), ddq, Dw), 3)
    ap = sc.actuator.pack(m)
    _actuator_loop(10, ap, c(res.v), np.zeros(m))
    t_act, _ = least_cpu(lambda: _actuator_loop(n, ap, c(res.v), np.zeros(m)), 3)
    st = sm.stats
    n_rec = len(res.t)
    us = 1e6 / n
    rhs_model = st["n_rhs"] * (t_law + t_act + t_dyn) / n
    rec_cost = t_run - t_norec
    lines = [
        f"breakdown ({scenario}, 30 s, dopri5 rtol 1e-6, one variant, CPU): whole per-run path {1e3 * t_path:.1f} ms "
        f"= driver {1e3 * t_run:.1f} ms + Python {1e3 * (t_path - t_run):.1f} ms (of which building the variant "
        f"scenario {1e3 * t_build:.1f} ms)",
        f"  steps {st['n_steps']} ({st['n_rejected']} rejected), right-hand sides {st['n_rhs']}, records {n_rec}",
        f"  one law evaluation {us * t_law:.2f} us, actuator {us * t_act:.3f} us, forward dynamics {us * t_dyn:.2f} "
        f"us: the right-hand sides ~ {1e3 * rhs_model:.1f} ms (law {1e3 * st['n_rhs'] * t_law / n:.1f}, dynamics "
        f"{1e3 * st['n_rhs'] * t_dyn / n:.1f})",
        f"  the {n_rec - 2} records (law + dense output + accumulation) {1e3 * rec_cost:.1f} ms "
        f"({1e6 * rec_cost / max(n_rec - 2, 1):.2f} us each; run with 2 records {1e3 * t_norec:.1f} ms, "
        f"{sm2.stats['n_steps']} steps); integrator and the rest ~ {1e3 * (t_norec - rhs_model):.1f} ms",
    ]
    return lines


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def abba(a: str, b: str, run: Any) -> tuple[dict[str, list[float]], str]:
    """Time ``run(label)`` (returns wall seconds) in the order a, b, b, a, so that a drift of the host's speed over
    the four campaigns cancels to first order; returns the times by label and the text "x.x, y.y" of each."""
    times: dict[str, list[float]] = {a: [], b: []}
    for label in (a, b, b, a):
        times[label].append(run(label))
    return times, {k: ", ".join(f"{t:.1f}" for t in v) for k, v in times.items()}


def scaling(tmp: Path, runs: int, chunk: int) -> str:
    """The PD campaign (half the runs) on 2 workers against 1, in the order 2, 1, 1, 2 (ABBA, as for Dask: one
    2-worker and one 1-worker campaign run one after the other gave 1.93x one night and 1.53x the next); the
    speed-up is the ratio of the sums. Returns the verdict line."""
    compile_once(spec("pd", runs, chunk).base)  # with --only scaling: no compile inside the first campaign
    times, each = abba("2", "1", lambda w: timed(spec("pd", runs, chunk), tmp, f"pd-{w}-worker", workers=int(w))[0])
    t1, t2 = sum(times["1"]), sum(times["2"])
    return (f"scaling 1 -> 2 workers (pd, {runs} runs each, order 2-1-1-2): {t1:.1f} s ({each['1']}) / {t2:.1f} s "
            f"({each['2']}) = {t1 / t2:.2f}x, target >= {TARGET_SCALING}: {verdict(t1 / t2 >= TARGET_SCALING)}")


def dask_against_pool(tmp: Path, runs: int, chunk: int) -> str:
    """The PD campaign on a Dask LocalCluster against the built-in pool, in interleaved order pool, Dask, Dask,
    pool (ABBA: a drift of the host's speed over the four campaigns cancels to first order; one pair, run apart,
    differed by -20 to +27 % on this machine from drift alone). Each time includes starting its workers (the pool's
    processes; the cluster, started afresh per campaign). Returns the verdict line."""
    from distributed import Client, LocalCluster

    def run(label: str) -> float:
        if label == "pool":
            return timed(spec("pd", runs, chunk), tmp, "pd-pool", workers=2)[0]
        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                          env={"NUMBA_NUM_THREADS": "1"}, silence_logs=logging.CRITICAL) as cluster, \
                Client(cluster) as client:
            start = time.perf_counter() - t0
            timed(spec("pd", runs, chunk), tmp, "pd-dask", executor=client.get_executor(pure=False))
            wall = time.perf_counter() - t0
        print(f"  pd-dask: {wall:.1f} s with the cluster's start ({start:.1f} s)")
        return wall

    compile_once(spec("pd", runs, chunk).base)  # with --only dask: no compile inside the first campaign
    times, each = abba("pool", "dask", run)
    wp, wd = sum(times["pool"]), sum(times["dask"])
    rel = wd / wp - 1
    return (f"Dask LocalCluster against the pool (pd, {runs} runs each, order pool-Dask-Dask-pool): Dask {wd:.1f} s "
            f"({each['dask']}) vs pool {wp:.1f} s ({each['pool']}), {100 * rel:+.0f} %, target within "
            f"{100 * TARGET_DASK:.0f} %: {verdict(abs(rel) <= TARGET_DASK)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=FULL, help="runs per campaign (targets scale with it)")
    ap.add_argument("--only", default="breakdown,mbft,pd,scaling,dask", help="comma-separated subset")
    ap.add_argument("--chunk-size", type=int, default=100)
    args = ap.parse_args()
    which = set(args.only.split(","))
    scale = args.runs / FULL
    print(f"spacerobot campaign benchmark - {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start; {args.runs} runs per campaign, chunks of "
          f"{args.chunk_size}" + (f" (targets scaled by {scale:g})" if scale != 1 else ""))
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaigns-"))
    lines = []
    peak = 0
    try:
        if "breakdown" in which:
            for name in ("pd", "mbft"):
                for line in breakdown(name):
                    print(line)
                    lines.append(line)
        for name in ("mbft", "pd"):
            if name not in which:
                continue
            wall, _, mem = timed(spec(name, args.runs, args.chunk_size), tmp, name, workers=2)
            peak = max(peak, mem)
            target = TARGETS[name] * scale
            lines.append(f"{name}: {args.runs} runs in {wall:.1f} s, target <= {target:.3g} s: "
                         f"{verdict(wall <= target)}")
        if "scaling" in which:
            lines.append(scaling(tmp, args.runs // 2, args.chunk_size))
        if "dask" in which:
            try:
                import distributed  # noqa: F401  (dask_against_pool imports it)
            except ImportError:
                lines.append("Dask: not installed (pip install 'spacerobot[dask]'), skipped")
                which.discard("dask")
        if "dask" in which:
            lines.append(dask_against_pool(tmp, args.runs // 2, args.chunk_size))
        if peak:
            lines.append(f"peak memory ({args.runs} runs, no trajectories): {peak / 2**30:.2f} GB, target <= "
                         f"{TARGET_MEMORY_GB} GB: {verdict(peak <= TARGET_MEMORY_GB * 2**30)}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    for line in lines:
        print(line)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
