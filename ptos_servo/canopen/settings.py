"""The master's parameters (one frozen dataclass, each field defined once) and the drives.

The drives themselves (``node_ids`` and ``joint_names``, lists) are :class:`DriveSpec`;
everything else is :class:`MasterSettings` (SI units; the ROS node declares one parameter
per field with its descriptor).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ptos_servo.errors import ParameterError
from ptos_servo.validation import check_range, spec_field, validate_fields


@dataclass(frozen=True)
class DriveSpec:
    """One drive on the bus: its node id and the joint it moves."""

    node_id: int
    joint: str

    def __str__(self) -> str:
        return f"drive {self.node_id} ({self.joint})"


def drive_specs(node_ids: Sequence[int], joint_names: Sequence[str]) -> list[DriveSpec]:
    """The drives from the ``node_ids`` and ``joint_names`` parameters (same length, ids
    1 ... 127 and names unique; no names given: ``joint<id>``)."""
    ids = list(node_ids)
    names = list(joint_names) or [f"joint{i}" for i in ids]
    if not ids:
        raise ParameterError("node_ids = []: at least one drive is needed")
    if len(names) != len(ids):
        raise ParameterError(f"joint_names has {len(names)} names for {len(ids)} node_ids")
    for i in ids:
        check_range("node_ids[k]", i, 1, 127, integer=True)
    if len(set(ids)) != len(ids) or len(set(names)) != len(names) or "" in names:
        raise ParameterError(f"node_ids {ids} and joint_names {names}: each must be unique and named")
    return [DriveSpec(i, n) for i, n in zip(ids, names)]


@dataclass(frozen=True)
class MasterSettings:
    """The CANopen master's parameters (SI units)."""

    can_interface: str = spec_field(
        "socketcan", "python-can interface: socketcan (a real bus, e.g. can0), virtual (in "
        "this process, with emulate), slcan, ...", read_only=True)
    can_channel: str = spec_field("can0", "python-can channel (can0; any name on virtual)",
                                  read_only=True)
    bitrate: int = spec_field(1000000, "CAN bit rate (interfaces that set it; SocketCAN takes "
                              "it from ip link)", "bit/s", low=10000, high=1000000, read_only=True)
    master_node_id: int = spec_field(127, "node id of the master's heartbeat (0x700 + id), "
                                     "watched by the drives (0x1016)", "", low=1, high=127,
                                     read_only=True)
    T: float = spec_field(0.002, "SYNC period (the controller's T; written to 0x1006)", "s",
                          low=0.0005, high=0.1, read_only=True)
    produce_sync: bool = spec_field(True, "the master produces SYNC (false: a drive does)",
                                    read_only=True)
    counts_per_rev: float = spec_field(
        0.0, "position increments per joint revolution (0: read 0x608F x 0x6091 from the "
        "drive)", "1/rev", low=0.0, high=1e12, read_only=True)
    k_t: float = spec_field(0.712, "motor torque constant: i_q [A] -> torque for 0x6071",
                            "N m/A", low=0.0, high=1e3, low_open=True, read_only=True)
    current_limit: float = spec_field(2.7, "peak current -> max torque 0x6072", "A",
                                      low=0.0, high=1e3, low_open=True, read_only=True)
    map_velocity: bool = spec_field(
        False, "also map 0x606C velocity and 0x6061 mode display (TPDO2: one more frame "
        "per drive and cycle)", read_only=True)
    heartbeat_period: float = spec_field(
        0.05, "heartbeat period of the drives (0x1017) and of the master", "s",
        low=0.001, high=10.0, read_only=True)
    heartbeat_timeout: float = spec_field(
        0.2, "a heartbeat older than this is lost (the master's watch and the drives' "
        "consumer time 0x1016)", "s", low=0.002, high=60.0, read_only=True)
    sdo_timeout: float = spec_field(0.3, "time to wait for each SDO answer", "s",
                                    low=0.01, high=10.0, read_only=True)
    step_timeout: float = spec_field(
        1.0, "bound of each start-up step that waits for the drive (first TPDO, a state "
        "change, the mode)", "s", low=0.01, high=60.0, read_only=True)
    command_timeout: float = spec_field(
        0.02, "target torque 0 when no command came for this long", "s", low=0.0, high=10.0,
        low_open=True)
    tpdo_missing_limit: int = spec_field(
        25, "consecutive SYNCs without a drive's TPDO that latch its fault (a busy machine "
        "stalls a Python reader for tens of ms; the controller's encoder timeout is shorter)",
        "", low=1,
        high=1000)
    sync_stall_periods: int = spec_field(
        50, "no SYNC for this many periods latches SYNC stalled", "", low=2, high=10000)
    status_every: int = spec_field(50, "publish drive_states every this many SYNCs (and on "
                                   "every change)", "", low=1, high=100000, read_only=True)
    realtime_priority: int = spec_field(
        0, "SCHED_FIFO priority of every thread of the master process (SYNC, bus reader, "
        "node, middleware): 0 none, 1 ... 99 (needs CAP_SYS_NICE; refused: a warning, normal "
        "priority)", "", low=0, high=99, read_only=True)
    emulate: bool = spec_field(
        False, "run emulated CiA 402 drives (the project's PMSM) in this process on the "
        "same bus (virtual interface)", read_only=True)

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.heartbeat_timeout <= self.heartbeat_period:
            raise ParameterError(f"heartbeat_timeout = {self.heartbeat_timeout} s must exceed "
                                 f"heartbeat_period = {self.heartbeat_period} s")

    @property
    def period_us(self) -> int:
        """T for 0x1006 [us]."""
        return round(self.T * 1e6)
