"""Tuning benchmark (issue 12): how fast a tuner's population is evaluated.

An NNFT population of ``--candidates`` (64) gain settings drawn in the shipped ``nnft_uncertain_100nm`` spec's
search box (uniform in its unit cube, seed 0), each on ``--plants`` (8) plants (the reproduction's plant and
plants drawn around it: masses and inertias ±15 %, dead zones 2-8 N·m), 30 s each, dopri5 (rtol 1e-6, atol
1e-8, metrics from 2 ms records):

- ``batch``: the whole population in ONE :meth:`~spacerobot.campaigns.VariantPool.evaluate` call on the
  built-in pool (2 workers; the pool is started once, before the timed repeats, as a tuning run keeps it);
- ``loop``: the same runs, one ``Scenario.simulate()`` at a time in a Python loop in this process (1 core),
  with the metrics computed from each result as the campaign evaluation does.

Each is timed ``--repeats`` times in the same process, interleaved (batch then loop, loop then batch, ...: this
host's speed drifts by up to 2x within minutes), wall and CPU time (this process and, for the batch, its workers,
read with psutil); medians are reported, and the speed-up is the median of the pairs' ratios. Prints evaluations
(candidates on every plant) per second and runs per second; nothing here fails the build.

Usage: ``python benchmarks/bench_tuning.py [--candidates 64] [--plants 8] [--repeats 3] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from spacerobot.campaigns.evaluation import evaluate
from spacerobot.campaigns.variants import VariantPool
from spacerobot.scenarios import from_dict
from spacerobot.tuning import from_dict as tune_from_dict
from spacerobot.tuning import load_shipped


def population(n_cand: int, n_plants: int) -> tuple[list[dict], int]:
    base = load_shipped("nnft_uncertain_100nm")
    raw = dict(base.raw)
    raw["plants"] = {**raw["plants"], "draws": max(0, n_plants - 3)}  # base + case2 + case3 + draws
    sp = tune_from_dict(raw, source="bench")
    u = np.random.default_rng(0).random((n_cand, sp.dim))
    raws = [r for k in range(n_cand) for r in sp.candidate_raws(u[k], f"c{k}")]
    return raws[: n_cand * n_plants], len(sp.plants)


def workers_cpu() -> float:
    """CPU time [s] of this process's live children (the pool's workers) and of this process."""
    import psutil

    total = time.process_time()
    for ch in psutil.Process().children(recursive=True):
        try:
            t = ch.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=64)
    ap.add_argument("--plants", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    raws, n_p = population(a.candidates, a.plants)
    n_runs = len(raws)
    print(f"spacerobot tuning benchmark - {platform.machine()}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f}; NNFT population {a.candidates} candidates x {n_p} plants = {n_runs} runs of "
          f"30 s (dopri5), {a.repeats} repeats")
    scen = [from_dict(r, source=f"run {i}") for i, r in enumerate(raws)]
    scen[0].simulate(t_final=1e-3, record_dt=1e-3)  # compile / load the cache here, untimed
    batch_wall, batch_cpu, loop_wall, loop_cpu = [], [], [], []
    with VariantPool(workers=a.workers) as pool:
        pool.evaluate(raws[: 2 * a.workers])  # start the workers (imports, cache loads), untimed
        desc = pool.description
        for r in range(a.repeats):  # interleaved, batch-loop then loop-batch, so that the host's drift cancels
            for what in (("batch", "loop") if r % 2 == 0 else ("loop", "batch")):
                if what == "batch":
                    t0, c0 = time.perf_counter(), workers_cpu()
                    table = pool.evaluate(raws)
                    batch_wall.append(time.perf_counter() - t0)
                    batch_cpu.append(workers_cpu() - c0)
                else:  # the pool's workers stay idle meanwhile, as between a tuner's generations
                    t0, c0 = time.perf_counter(), time.process_time()
                    rows = [evaluate([sc])[0] for sc in scen]
                    loop_wall.append(time.perf_counter() - t0)
                    loop_cpu.append(time.process_time() - c0)
    n_ok = int((table["status"] == "ok").sum())
    assert [r["status"] for r in rows] == list(table["status"]), "batch and loop disagree on a run's status"
    mb, ml = statistics.median(batch_wall), statistics.median(loop_wall)
    paired = statistics.median(lw / bw for lw, bw in zip(loop_wall, batch_wall, strict=True))
    print(f"  batch ({desc}): median {mb:.1f} s wall (repeats {', '.join(f'{w:.1f}' for w in batch_wall)}), "
          f"{statistics.median(batch_cpu):.1f} s CPU (driver + workers); {a.candidates / mb:.2f} evaluations/s, "
          f"{n_runs / mb:.1f} runs/s; {n_ok} of {n_runs} runs completed")
    print(f"  loop (one simulate() at a time, 1 core): median {ml:.1f} s wall (repeats "
          f"{', '.join(f'{w:.1f}' for w in loop_wall)}), {statistics.median(loop_cpu):.1f} s CPU; "
          f"{a.candidates / ml:.2f} evaluations/s, {n_runs / ml:.1f} runs/s")
    print(f"  speed-up of the batch over the loop: {paired:.2f}x wall (median of the {a.repeats} interleaved pairs; "
          f"on {a.workers} workers); load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
