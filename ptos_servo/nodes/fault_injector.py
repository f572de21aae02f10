"""The fault injector of ``ptos demo --only faults`` (:mod:`ptos_servo.demo.faults`).

Driven by the simulator's ``encoder`` samples (their stamps: simulated time in lockstep,
wall time in realtime): once the recorder and the controller are there, it sends the move's
target on ``setpoint`` at ``move_at`` and injects ``action`` at ``inject_at`` (both [s]
after its first sample), marking the instant on ``fault_injection`` (std_msgs/Header,
stamp = the sample's stamp, frame_id = the action). For the relayed actions it republishes
each sample on ``encoder_in`` (the controller's encoder, remapped), dropped, frozen, jumped
or re-stamped as the action says. It exits ``duration`` [s] after the injection.

    python -m ptos_servo.nodes.fault_injector --ros-args -p action:=silence -p gap:=0.3
"""

from __future__ import annotations

import math
import os
import signal
import sys
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header

from ptos_msgs.msg import ControllerState, CurrentCommand
from ptos_servo.demo.faults import RELAYED, FaultInjectorParams
from ptos_servo.nodes.draining import subscribe_draining
from ptos_servo.nodes.parameters import DataclassParameters
from ptos_servo.nodes.qos import LOOP_DEPTH, LOOP_QOS


#: States of a closed loop in a row before the case starts (0.2 s of samples).
SETTLE_SAMPLES = 100


def _seconds(stamp: Any) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class FaultInjector(Node):
    """One case's injection on the live loop (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("fault_injector")
        self.p = DataclassParameters(self, FaultInjectorParams).value
        self.done = False
        self._t0: float | None = None
        self._moved = self._injected = False
        self._injected_at = math.nan
        self._frozen: float | None = None
        self._last_stamp: Any = None
        self._marker = self.create_publisher(Header, "fault_injection", 10)
        self._setpoint = self.create_publisher(Float64, "setpoint", 10)
        # the relay and the second source offer what the simulator's encoder writer offers
        # (a recorder asks transient-local only when every publisher of a topic offers it)
        self._relay = (self.create_publisher(JointState, "encoder_in", LOOP_QOS)
                       if self.p.action in RELAYED else None)
        self._extra: Any = None
        self._iq = self.create_publisher(CurrentCommand, "iq_command", 10) if self.p.action == "iq_command" else None
        self._settled = 0
        self._r0 = math.nan
        self._taken: float | None = None
        # draining: one wake-up per burst, so the injector acts on the loop's present sample
        # (one wake-up per message fell ~0.5 s of simulated time behind a loaded lockstep loop)
        subscribe_draining(self, JointState, "encoder", lambda m, _info: self._on_sample(m), LOOP_DEPTH)
        subscribe_draining(self, ControllerState, "controller_state",
                           lambda m, _info: self._on_state(m), LOOP_DEPTH)

    def _on_state(self, msg: ControllerState) -> None:
        """Count the controller's states in a row that show the loop closed (HOLD; with
        no encoder at all: any state)."""
        closed = self.p.action == "no_encoder" or msg.mode == ControllerState.MODE_HOLD
        self._settled = self._settled + 1 if closed else 0
        if self._t0 is None:
            self._r0 = msg.setpoint
        elif self._moved and self._taken is None and msg.setpoint != self._r0:
            self._taken = _seconds(msg.header.stamp)  # the controller took the target

    def _ready(self) -> bool:
        """The loop has been closed for SETTLE_SAMPLES states in a row (the controller's and
        the simulator's topics matched), and the recorder records every topic judged."""
        counts = (self._marker.get_subscription_count() >= 1,
                  self._setpoint.get_subscription_count() >= 2,  # controller, recorder
                  self.count_subscribers("controller_state") >= 2,  # us, recorder
                  self.count_subscribers("motor_state") >= 1,
                  self.count_subscribers("iq_command") >= 2,  # simulator, recorder
                  self._relay is None or self._relay.get_subscription_count() >= 2)
        return self._settled >= SETTLE_SAMPLES and all(counts)

    def _on_sample(self, msg: JointState) -> None:
        t = _seconds(msg.header.stamp)
        if self._t0 is None:
            if not self._ready():
                self._forward(msg, drop=self.p.action == "no_encoder")
                return
            self._t0 = t
        elapsed = t - self._t0
        if not self._moved and elapsed >= self.p.move_at:
            self._moved = True
            self._setpoint.publish(Float64(data=float(self.p.target)))
        if self._moved and self._taken is None and self.p.action == "no_encoder":
            self._taken = t  # no controller_state will show the target taken
        if not self._injected and self._taken is not None and t - self._taken >= self.p.inject_at:
            self._injected, self._injected_at = True, t
            self._marker.publish(Header(stamp=msg.header.stamp, frame_id=self.p.action))
            self._inject(msg)
            self.get_logger().info(f"injected {self.p.action} at t = {t:.6f} s")
        drop = self.p.action == "no_encoder" or (
            self.p.action == "silence" and self._injected and t < self._injected_at + self.p.gap)
        self._forward(msg, drop)
        if self._injected and t - self._injected_at >= self.p.duration:
            self.done = True

    def _inject(self, msg: JointState) -> None:
        action = self.p.action
        if action == "second_publisher":  # a second source on the controller's encoder topic
            self._extra = self.create_publisher(JointState, "encoder", LOOP_QOS)
        elif action == "freeze":
            self._frozen = float(msg.position[0])
        elif action == "jump":
            msg.position = [float(msg.position[0]) + self.p.jump]
        elif action == "stamp_back" and self._last_stamp is not None:
            back = _seconds(self._last_stamp) - self.p.stamp_back
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(back // 1), int(round((back % 1) * 1e9)) % 1_000_000_000
        elif action == "iq_command" and self._iq is not None:
            command = CurrentCommand(iq=float(self.p.iq), id=0.0)
            command.header.stamp = msg.header.stamp
            self._iq.publish(command)
        elif action == "nan_setpoint":
            self._setpoint.publish(Float64(data=math.nan))
        elif action == "quick_stop" and self.p.controller_pid > 0:
            os.kill(self.p.controller_pid, signal.SIGINT)
            self.get_logger().info(f"SIGINT to the controller (pid {self.p.controller_pid})")

    def _forward(self, msg: JointState, drop: bool) -> None:
        if self._relay is None or drop:
            return
        if self._frozen is not None:
            msg.position = [self._frozen]
        self._relay.publish(msg)
        self._last_stamp = msg.header.stamp

    def shutdown(self) -> None:
        """Nothing to stop (the runtime's contract)."""


def main(argv: list[str] | None = None) -> int:
    from ptos_servo.nodes.runtime import init_ros, make_executor, stop_requested

    args = sys.argv[1:] if argv is None else argv
    ros_args = args[args.index("--ros-args") + 1:] if "--ros-args" in args else []
    with stop_requested() as stop:
        rclpy = init_ros(ros_args)
        try:
            node = FaultInjector()
            executor = make_executor("single")
            executor.add_node(node)
            while not (stop.is_set() or node.done) and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            return 0
        finally:
            rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
