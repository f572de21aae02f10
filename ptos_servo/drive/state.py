"""Drive states, published modes (values of ptos_msgs/ControllerState.mode), the loop's output.

The state machine follows CiA 402 / IEC 61800-7 in the parts a position servo needs::

    NOT_READY --first valid sample--> ENABLED --quick_stop()--> QUICK_STOP --at rest--> DISABLED
        any state --fault--> FAULT (0 A, bits latched) --reset_fault(), cause gone--> ENABLED
        DISABLED --reset_fault()--> ENABLED (holding where the axis is)

NOT_READY waits for the encoder (0 A; after ``encoder_timeout`` from the start the
NO_ENCODER fault bit is shown, and it clears by itself at the first valid sample, as nothing
has moved yet). Every other fault latches.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from ptos_servo.core.modes import Mode
from ptos_servo.core.params import PtosParams

#: The PTOS law's modes (core) and the drive's own, as published in ControllerState.mode.
MODE_IDLE = int(Mode.IDLE)
MODE_PTOS = int(Mode.PTOS)
MODE_SPEED_REGULATION = int(Mode.SPEED_REGULATION)
MODE_HOLD = int(Mode.HOLD)
MODE_FAULT = int(Mode.FAULT)
MODE_QUICK_STOP = int(Mode.QUICK_STOP)
MODE_DISABLED = int(Mode.DISABLED)


class DriveState(enum.IntEnum):
    """State of the drive state machine (see the module docstring)."""

    NOT_READY = 0
    ENABLED = 1
    QUICK_STOP = 2
    DISABLED = 3
    FAULT = 4


def stopping_distance(v: float, params: PtosParams) -> float:
    """|e| at which the PTOS profile (4) asks for speed v >= 0 [rad/s], i.e. f_p^-1(v) [rad]:
    the point the PTOS law brakes to (at alpha u_max on its curve) from speed v.

    (k2/k1) v in the linear zone (v <= (k1/k2) y_l), else (v + J_p)^2 / (2 b alpha u_max),
    about v^2 / (2 b alpha u_max) at speed.
    """
    linear = params.k1 / params.k2
    if v <= linear * params.y_l:
        return v / linear
    return (v + params.J_p) ** 2 / (2.0 * params.b * params.alpha * params.u_max)


def stopping_point(y: float, v: float, params: PtosParams) -> float:
    """Where the PTOS law brings an axis at y [rad] moving at v [rad/s] to rest on its
    braking curve: y + sign(v) stopping_distance(|v|) [rad] (quick stop, a halt)."""
    return y + math.copysign(stopping_distance(abs(v), params), v)


class LoopOutput(NamedTuple):
    """What to publish for one cycle (SI units)."""

    u_applied: float  # the current command [A]
    u_unsaturated: float  # the law before saturation [A]
    e: float  # r - y [rad]
    v_hat: float  # [rad/s]
    d_hat: float  # [A]
    mode: int  # ControllerState.mode
    fault_bits: int  # ControllerState.fault_bits (latched)
    setpoint: float  # r [rad], NaN without one
    position: float  # y [rad] (NaN without a sample)
    command: bool  # publish an iq_command too (False: controller_state only)
