"""What the servo drive may do in each ROS 2 lifecycle state (pure, no rclpy).

The controller node is a managed node (``rclpy.lifecycle``); its primary states map onto a
CiA 402 drive as follows::

    unconfigured  no control loop (parameters may be invalid, no observer)      no torque
    inactive      loop built and fed (observer tracks, faults latch) -- "switched on"
    active        servo on: the PTOS law commands i_q* -- "operation enabled"
    finalized     nothing is published any more                                  no torque

Outside ``active`` the drive produces no torque: every output is gated by
:meth:`LifecycleGate.gate` to 0 A (mode DISABLED, or FAULT when a fault is latched, so a
ROS system sees the axis is disabled). Whether an ``iq_command`` is published at all
depends on the axis' history: a drive that was never operation-enabled sends **no**
command (the simulator's holding brake stays on, as a real drive keeps its brake until
servo-on; a 0 A command would release it and let a load turn the axis); once the servo
has been on (the brake is released), every sample is answered with an explicit 0 A so
the motor's command watchdog sees a live, safe reference. Set-points are only taken while
``active``: nothing moves on activation without a new one (the axis holds where it is).

Currents [A], positions [rad].
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ptos_servo.drive.state import MODE_DISABLED, MODE_FAULT, DriveState, LoopOutput
from ptos_servo.validation import spec_field, validate_fields


class Phase(enum.IntEnum):
    """The lifecycle's primary states (lifecycle_msgs/State ids)."""

    UNCONFIGURED = 1
    INACTIVE = 2
    ACTIVE = 3
    FINALIZED = 4


@dataclass(frozen=True)
class LifecycleParams:
    """Lifecycle parameters of the controller node."""

    autostart: bool = spec_field(
        True, "true: configure and activate at start (a bare `ros2 run` servos on); "
        "false: start unconfigured and wait for the lifecycle transitions", read_only=True)
    last_words_timeout: float = spec_field(
        0.5, "how long the last words (0 A at shutdown) wait until every subscriber has "
        "acknowledged everything iq_command and controller_state carried (a sample a "
        "subscriber lost is sent again at the writer's next heartbeat, every 3 s)", "s",
        low=0.0, high=60.0, read_only=True)

    def __post_init__(self) -> None:
        validate_fields(self)


class LifecycleGate:
    """The lifecycle phase and what it lets through (see the module docstring)."""

    def __init__(self) -> None:
        self.phase = Phase.UNCONFIGURED
        self.released = False  # the servo was on once (the holding brake is released)

    def move_to(self, phase: Phase) -> None:
        """Enter ``phase`` (the node calls this when a transition succeeded)."""
        self.phase = phase
        if phase is Phase.ACTIVE:
            self.released = True

    @property
    def drives(self) -> bool:
        """True when the loop's currents reach the motor (``active``)."""
        return self.phase is Phase.ACTIVE

    @property
    def takes_setpoints(self) -> bool:
        """True when a set-point may become the target (``active``)."""
        return self.phase is Phase.ACTIVE

    @property
    def publishes(self) -> bool:
        """False once finalized: nothing is published any more."""
        return self.phase is not Phase.FINALIZED

    def gate(self, out: LoopOutput) -> LoopOutput:
        """The loop's output as it may leave the node in this phase: unchanged while
        ``active``; else 0 A (u_applied = u_unsaturated = 0), mode DISABLED (FAULT when
        a fault is latched or shown), an iq_command only once the servo was on."""
        if self.phase is Phase.ACTIVE:
            return out
        mode = MODE_FAULT if out.fault_bits or out.mode == MODE_FAULT else MODE_DISABLED
        return out._replace(u_applied=0.0, u_unsaturated=0.0, mode=mode,
                            command=out.command and self.released and self.publishes)

    def unconfigured(self, position: float, fault_bits: int = 0) -> LoopOutput:
        """The output for an encoder sample at ``position`` [rad] while no loop exists."""
        mode = MODE_FAULT if fault_bits else MODE_DISABLED
        return LoopOutput(0.0, 0.0, math.nan, math.nan, math.nan, mode, fault_bits, math.nan,
                          position, self.released and self.publishes)


def activation_refusal(state: DriveState, faults: str) -> str | None:
    """Why the drive may not be activated in drive ``state`` (a latched fault, described
    by ``faults``, must be reset first with ``~/reset_fault``), or None."""
    if state is DriveState.FAULT:
        return f"latched fault ({faults}): call ~/reset_fault first"
    return None
