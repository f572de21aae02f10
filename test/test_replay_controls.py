"""``ptos replay`` controls (issue 12.4): the pausable playback clock (pure), ``--remap``,
``--start-paused`` with the pause/resume services, and the default bounded wait for matched
subscribers (a subscriber that appears after the replayer loses nothing)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cli_helpers
import pytest

from ptos_servo.bag.playclock import PlayClock
from ros_helpers import Processes, processes, ros_env  # noqa: F401  (fixtures)


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_play_clock_stands_still_while_paused() -> None:
    now = FakeTime()
    clock = PlayClock(now=now)
    now.t += 1.5
    assert clock.elapsed() == pytest.approx(1.5)
    assert clock.pause() and not clock.pause() and clock.paused
    now.t += 10.0  # paused 10 s: playback time stays
    assert clock.elapsed() == pytest.approx(1.5)
    assert clock.resume() and not clock.resume() and not clock.paused
    now.t += 0.25
    assert clock.elapsed() == pytest.approx(1.75)  # every later message 10 s later
    assert clock.toggle() is True and clock.paused
    now.t += 3.0
    assert clock.toggle() is False and clock.elapsed() == pytest.approx(1.75)
    clock.restart()
    assert clock.elapsed() == 0.0


def test_play_clock_starts_paused_and_waits() -> None:
    now = FakeTime()
    clock = PlayClock(paused=True, now=now)
    now.t += 5.0
    clock.restart()  # a new pass stays paused
    assert clock.paused and clock.elapsed() == 0.0
    stop = threading.Event()
    stop.set()
    assert clock.wait_until(0.0, stop) is False  # a stop ends a paused wait
    clock.resume()
    stop.clear()
    assert clock.wait_until(0.0, stop) is True  # due: no wait
    now.t += 2.0
    assert clock.wait_until(2.0, stop) is True


def _float_bag(path: Path, topic: str, values: list[float], spacing: float,
               durability: str = "volatile") -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from ptos_servo.bag.metadata import QosProfile
    from ptos_servo.bag.writer import BagWriter

    t0 = 7 * 10**9
    with BagWriter(path) as writer:
        writer.add_topic(topic, "std_msgs/msg/Float64", [QosProfile(durability=durability)])
        for i, value in enumerate(values):
            writer.write(topic, serialize_message(Float64(data=value)), t0 + round(i * spacing * 1e9))


class Listener:
    """A node of the test that records a Float64 topic (values, writers' stamps [s])."""

    def __init__(self, context, topic: str, durability: str = "volatile") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import Float64

        self.node = rclpy.create_node("replay_listener", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.values: list[float] = []
        self.stamps: list[float] = []

        def on_message(msg, info) -> None:
            self.values.append(msg.data)
            self.stamps.append(info["source_timestamp"] * 1e-9)

        qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if durability == "transient_local" else DurabilityPolicy.VOLATILE)
        self.subscription = self.node.create_subscription(Float64, topic, on_message, qos)

    def spin_until(self, condition, timeout: float, what: str, also=lambda: None) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.02)
            also()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, service: str):
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, service)
        self.spin_until(client.service_is_ready, 30.0, service)
        future = client.call_async(Trigger.Request())
        self.spin_until(future.done, 30.0, f"{service} response")
        return future.result()


@pytest.mark.ros
def test_remap_publishes_a_bag_topic_under_another_name(tmp_path: Path, processes: Processes,  # noqa: F811
                                                        ros_context) -> None:
    _float_bag(tmp_path / "bag", "/setpoint", [1.0, 2.0, 3.0, 4.0, 5.0], 0.02)
    listener = Listener(ros_context, "/axis2/setpoint")
    replay = processes.ptos("replay", str(tmp_path / "bag"), "--remap", "/setpoint:=/axis2/setpoint",
                            "--wait-subscribers", "/axis2/setpoint=1")
    root_publishers = []
    listener.spin_until(lambda: len(listener.values) == 5, 60.0, "5 remapped messages",
                        also=lambda: root_publishers.append(listener.node.count_publishers("/setpoint")))
    out, err = replay.communicate(timeout=60)
    assert replay.returncode == 0, out + err
    assert listener.values == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert max(root_publishers) == 0  # nothing was published under the bag's own name


@pytest.mark.ros
def test_a_remap_rcl_refuses_is_one_line(tmp_path: Path) -> None:
    _float_bag(tmp_path / "bag", "/setpoint", [1.0], 0.02)
    replay = cli_helpers.ptos("replay", str(tmp_path / "bag"), "--remap", "/setpoint")  # in process
    assert replay.returncode == 2 and "'/setpoint' is not FROM:=TO" in replay.stderr, replay
    replay = cli_helpers.ptos("replay", str(tmp_path / "bag"), "--remap", "/setpoint:=bad name")
    assert replay.returncode == 2, replay
    err = replay.stderr
    assert err.startswith("ptos: error: --remap") and len(err.strip().splitlines()) == 1, err


@pytest.mark.ros
def test_start_paused_then_resume_pause_resume(tmp_path: Path, processes: Processes,  # noqa: F811
                                               ros_context) -> None:
    """Started paused, nothing is published until ~/resume; a pause mid-play delays every
    later message by the pause (the writers' stamps), none is lost or reordered."""
    spacing, values = 0.1, [float(i) for i in range(10)]
    _float_bag(tmp_path / "bag", "/setpoint", values, spacing)
    listener = Listener(ros_context, "/setpoint")
    replay = processes.ptos("replay", str(tmp_path / "bag"), "--start-paused",
                            "--wait-subscribers", "/setpoint=1")
    assert listener.call("/ptos_replayer/is_paused").success is True
    listener.spin_until(lambda: listener.subscription.get_publisher_count() >= 1, 60.0,
                        "the replayer's publisher")
    listener.spin_for(0.5)
    assert listener.values == []  # paused: nothing published
    resumed = listener.call("/ptos_replayer/resume")
    assert resumed.success is True and resumed.message == "playing"
    listener.spin_until(lambda: len(listener.values) >= 3, 30.0, "3 messages")
    paused = listener.call("/ptos_replayer/pause")
    assert paused.success is True and paused.message == "paused"
    begin, held = time.monotonic(), len(listener.values)
    listener.spin_for(0.8)
    during = len(listener.values) - held
    assert during <= 1  # at most one in flight when the pause took effect
    assert listener.call("/ptos_replayer/toggle_paused").message == "playing"
    pause = time.monotonic() - begin
    listener.spin_until(lambda: len(listener.values) == len(values), 30.0, "every message")
    out, err = replay.communicate(timeout=60)
    assert replay.returncode == 0, out + err
    assert "paused;" in out
    assert listener.values == values
    gaps = [b - a for a, b in zip(listener.stamps, listener.stamps[1:])]
    assert max(gaps) >= spacing + 0.8 * pause - 0.05  # the pause is in the schedule


@pytest.mark.ros
def test_default_wait_for_a_late_subscriber(tmp_path: Path, processes: Processes,  # noqa: F811
                                            ros_context) -> None:
    """Without --wait-subscribers the replayer waits (at most --wait-matched, default 5 s)
    for a subscriber on every topic: one created only after the replayer is up gets every
    message. The default is checked on the parser; the run gives the wait a bound that DDS
    discovery on a loaded machine stays inside (5 s was seen exceeded).

    The topic is transient-local, recorded so and replayed so: the wait is on the writer's
    side matching the subscriber, and the subscriber's side of discovery can come later (seen
    on a fresh clone: a volatile listener got fewer than 3 messages). Then a volatile reader
    misses what was published before its side matched; a transient-local one gets the
    writer's history when it matches, which the replayer keeps alive until acknowledged."""
    from ptos_servo.cli.main import build_parser

    assert build_parser().parse_args(["replay", "b"]).wait_matched == 5.0
    _float_bag(tmp_path / "bag", "/setpoint", [1.0, 2.0, 3.0], 0.01, durability="transient_local")
    import rclpy

    watcher = rclpy.create_node("replay_watcher", context=ros_context)
    replay = processes.ptos("replay", str(tmp_path / "bag"), "--wait-matched", "60")
    deadline = time.monotonic() + 60
    while "ptos_replayer" not in watcher.get_node_names():
        assert time.monotonic() < deadline and replay.poll() is None, "replayer did not start"
        time.sleep(0.05)  # polling the graph (no callback to spin for)
    listener = Listener(ros_context, "/setpoint", durability="transient_local")  # only now
    listener.spin_until(lambda: len(listener.values) == 3, 30.0, "3 messages")
    out, err = replay.communicate(timeout=60)
    assert replay.returncode == 0 and "no subscriber matched" not in out, out + err
    alone = cli_helpers.ptos("replay", str(tmp_path / "bag"), "--topics", "/setpoint",  # in process
                             "--remap", "/setpoint:=/nobody", "--wait-matched", "0.5")
    assert alone.returncode == 0 and "no subscriber matched after 0.5 s: /nobody" in alone.stdout, alone
