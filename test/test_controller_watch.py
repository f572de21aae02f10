"""A realtime set-point driver paced by the drive (``ptos setpoint --wait-controller``, as
``ptos run`` starts it): no set-point before the controller answers encoder samples, and
each hold counted from when the controller reports the target in use."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from ptos_servo.cli import run as run_cli
from ptos_servo.drive.state import MODE_FAULT, MODE_HOLD, MODE_IDLE, MODE_PTOS, MODE_QUICK_STOP
from ptos_servo.nodes.controller_watch import answering, in_use
from ptos_servo.processes import ptos_argv
from ptos_servo.supervision import FAULT_NO_ENCODER

HOLD = 0.3  # [s]
#: How long the fake controller delays reporting the first target in use [s]: longer than
#: the hold, so a driver on wall time alone would publish the next target before it.
LATE = 0.6


def _state(mode: int, position: float, setpoint: float = math.nan) -> SimpleNamespace:
    return SimpleNamespace(mode=mode, position=position, setpoint=setpoint)


def test_answering_and_in_use() -> None:
    assert answering(_state(MODE_HOLD, 0.0)) and answering(_state(MODE_IDLE, 1.0))
    assert answering(_state(MODE_PTOS, -2.0))
    assert not answering(_state(MODE_FAULT, math.nan))  # NO_ENCODER: no sample yet
    assert not answering(_state(MODE_FAULT, 0.5))  # latched: set-points ignored
    assert not answering(_state(MODE_QUICK_STOP, 0.5)) and not answering(_state(MODE_HOLD, math.nan))
    assert in_use(_state(MODE_HOLD, 0.0, 3.0), 3.0, 0.0)
    assert in_use(_state(MODE_HOLD, 0.0, 3.0), 3.0, None)
    assert not in_use(_state(MODE_HOLD, 0.0, 0.0), 3.0, 0.0)
    assert in_use(_state(MODE_HOLD, 0.0, 2.5), 3.0, 0.0)  # clamped to a soft limit
    assert not in_use(_state(MODE_HOLD, 0.0, 2.5), 3.0, None)
    assert not in_use(_state(MODE_FAULT, math.nan, math.nan), 3.0, 0.0)


def _plan(*words: str) -> dict[str, list[str]]:
    parser = argparse.ArgumentParser()
    run_cli.register(parser.add_subparsers())
    return dict(run_cli.commands(parser.parse_args(["run", *words])))


def test_run_paces_realtime_drivers_by_the_controller_and_the_recorder(tmp_path: Path) -> None:
    realtime = _plan("--setpoints", "--sequence 0 1 --hold 0.2")["setpoint"]
    assert "--wait-controller" in realtime and "--wait-subscribers" not in realtime
    recorded = _plan("--setpoints", "--sequence 0 1 --hold 0.2", "--record",
                     str(tmp_path / "bag"))["setpoint"]
    assert recorded[recorded.index("--subscribers") + 1] == "2"  # controller, recorder
    # the recorder subscribes each topic once it sees a publisher: the loop's ones too
    assert recorded[recorded.index("--wait-subscribers") + 1:][:4] == [
        "encoder=2", "iq_command=2", "controller_state=1", "motor_state=1"]
    lockstep = _plan("--mode", "lockstep", "--setpoints", "--sequence 0 1 --hold 0.2")
    assert "--wait-controller" not in lockstep["setpoint"]  # simulated time: its own barrier


class FakeController:
    """Publishes controller_state as the drive would (``answer`` True: holding on samples,
    reporting ``reported`` as its set-point; False: the NO_ENCODER fault); records the
    set-points received with their arrival time (time.monotonic() [s])."""

    def __init__(self, context) -> None:
        import rclpy
        from ptos_msgs.msg import ControllerState
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64

        self.node = rclpy.create_node("controller", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.answer = False
        self.reported = 0.0
        self.received: list[tuple[float, float]] = []
        self._msg = ControllerState()
        self._pub = self.node.create_publisher(ControllerState, "controller_state", 10)
        self.node.create_subscription(
            Float64, "setpoint", lambda m: self.received.append((time.monotonic(), m.data)), 10)
        self.node.create_timer(0.002, self._publish)

    def _publish(self) -> None:
        msg = self._msg
        msg.mode = MODE_HOLD if self.answer else MODE_FAULT
        msg.fault_bits = 0 if self.answer else FAULT_NO_ENCODER
        msg.position = 0.0 if self.answer else math.nan
        msg.setpoint = self.reported
        self._pub.publish(msg)

    def spin_until(self, condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.005)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_setpoint_driver_waits_for_the_loop_and_holds_from_the_controllers_take(
        tmp_path: Path, processes, ros_context) -> None:
    fake = FakeController(ros_context)
    try:
        driver = processes.start("setpoint", ptos_argv(
            "setpoint", "--sequence", "1", "2", "--hold", str(HOLD), "--wait-controller"))
        fake.spin_until(lambda: fake.node.count_publishers("/setpoint") > 0
                        and fake.node.count_subscribers("/controller_state") > 0, 30.0,
                        "the driver's publisher and subscription")
        # the controller is there (subscribed) but answers no sample: nothing is published
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # a window of the NO_ENCODER fault
            fake.executor.spin_once(timeout_sec=0.005)
        assert fake.received == []
        fake.answer = True
        fake.spin_until(lambda: len(fake.received) >= 1, 30.0, "the first set-point")
        assert fake.received[0][1] == 1.0
        # the controller reports the target only LATE s on (a stalled controller)
        end = fake.received[0][0] + LATE
        while time.monotonic() < end:
            fake.executor.spin_once(timeout_sec=0.005)
        assert len(fake.received) == 1, fake.received  # not on wall time from publishing
        fake.reported, taken = 1.0, time.monotonic()
        fake.spin_until(lambda: len(fake.received) >= 2, 30.0, "the second set-point")
        assert fake.received[1][1] == 2.0
        assert fake.received[1][0] - taken >= HOLD  # the hold counts from the take
        fake.reported = 2.0
        fake.spin_until(lambda: not driver.running, 30.0, "the driver to end after its hold")
        assert driver.popen.returncode == 0, driver.log_path.read_text()
    finally:
        fake.close()
