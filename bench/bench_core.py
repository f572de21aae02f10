"""Benchmark of the control core: PtosController.step time, the drive's checks around it
(ControlLoop.on_sample: encoder supervision, following error, stall, state machine) and
offline simulation speed.

Run: .venv/bin/python bench/bench_core.py   (prints medians / p99; not a test)
"""

from __future__ import annotations

import math
import time

import numpy as np

from ptos_servo.core.controller import PtosController
from ptos_servo.core.params import PtosParams
from ptos_servo.closedloop.simulate import simulate
from ptos_sim.double_integrator import DoubleIntegrator


def bench_step(params: PtosParams, n: int = 20000) -> tuple[float, float]:
    """Median and p99 of one controller step [us] along a closed-loop 16 pi move."""
    controller = PtosController(params)
    controller.reset(0.0)
    timings = np.empty(n)
    clock = time.perf_counter_ns
    for k, (y, target) in enumerate(_trajectory(params, n)):
        t0 = clock()
        controller.step(y, target)
        timings[k] = clock() - t0
    return float(np.median(timings)) / 1e3, float(np.percentile(timings, 99)) / 1e3


def _trajectory(params: PtosParams, n: int) -> list[tuple[float, float]]:
    """(y, r) of a closed-loop run with a 16 pi move every second (the samples the two
    timed callers see alike)."""
    controller = PtosController(params)
    plant = DoubleIntegrator(u_max=params.u_max)
    plant.reset()
    controller.reset(0.0)
    samples = []
    for k in range(n):
        target = 16 * math.pi if (k // 500) % 2 == 0 else 0.0
        y = plant.encoder_position()
        samples.append((y, target))
        plant.advance(controller.step(y, target).u_applied, params.T)
    return samples


def bench_checks(params: PtosParams, n: int = 5000, rounds: int = 5) -> dict[str, float]:
    """Per-sample times [us] of PtosController.step and of ControlLoop.on_sample (the drive:
    the same law plus its checks) on the same samples, each call timed, in alternating
    rounds so that the machine's drift hits both alike: medians and p99 of each."""
    from ptos_servo.drive.loop import ControlLoop
    from ptos_servo.drive.state import MODE_FAULT
    from ptos_servo.supervision import SupervisionParams

    samples = _trajectory(params, n)
    T = params.T
    clock = time.perf_counter_ns
    steps, loops = np.empty((rounds, n)), np.empty((rounds, n))
    for i in range(rounds):
        controller = PtosController(params)
        controller.reset(0.0)
        for k, (y, r) in enumerate(samples):
            t0 = clock()
            controller.step(y, r)
            steps[i, k] = clock() - t0
        loop = ControlLoop(params, SupervisionParams(), 0.0)
        for k, (y, r) in enumerate(samples):
            t0 = clock()
            if k % 500 == 0:
                loop.setpoint(r, k * T)
            out = loop.on_sample(y, k * T, k * T)
            loops[i, k] = clock() - t0
            if out.mode == MODE_FAULT:
                raise AssertionError(f"the drive faulted at sample {k}: not a like-for-like timing")
    return {"step_p50": float(np.median(steps)) / 1e3, "step_p99": float(np.percentile(steps, 99)) / 1e3,
            "loop_p50": float(np.median(loops)) / 1e3, "loop_p99": float(np.percentile(loops, 99)) / 1e3}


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
    params = PtosParams()
    c = bench_checks(params)
    added = c["loop_p50"] - c["step_p50"]
    print(f"drive checks, same samples: PtosController.step p50 {c['step_p50']:.2f} us p99 "
          f"{c['step_p99']:.2f} us; ControlLoop.on_sample p50 {c['loop_p50']:.2f} us p99 "
          f"{c['loop_p99']:.2f} us; the checks add {added:.2f} us per sample = "
          f"{100 * added / (params.T * 1e6):.2f} % of one core at 500 Hz")

if __name__ == "__main__":
    main()
