"""Run one node until SIGINT/SIGTERM, then let it send its last words and exit cleanly.

rclpy's own signal handler shuts the context down at the first Ctrl-C, after which nothing
can be published; a controller must still send a final 0 A command. So rclpy is initialised
without signal handlers, SIGINT/SIGTERM only set a flag, the executor spins until the flag
is set, and then the node's ``shutdown()`` runs while the context is still alive.

A node that must stop under control first (the controller's quick stop: brake to rest,
then 0 A) has ``request_stop()`` returning the longest time it may take [s] and
``stop_done()``; the executor keeps spinning until it is done or that time has passed,
and only then is ``shutdown()`` called.
"""

from __future__ import annotations

import signal
import sys
import time
from typing import Callable, Protocol, Sequence

from ptos_servo.errors import PtosError


class StoppableNode(Protocol):
    def shutdown(self) -> None:
        """Publish final messages (e.g. 0 A) and wait until they are delivered."""

    def destroy_node(self) -> None: ...


def _controlled_stop(node: StoppableNode, executor, ok: Callable[[], bool]) -> None:
    """Let a node with ``request_stop``/``stop_done`` finish its controlled stop (bounded)."""
    request = getattr(node, "request_stop", None)
    if request is None or not ok():
        return
    deadline = time.monotonic() + float(request())
    while ok() and not node.stop_done() and time.monotonic() < deadline:  # type: ignore[attr-defined]
        executor.spin_once(timeout_sec=0.01)


def spin_node(make_node: Callable[[], StoppableNode], ros_args: Sequence[str] = (),
              executor_kind: str = "single") -> int:
    """Create the node with ``make_node`` (after rclpy.init with ``--ros-args ROS_ARGS``)
    and spin it until SIGINT/SIGTERM.

    ``executor_kind``: ``single`` (SingleThreadedExecutor) or ``events``
    (rclpy.experimental.EventsExecutor). Returns the exit status (0 after a signal).
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop: list[int] = []

    def request_stop(signum: int, _frame: object) -> None:
        stop.append(signum)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=["ptos", "--ros-args", *ros_args] if ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        from rclpy.exceptions import InvalidParameterValueException, ParameterException

        try:
            node = make_node()
        except (PtosError, InvalidParameterValueException, ParameterException) as exc:
            # a start-up parameter outside its descriptor's range, or the dataclass's
            print(f"ptos: error: {exc}", file=sys.stderr)
            return 2
        if executor_kind == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)  # type: ignore[arg-type]  # a StoppableNode is an rclpy Node
        try:
            while not stop and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
            _controlled_stop(node, executor, rclpy.ok)
            node.shutdown()
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
        return 0
    finally:
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)

