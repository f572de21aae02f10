"""Drive a managed node's lifecycle from outside: ``ptos lifecycle`` and ``ptos run --managed``.

The standard ``lifecycle_msgs`` services every managed node has (``<node>/change_state``,
``<node>/get_state``, ``<node>/get_available_transitions``), as ``ros2 lifecycle set|get``
call them. Every wait is bounded (discovery on a loaded machine takes seconds).
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Sequence

from ptos_servo.errors import UserError

#: Transitions by label (lifecycle_msgs/Transition), as ``ros2 lifecycle set`` names them.
TRANSITIONS: tuple[str, ...] = ("configure", "activate", "deactivate", "cleanup", "shutdown")
#: The primary state each transition ends in when it succeeds (lifecycle_msgs/State labels).
DESTINATIONS: dict[str, str] = {"configure": "inactive", "activate": "active",
                                "deactivate": "inactive", "cleanup": "unconfigured",
                                "shutdown": "finalized"}


class LifecycleClient:
    """Clients of one managed node's lifecycle services: on a private rclpy context, or on
    a caller's ``node`` spun by its ``executor`` (e.g. the test probe, whose subscriptions
    keep recording while a transition runs).

    Args:
        target: the node's fully qualified name, e.g. ``/controller`` or ``/axis1/controller``.
        timeout: the longest wait for a service or a response [s].
        node, executor: the caller's node and the executor spinning it (both or neither).
    """

    def __init__(self, target: str, timeout: float = 30.0, node: Any = None,
                 executor: Any = None) -> None:
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

        self.target = target if target.startswith("/") else f"/{target}"
        self.timeout = timeout
        self._context: Any = None
        if node is None:
            import rclpy
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.signals import SignalHandlerOptions

            self._context = rclpy.Context()
            rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
            node = rclpy.create_node(f"ptos_lifecycle_{os.getpid()}", context=self._context,
                                     start_parameter_services=False)
            executor = SingleThreadedExecutor(context=self._context)
            executor.add_node(node)
        self._node, self._executor = node, executor
        self._change = self._node.create_client(ChangeState, f"{self.target}/change_state")
        self._get = self._node.create_client(GetState, f"{self.target}/get_state")
        self._available = self._node.create_client(
            GetAvailableTransitions, f"{self.target}/get_available_transitions")

    def _ready(self, client: Any) -> float:
        """Wait (bounded) until ``client``'s service is there; the deadline of the call."""
        from ptos_servo.nodes.runtime import spin_until

        deadline = time.monotonic() + self.timeout
        if not spin_until(self._executor, client.service_is_ready, period=0.05,
                          timeout=self.timeout):
            raise UserError(f"{client.srv_name}: no such service within {self.timeout} s "
                            "(is the node running and managed?)")
        return deadline

    def _call(self, client: Any, request: Any) -> Any:
        """The response to a request that is safe to repeat (sent again when unanswered:
        :func:`ptos_servo.nodes.runtime.answered`)."""
        from ptos_servo.nodes.runtime import answered

        deadline = self._ready(client)
        future = answered(self._executor, lambda: client.call_async(request),
                          max(0.0, deadline - time.monotonic()))
        if future is None:
            raise UserError(f"{client.srv_name}: no response within {self.timeout} s")
        return future.result()

    def state(self) -> str:
        """The node's lifecycle state label (unconfigured, inactive, active, finalized)."""
        from lifecycle_msgs.srv import GetState

        return self._call(self._get, GetState.Request()).current_state.label

    def available(self) -> list[str]:
        """Labels of the transitions possible from the present state."""
        from lifecycle_msgs.srv import GetAvailableTransitions

        response = self._call(self._available, GetAvailableTransitions.Request())
        return [t.transition.label for t in response.available_transitions]

    def change(self, transition: str) -> bool:
        """Trigger ``transition`` (a label of :data:`TRANSITIONS`); True when it succeeded.

        A change is not safe to repeat blindly: without a response in RESEND s the node's
        state is asked; in the transition's destination the transition was made (its response
        lost), else the request is sent again; a repeat refused because the first one had
        been taken meanwhile still ends in the destination, which is what counts."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        from ptos_servo.nodes.runtime import resend_until_answered

        goal = DESTINATIONS[transition]
        request = ChangeState.Request(transition=Transition(label=transition))
        deadline = self._ready(self._change)
        made: list[bool] = []

        def again() -> bool:  # no response yet: made (the response lost), or send again
            if self.state() == goal:
                made.append(True)
                return False
            return True

        sent = resend_until_answered(self._executor, lambda: self._change.call_async(request),
                                     max(0.0, deadline - time.monotonic()), again=again)
        if made:
            return True
        responses = [f.result() for f in sent if f.done()]
        if not responses:
            if self.state() == goal:  # the last response lost at the deadline
                return True
            raise UserError(f"{self._change.srv_name}: no response within {self.timeout} s")
        if any(r.success for r in responses):
            return True
        return len(sent) > 1 and self.state() == goal

    def close(self) -> None:
        """Destroy the clients (and the private context with its node, if one was made)."""
        if self._context is None:
            for client in (self._change, self._get, self._available):
                self._node.destroy_client(client)
            return
        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()
        self._context.try_shutdown()

    def __enter__(self) -> "LifecycleClient":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def drive(target: str, transitions: Sequence[str], report: Callable[[str], None],
          timeout: float = 30.0) -> bool:
    """Trigger ``transitions`` on ``target`` in order, reporting each
    (``/controller: configure -> inactive``); stops at the first that fails (reported with
    the state the node stayed in) and returns False, else True."""
    unknown = [t for t in transitions if t not in TRANSITIONS]
    if unknown:
        raise UserError(f"unknown transition {unknown[0]!r}: choose from {', '.join(TRANSITIONS)}")
    with LifecycleClient(target, timeout) as client:
        for transition in transitions:
            before = client.state()
            ok = client.change(transition)
            after = client.state()
            if not ok:
                report(f"{client.target}: {transition} FAILED in state {before}, stays {after} "
                       "(the node's log says why)")
                return False
            report(f"{client.target}: {transition}: {before} -> {after}")
    return True
