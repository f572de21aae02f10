"""``ptos record OUT [--topics ...]``: record topics to a rosbag2-compatible MCAP bag.

SIGINT or SIGTERM closes the bag (summary, index, metadata.yaml) and exits 0. ``--expect
TOPIC=N ...`` with ``--notify-fd FD``: once the bag holds at least N messages of every such
topic, one line ``complete`` is written to the inherited file descriptor FD, which is then
closed (``ptos run`` waits on it for a lockstep loop's known samples). From Python, a
recording beside a run is :class:`RecordProcess` (a child of a ProcessGroup) or, in-process,
:class:`ptos_servo.nodes.recorder.RecorderNode` added to the caller's executor.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Mapping

from ptos_servo.cli.arguments import topic_count

if TYPE_CHECKING:
    from ptos_servo.processes import ProcessGroup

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
    parser.add_argument("--expect", nargs="+", type=topic_count, default=[], metavar="TOPIC=N",
                        help="with --notify-fd: the messages per topic to report once held")
    parser.add_argument("--notify-fd", type=int, metavar="FD",
                        help="inherited file descriptor to write 'complete' to once the bag "
                             "holds every --expect count (then closed)")
    parser.set_defaults(handler=run)


def notifier(fd: int):  # noqa: ANN201 - a callable
    """``on_complete`` of the recorder: one line on ``fd``, then ``fd`` closed."""
    def notify() -> None:
        with os.fdopen(fd, "w") as stream:
            stream.write("complete\n")

    return notify


def run(args: argparse.Namespace) -> int:
    from ptos_servo.nodes.runtime import init_ros, make_executor, spin_until, stop_requested

    with stop_requested() as stop:  # first: a SIGINT from now on closes the bag cleanly
        from ptos_servo.bag.writer import BagWriter

        writer = BagWriter(args.out, compression=args.compression, max_bag_size=args.max_bag_size,
                           max_bag_duration=args.max_bag_duration)
        rclpy = init_ros()
        from ptos_servo.nodes.recorder import RecorderNode

        node = RecorderNode(writer, args.topics, expect=dict(args.expect),
                            on_complete=None if args.notify_fd is None else notifier(args.notify_fd))
        # the SingleThreadedExecutor: the recorder's generic (serialised) subscriptions and
        # its close are what the bag tests exercise; the experimental EventsExecutor is the
        # loop nodes' default
        executor = make_executor("single")
        executor.add_node(node)
        print(f"{READY_LINE} {args.out}", flush=True)
        if args.duration > 0:
            threading.Timer(args.duration, stop.set).start()
        try:
            spin_until(executor, stop.is_set)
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
    """``ptos record`` as a child of a :class:`~ptos_servo.processes.ProcessGroup`: start,
    :meth:`wait_ready`, :meth:`stop` (SIGINT: the bag is closed).

    The child runs ``ptos record OUT [--topics ...] EXTRA_ARGS`` with the workspace paths
    and ``env`` (default: this process's; ROS_DOMAIN_ID etc.), in ``group`` (default: its
    own). Its output (stdout and stderr) is collected line by line in :attr:`lines`. Use as
    a context manager: the child is stopped on exit (SIGINT, then SIGTERM, then SIGKILL).
    """

    def __init__(self, out: str | Path, topics: Iterable[str] | None = None, *,
                 extra_args: Iterable[str] = (), env: Mapping[str, str] | None = None,
                 group: ProcessGroup | None = None):
        from ptos_servo.processes import ProcessGroup, ptos_argv, ros_environment

        args = ["record", str(out), *extra_args]
        if topics is not None:
            args += ["--topics", *topics]
        self.group = group if group is not None else ProcessGroup(env=ros_environment(env))
        self.out = Path(out)
        self.lines: list[str] = []
        self._ready = threading.Event()
        self.child = self.group.start("recorder", ptos_argv(*args), stdout=subprocess.PIPE)
        self.process = self.child.popen
        self._reader = threading.Thread(target=self._read_output, daemon=True)
        self._reader.start()

    def _read_output(self) -> None:
        assert self.process.stdout is not None
        for raw in self.process.stdout:
            line = raw.decode(errors="replace").rstrip("\n")
            self.lines.append(line)
            if line.startswith(READY_LINE):
                self._ready.set()
        self._ready.set()  # exited: do not make wait_ready wait for nothing

    def wait_ready(self, timeout: float = 30.0) -> None:
        """Block until the recorder subscribes to the graph; RuntimeError if it died."""
        if not self._ready.wait(timeout) or self.process.poll() is not None:
            raise RuntimeError("ptos record did not start:\n" + "\n".join(self.lines))

    def stop(self, timeout: float = 30.0) -> int:
        """SIGINT (once its handler is in place), wait for the bag to be closed; returns the
        exit status (0 = clean)."""
        if self.process.poll() is None:
            self._ready.wait(timeout)
        status = self.group.stop(self.child, timeout)
        self._reader.join(timeout)
        return status if status is not None else -1

    def __enter__(self) -> RecordProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
