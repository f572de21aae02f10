"""CiA 301 / CiA 402 names the master and the emulated drive share (pure, no rclpy).

The device states, controlword commands and statusword masks are python-canopen's
(:class:`canopen.profiles.p402.State402`); this module adds what it lacks: the object
indices used here, the statusword bits by name, and EMCY error codes decoded by name from
the CiA 301 / CiA 402 ranges (most specific match first).
"""

from __future__ import annotations

from canopen.emcy import EmcyError
from canopen.profiles.p402 import OperationMode, State402
from canopen.sdo import SdoAbortedError

# --- objects (CiA 301 communication, CiA 402 drive profile) ------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COB_ID_SYNC = 0x1005
CYCLE_PERIOD = 0x1006          # communication cycle period [us]
CONSUMER_HEARTBEAT = 0x1016    # sub 1: (producer node id << 16) | time [ms]
PRODUCER_HEARTBEAT = 0x1017    # [ms]
ABORT_CONNECTION = 0x6007      # reaction to a lost master: 3 = quick stop
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064       # [increments]
VELOCITY_ACTUAL = 0x606C       # [increments/s]
TARGET_TORQUE = 0x6071         # [per mille of 0x6076]
MAX_TORQUE = 0x6072            # [per mille of 0x6076]
RATED_TORQUE = 0x6076          # [mN m]
TORQUE_ACTUAL = 0x6077         # [per mille of 0x6076]
ENCODER_RESOLUTION = 0x608F    # sub 1 increments per sub 2 motor revolutions
GEAR_RATIO = 0x6091            # sub 1 motor revolutions per sub 2 shaft revolutions
SUPPORTED_MODES = 0x6502

#: 0x1000 device type: the low 16 bits name the profile
PROFILE_402 = 402
#: 0x6060 / 0x6061 cyclic synchronous torque mode, and its bit in 0x6502
MODE_CST = OperationMode.CYCLIC_SYNCHRONOUS_TORQUE
MODE_CST_SUPPORTED = OperationMode.SUPPORTED["CYCLIC SYNCHRONOUS TORQUE"]
#: 0x6007 abort connection option code: quick stop
ABORT_QUICK_STOP = 3

# --- statusword and controlword ----------------------------------------------------------
SW_FAULT = 0x0008
SW_QUICK_STOP = 0x0020   # 0: a quick stop is active
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
CW_FAULT_RESET = 0x0080
CW = State402.CW_COMMANDS_CODE
TRANSITIONS = State402.TRANSITIONTABLE

OPERATION_ENABLED = "OPERATION ENABLED"
SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
FAULT = "FAULT"
FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
NOT_READY = "NOT READY TO SWITCH ON"


def state_of(statusword: int) -> str:
    """The CiA 402 device state a statusword shows (python-canopen's masks), or UNKNOWN."""
    for name, (mask, bits) in State402.SW_MASK.items():
        if statusword & mask == bits:
            return name
    return "UNKNOWN"


def statusword_of(state: str, *, remote: bool = True, warning: bool = False) -> int:
    """The statusword of a device in ``state`` (the bits python-canopen's mask tests, bit 5
    "quick stop" set outside QUICK STOP ACTIVE, bit 9 remote)."""
    _, bits = State402.SW_MASK[state]
    if state in (OPERATION_ENABLED, "SWITCHED ON", "READY TO SWITCH ON"):
        bits |= SW_QUICK_STOP
    return bits | (SW_REMOTE if remote else 0) | (SW_WARNING if warning else 0)


def next_command(state: str, target: str) -> int | None:
    """The controlword that moves a device from ``state`` one transition towards
    ``target`` (python-canopen's transition table and indirect path), or None when it is
    there or no transition leads on (FAULT needs a fault reset, :data:`CW_FAULT_RESET`)."""
    if state == target or state == FAULT_REACTION_ACTIVE:
        return None
    if (state, target) in TRANSITIONS:
        return TRANSITIONS[(state, target)]
    step = State402.next_state_indirect(state)
    if step is None or (state, step) not in TRANSITIONS:
        return None
    return TRANSITIONS[(state, step)]


# --- EMCY error codes --------------------------------------------------------------------
#: (code, mask, name): CiA 301 general ranges and the CiA 402 drive codes, most specific
#: first; python-canopen's coarse table names the rest.
EMCY_NAMES: tuple[tuple[int, int, str], ...] = (
    (0x2310, 0xFFFF, "continuous over-current"),
    (0x2320, 0xFFF0, "short circuit / earth leakage"),
    (0x2300, 0xFF00, "over-current at the outputs"),
    (0x2200, 0xFF00, "over-current inside the device"),
    (0x2100, 0xFF00, "over-current at the input"),
    (0x3110, 0xFFF0, "mains over-voltage"),
    (0x3120, 0xFFF0, "mains under-voltage (mains lost)"),
    (0x3210, 0xFFF0, "DC link over-voltage"),
    (0x3220, 0xFFF0, "DC link under-voltage"),
    (0x3000, 0xF000, "voltage"),
    (0x4210, 0xFFF0, "excess device temperature"),
    (0x4310, 0xFFF0, "excess drive (motor) temperature"),
    (0x4000, 0xF000, "temperature"),
    (0x5000, 0xFF00, "device hardware"),
    (0x6000, 0xF000, "device software"),
    (0x7305, 0xFFFF, "incremental encoder 1 fault"),
    (0x7300, 0xFF00, "sensor (encoder) fault"),
    (0x8110, 0xFFFF, "CAN overrun"),
    (0x8120, 0xFFFF, "CAN error passive"),
    (0x8130, 0xFFFF, "heartbeat / life guard error"),
    (0x8140, 0xFFFF, "recovered from bus-off"),
    (0x8100, 0xFF00, "communication"),
    (0x8210, 0xFFFF, "PDO not processed (length)"),
    (0x8300, 0xFF00, "torque control"),
    (0x8400, 0xFF00, "velocity control"),
    (0x8611, 0xFFFF, "following error"),
    (0x9000, 0xFF00, "external error (e.g. safe torque off input)"),
)
EMCY_OVER_CURRENT = 0x2310
EMCY_ENCODER = 0x7305
EMCY_STO = 0x9000
EMCY_UNDER_VOLTAGE = 0x3220
EMCY_HEARTBEAT = 0x8130


def emcy_name(code: int) -> str:
    """The name of an EMCY error code (CiA 301 / 402 ranges), e.g. 0x2310 -> continuous
    over-current; the coarse class for codes not listed; ``error reset`` for 0x00xx."""
    for value, mask, name in EMCY_NAMES:
        if code & mask == value:
            return name
    coarse = EmcyError(code, 0, b"", 0.0).get_desc()
    return coarse.lower() if coarse else "unknown"


def describe_emcy(code: int) -> str:
    """``EMCY 0x2310 (continuous over-current)``."""
    return f"EMCY 0x{code:04X} ({emcy_name(code)})"


def describe_abort(code: int) -> str:
    """``SDO abort 0x06090030 (Value range of parameter exceeded)``."""
    text = SdoAbortedError.CODES.get(code, "unknown abort code")
    return f"SDO abort 0x{code:08X} ({text})"
