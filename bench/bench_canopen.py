"""Benchmark of several CiA 402 drives on one CANopen bus: CPU per axis, every sample
answered, late commands, and the bus load. A script, not a test.

    .venv/bin/python -m ptos_servo.workspace .venv/bin/python bench/bench_canopen.py
        [--drives 1 2 4 6] [--window 10] [--mode core|ros]

For each N, N emulated drives (ptos_sim.canopen: the project's PMSM with its 20 kHz current
loops behind a python-canopen LocalNode each) on one python-can ``virtual`` bus with the
project's master (ptos_servo.canopen.master.CanopenMaster, SYNC every T = 2 ms from
python-can's periodic send), every axis closed by its drive loop (drive.axes.AxisGroup: one
controller for all axes, each axis a square wave of +-pi, period 1 s):

* ``--mode core`` (default): everything in this process, no ROS -- the master's notifier
  thread hands each complete cycle to the axis group and sends its commands as RPDOs: the
  cost of the CANopen path and the control law without the middleware;
* ``--mode ros``: ``ptos canopen`` (the master node with ``emulate: true``: its drives in
  its process) and ``ptos axes-controller`` (one process for every joint) as two processes,
  the set-points on ``<joint>/setpoint``; CPU of each process from /proc/<pid>/stat and
  the commands' pairing from the master's ``/diagnostics``.

The master's supervision is relaxed (:data:`RELAXED`: a shared machine's stalls would latch
TPDO-missing and heartbeat faults, which take a drive out of the cycles). Over ``--window``
seconds of wall time after start-up: CPU (user + system) / window per
axis (100 % = one core), SYNCs sent, cycles handed on, commands on time / late / unknown
(:class:`ptos_servo.canopen.cycle.CycleBook`: late = answering an older cycle than the
newest, i.e. not before the next SYNC), the latency from the SYNC's instant to the command
sent (median, p99), and the machine's busy share and load average in the window. The bus
load is computed, not measured (:mod:`ptos_servo.canopen.busload`: the frames each cycle
carries with CAN frame overhead and worst-case bit stuffing at the master's bit rate).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import threading
import time
import uuid
from pathlib import Path

import numpy as np

#: characters of the master's fault text shown with a row
FAULT_TEXT = 200
#: the square wave of each axis: amplitude [rad], period [s]
AMPLITUDE, PERIOD = math.pi, 1.0
#: largest start-up time [s]
STARTUP = 30.0
#: the master's supervision relaxed for a shared machine: the bench measures the cycle's
#: cost and timing, and a stall of this machine (tens to hundreds of ms here) would latch a
#: drive's TPDO-missing (10 SYNCs) or heartbeat (0.2 s) fault and take it out of the cycles
RELAXED = {"tpdo_missing_limit": 500, "heartbeat_timeout": 2.0, "sync_stall_periods": 1000}


def busy_ticks() -> tuple[int, int]:
    """(busy, total) jiffies of the whole machine (/proc/stat)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


def own_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def bus_load_line(n: int) -> str:
    import canopen

    from ptos_servo.canopen.busload import cycle_load, largest_fit
    from ptos_servo.canopen.settings import MasterSettings
    from ptos_sim.canopen import EDS_PATH

    od = canopen.import_od(str(EDS_PATH))
    s = MasterSettings()
    load = cycle_load(n, s, lambda i: len(od[i]))
    return (f"{load.frames:.2f} frames, {load.bits_nominal:.0f} bits ({load.bits_worst:.0f} worst "
            f"case) per cycle: {100 * load.load_nominal:.1f} % ({100 * load.load_worst:.1f} %) "
            f"of 1 Mbit/s at T = {s.T * 1e3:g} ms; fits up to {largest_fit(s, lambda i: len(od[i]))}")


def run_core(n: int, window: float) -> dict[str, float]:
    """N drives, the master and the axis group in this process."""
    from ptos_servo.canopen.master import CanopenMaster
    from ptos_servo.canopen.settings import MasterSettings, drive_specs
    from ptos_servo.core.params import PtosParams
    from ptos_servo.drive.axes import AxisGroup
    from ptos_servo.supervision import SupervisionParams
    from ptos_sim.canopen import EDS_PATH
    from ptos_sim.canopen.bus import EmulatedBus

    channel = f"bench-{uuid.uuid4().hex}"
    settings = MasterSettings(can_interface="virtual", can_channel=channel, emulate=True,
                              step_timeout=STARTUP, **RELAXED)
    joints = [f"j{i}" for i in range(1, n + 1)]
    params = PtosParams(input_delay=settings.T)  # the RPDO acts at the next SYNC
    group = AxisGroup(joints, params, SupervisionParams(), time.time())
    latencies: list[float] = []
    pairing = {"on_time": 0, "late": 0, "unknown": 0}
    lock = threading.Lock()
    start = [0.0]

    errors: list[str] = []

    def on_cycle(cycle) -> None:
        try:
            answer(cycle)
        except Exception as exc:  # in the bus's notifier thread: kept for the report
            if not errors:
                import traceback
                errors.append(traceback.format_exc())
            raise exc

    def answer(cycle) -> None:
        now = time.time()
        stamp = cycle.stamp_ns * 1e-9
        phase = math.floor((stamp - start[0]) / (PERIOD / 2))
        for joint in joints:
            group.loops[joint].setpoint(AMPLITUDE if phase % 2 == 0 else -AMPLITUDE, stamp)
        names = list(cycle.samples)
        outputs = group.on_message(names, [cycle.samples[j].position for j in names], stamp, now)
        how = master.command({j: out.u_applied for j, out in outputs}, cycle.stamp_ns)
        with lock:
            latencies.append(time.time() - stamp)
            pairing[how] += 1

    drives = EmulatedBus("virtual", channel, list(range(1, n + 1)))
    faults: list[str] = []

    def report(line: str) -> None:
        if line.startswith("FAULT") and len(faults) < 3:
            faults.append(line)

    master = CanopenMaster(settings, drive_specs(list(range(1, n + 1)), joints), EDS_PATH,
                           report=report, on_cycle=on_cycle)
    drives.start()
    try:
        start[0] = time.time()
        master.start()
        why = master.enable(timeout=STARTUP)
        if why is not None:
            return {"n": n, "failed": f"not enabled ({why}); {'; '.join(faults) or 'no fault'}"}
        time.sleep(0.5)
        with lock:
            latencies.clear()
            pairing.update(on_time=0, late=0, unknown=0)
        book = master.book
        syncs0, published0 = book.cycles, book.published
        cpu0, busy0, wall0, load0 = own_cpu(), busy_ticks(), time.monotonic(), os.getloadavg()[0]
        time.sleep(window)
        cpu1, busy1, wall1, load1 = own_cpu(), busy_ticks(), time.monotonic(), os.getloadavg()[0]
        syncs, published = book.cycles - syncs0, book.published - published0
        with lock:
            lat = np.array(latencies)
            counts = dict(pairing)
    finally:
        master.stop()
        drives.stop()
    if errors:
        raise RuntimeError(f"a cycle failed:\n{errors[0]}")
    span = wall1 - wall0
    commands = sum(counts.values())
    machine = (busy1[0] - busy0[0]) / max(1, busy1[1] - busy0[1]) * os.cpu_count()
    return {"n": n, "cpu_per_axis": (cpu1 - cpu0) / span / n, "cpu": (cpu1 - cpu0) / span,
            "syncs": syncs, "published": published, "commands": commands,
            "late": counts["late"] / commands if commands else math.nan,
            "unknown": counts["unknown"], "rate": syncs / span,
            "answered": commands / published if published else math.nan,
            "latency_p50": float(np.percentile(lat, 50)) if lat.size else math.nan,
            "latency_p99": float(np.percentile(lat, 99)) if lat.size else math.nan,
            "machine": machine, "load": (load0 + load1) / 2, "faults": "; ".join(faults)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drives", type=int, nargs="+", default=[1, 2, 4, 6])
    parser.add_argument("--window", type=float, default=10.0, help="measured wall time [s]")
    parser.add_argument("--mode", choices=("core", "ros"), default="core")
    args = parser.parse_args()
    context = None
    if args.mode == "ros":
        import rclpy

        from ptos_servo.processes import isolated_ros_environment

        os.environ.update(isolated_ros_environment())
        context = rclpy.Context()
        rclpy.init(context=context)
    print(f"mode {args.mode}, window {args.window} s, {os.cpu_count()} cores")
    print("| N | CPU per axis | CPU total | SYNC/s | cycles | commands | answered | late | "
          "latency p50 / p99 [ms] | machine busy [cores] | load | bus load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.drives:
        r = run_core(n, args.window) if args.mode == "core" else run_ros(n, args.window, context)
        if "failed" in r:
            print(f"| {n} | {r['failed']} | | | | | | | | {busy_ticks() and ''} | "
                  f"{os.getloadavg()[0]:.1f} | {bus_load_line(n)} |", flush=True)
            continue
        print(f"| {n} | {100 * r['cpu_per_axis']:.1f} % | {100 * r['cpu']:.1f} % | {r['rate']:.1f} | "
              f"{r['published']} | {r['commands']} | {100 * r['answered']:.2f} % | "
              f"{100 * r['late']:.2f} % | {1e3 * r['latency_p50']:.2f} / {1e3 * r['latency_p99']:.2f} | "
              f"{r['machine']:.2f} | {r['load']:.1f} | {bus_load_line(n)} |"
              + (f" master {100 * r['cpu_master']:.1f} %, controller {100 * r['cpu_controller']:.1f} %"
                 if "cpu_master" in r else "")
              + (f" faults: {r['faults'][:FAULT_TEXT]}" if r["faults"] else ""), flush=True)
    return 0


#: the master's cumulative /diagnostics counters (ptos_servo.canopen.health.master_status)
COUNTERS = ("cycles", "samples published", "commands on time", "commands late",
            "commands answering no sample")


class MasterDiagnostics:
    """The master's last /diagnostics counters (``ptos canopen``'s status)."""

    def __init__(self, context) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node("bench_canopen_diagnostics", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.counters: dict[str, int] | None = None
        self.level = 0
        self.message = ""
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_array, 100)

    def _on_array(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if all(k in values for k in COUNTERS):
                self.counters = {k: int(values[k]) for k in COUNTERS}
                self.level, self.message = status.level[0], status.message

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def run_ros(n: int, window: float, context=None) -> dict:
    """``ptos canopen`` (emulated drives in its process) and ``ptos axes-controller`` as two
    processes; every axis holds its position (the loops run at 500 Hz all the same)."""
    from bench_loop import cpu_seconds

    from ptos_servo.processes import ProcessGroup, isolated_ros_environment, ptos_argv

    ids = ", ".join(str(i) for i in range(1, n + 1))
    joints = ", ".join(f"j{i}" for i in range(1, n + 1))
    relaxed = [w for k, v in RELAXED.items() for w in ("-p", f"{k}:={v}")]
    master = ptos_argv("canopen", "--ros-args", *relaxed, "-p", "can_interface:=virtual",
                       "-p", "emulate:=true", "-p", f"node_ids:=[{ids}]",
                       "-p", f"joint_names:=[{joints}]", "-p", "T:=0.002")
    controller = ptos_argv("axes-controller", "--ros-args", "-p", f"joint_names:=[{joints}]",
                           "-p", "input_delay:=0.002")
    listener = MasterDiagnostics(context)
    log_dir = Path("runs") / f"bench_canopen-{n}"
    try:
        with ProcessGroup(log_dir=log_dir, env=isolated_ros_environment()) as group:
            children = {"master": group.start("master", master),
                        "controller": group.start("controller", controller)}
            deadline = time.monotonic() + STARTUP * 4
            while listener.counters is None or listener.counters["commands on time"] < 500:
                if time.monotonic() > deadline or any(not c.running for c in children.values()):
                    return {"n": n, "failed": f"no answered cycles (see {log_dir}): "
                                              f"{listener.message or 'no status'}"}
                listener.spin_for(0.2)
            listener.spin_for(1.2)
            first = dict(listener.counters)
            cpu0 = {k: cpu_seconds(c.popen.pid) for k, c in children.items()}
            busy0, wall0, load0 = busy_ticks(), time.monotonic(), os.getloadavg()[0]
            listener.spin_for(window)
            last = dict(listener.counters)
            wall = time.monotonic() - wall0
            busy1, load1 = busy_ticks(), os.getloadavg()[0]
            cpu = {k: (cpu_seconds(c.popen.pid) - cpu0[k]) / wall for k, c in children.items()}
    finally:
        listener.close()
    d = {k: last[k] - first[k] for k in COUNTERS}
    commands = d["commands on time"] + d["commands late"] + d["commands answering no sample"]
    machine = (busy1[0] - busy0[0]) / max(1, busy1[1] - busy0[1]) * os.cpu_count()
    span = window  # the counters' window (one status a second: the same length)
    return {"n": n, "cpu_per_axis": sum(cpu.values()) / n, "cpu": sum(cpu.values()),
            "cpu_master": cpu["master"], "cpu_controller": cpu["controller"],
            "syncs": d["cycles"], "published": d["samples published"], "commands": commands,
            "late": d["commands late"] / commands if commands else math.nan,
            "unknown": d["commands answering no sample"], "rate": d["cycles"] / span,
            "answered": commands / d["samples published"] if d["samples published"] else math.nan,
            "latency_p50": math.nan, "latency_p99": math.nan,
            "machine": machine, "load": (load0 + load1) / 2,
            "faults": "" if listener.level == 0 else listener.message}


if __name__ == "__main__":
    raise SystemExit(main())
