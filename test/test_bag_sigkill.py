"""``ptos record`` killed with SIGKILL loses at most 0.25 s of messages on every topic.

Each test records over DDS with ``ptos record`` (a child process), watches the same topics
with a probe subscriber in the test, SIGKILLs the recorder right after the probe has seen a
message with a known stamp, repairs the bag with ``ptos bag reindex``, opens it with rosbags
and with our reader, and compares per topic the newest stamp recorded with the newest stamp
the probe had seen before the kill: the difference is the time lost (≤ 0.25 s, issue 11.9).
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import cli_helpers
import pytest

from ptos_servo.bag.decode import read_topic_arrays
from ptos_servo.bag.reader import BagReader
from ptos_servo.processes import ProcessGroup
from ros_probe import SLACK, Probe, ptos_node_argv

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

MAX_LOSS = 0.25  # s
RECORDER_NODE = "ptos_recorder"


def stamp_ns(message: Any) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def wait_recorder_subscribed(probe: Probe, topics: list[str], timeout: float = 30.0) -> None:
    """Bounded wait until ``ptos record``'s node subscribes every topic (graph event)."""
    def subscribed() -> bool:
        return all(any(info.node_name == RECORDER_NODE
                       for info in probe.node.get_subscriptions_info_by_topic(topic))
                   for topic in topics)

    probe.spin_until(subscribed, timeout, f"the recorder to subscribe {topics}")


def start_recorder(processes: ProcessGroup, out: Path, topics: list[str]):
    return processes.start("record", [sys.executable, "-m", "ptos_servo.cli.main", "record",
                                      str(out), "--topics", *topics])


def kill_and_repair(recorder, out: Path) -> tuple[BagReader, int]:
    """SIGKILL the recorder now; ``ptos bag reindex``; rosbags and our reader agree.

    Returns the reader and the system time of the kill [ns] (the stamps' clock).
    """
    from rosbags.rosbag2 import Reader

    killed_at = time.time_ns()
    recorder.popen.send_signal(signal.SIGKILL)
    assert recorder.popen.wait(30) == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()  # no clean close happened
    fixed = cli_helpers.ptos("bag", "reindex", str(out))  # in process
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    reader = BagReader(out)
    assert reader.warnings == []
    with Reader(out) as bag:  # another implementation opens the repaired bag
        counts = {c.topic: c.msgcount for c in bag.connections}
        assert sum(1 for _ in bag.messages()) == sum(counts.values())
    assert counts == {name: t.message_count for name, t in reader.topics.items()}
    return reader, killed_at


def losses(reader: BagReader, seen: dict[str, int], killed_at: int, what: str,
           ) -> dict[str, float]:
    """Per topic: newest stamp the probe saw before the kill minus newest recorded [s].

    Printed with the kill time minus the newest recorded stamp (that one also counts what
    was published but not yet received when the kill came).
    """
    lost, to_kill = {}, {}
    for topic, newest_seen in seen.items():
        stamps = read_topic_arrays(reader, topic, ["header.stamp"])["header.stamp"]
        assert len(stamps), f"nothing recorded on {topic}"
        lost[topic] = max(0.0, (newest_seen - int(stamps[-1])) * 1e-9)
        to_kill[topic] = round((killed_at - int(stamps[-1])) * 1e-9, 4)
    print(f"\nSIGKILL, {what}: lost after the probe's newest stamp [s] {json.dumps(lost)}; "
          f"kill time - newest recorded stamp [s] {json.dumps(to_kill)}")
    return lost


@pytest.mark.parametrize("topics, rate", [(3, 500.0), (1, 20.0)], ids=["3x500Hz", "1x20Hz"])
def test_killed_recorder_of_a_load_publisher(tmp_path: Path, processes: ProcessGroup,
                                             ros_context, topics: int, rate: float) -> None:
    """Several topics at 500 Hz (chunks closed on write), or one quiet topic at 20 Hz (closed
    by the writer thread's timer: no write follows the last messages)."""
    from ptos_msgs.msg import MotorState

    from ptos_servo.nodes.qos import LOOP_DEPTH

    names = [f"/load_{k}" for k in range(topics)]
    probe = Probe(ros_context)
    try:
        seen: dict[str, list[tuple[float, int]]] = {n: [] for n in names}
        for name in names:
            probe.node.create_subscription(
                MotorState, name,
                lambda m, s=seen[name]: s.append((m.angle, stamp_ns(m))), 1000)
        out = tmp_path / "killed"
        recorder = start_recorder(processes, out, names)
        processes.start("load", [sys.executable, "-m", "ptos_servo.nodes.load_publisher",
                                 "--topics", str(topics), "--rate", str(rate), "--duration",
                                 "60", "--subscribers", "2", "--wait", "60",
                                 "--depth", str(LOOP_DEPTH)])
        # 2 s of messages seen on every topic (the recorder subscribed: the publisher waited)
        probe.spin_until(lambda: all(len(s) >= 2 * rate for s in seen.values()), 60.0,
                   "2 s of messages on every topic")
        newest = {n: s[-1][1] for n, s in seen.items()}  # the known stamps, then the kill
        reader, killed_at = kill_and_repair(recorder, out)
    finally:
        probe.close()
    lost = losses(reader, newest, killed_at, f"{topics} x {rate:g} Hz")
    for name in names:
        angles = read_topic_arrays(reader, name, ["angle"])["angle"]
        # in publishing order, each once (DDS may drop some on an overloaded machine: reliable
        # keep-last history; not the recorder's file, so not asserted here)
        assert angles[0] == 0 and np.all(np.diff(angles) > 0), name
        assert lost[name] <= MAX_LOSS, (name, lost)


@pytest.mark.realtime
def test_killed_recorder_of_a_realtime_loop_then_analyze(tmp_path: Path,
                                                         processes: ProcessGroup,
                                                         ros_context) -> None:
    """The PMSM loop at 500 Hz: one move recorded, SIGKILL 0.6 s after the set-point; the
    repaired bag has every topic up to ≤ 0.25 s before the probe's newest sample and ``ptos
    analyze`` finds the move.

    The controller gets the realtime tests' SLACK: with the default 20 ms encoder timeout a
    stall of this loaded machine latched a FAULT, and the set-point was ignored (no move to
    record). The move is commanded once the drive holds on encoder samples: controller_state
    flows before that too (the NO_ENCODER fault, no position), and a set-point taken then
    was seen as a move's start without a position."""
    topics = ["/controller_state", "/motor_state", "/encoder", "/iq_command", "/setpoint"]
    probe = Probe(ros_context)
    try:
        out = tmp_path / "loop"
        recorder = start_recorder(processes, out, topics)
        processes.start("controller", ptos_node_argv("controller", *SLACK))
        processes.start("simulator", ptos_node_argv("simulator", "plant:=pmsm"))
        probe.wait_holding()  # the loop runs (a fault latched by a stall before it is reset)
        # the probe's own readers match each topic when they do: the newest stamp of each
        # is what the losses are measured against
        probe.spin_until(lambda: all((probe.motor, probe.encoders, probe.commands)), 60.0,
                         "the probe to see every loop topic")
        wait_recorder_subscribed(probe, topics[:4])
        target = 2 * math.pi
        probe.publish_setpoint(target)  # the recorder subscribes /setpoint once it exists
        wait_recorder_subscribed(probe, topics[4:])
        probe.setpoint_pub.publish(probe._float(data=target))  # recorded for sure
        probe.spin_until(lambda: probe.states[-1][1].setpoint == target, 10.0, "the move")
        begin = time.monotonic()
        probe.spin_until(lambda: time.monotonic() - begin > 0.6, 5.0, "the move to settle")
        newest = {"/controller_state": stamp_ns(probe.states[-1][1]),
                  "/motor_state": stamp_ns(probe.motor[-1][1]),
                  "/encoder": stamp_ns(probe.encoders[-1][1]),
                  "/iq_command": stamp_ns(probe.commands[-1][1])}
        reader, killed_at = kill_and_repair(recorder, out)
    finally:
        probe.close()
    lost = losses(reader, newest, killed_at, "realtime PMSM loop")
    assert all(v <= MAX_LOSS for v in lost.values()), lost
    assert reader.topics["/setpoint"].message_count >= 1
    result = cli_helpers.ptos("analyze", "--json", str(out))  # in process
    assert result.returncode == 0, result.stderr
    moves = json.loads(result.stdout)["moves"]
    # the move, read from the repaired bag (how well the loop ran on this machine is the
    # realtime tests' matter, not the recorder's)
    assert [m["target"] for m in moves] == [pytest.approx(target)]
