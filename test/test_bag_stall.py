"""A recorder that stalls loses nothing once it resumes, and says when it holds a run's samples.

A reliable reader that stalls until its shared-memory port (512 messages) overflows holds
every later sample back until the writer sends the lost ones again, at the writer's next
heartbeat (Fast DDS: every 3 s). Here ``ptos record`` is stopped (SIGSTOP) while a writer
publishes 2000 samples in a burst, then continued:

* the writer's last words (:func:`ptos_servo.nodes.qos.wait_all_acked` within
  ``LAST_WORDS_TIMEOUT``, as a recorded realtime run's controller and simulator end) find
  every sample acknowledged, and the bag holds them all;
* with ``--expect TOPIC=N --notify-fd FD`` the recorder reports ``complete`` on FD once the
  bag holds them (a recorded lockstep run's end), and only then.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import time
from pathlib import Path

import pytest

TOPIC = "/stall_test"
BURST = 2000  # samples published while the recorder is stopped: far more than 512

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def _writer(ros_context):  # noqa: ANN202 - (node, publisher)
    """A node publishing Float64 on TOPIC with the loop's QoS and a history deep enough
    that the burst itself overwrites nothing."""
    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64

    from ptos_servo.nodes.qos import LOOP_QOS

    node = rclpy.create_node("stall_writer", context=ros_context)
    qos = QoSProfile(history=LOOP_QOS.history, depth=2 * BURST,
                     reliability=LOOP_QOS.reliability, durability=LOOP_QOS.durability)
    return node, node.create_publisher(Float64, TOPIC, qos)


def _wait_subscribed(publisher, recorder) -> None:
    give_up = time.monotonic() + 60.0
    while publisher.get_subscription_count() < 1:  # the recorder's reader matched
        assert time.monotonic() < give_up, "the recorder never subscribed"
        assert recorder.popen.poll() is None, "ptos record ended"
        time.sleep(0.01)


def _stalled_burst(publisher, recorder) -> None:
    from rclpy.duration import Duration
    from std_msgs.msg import Float64

    publisher.publish(Float64(data=-1.0))
    assert publisher.wait_for_all_acked(Duration(seconds=30)), "the first sample"
    recorder.popen.send_signal(signal.SIGSTOP)
    try:
        for k in range(BURST):
            publisher.publish(Float64(data=float(k)))
    finally:
        recorder.popen.send_signal(signal.SIGCONT)


def _recorded(out: Path) -> list[float]:
    from ptos_servo.bag.decode import read_topic_arrays
    from ptos_servo.bag.reader import BagReader

    return read_topic_arrays(BagReader(out), TOPIC, ["data"])["data"].tolist()


def test_stalled_recorder_gets_every_sample_before_the_writer_ends(
        tmp_path: Path, processes, ros_context) -> None:
    from ptos_servo.cli.loop import LAST_WORDS_TIMEOUT
    from ptos_servo.nodes.qos import wait_all_acked

    out = tmp_path / "bag"
    node, publisher = _writer(ros_context)
    try:
        recorder = processes.start("record", [sys.executable, "-m", "ptos_servo.cli.main",
                                              "record", str(out), "--topics", TOPIC])
        _wait_subscribed(publisher, recorder)
        _stalled_burst(publisher, recorder)
        assert wait_all_acked((publisher,), LAST_WORDS_TIMEOUT), (
            f"not every sample acknowledged {LAST_WORDS_TIMEOUT} s after the stall")
    finally:
        node.destroy_node()
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.popen.wait(60) == 0
    assert _recorded(out) == [-1.0, *map(float, range(BURST))]


def test_recorder_reports_once_it_holds_the_expected_samples(
        tmp_path: Path, processes, ros_context) -> None:
    from ptos_servo.cli.run import RECORDED_TIMEOUT, recorder_holds_all

    out = tmp_path / "bag"
    notify, report = os.pipe()
    node, publisher = _writer(ros_context)
    try:
        recorder = processes.start("record", [
            sys.executable, "-m", "ptos_servo.cli.main", "record", str(out), "--topics", TOPIC,
            "--expect", f"{TOPIC.lstrip('/')}={BURST + 1}", "--notify-fd", str(report)],
            pass_fds=(report,))
        os.close(report)
        _wait_subscribed(publisher, recorder)
        _stalled_burst(publisher, recorder)
        assert recorder_holds_all(notify, RECORDED_TIMEOUT), "no report within the bound"
        # the report came with the last expected sample, not before: the bag has them all
        recorder.popen.send_signal(signal.SIGINT)
        assert recorder.popen.wait(60) == 0
        assert _recorded(out) == [-1.0, *map(float, range(BURST))]
    finally:
        node.destroy_node()
        os.close(notify)


def test_recorder_does_not_report_short_of_the_expected_samples(
        tmp_path: Path, processes, ros_context) -> None:
    from std_msgs.msg import Float64

    notify, report = os.pipe()
    node, publisher = _writer(ros_context)
    try:
        recorder = processes.start("record", [
            sys.executable, "-m", "ptos_servo.cli.main", "record", str(tmp_path / "bag"),
            "--topics", TOPIC, "--expect", f"{TOPIC}=11", "--notify-fd", str(report)],
            pass_fds=(report,))
        os.close(report)
        _wait_subscribed(publisher, recorder)
        for k in range(10):
            publisher.publish(Float64(data=float(k)))
        assert not select.select([notify], [], [], 2.0)[0], "reported with 10 of 11"
        publisher.publish(Float64(data=10.0))
        assert select.select([notify], [], [], 30.0)[0] and os.read(notify, 64) == b"complete\n"
        recorder.popen.send_signal(signal.SIGINT)
        assert recorder.popen.wait(60) == 0
    finally:
        node.destroy_node()
        os.close(notify)
