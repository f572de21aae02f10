"""The CiA 402 device state machine of a drive (pure): what a controlword does.

States and transitions (numbers as in CiA 402 / IEC 61800-7-201)::

    NOT READY TO SWITCH ON --1--> SWITCH ON DISABLED --2 shutdown--> READY TO SWITCH ON
    READY TO SWITCH ON --3 switch on--> SWITCHED ON --4 enable operation--> OPERATION ENABLED
    OPERATION ENABLED --5 disable operation--> SWITCHED ON --6 shutdown--> READY TO SWITCH ON
    --7/9/10/12 disable voltage-->  SWITCH ON DISABLED     OPERATION ENABLED --8--> READY
    OPERATION ENABLED --11 quick stop--> QUICK STOP ACTIVE --(at rest)--> SWITCH ON DISABLED
    any --13 fault--> FAULT REACTION ACTIVE --14--> FAULT --15 fault reset--> SWITCH ON DISABLED

Controlword commands (bits 7, 3, 2, 1, 0): shutdown 0xxx x110, switch on 0xxx 0111, enable
operation 0xxx 1111, disable voltage 0xxx xx0x, quick stop 0xxx x01x, fault reset a rising
edge of bit 7. Quick stop option 2 (0x605A): the drive brakes to rest, then SWITCH ON
DISABLED (the brake is the drive's, :mod:`ptos_sim.canopen.drive`).
"""

from __future__ import annotations

from ptos_servo.canopen.profile import (
    CW_FAULT_RESET, FAULT, FAULT_REACTION_ACTIVE, NOT_READY, OPERATION_ENABLED,
    QUICK_STOP_ACTIVE, SWITCH_ON_DISABLED, statusword_of)

READY = "READY TO SWITCH ON"
SWITCHED_ON = "SWITCHED ON"

#: Controlword commands by their bit patterns (mask, value), checked in this order.
COMMANDS: tuple[tuple[str, int, int], ...] = (
    ("disable voltage", 0x02, 0x00),
    ("quick stop", 0x06, 0x02),
    ("shutdown", 0x07, 0x06),
    ("enable operation", 0x0F, 0x0F),
    ("switch on", 0x0F, 0x07),
)

#: (state, command) -> next state
NEXT: dict[tuple[str, str], str] = {
    (SWITCH_ON_DISABLED, "shutdown"): READY,                      # 2
    (READY, "switch on"): SWITCHED_ON,                            # 3
    (READY, "enable operation"): OPERATION_ENABLED,               # 3 + 4
    (SWITCHED_ON, "enable operation"): OPERATION_ENABLED,         # 4
    (OPERATION_ENABLED, "switch on"): SWITCHED_ON,                # 5
    (SWITCHED_ON, "shutdown"): READY,                             # 6
    (READY, "disable voltage"): SWITCH_ON_DISABLED,               # 7
    (READY, "quick stop"): SWITCH_ON_DISABLED,                    # 7
    (OPERATION_ENABLED, "shutdown"): READY,                       # 8
    (OPERATION_ENABLED, "disable voltage"): SWITCH_ON_DISABLED,   # 9
    (SWITCHED_ON, "disable voltage"): SWITCH_ON_DISABLED,         # 10
    (SWITCHED_ON, "quick stop"): SWITCH_ON_DISABLED,              # 10
    (OPERATION_ENABLED, "quick stop"): QUICK_STOP_ACTIVE,         # 11
    (QUICK_STOP_ACTIVE, "disable voltage"): SWITCH_ON_DISABLED,   # 12
}


def command_of(controlword: int) -> str | None:
    """The command a controlword gives (bits 0-3), or None (no command of the table)."""
    for name, mask, value in COMMANDS:
        if controlword & mask == value:
            return name
    return None


class DeviceStateMachine:
    """One drive's CiA 402 state; the drive calls :meth:`fault` and :meth:`stopped`."""

    def __init__(self) -> None:
        self.state = NOT_READY
        self._controlword = 0
        self.state = SWITCH_ON_DISABLED  # transition 1: self-test passed
        self.fault_persists = False  # a cause that a fault reset cannot clear

    @property
    def statusword(self) -> int:
        return statusword_of(self.state)

    @property
    def torque_on(self) -> bool:
        """The power stage drives the motor (the target torque or the quick stop brake)."""
        return self.state in (OPERATION_ENABLED, QUICK_STOP_ACTIVE)

    def controlword(self, value: int) -> str:
        """Take a controlword; returns the state after it."""
        rising_reset = value & CW_FAULT_RESET and not self._controlword & CW_FAULT_RESET
        self._controlword = value
        if self.state == FAULT:
            if rising_reset and not self.fault_persists:
                self.state = SWITCH_ON_DISABLED  # 15
            return self.state
        if self.state == FAULT_REACTION_ACTIVE or value & CW_FAULT_RESET:
            return self.state
        command = command_of(value)
        if command is not None:
            self.state = NEXT.get((self.state, command), self.state)
        return self.state

    def fault(self) -> None:
        """A fault: FAULT REACTION ACTIVE (13), torque off; :meth:`reacted` ends it."""
        self.state = FAULT_REACTION_ACTIVE

    def reacted(self) -> None:
        """The fault reaction is over: FAULT (14)."""
        if self.state == FAULT_REACTION_ACTIVE:
            self.state = FAULT

    def stopped(self) -> None:
        """The quick stop brought the motor to rest: SWITCH ON DISABLED (option 2)."""
        if self.state == QUICK_STOP_ACTIVE:
            self.state = SWITCH_ON_DISABLED

    def quick_stop(self) -> None:
        """A quick stop the drive decides itself (a lost master): from OPERATION ENABLED."""
        if self.state == OPERATION_ENABLED:
            self.state = QUICK_STOP_ACTIVE

    def disable(self) -> None:
        """Power stage off by the drive itself (an enable input dropped, mains lost)."""
        if self.state not in (FAULT, FAULT_REACTION_ACTIVE):
            self.state = SWITCH_ON_DISABLED
