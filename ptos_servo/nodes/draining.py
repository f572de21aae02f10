"""Subscriptions whose callback also takes every message already waiting.

rclpy wakes an executor once per message, and a wake-up costs far more than a take: a node
that follows a 500 Hz topic (or two) on a loaded machine falls behind until the history
overflows, and then acts on old samples. A draining subscription hands the callback's
message and then everything else pending on the topic to ``on_message(msg, info)``, in
order, in one wake-up (``info``: rclpy's message info, ``source_timestamp`` and
``received_timestamp`` [ns]). A node that drains one topic may meanwhile leave another
waiting: receive times of two topics can be apart by the length of a burst, their writers'
source timestamps are not.
"""

from __future__ import annotations

from typing import Any, Callable

OnMessage = Callable[[Any, dict], None]


def take_pending(subscription: Any, on_message: OnMessage, raw: bool = False) -> None:
    """Hand every message waiting in ``subscription`` to ``on_message(msg, info)``:
    deserialised, or its serialized bytes with ``raw``."""
    kind = subscription.msg_type
    with subscription.handle:
        while (taken := subscription.handle.take_message(kind, raw)):
            on_message(taken[0], taken[1])


def subscribe_draining(node: Any, kind: Any, topic: str, on_message: OnMessage, qos: Any) -> Any:
    """``node.create_subscription`` of ``kind`` on ``topic`` with ``qos`` (a profile or a
    depth) whose callback passes its message and all pending ones to ``on_message``."""
    subscription: Any = None

    def callback(msg: Any, info: dict) -> None:
        on_message(msg, info)
        take_pending(subscription, on_message)

    # rclpy passes the message info to a callback of two parameters (its annotation names
    # only the one-parameter form)
    with_info: Any = callback
    subscription = node.create_subscription(kind, topic, with_info, qos)
    return subscription
