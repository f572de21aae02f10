"""A recorder that stalls loses nothing once it resumes (the package's DDS profile).

A reliable reader that stalls until its shared-memory port (512 messages) overflows holds
every later sample back until the writer sends the lost ones again, at the writer's next
heartbeat: 3 s by Fast DDS's default, 0.1 s with :mod:`ptos_servo.nodes.dds`. On CI a
controller ended 2.3 s after such a loss and a recorded lockstep run kept 133 of its 401
controller_state messages. Here ``ptos record`` is stopped (SIGSTOP) while a writer
publishes 2000 samples in a burst, continued, and the writer's last words
(:func:`ptos_servo.nodes.qos.wait_all_acked` within LAST_WORDS_ACK_TIMEOUT, as the controller
and the simulator end) must find every sample acknowledged; the bag then holds them all.
Without the profile the same test fails: the acknowledgement came 1.7 s after the burst
(measured, twice) against the 1 s bound.
"""

from __future__ import annotations

import os
import signal
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ptos_servo.nodes.dds import (PROFILES_FILE, PROFILES_VARIABLE, WORKING_DIRECTORY_PROFILES,
                                  use_package_profiles)

TOPIC = "/stall_test"
BURST = 2000  # samples published while the recorder is stopped: far more than 512


def test_profile_sets_a_0_1_s_heartbeat_and_nothing_else() -> None:
    namespace = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(PROFILES_FILE).getroot()
    assert [child.tag.split("}")[1] for child in root] == ["data_writer"]
    writer = root.find("p:data_writer", namespace)
    assert writer is not None and writer.get("is_default_profile") == "true"
    period = writer.find("p:times/p:heartbeatPeriod", namespace)
    assert period is not None
    seconds = int(period.findtext("p:sec", "", namespace)) + int(
        period.findtext("p:nanosec", "", namespace)) * 1e-9
    assert seconds == pytest.approx(0.1)
    assert [e.tag.split("}")[1] for e in writer.iter()] == [
        "data_writer", "times", "heartbeatPeriod", "sec", "nanosec"]


def test_package_profile_unless_the_user_chose_another(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    env: dict[str, str] = {}
    assert use_package_profiles(env) and env == {PROFILES_VARIABLE: str(PROFILES_FILE)}
    assert use_package_profiles(env)  # again: unchanged
    env = {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    assert use_package_profiles(env) and env[PROFILES_VARIABLE] == str(PROFILES_FILE)
    own = {PROFILES_VARIABLE: "/etc/my_profiles.xml"}
    assert not use_package_profiles(own) and own == {PROFILES_VARIABLE: "/etc/my_profiles.xml"}
    other = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert not use_package_profiles(other) and PROFILES_VARIABLE not in other
    (tmp_path / WORKING_DIRECTORY_PROFILES).write_text("<profiles/>")
    here: dict[str, str] = {}
    assert not use_package_profiles(here) and here == {}


def test_the_test_run_and_its_children_use_it() -> None:
    """conftest sets it, as ptos's init_ros does for every node process."""
    assert os.environ[PROFILES_VARIABLE] == str(PROFILES_FILE)


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_stalled_recorder_gets_every_sample_before_the_writer_ends(
        tmp_path: Path, processes, ros_context) -> None:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64

    from ptos_servo.bag.decode import read_topic_arrays
    from ptos_servo.bag.reader import BagReader
    from ptos_servo.nodes.qos import LAST_WORDS_ACK_TIMEOUT, LOOP_QOS, wait_all_acked

    node = rclpy.create_node("stall_writer", context=ros_context)
    try:
        # the loop's QoS with a history deep enough that the burst itself overwrites nothing
        qos = QoSProfile(history=LOOP_QOS.history, depth=2 * BURST,
                         reliability=LOOP_QOS.reliability, durability=LOOP_QOS.durability)
        publisher = node.create_publisher(Float64, TOPIC, qos)
        out = tmp_path / "bag"
        recorder = processes.start("record", [sys.executable, "-m", "ptos_servo.cli.main",
                                              "record", str(out), "--topics", TOPIC])
        give_up = time.monotonic() + 60.0
        while publisher.get_subscription_count() < 1:  # the recorder subscribed (graph event)
            assert time.monotonic() < give_up, "the recorder never subscribed"
            assert recorder.popen.poll() is None, "ptos record ended"
            time.sleep(0.01)
        publisher.publish(Float64(data=-1.0))
        assert publisher.wait_for_all_acked(Duration(seconds=30)), "the first sample"
        recorder.popen.send_signal(signal.SIGSTOP)
        try:
            for k in range(BURST):
                publisher.publish(Float64(data=float(k)))
        finally:
            recorder.popen.send_signal(signal.SIGCONT)
        assert wait_all_acked((publisher,), LAST_WORDS_ACK_TIMEOUT), (
            f"not every sample acknowledged {LAST_WORDS_ACK_TIMEOUT} s after the stall")
    finally:
        node.destroy_node()
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.popen.wait(60) == 0
    data = read_topic_arrays(BagReader(out), TOPIC, ["data"])
    assert data["data"].tolist() == [-1.0, *map(float, range(BURST))]
