"""Test helpers: bags written with the mcap_ros2 writer, as a recorder or another tool would.

The ros2msg schema of a type is its .msg text followed by its dependencies, each after a line
of 80 '=' and 'MSG: pkg/Type' (rosbag2's form); the texts come from msg_defs/msg (ptos_msgs)
and the installed interface packages under sys.prefix/share.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Iterable

REPO_ROOT = Path(__file__).resolve().parent.parent
SEPARATOR = "=" * 80
DEPENDENCIES = {
    "ptos_msgs/msg/ControllerState": ["std_msgs/Header", "builtin_interfaces/Time"],
    "ptos_msgs/msg/MotorState": ["std_msgs/Header", "builtin_interfaces/Time"],
    "sensor_msgs/msg/JointState": ["std_msgs/Header", "builtin_interfaces/Time"],
    "std_msgs/msg/Float64": [],
}


def msg_file(type_name: str) -> Path:
    package, name = type_name.replace("/msg/", "/").split("/")
    if package == "ptos_msgs":
        return REPO_ROOT / "msg_defs" / "msg" / f"{name}.msg"
    return Path(sys.prefix) / "share" / package / "msg" / f"{name}.msg"


def definition(type_name: str) -> str:
    text = msg_file(type_name).read_text()
    for dep in DEPENDENCIES[type_name]:
        text += f"\n{SEPARATOR}\nMSG: {dep}\n" + msg_file(dep).read_text()
    return text


def header(t: float, epoch_ns: int = 0) -> dict[str, Any]:
    """A std_msgs/Header stamped ``epoch_ns`` + t [s]."""
    ns = epoch_ns + int(round(t * 1e9))
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": ""}


def write_bag(directory: Path, messages: Iterable[tuple[str, str, float, dict[str, Any]]],
              epoch_ns: int = 0, log_delay: float = 0.0) -> Path:
    """Write ``(topic, type, t [s], fields)`` messages into ``directory/<name>_0.mcap``,
    logged at ``epoch_ns`` + t + log_delay."""
    from mcap_ros2.writer import Writer

    directory.mkdir(parents=True)
    path = directory / f"{directory.name}_0.mcap"
    schemas: dict[str, Any] = {}
    with path.open("wb") as stream:
        writer = Writer(stream)
        for topic, type_name, t, fields in messages:
            if type_name not in schemas:
                schemas[type_name] = writer.register_msgdef(type_name, definition(type_name))
            log_time = epoch_ns + int(round((t + log_delay) * 1e9))
            writer.write_message(topic, schemas[type_name], fields, log_time=log_time)
        writer.finish()
    return path


def controller_state(t: float, r: float, y: float, v_hat: float, d_hat: float,
                     u: float, epoch_ns: int = 0, u_max: float = 1.5) -> dict[str, Any]:
    return {"header": header(t, epoch_ns), "setpoint": r, "position": y, "error": r - y,
            "velocity_estimate": v_hat, "disturbance_estimate": d_hat, "u_unsaturated": u,
            "u_applied": max(-u_max, min(u_max, u)), "mode": 1, "fault_bits": 0}


def motor_state(t: float, angle: float, speed: float, iq: float, uq: float,
                epoch_ns: int = 0) -> dict[str, Any]:
    return {"header": header(t, epoch_ns), "angle": angle, "speed": speed, "iq": iq, "id": 0.01 * iq,
            "uq": uq, "ud": -0.1 * uq, "electrical_angle": (4 * angle) % (2 * math.pi),
            "load_torque": 0.1, "disturbance": -0.1 / 0.712}
