"""Benchmark of the PMSM simulator: one motor with its 20 kHz current loops, and a batch.

Prints simulated seconds per wall second for a single PmsmPlant (target ≥ 5, so the
simulator node keeps up with margin) and motor-seconds per wall second for a batch of
256 motors stepped as numpy arrays (target ≥ 200). Each figure is the median over
repeats (p10–p90 shown); the workload is a bang-bang i_q* profile of ±1.5 A at the
controller's 2 ms period, with a load step, which exercises the voltage limit.

Run: .venv/bin/python bench/bench_pmsm.py [--repeats N] [--seconds S] [--motors N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ptos_sim.batch import PmsmBatch
from ptos_sim.load import StepLoad
from ptos_sim.params import MotorParams, PmsmConfig
from ptos_sim.pmsm import PmsmPlant

T = 0.002


def profile(k: int) -> float:
    """i_q* [A] at controller sample k: ±1.5 A for 80 ms each, as in a long move."""
    return 1.5 if (k // 40) % 2 == 0 else -1.5


def time_single(seconds: float) -> float:
    plant = PmsmPlant(load=StepLoad(0.0, times=(seconds / 2,), levels=(0.24,)))
    start = time.perf_counter()
    for k in range(round(seconds / T)):
        plant.advance(profile(k), T)
    return seconds / (time.perf_counter() - start)


def time_batch(seconds: float, motors: int) -> float:
    # a sweep of b and load torque, as a parameter study would use
    configs = [
        PmsmConfig(motor=MotorParams(b=b), load_torque=tl)
        for b, tl in zip(np.linspace(840, 1400, motors), np.linspace(0.0, 0.64, motors))
    ]
    batch = PmsmBatch(configs)
    scale = np.linspace(0.5, 1.0, motors)
    start = time.perf_counter()
    for k in range(round(seconds / T)):
        batch.advance(profile(k) * scale, T)
    return motors * seconds / (time.perf_counter() - start)


def summary(values: list[float]) -> str:
    p10, p50, p90 = np.percentile(values, [10, 50, 90])
    return f"median {p50:8.1f}   (p10 {p10:.1f}, p90 {p90:.1f}, n={len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated s per repeat")
    parser.add_argument("--motors", type=int, default=256)
    args = parser.parse_args()
    single = [time_single(args.seconds) for _ in range(args.repeats)]
    print(f"single motor, 20 kHz current loops: simulated s per wall s  {summary(single)}")
    print(f"  -> per current-loop tick: {1e6 / (20000 * np.median(single)):.2f} µs")
    batch = [time_batch(args.seconds / 4, args.motors) for _ in range(args.repeats)]
    print(f"batch of {args.motors} motors: motor-seconds per wall s         {summary(batch)}")


if __name__ == "__main__":
    main()
