"""Subscriptions whose callback also takes every message already waiting.

rclpy wakes an executor once per message, and a wake-up costs far more than a take: a node
that follows a 500 Hz topic (or two) on a loaded machine falls behind until the history
overflows, and then acts on old samples. A draining subscription hands the callback's
message and then everything else pending on the topic to ``on_message``, in order, in one
wake-up.
"""

from __future__ import annotations

from typing import Any, Callable


def take_pending(subscription: Any, on_message: Callable[[Any], None]) -> None:
    """Hand every message waiting in ``subscription`` (deserialised) to ``on_message``."""
    kind = subscription.msg_type
    with subscription.handle:
        while (taken := subscription.handle.take_message(kind, False)):
            on_message(taken[0])


def subscribe_draining(node: Any, kind: Any, topic: str, on_message: Callable[[Any], None],
                       qos: Any) -> Any:
    """``node.create_subscription`` of ``kind`` on ``topic`` with ``qos`` (a profile or a
    depth) whose callback passes its message and all pending ones to ``on_message``."""
    subscription: Any = None

    def callback(msg: Any) -> None:
        on_message(msg)
        take_pending(subscription, on_message)

    subscription = node.create_subscription(kind, topic, callback, qos)
    return subscription
