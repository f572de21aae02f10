"""Benchmark of the control core: PtosController.step time and offline simulation speed.

Run: .venv/bin/python bench/bench_core.py   (prints medians / p99; not a test)
"""

from __future__ import annotations

import math
import time

import numpy as np

from ptos_servo.core.controller import PtosController
from ptos_servo.core.params import PtosParams
from ptos_servo.core.simulate import simulate
from ptos_sim.double_integrator import DoubleIntegrator


def bench_step(params: PtosParams, n: int = 20000) -> tuple[float, float]:
    """Median and p99 of one controller step [us] along a closed-loop 16 pi move."""
    controller = PtosController(params)
    plant = DoubleIntegrator(u_max=params.u_max)
    plant.reset()
    controller.reset(0.0)
    timings = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        target = 16 * math.pi if (k // 500) % 2 == 0 else 0.0  # a move every second
        y = plant.encoder_position()
        t0 = clock()
        out = controller.step(y, target)
        timings[k] = clock() - t0
        plant.advance(out.u_applied, params.T)
    return float(np.median(timings)) / 1e3, float(np.percentile(timings, 99)) / 1e3


def bench_simulation(params: PtosParams, duration: float = 20.0, repeats: int = 3) -> float:
    """Simulated seconds per wall-clock second of the closed loop (best of ``repeats``)."""
    rates = []
    for _ in range(repeats):
        plant = DoubleIntegrator(u_max=params.u_max, disturbance=0.2)
        plant.reset()
        t0 = time.perf_counter()
        simulate(params, plant, 16 * math.pi, duration)
        rates.append(duration / (time.perf_counter() - t0))
    return max(rates)


def main() -> None:
    for label, params in (
        ("v_max = inf, zoh", PtosParams()),
        ("v_max = 100, zoh", PtosParams(v_max=100.0)),
        ("v_max = 100, paper", PtosParams(v_max=100.0, observer="paper")),
    ):
        median, p99 = bench_step(params)
        rate = bench_simulation(params)
        print(f"{label:20s} step median {median:6.2f} us  p99 {p99:6.2f} us  "
              f"simulation {rate:7.1f} simulated s / wall s")
    print("target: median step <= 20 us")


if __name__ == "__main__":
    main()
