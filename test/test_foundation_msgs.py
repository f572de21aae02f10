"""ptos_msgs builds, every message imports, and round-trips through rclpy serialisation."""

from __future__ import annotations

import math

import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")


def _messages():
    from ptos_msgs.msg import ControllerState, CurrentCommand, MotorState

    stamp = {"sec": 12, "nanosec": 345_678_901}
    cmd = CurrentCommand(iq=-1.25, id=0.125)
    cmd.header.stamp.sec, cmd.header.stamp.nanosec = stamp["sec"], stamp["nanosec"]
    state = ControllerState(
        setpoint=math.pi, position=3.0, error=math.pi - 3.0, velocity_estimate=-12.5,
        disturbance_estimate=0.2, u_unsaturated=2.5, u_applied=1.5,
        mode=ControllerState.MODE_SPEED_REGULATION,
        fault_bits=ControllerState.FAULT_ENCODER_TIMEOUT | ControllerState.FAULT_ENCODER_JUMP,
    )
    state.header.frame_id = "axis0"
    motor = MotorState(angle=1.0, speed=100.0, iq=1.2, id=-0.01, uq=80.0, ud=-3.0,
                       electrical_angle=4.0, load_torque=0.24, disturbance=-0.24 / 0.712)
    return [cmd, state, motor]


@pytest.mark.parametrize("index", range(3))
def test_message_round_trips_through_cdr(index: int) -> None:
    message = _messages()[index]
    data = rclpy_serialization.serialize_message(message)
    assert isinstance(data, bytes) and len(data) > 8
    again = rclpy_serialization.deserialize_message(data, type(message))
    assert again == message


def test_controller_state_constants_are_distinct() -> None:
    from ptos_msgs.msg import ControllerState

    bits = [ControllerState.FAULT_ENCODER_TIMEOUT, ControllerState.FAULT_ENCODER_NONFINITE,
            ControllerState.FAULT_ENCODER_JUMP]
    assert all(b & (b - 1) == 0 and b for b in bits) and len(set(bits)) == len(bits)


def test_the_modes_are_the_messages() -> None:
    """The package's one definition of the mode numbers is the message's, name for name."""
    from ptos_msgs.msg import ControllerState

    from ptos_servo.core.modes import Mode

    published = {name[len("MODE_"):]: value for name, value in vars(ControllerState).items()
                 if name.startswith("MODE_") and isinstance(value, int)}
    assert published == {mode.name: mode.value for mode in Mode}
    assert len(set(published.values())) == len(published) == 7


def test_message_fields_have_units_documented() -> None:
    """Every float field of the .msg files carries a unit in its comment (SI, REP 103)."""
    from pathlib import Path

    msg_dir = Path(__file__).resolve().parent.parent / "msg_defs" / "msg"
    for path in msg_dir.glob("*.msg"):
        for line in path.read_text().splitlines():
            if line.startswith("float64 "):
                assert "[" in line and "]" in line, f"{path.name}: no unit on '{line}'"
