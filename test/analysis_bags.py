"""Test helpers: bags written with the mcap_ros2 writer, as another tool would write them
(a writer independent of the project's own ``BagWriter``), with rosbag2-form schemas."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

from ptos_servo.core.modes import Mode

REPO_ROOT = Path(__file__).resolve().parent.parent


def definition(type_name: str) -> str:
    """The ros2msg schema in rosbag2's concatenated form (the project's one builder)."""
    from ptos_servo.bag.schema import full_definition

    return full_definition(type_name)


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
            "u_applied": max(-u_max, min(u_max, u)), "mode": int(Mode.PTOS), "fault_bits": 0}


def motor_state(t: float, angle: float, speed: float, iq: float, uq: float,
                epoch_ns: int = 0) -> dict[str, Any]:
    return {"header": header(t, epoch_ns), "angle": angle, "speed": speed, "iq": iq, "id": 0.01 * iq,
            "uq": uq, "ud": -0.1 * uq, "electrical_angle": (4 * angle) % (2 * math.pi),
            "load_torque": 0.1, "disturbance": -0.1 / 0.712}
