"""Drive states and published modes (values of ptos_msgs/ControllerState.mode).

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

from ptos_servo.core.controller import Mode

#: The PTOS law's modes (core) and the drive's own, as published in ControllerState.mode.
MODE_IDLE = int(Mode.IDLE)
MODE_PTOS = int(Mode.PTOS)
MODE_SPEED_REGULATION = int(Mode.SPEED_REGULATION)
MODE_HOLD = int(Mode.HOLD)
MODE_FAULT = int(Mode.FAULT)
MODE_QUICK_STOP = 5  # braking to rest under control (PTOS towards the stopping point)
MODE_DISABLED = 6  # after a quick stop: 0 A until reset_fault re-enables


class DriveState(enum.IntEnum):
    """State of the drive state machine (see the module docstring)."""

    NOT_READY = 0
    ENABLED = 1
    QUICK_STOP = 2
    DISABLED = 3
    FAULT = 4
