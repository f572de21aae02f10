"""Benchmark of multi-axis runs: CPU per axis at 500 Hz, and the largest number
of axes this machine holds on time. A script, not a test.

    .venv/bin/python -m ptos_servo.workspace .venv/bin/python bench/bench_axes.py
        [--axes 1 2 3 4] [--window 10] [--repeats 3] [--plant pmsm|double_integrator]

For each N: the processes of ``ptos run --axes N`` (realtime, no set-points: every axis holds
its position, the loop runs at 500 Hz all the same), planned by
:func:`ptos_servo.cli.run.commands` and started here so that their pids are known. Once every
controller reports encoder samples on ``/diagnostics``, over a fixed ``--window`` of wall time:

* CPU: user + system time of each controller and simulator process (/proc/<pid>/stat) over
  the window / the window (100 % = one core), with the samples per second the slowest axis
  achieved (500 on time: a loop starved by a loaded machine runs fewer cycles, and its CPU
  share is then not the share of a 500 Hz loop);
* late commands: the controllers' own judgement on ``/diagnostics``
  (:class:`ptos_servo.diagnostics.LoopHealth`: a command is late when its latency from the
  encoder sample exceeds T; WARN above ``LATE_WARN_FRACTION`` = 1 %), summed over the
  statuses published in the window: late / commands per axis;
* the conditions: the load average and the whole machine's busy CPU (/proc/stat) in the
  window, and how much of it was not this run's.

Medians over ``--repeats``. N holds when the median over repeats of its worst axis's late
share is at most 1 % and of its slowest axis's rate at least 95 % of 500 samples/s (a loop
that misses samples answers few commands late: it is not holding 500 Hz). Increasing N stops after the first N that does not hold (unless
``--keep-going``). ``latency p99``: the median over the window's seconds of the controllers'
command latency p99 (the worst axis).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from bench_loop import cpu_seconds
from ptos_servo.diagnostics import LATE_WARN_FRACTION
from ptos_servo.processes import ProcessGroup, isolated_ros_environment, ptos_argv

#: /diagnostics keys of :func:`ptos_servo.diagnostics.loop_values`.
SAMPLES_KEY, COMMANDS_KEY, LATE_KEY = ("samples (last 1 s)", "commands (last 1 s)",
                                       "late commands (latency > T)")
LATENCY_KEY = "command latency p99 [ms]"
RATE = 500.0  # [samples/s] of the loop (T = 2 ms)
#: An axis runs at 500 Hz when it gets at least this share of 500 samples/s.
ON_RATE = 0.95
STARTUP_TIMEOUT = 120.0  # [s] for every controller to answer samples (a loaded machine)


def busy_ticks() -> tuple[int, int]:
    """(busy, total) jiffies of the whole machine (/proc/stat)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


class DiagnosticsListener:
    """The controllers' loop health from /diagnostics, per status name."""

    def __init__(self, context) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node("bench_axes_diagnostics", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.recording = False
        self.totals: dict[str, np.ndarray] = {}  # name -> (samples, commands, late)
        self.latency_p99: dict[str, list[float]] = {}  # name -> each second's p99 [ms]
        self.seen: set[str] = set()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_array, 100)

    def _on_array(self, msg) -> None:
        for status in msg.status:
            if not status.name.endswith("controller: servo drive"):
                continue
            values = {kv.key: kv.value for kv in status.values}
            counts = np.array([int(values[k]) for k in (SAMPLES_KEY, COMMANDS_KEY, LATE_KEY)])
            if counts[0] > 0:
                self.seen.add(status.name)
            if self.recording:
                self.totals[status.name] = self.totals.get(status.name, 0) + counts
                self.latency_p99.setdefault(status.name, []).append(float(values[LATENCY_KEY]))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


def one_run(context, axes: int, plant: str, window: float, log_dir: Path) -> dict:
    """Start N axes, wait for every controller's samples, measure over ``window`` [s]."""
    from ptos_servo.cli import run
    from ptos_servo.cli.main import build_parser

    plan = run.commands(build_parser().parse_args(["run", "--axes", str(axes), "--plant", plant]))
    listener = DiagnosticsListener(context)
    try:
        with ProcessGroup(log_dir=log_dir, env=isolated_ros_environment()) as group:
            children = {name: group.start(name, ptos_argv(*argv)) for name, argv in plan}
            deadline = time.monotonic() + STARTUP_TIMEOUT
            while len(listener.seen) < axes:
                if time.monotonic() > deadline or any(not c.running for c in children.values()):
                    raise RuntimeError(f"{axes} axes did not start (see {log_dir})")
                listener.spin_for(0.2)
            listener.spin_for(2.0)  # past the start-up second
            cpu0 = {n: cpu_seconds(c.popen.pid) for n, c in children.items()}
            busy0, wall0, load0 = busy_ticks(), time.monotonic(), os.getloadavg()[0]
            listener.recording = True
            listener.spin_for(window)
            listener.recording = False
            wall = time.monotonic() - wall0
            busy1, load1 = busy_ticks(), os.getloadavg()[0]
            cpu = {n: (cpu_seconds(c.popen.pid) - cpu0[n]) / wall for n, c in children.items()}
    finally:
        listener.close()
    ticks = os.sysconf("SC_CLK_TCK")
    machine = (busy1[0] - busy0[0]) / ticks / wall  # cores busy, everything on the machine
    ours = sum(cpu.values())
    # per axis (status "/axisK/controller: servo drive"): late share, samples per second
    totals = {name.split("/")[1]: t for name, t in listener.totals.items()}
    late = {axis: t[2] / t[1] if t[1] else 1.0 for axis, t in totals.items()}  # none: all
    rate = {axis: t[0] / wall for axis, t in totals.items()}

    def per_axis(role: str) -> float:
        """Mean CPU share of the role's processes."""
        return float(np.mean([v for n, v in cpu.items() if n.endswith(f".{role}")]))

    latencies = [float(np.nanmedian(v)) for v in listener.latency_p99.values()
                 if np.isfinite(v).any()]
    return {"controller": per_axis("controller"), "simulator": per_axis("simulator"),
            "worst_late": max(late.values()) if len(late) == axes else 1.0,
            "rate": min(rate.values()) if rate else 0.0,
            "latency": max(latencies) if latencies else float("nan"),
            "machine": machine, "others": machine - ours, "load": (load0 + load1) / 2}


def main() -> None:
    import rclpy

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--axes", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    parser.add_argument("--window", type=float, default=10.0, help="measuring window [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--plant", default="pmsm", choices=("pmsm", "double_integrator"))
    parser.add_argument("--keep-going", action="store_true",
                        help="measure every N of --axes, also after one that does not hold")
    args = parser.parse_args()
    os.environ.update(isolated_ros_environment())
    context = rclpy.Context()
    rclpy.init(context=context)
    log_root = Path("/tmp") / f"bench_axes_{os.getpid()}"
    print(f"{os.cpu_count()} cores; plant {args.plant}; window {args.window} s; "
          f"{args.repeats} repeats; logs in {log_root}")
    print(" N | controller CPU/axis | simulator CPU/axis | worst axis late | "
          "latency p99 [ms] | min samples/s | machine busy (others) | load | holds")
    largest, holding = 0, True
    try:
        for n in args.axes:
            runs = [one_run(context, n, args.plant, args.window, log_root / f"n{n}_r{r}")
                    for r in range(args.repeats)]
            med = {k: float(np.nanmedian([r[k] for r in runs])) for k in runs[0]}
            holds = med["worst_late"] <= LATE_WARN_FRACTION and med["rate"] >= ON_RATE * RATE
            holding = holding and holds  # every smaller N held too
            largest = n if holding else largest
            print(f"{n:2d} | {100 * med['controller']:18.1f}% | {100 * med['simulator']:17.1f}% | "
                  f"{100 * med['worst_late']:14.2f}% | {med['latency']:16.2f} | {med['rate']:13.0f} | "
                  f"{100 * med['machine']:5.0f}% ({100 * med['others']:4.0f}%) of "
                  f"{100 * os.cpu_count():.0f}% | {med['load']:4.1f} | {'yes' if holds else 'no'}",
                  flush=True)
            if not holds and not args.keep_going:
                break
    finally:
        context.try_shutdown()
    print(f"largest N at 500 Hz with late commands <= {100 * LATE_WARN_FRACTION:g} %: {largest}")


if __name__ == "__main__":
    main()
