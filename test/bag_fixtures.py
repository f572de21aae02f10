"""A reference bag for the bag tests: known messages of ptos_msgs, std_msgs, sensor_msgs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from ptos_servo.bag.metadata import QosProfile
from ptos_servo.bag.writer import BagWriter

QOS_RELIABLE = QosProfile(history="keep_last", depth=10)
QOS_LATCHED = QosProfile(history="keep_last", depth=1, durability="transient_local",
                         reliability="reliable", deadline=2_500_000_000)
TOPICS = {
    "/controller_state": "ptos_msgs/msg/ControllerState",
    "/current_command": "ptos_msgs/msg/CurrentCommand",
    "/setpoint": "std_msgs/msg/Float64",
    "/note": "std_msgs/msg/String",
    "/joints": "sensor_msgs/msg/JointState",
}
T0 = 1_700_000_000_000_000_000  # ns


@dataclass(frozen=True)
class Written:
    """What was written: (topic, log_time, publish_time, message) in log-time order.

    ``data`` holds the serialized bytes (padding bytes of rclpy's CDR are not deterministic).
    """

    path: Path
    records: list[tuple[str, int, int, object]]
    data: list[bytes]


def make_message(topic: str, i: int, rng: np.random.Generator) -> object:
    from ptos_msgs.msg import ControllerState, CurrentCommand
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    stamp_ns = T0 + i * 2_000_000
    if topic == "/controller_state":
        msg = ControllerState(setpoint=1.0, position=float(rng.normal()), mode=i % 5,
                              fault_bits=i % 8, u_applied=float(rng.uniform(-7, 7)))
    elif topic == "/current_command":
        msg = CurrentCommand(iq=float(rng.normal()), id=0.0)
    elif topic == "/setpoint":
        return Float64(data=float(i) * 0.5)
    elif topic == "/note":
        return String(data=f"note {i} \u00b5")
    else:
        return JointState(name=["a", "b"], position=list(rng.normal(size=2)),
                          velocity=[float(i)], effort=[0.5])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.header.frame_id = f"f{i}"
    return msg


def write_reference_bag(path: Path, n: int = 200, **writer_options: object) -> Written:
    """``n`` ticks 2 ms apart; every topic a message each tick except /note (every 10th)."""
    rng = np.random.default_rng(7)
    records, data = [], []
    with BagWriter(path, **writer_options) as writer:  # type: ignore[arg-type]
        for topic, type_name in TOPICS.items():
            qos = [QOS_LATCHED] if topic == "/setpoint" else [QOS_RELIABLE, QOS_RELIABLE]
            writer.add_topic(topic, type_name, qos)
        for i in range(n):
            for k, topic in enumerate(TOPICS):
                if topic == "/note" and i % 10:
                    continue
                message = make_message(topic, i, rng)
                log_time = T0 + i * 2_000_000 + k * 1000 + 50_000
                publish_time = T0 + i * 2_000_000 + k * 1000
                data.append(serialize_message(message))
                writer.write(topic, data[-1], log_time, publish_time)
                records.append((topic, log_time, publish_time, message))
    return Written(path, records, data)
