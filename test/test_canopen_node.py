"""The CANopen master node with an emulated drive in its process (virtual bus), over ROS.

In-process: the master node and a test node in one executor; every wait is on a message
or an answer, bounded. Then ``ptos run --plant canopen`` end to end, recorded, analysed.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from canopen_bus import BOUND

pytestmark = pytest.mark.ros


def _spin_until(executor, done, timeout: float = BOUND) -> bool:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


@pytest.mark.timeout(60)
def test_the_master_node_publishes_samples_takes_commands_and_reports_faults(ros_context) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from ptos_msgs.msg import CurrentCommand, DriveStates
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from ptos_servo.nodes.canopen_master import CanopenMasterNode
    from ptos_servo.nodes.qos import LOOP_QOS

    overrides = [Parameter("can_interface", value="virtual"), Parameter("emulate", value=True),
                 Parameter("can_channel", value=f"node-{uuid.uuid4().hex}"),
                 Parameter("joint_names", value=["rotor"])]
    master = CanopenMasterNode(context=ros_context, parameter_overrides=overrides)
    peer = Node("canopen_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(master)
    executor.add_node(peer)
    samples: list = []
    states: list = []
    diagnostics: list = []
    peer.create_subscription(JointState, "encoder", samples.append, LOOP_QOS)
    peer.create_subscription(DriveStates, "drive_states", states.append, LOOP_QOS)
    peer.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    command = peer.create_publisher(CurrentCommand, "iq_command", 10)
    fault = peer.create_publisher(String, "/canopen_master/emulated_fault", 10)

    def call(name: str):
        client = peer.create_client(Trigger, f"/canopen_master/{name}")
        assert _spin_until(executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        assert _spin_until(executor, future.done, 10.0)
        return future.result()

    try:
        assert _spin_until(executor, lambda: len(samples) >= 20)
        msg = samples[-1]
        assert list(msg.name) == ["rotor"] and len(msg.position) == 1 and len(msg.effort) == 1
        stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in samples[-10:]]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        assert _spin_until(executor, lambda: any("OPERATION ENABLED" in m.state for m in states))
        assert states[-1].mode[0] == 10 and list(states[-1].node_ids) == [1]
        answer = CurrentCommand(iq=0.5)
        answer.header.stamp = samples[-1].header.stamp
        command.publish(answer)
        book = master._master.book
        assert _spin_until(executor, lambda: book.on_time + book.late >= 1)
        assert call("init").message == "refused: every drive is OPERATION ENABLED already"

        fault.publish(String(data="over_current"))
        assert _spin_until(executor, lambda: any(
            s.level == b"\x02" and "EMCY 0x2310 (continuous over-current)" in s.message
            for d in diagnostics for s in d.status), 5.0)
        assert _spin_until(executor, lambda: any(m.fault[0] for m in states))
        assert states[-1].emcy_code[0] == 0x2310
        count = len(samples)  # the faulted drive's joint is handed on no more
        _spin_until(executor, lambda: False, 0.2)
        assert all("rotor" not in s.name for s in samples[count:])
        recovered = call("recover")
        assert recovered.success, recovered.message
        assert _spin_until(executor, lambda: "rotor" in samples[-1].name)
        halted = call("halt")
        assert halted.success, halted.message
        again = call("halt")
        assert not again.success and again.message == "refused: no drive is enabled (nothing to halt)"
    finally:
        master.shutdown()
        executor.shutdown(timeout_sec=1.0)
        master.destroy_node()
        peer.destroy_node()


def _logs(folder: Path) -> str:
    """Every node's log of a run (``--log-dir``), for a failure's message."""
    return "".join(f"\n--- {log.name}\n{log.read_text(errors='replace')}"
                   for log in sorted(folder.glob("*.log")))


@pytest.mark.timeout(120)
def test_ptos_run_plant_canopen_records_the_drive_states_and_analyzes(tmp_path: Path) -> None:
    bag = tmp_path / "canopen"
    run = subprocess.run([sys.executable, "-m", "ptos_servo.cli.main", "run", "--plant", "canopen",
                          "--setpoints", "--sequence 0 1.0 --hold 0.6", "--record", str(bag),
                          "--log-dir", str(tmp_path / "logs")],
                         capture_output=True, text=True, timeout=100)
    assert run.returncode == 0, run.stdout + run.stderr + _logs(tmp_path / "logs")
    from ptos_servo.analysis import bag_fields

    reader = bag_fields.open_bag(bag)
    assert {"/encoder", "/iq_command", "/drive_states", "/controller_state"} <= set(bag_fields.list_topics(reader))
    states = bag_fields.read_fields(reader, {"/drive_states": ["statusword[0]"]})["/drive_states"]
    assert states.stamp.size > 0
    assert (states.fields["statusword[0]"].astype(int) & 0x6F == 0x27).any()  # OPERATION ENABLED
    # the master's end waits for the recorder's acknowledgement: the bag holds the samples
    # to the end of the run, the last one the master published included
    last = re.search(r"stopped: last encoder sample stamped (\d+) ns",
                     (tmp_path / "logs" / "canopen.log").read_text())
    assert last is not None, _logs(tmp_path / "logs")
    encoder = bag_fields.read_fields(reader, {"/encoder": ["position[0]"]})["/encoder"]
    assert int(last.group(1)) in set(encoder.stamp.tolist()), _logs(tmp_path / "logs")
    analyze = subprocess.run([sys.executable, "-m", "ptos_servo.cli.main", "analyze", str(bag)],
                             capture_output=True, text=True, timeout=60)
    assert analyze.returncode == 0, analyze.stdout + analyze.stderr
    assert "1.0000" in analyze.stdout  # the move to 1 rad, read from the CANopen run's bag


def test_the_realtime_priority_reaches_every_thread_of_the_master_process() -> None:
    """The threads started before configure (the middleware's) get the priority too: none
    left at normal priority for the real-time bus threads to wait on."""
    from ptos_servo.nodes.canopen_master import realtime_process

    stop = threading.Event()
    earlier = threading.Thread(target=stop.wait, daemon=True)
    earlier.start()
    try:
        try:
            realtime_process(1)
        except PermissionError:
            pytest.skip("SCHED_FIFO refused here (no CAP_SYS_NICE)")
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
        assert earlier.native_id in tasks
        assert {os.sched_getscheduler(t) for t in tasks} == {os.SCHED_FIFO}
    finally:
        for task in os.listdir("/proc/self/task"):
            try:
                os.sched_setscheduler(int(task), os.SCHED_OTHER, os.sched_param(0))
            except ProcessLookupError:
                pass
        stop.set()
        earlier.join(timeout=BOUND)
