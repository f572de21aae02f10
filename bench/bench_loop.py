"""Benchmark of the DDS loop: 500 Hz period jitter, encoder-to-command latency, lockstep
speed, CPU share of each node. A script, not a test: prints medians/p99.

    .venv/bin/python -m ptos_servo.workspace .venv/bin/python bench/bench_loop.py [--seconds 5]
        [--executor single|events] [--plant pmsm|double_integrator]

* jitter: |period - 2 ms| of the encoder sampling instants (the simulator's 500 Hz timer;
  in the default sample trigger the controller's cycle runs on each of them);
* latency: from the encoder sample's stamp to the arrival of the command answering it
  (stamp = the simulator's clock at sampling; arrival measured by a probe node on the same
  clock, so it includes the hop to the probe);
* lockstep speed: simulated seconds per wall second;
* CPU: user+system time of each node process / wall time (100 % = one core).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from ptos_servo.nodes.probe import LoopProbe
from ptos_servo.nodes.runtime import DEFAULT_EXECUTOR, EXECUTORS
from ptos_servo.processes import ProcessGroup, isolated_environment, ptos_node_argv


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def node_argv(name: str, executor: str, *params: str) -> list[str]:
    argv = ptos_node_argv(name, *params)
    i = argv.index("--ros-args")
    return argv[:i] + ["--executor", executor] + argv[i:]


def stats_us(values: np.ndarray) -> str:
    p50, p99 = np.percentile(values, [50, 99]) * 1e6
    return f"p50 {p50:7.1f} us  p99 {p99:7.1f} us  max {values.max() * 1e6:7.1f} us  (n = {values.size})"


def measure(ctx, mode: str, plant: str, executor: str, seconds: float) -> None:
    from ptos_msgs.msg import CurrentCommand

    lockstep = mode == "lockstep"
    with ProcessGroup(log_dir=Path("/tmp") / f"bench_loop_{os.getpid()}") as group:
        controller = group.start("controller", node_argv(
            "controller", executor, f"use_sim_time:={'true' if lockstep else 'false'}"))
        simulator = group.start("simulator", node_argv(
            "simulator", executor, f"mode:={mode}", f"plant:={plant}"))
        probe = LoopProbe(ctx)
        clock = probe.node.get_clock()
        arrivals: dict[tuple[int, int], float] = {}
        probe.commands_cb = probe.node.create_subscription(
            CurrentCommand,
            "iq_command",
            lambda m: arrivals.setdefault((m.header.stamp.sec, m.header.stamp.nanosec),
                                          clock.now().nanoseconds * 1e-9), 1000)
        probe.wait_holding()  # the loop runs: the controller holds (NO_ENCODER states came before)
        # a square wave keeps the loop busy (PTOS, HOLD, saturation)
        for k in range(int(seconds / 0.5)):
            probe.publish_setpoint(2 * math.pi if k % 2 == 0 else 0.0)
            if k == 0:
                wall0, cpu0 = time.monotonic(), {c.name: cpu_seconds(c.popen.pid) for c in (controller, simulator)}
                n0 = len(probe.states)
            if lockstep:
                t_start = probe.state_arrays(len(probe.states) - 1)["t"][0]
                probe.spin_until(lambda: probe.state_arrays(len(probe.states) - 1)["t"][0] >= t_start + 0.5,
                                 60.0, "0.5 s of simulated time")
            else:
                probe.spin_for(0.5)
        wall = time.monotonic() - wall0
        cpu = {c.name: cpu_seconds(c.popen.pid) - cpu0[c.name] for c in (controller, simulator)}
        states = probe.state_arrays(n0)
        probe.close()
    print(f"== {mode}, plant {plant}, executor {executor}, {wall:.1f} s wall")
    if lockstep:
        simulated = states["t"][-1] - states["t"][0]
        print(f"lockstep speed: {simulated / wall:.2f} x real time ({simulated:.2f} s simulated)")
    else:
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in probe.encoders])
        stamps = stamps[stamps >= states["t"][0]]
        print("period jitter |period - 2 ms|: " + stats_us(np.abs(np.diff(stamps) - 0.002)))
        lat = np.array([arrivals[k] - (k[0] + k[1] * 1e-9) for k in
                        ((m.header.stamp.sec, m.header.stamp.nanosec) for _, m in probe.encoders)
                        if k in arrivals])
        print("encoder-to-command latency:   " + stats_us(lat))
    print("CPU share: " + ", ".join(f"{name} {100 * s / wall:.0f} %" for name, s in cpu.items()))


def main() -> int:
    os.environ.update(isolated_environment())  # this run's own ROS domain, localhost only
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--executor", choices=EXECUTORS, default=DEFAULT_EXECUTOR)
    parser.add_argument("--plant", choices=("pmsm", "double_integrator"), default="pmsm")
    args = parser.parse_args()
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        for mode in ("realtime", "lockstep"):
            measure(ctx, mode, args.plant, args.executor, args.seconds)
    finally:
        ctx.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
