"""SIGINT/SIGTERM as a stop request, so that a node can close its outputs cleanly.

rclpy's own handler is disabled (``SignalHandlerOptions.NO``) by :func:`init_without_signals`:
it would shut the context down before the recorder has written its bag.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


def stop_event_on_signals() -> threading.Event:
    """An Event set by SIGINT or SIGTERM (installed now, in the main thread)."""
    stop = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def init_without_signals() -> Any:
    """``rclpy.init`` without rclpy's signal handlers; returns the rclpy module."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy
