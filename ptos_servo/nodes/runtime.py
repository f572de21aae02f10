"""How every ``ptos`` process runs its rclpy node(s): one signal path, one executor default.

rclpy's own signal handler shuts the context down at the first Ctrl-C, after which nothing
can be published; a controller must still send a final 0 A command, the recorder must
still write its bag. So rclpy is initialised without signal handlers (:func:`init_ros`),
SIGINT/SIGTERM only set an event (:func:`stop_requested`), the executor spins until it is
set, and then the node's last words run while the context is still alive.

:func:`spin_node` is that for a node with ``shutdown()`` (controller, simulator): a node
that must stop under control first (the controller's quick stop: brake to rest, then 0 A)
has ``request_stop()`` returning the longest time it may take [s] and ``stop_done()``;
the executor keeps spinning until it is done or that time has passed, and only then is
``shutdown()`` called. ``ptos record`` and ``ptos replay`` use the same pieces.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Protocol, Sequence

from ptos_servo.errors import PtosError

#: The rclpy executors a node can spin in: rclpy.experimental.EventsExecutor (events in
#: arrival order, about half the CPU and latency) and SingleThreadedExecutor.
EXECUTORS: tuple[str, ...] = ("events", "single")
#: The executor of every node unless asked otherwise (``--executor``).
DEFAULT_EXECUTOR = "events"


class StoppableNode(Protocol):
    def shutdown(self) -> None:
        """Publish final messages (e.g. 0 A) and wait until they are delivered."""

    def destroy_node(self) -> None: ...


@contextmanager
def stop_requested() -> Iterator[threading.Event]:
    """An Event that SIGINT or SIGTERM sets (handlers installed now, in the main thread,
    and the previous ones restored on leaving the block)."""
    stop = threading.Event()

    def handler(_signum: int, _frame: object) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def init_ros(ros_args: Sequence[str] = ()) -> Any:
    """``rclpy.init`` (with ``--ros-args ROS_ARGS``) without rclpy's signal handlers; returns
    the rclpy module."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=["ptos", "--ros-args", *ros_args] if ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def make_executor(kind: str = DEFAULT_EXECUTOR) -> Any:
    """The rclpy executor named ``kind`` (one of :data:`EXECUTORS`)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    raise ValueError(f"executor {kind!r}: choose from {EXECUTORS}")


#: wall time [s] without an answer after which a service request is sent again.
#: rmw_fastrtps drops a service response when the server has not yet matched the client's
#: response reader 100 ms after the request came (ros2/rmw_fastrtps#842: the two topics of
#: a service are discovered independently), which a client started a moment ago on a loaded
#: machine meets. Only requests that are safe to repeat are sent again (:func:`answered`).
RESEND = 5.0


def spin_until(executor: Any, done: Callable[[], bool], period: float = 0.1,
               timeout: float = math.inf) -> bool:
    """Spin ``executor`` until ``done()`` (checked at least every ``period`` [s]) or
    ``timeout`` [s] of wall time has passed; whether ``done()``."""
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() >= deadline:
            return False
        executor.spin_once(timeout_sec=min(period, max(deadline - time.monotonic(), 0.0)))
    return True


def resend_until_answered(executor: Any, send: Callable[[], Any], wait: float, *,
                          interrupted: Callable[[], bool] = lambda: False,
                          again: Callable[[], bool] = lambda: True) -> list[Any]:
    """Send a request with ``send()`` (returns its Future) and spin ``executor`` until one of
    those sent is answered, for at most ``wait`` [s]: after each :data:`RESEND` s without an
    answer ``again()`` is asked whether to send it again (False: stop waiting, e.g. the
    caller learned the outcome otherwise; it may also report the resend). ``interrupted()``
    ends the wait at once, before the first request too. Returns the Futures sent, in order."""
    sent: list[Any] = []
    deadline = time.monotonic() + wait
    while not interrupted() and time.monotonic() < deadline:
        if sent and not again():
            break
        sent.append(send())
        if spin_until(executor, lambda: interrupted() or any(f.done() for f in sent), period=0.05,
                      timeout=min(RESEND, max(0.0, deadline - time.monotonic()))):
            break
    return sent


def answered(executor: Any, send: Callable[[], Any], wait: float,
             interrupted: Callable[[], bool] = lambda: False) -> Any | None:
    """Send a request that is safe to repeat with ``send()`` (returns its Future) and spin
    ``executor`` until it is answered, sending it again every :data:`RESEND` s without an
    answer; the answered Future, or None after ``wait`` [s] or once ``interrupted()``."""
    sent = resend_until_answered(executor, send, wait, interrupted=interrupted)
    return next((f for f in sent if f.done()), None)


def _controlled_stop(node: StoppableNode, executor: Any, ok: Callable[[], bool]) -> None:
    """Let a node with ``request_stop``/``stop_done`` finish its controlled stop (bounded)."""
    request = getattr(node, "request_stop", None)
    if request is None or not ok():
        return
    spin_until(executor, lambda: not ok() or node.stop_done(),  # type: ignore[attr-defined]
               period=0.01, timeout=float(request()))


def spin_node(make_node: Callable[[], StoppableNode], ros_args: Sequence[str] = (),
              executor_kind: str = DEFAULT_EXECUTOR) -> int:
    """Create the node with ``make_node`` (after rclpy.init with ``--ros-args ROS_ARGS``)
    and spin it in the ``executor_kind`` executor (:data:`EXECUTORS`) until SIGINT/SIGTERM;
    then its controlled stop, if it has one, and its ``shutdown()``.

    Returns the exit status: 0 after a signal, 2 when a start-up parameter is refused.
    """
    with stop_requested() as stop:
        rclpy = init_ros(ros_args)
        try:
            from rclpy.exceptions import InvalidParameterValueException, ParameterException

            try:
                node = make_node()
            except (PtosError, InvalidParameterValueException, ParameterException) as exc:
                # a start-up parameter outside its descriptor's range, or the dataclass's
                print(f"ptos: error: {exc}", file=sys.stderr)
                return 2
            executor = make_executor(executor_kind)
            executor.add_node(node)
            try:
                spin_until(executor, lambda: stop.is_set() or not rclpy.ok())
                _controlled_stop(node, executor, rclpy.ok)
                node.shutdown()
            finally:
                executor.shutdown(timeout_sec=1.0)
                node.destroy_node()
            return 0
        finally:
            rclpy.try_shutdown()
