"""What a set-point driver sees of the drive: its controller_state (ptos_msgs/ControllerState).

A realtime driver (``ptos setpoint``, ``ptos replay`` in ``ptos run``) must not play its
schedule into a drive that does not act on it yet: the controller subscribes ``setpoint``
before its first encoder sample, and on a loaded machine the loop may start seconds after
that (the controller publishes the NO_ENCODER fault meanwhile). A schedule started on the
subscription alone can be played out before the first sample (no move at all), or have a
target taken late by a stalled controller (the run ends inside the last move).
:class:`ControllerWatch` gives the events to wait for instead:

* :func:`answering` -- the drive answers encoder samples: ENABLED (mode IDLE, PTOS,
  SPEED_REGULATION or HOLD) with a measured position, so a set-point now is acted on;
* :func:`in_use` -- the drive reports a published target as its set-point.

The watch's reader lives on a node of its own that no executor spins and keeps only the
latest message: the driver takes it when it asks (:meth:`ControllerWatch.poll`), so the
500 Hz topic costs it no Python callback per message, and a process that spins no executor
(the replayer) can use it as well.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable

from ptos_servo.drive.state import MODE_HOLD, MODE_IDLE, MODE_PTOS, MODE_SPEED_REGULATION

#: ControllerState.mode of a drive that acts on set-points and answers encoder samples.
ANSWERING_MODES: tuple[int, ...] = (MODE_IDLE, MODE_PTOS, MODE_SPEED_REGULATION, MODE_HOLD)


def answering(state: Any) -> bool:
    """True when ``state`` (a ControllerState) comes from an enabled drive answering a sample."""
    return state.mode in ANSWERING_MODES and math.isfinite(state.position)


def in_use(state: Any, target: float, before: float | None) -> bool:
    """True when ``state`` shows the drive using ``target`` [rad] published while it reported
    ``before`` [rad] (None: nothing yet): its set-point is the target, or changed from
    ``before`` (the drive clamps a target outside its soft limits to the nearer one)."""
    r = state.setpoint
    return r == target or (before is not None and math.isfinite(r) and r != before)


class ControllerWatch:
    """The latest controller_state of ``node``'s namespace, and bounded waits on it."""

    def __init__(self, node: Any, topic: str = "controller_state") -> None:
        from ptos_msgs.msg import ControllerState
        from rclpy.node import Node

        self._type = ControllerState
        self.latest: Any = None
        self._inbox = Node(f"{node.get_name()}_controller_watch", namespace=node.get_namespace(),
                           context=node.context, use_global_arguments=False,
                           enable_rosout=False, start_parameter_services=False)
        self._subscription = self._inbox.create_subscription(
            ControllerState, node.resolve_topic_name(topic), lambda _msg: None, 1)

    def poll(self) -> Any:
        """Take every message waiting in the reader; the latest one (None before any)."""
        handle = self._subscription.handle
        with handle:
            while (taken := handle.take_message(self._type, False)) is not None:
                self.latest = taken[0]
        return self.latest

    def wait(self, condition: Callable[[Any], bool], timeout: float,
             stop: threading.Event | None = None, period: float = 0.002) -> bool:
        """Poll until the latest state satisfies ``condition``; False after ``timeout`` [s]
        or when ``stop`` is set."""
        deadline = time.monotonic() + timeout
        while True:
            state = self.poll()
            if state is not None and condition(state):
                return True
            if time.monotonic() > deadline or (stop is not None and stop.is_set()):
                return False
            time.sleep(period)

    def describe(self) -> str:
        """The latest state in a few words, for a message (mode, fault bits)."""
        state = self.latest
        if state is None:
            return "no controller_state received"
        return f"controller mode {state.mode}, fault bits {state.fault_bits}"

    def close(self) -> None:
        """Drop the subscription and its node."""
        self._inbox.destroy_node()
