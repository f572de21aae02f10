"""The published modes of the controller: the values of ptos_msgs/ControllerState.mode.

The one definition of the mode numbers in the package (a test holds each equal to the
message's ``MODE_<NAME>`` constant). The PTOS law (:mod:`ptos_servo.core.controller`) yields
IDLE, PTOS, SPEED_REGULATION and HOLD; the drive (:mod:`ptos_servo.drive.state`) adds FAULT,
QUICK_STOP and DISABLED.
"""

from __future__ import annotations

import enum


class Mode(enum.IntEnum):
    """ControllerState.mode: which law, or which drive state, produced the command."""

    IDLE = 0  # no set-point yet and hold_on_start false: 0 A
    PTOS = 1  # PTOS law (11), outside the linear zone
    SPEED_REGULATION = 2  # speed-regulation law (21), |v_hat| held at v_max
    HOLD = 3  # PTOS law inside its linear zone (|e| <= y_l): settling / holding
    FAULT = 4  # a fault is latched: 0 A until reset_fault
    QUICK_STOP = 5  # braking to rest under control (PTOS towards the stopping point)
    DISABLED = 6  # after a quick stop: 0 A until reset_fault re-enables
