"""Which joint of an encoder ``sensor_msgs/JointState`` is the axis (pure, no rclpy).

A JointState driver (``/joint_states``) often publishes several joints. The controller's
``joint_name`` parameter (:class:`EncoderInput`) selects the axis by name:

* ``joint_name`` empty (default): ``position[0]`` -- the only joint, or the first (one log
  line says which, when the message names several); an empty ``position`` is a non-finite
  sample (NaN): ``FAULT_ENCODER_NONFINITE``;
* ``joint_name`` set: the position of that name. A message without it (or whose
  ``position`` is shorter than its ``name``) is **no sample**: the loop never sees it, so
  a driver that stops sending the joint ends in the encoder timeout (latched, 0 A) exactly
  as silence does -- an absent joint is never taken for a valid reading. Each such message
  is counted and logged as an error, rate-limited.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from ptos_servo.drive.ratelimit import RateLimitedLog
from ptos_servo.validation import spec_field, validate_fields


@dataclass(frozen=True)
class EncoderInput:
    """How the controller reads its encoder topic."""

    joint_name: str = spec_field(
        "", "joint of the encoder JointState that is the axis; empty: the only or first joint. "
        "A message without the named joint is no sample (encoder timeout if it persists)",
        read_only=True)

    def __post_init__(self) -> None:
        validate_fields(self)


class JointSelector:
    """The axis position of each encoder message.

    Args:
        joint: the joint name ("" = the only or first joint).
        log: where the rate-limited error lines go.
    """

    def __init__(self, joint: str, log: RateLimitedLog) -> None:
        self.joint = joint
        self._log = log
        self._index: int | None = None  # where the joint was in the last message
        self._told_first = False
        self.missing = 0  # messages without the joint, since the start

    def position(self, names: Sequence[str], positions: Sequence[float], now: float) -> float | None:
        """The axis position y [rad] of a message received at ``now`` [s], or None when the
        message has no sample of the joint (counted in :attr:`missing`, logged)."""
        joint = self.joint
        if not joint:
            if len(names) > 1 and not self._told_first:
                self._told_first = True
                self._log.logger.info(
                    f"encoder: {len(names)} joints in the message; using the first, '{names[0]}' "
                    "(set joint_name to choose)")
            return float(positions[0]) if len(positions) else math.nan
        i = self._index
        if i is None or i >= len(names) or names[i] != joint:
            i = self._index = _find(names, joint)
        if i is not None and i < len(positions):
            return float(positions[i])
        self.missing += 1
        why = "has no position for it" if i is not None else f"names {list(names)[:8]}"
        self._log.say("joint", "error",
                      f"encoder message without joint '{joint}' ({why}): no sample", now)
        return None


def _find(names: Sequence[str], joint: str) -> int | None:
    for i, name in enumerate(names):
        if name == joint:
            return i
    return None
