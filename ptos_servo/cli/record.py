"""``ptos record OUT [--topics ...]``: record topics to a rosbag2-compatible MCAP bag.

SIGINT or SIGTERM closes the bag (summary, index, metadata.yaml) and exits 0. From Python, a
recording beside a run is :class:`RecordProcess` (a subprocess) or, in-process,
:class:`ptos_servo.nodes.recorder.RecorderNode` added to the caller's executor.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Iterable

READY_LINE = "ptos record: recording to"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("record", help="record topics to an MCAP bag (rosbag2 layout)")
    parser.add_argument("out", type=Path, help="bag directory to create (must not exist)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="topics to record (default: every topic, also ones appearing later)")
    parser.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                        help="split into OUT_<n>.mcap files of about this size (0: no split)")
    parser.add_argument("--max-bag-duration", type=float, default=0.0, metavar="S",
                        help="split after this many seconds of messages per file (0: no split)")
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                        help="MCAP chunk compression (default zstd)")
    parser.add_argument("--duration", type=float, default=0.0, metavar="S",
                        help="stop after S seconds (0: until SIGINT/SIGTERM)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ptos_servo.nodes.signals import init_without_signals, stop_event_on_signals

    stop = stop_event_on_signals()  # first: a SIGINT from now on closes the bag cleanly
    from ptos_servo.bag.writer import BagWriter

    writer = BagWriter(args.out, compression=args.compression, max_bag_size=args.max_bag_size,
                       max_bag_duration=args.max_bag_duration)
    rclpy = init_without_signals()
    from rclpy.executors import SingleThreadedExecutor

    from ptos_servo.nodes.recorder import RecorderNode

    node = RecorderNode(writer, args.topics)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print(f"{READY_LINE} {args.out}", flush=True)
    if args.duration > 0:
        threading.Timer(args.duration, stop.set).start()
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        metadata = node.close()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    counts = ", ".join(f"{t.name}: {t.message_count}" for t in metadata.topics) or "no topics"
    print(f"ptos record: wrote {metadata.message_count} messages to {args.out} ({counts})",
          flush=True)
    return 0


class RecordProcess:
    """``ptos record`` as a subprocess: start, :meth:`wait_ready`, :meth:`stop` (SIGINT).

    The child runs ``python -m ptos_servo.cli.main record`` with the workspace environment
    (ROS_DOMAIN_ID etc. from ``env``, default this process's). Use as a context manager: the
    child is stopped on exit, and killed if it does not exit within the timeout.
    """

    def __init__(self, out: str | Path, topics: Iterable[str] | None = None, *,
                 extra_args: Iterable[str] = (), env: dict[str, str] | None = None):
        from ptos_servo.workspace import GUARD_VARIABLE, install_base, workspace_environment

        command = [sys.executable, "-m", "ptos_servo.cli.main", "record", str(out), *extra_args]
        if topics is not None:
            command += ["--topics", *topics]
        child_env = workspace_environment(install_base(), dict(os.environ if env is None else env))
        child_env[GUARD_VARIABLE] = str(install_base())
        self.out = Path(out)
        self.lines: list[str] = []
        self._ready = threading.Event()
        self.process = subprocess.Popen(command, env=child_env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
        self._reader = threading.Thread(target=self._read_output, daemon=True)
        self._reader.start()

    def _read_output(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))
            if line.startswith(READY_LINE):
                self._ready.set()
        self._ready.set()  # exited: do not make wait_ready wait for nothing

    def wait_ready(self, timeout: float = 30.0) -> None:
        """Block until the recorder subscribes to the graph; RuntimeError if it died."""
        if not self._ready.wait(timeout) or self.process.poll() is not None:
            raise RuntimeError("ptos record did not start:\n" + "\n".join(self.lines))

    def stop(self, timeout: float = 30.0) -> int:
        """SIGINT, wait for the bag to be closed; returns the exit status (0 = clean)."""
        if self.process.poll() is None:
            self._ready.wait(timeout)
            self.process.send_signal(signal.SIGINT)
        try:
            status = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            status = self.process.wait()
        self._reader.join(timeout)
        return status

    def __enter__(self) -> RecordProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
