"""Benchmark of the closed-loop batch simulator (ptos_servo.closedloop.batch_loop).

Prints motor-seconds per wall second (median over repeats, p10-p90) for:

* the PMSM with its 20 kHz current loops, closed loop (goal >= 2,000),
* the double integrator, closed loop (goal >= 100,000),
* the open-loop numpy PMSM batch (ptos_sim.batch.PmsmBatch, the bang-bang profile of
  bench_pmsm.py) as the in-run baseline, and the ratio closed-loop PMSM / baseline,
* the same closed-loop PMSM batch with numba on one thread (the scaling),
* motor-seconds per CPU second of this process (less sensitive to a loaded machine).

Scenarios: targets pi..16pi, b_plant/b in [0.75, 1.25], loads up to rated, encoder on,
as the tuner uses them. Compilation happens once before timing (numba cache on disk).

Run: .venv/bin/python bench/bench_batch.py [--repeats N] [--motors-pmsm N] [--motors-di N]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ptos_servo.closedloop.batch_loop import Scenario, simulate_batch
from ptos_servo.core.params import PtosParams


def scenarios(n: int, plant: str) -> list[Scenario]:
    rng = np.random.default_rng(1)
    params = PtosParams()
    load_max = 0.64 if plant == "pmsm" else 0.9
    return [
        Scenario(
            target=float(rng.choice([1, 2, 4, 8, 16])) * math.pi,
            params=params,
            b_plant=float(params.b * rng.uniform(0.75, 1.25)),
            load=float(rng.uniform(0.0, load_max)),
            counts_per_rev=10000,
        )
        for _ in range(n)
    ]


def time_closed_loop(plant: str, n: int, seconds: float, threads: int = 0) -> tuple[float, float]:
    """(motor-seconds per wall second, per CPU second of this process)."""
    batch = scenarios(n, plant)
    start, cpu = time.perf_counter(), time.process_time()
    simulate_batch(batch, seconds, plant, record=False, threads=threads)
    return n * seconds / (time.perf_counter() - start), n * seconds / (time.process_time() - cpu)


def time_open_loop_baseline(seconds: float, motors: int) -> float:
    import bench_pmsm

    return bench_pmsm.time_batch(seconds, motors)


def summary(values: list[float]) -> str:
    p10, p50, p90 = np.percentile(values, [10, 50, 90])
    return f"median {p50:10.1f}   (p10 {p10:.1f}, p90 {p90:.1f}, n={len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--motors-pmsm", type=int, default=256)
    parser.add_argument("--motors-di", type=int, default=4096)
    parser.add_argument("--seconds", type=float, default=0.5, help="simulated time per scenario [s]")
    args = parser.parse_args()
    # compile (or load from the cache) before timing
    simulate_batch(scenarios(2, "pmsm"), 0.01, "pmsm")
    simulate_batch(scenarios(2, "double-integrator"), 0.01)
    pmsm, pmsm1, di, base, pmsm_cpu, di_cpu = [], [], [], [], [], []
    for _ in range(args.repeats):
        wall, cpu = time_closed_loop("pmsm", args.motors_pmsm, args.seconds)
        pmsm.append(wall)
        pmsm_cpu.append(cpu)
        pmsm1.append(time_closed_loop("pmsm", args.motors_pmsm, args.seconds, threads=1)[0])
        wall, cpu = time_closed_loop("double-integrator", args.motors_di, args.seconds)
        di.append(wall)
        di_cpu.append(cpu)
        base.append(time_open_loop_baseline(args.seconds / 5, 256))
    ratio = [a / b for a, b in zip(pmsm, base)]
    print(f"closed-loop PMSM, {args.motors_pmsm} scenarios   [motor-s/s] {summary(pmsm)}   goal >= 2000")
    print(f"  same, numba on 1 thread              [motor-s/s] {summary(pmsm1)}")
    print(f"closed-loop double integrator, {args.motors_di}  [motor-s/s] {summary(di)}   goal >= 100000")
    print(f"closed-loop PMSM per CPU second       [motor-s/s] {summary(pmsm_cpu)}")
    print(f"closed-loop DI per CPU second         [motor-s/s] {summary(di_cpu)}")
    print(f"open-loop numpy PMSM batch (baseline)  [motor-s/s] {summary(base)}")
    print(f"closed-loop PMSM / open-loop baseline  [x]         {summary(ratio)}")


if __name__ == "__main__":
    main()
