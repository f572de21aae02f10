"""A node that watches the loop's topics and talks to the nodes: for tests and benchmarks.

:class:`LoopProbe` records what the controller and the simulator publish and publishes
set-points, in a caller's rclpy context. Every wait is bounded:
:meth:`LoopProbe.spin_until` raises TimeoutError at its deadline.

It ships in the package, not with the tests, because ``make bench`` uses it too
(``bench/bench_loop.py`` measures the loop's timing through it); no node of the product
imports it.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from ptos_servo.nodes.runtime import answered

#: History of the probe's subscriptions: 10 s of a 500 Hz topic
PROBE_DEPTH = 5000
#: The loop's topics a probe subscribes by default.
LOOP_TOPICS = ("controller_state", "iq_command", "encoder", "motor_state")
#: Bound of every wait for a service's response [s] (reset_fault, set_parameters, the
#: lifecycle's): a loaded machine (make test-stress) can take more than 10 s
SERVICE_WAIT = 30.0


class LoopProbe:
    """Subscribes controller_state, iq_command, encoder, motor_state (kept with their
    arrival time, ``time.monotonic()`` [s]); publishes set-points; sets node parameters.

    ``topics``: the subset of :data:`LOOP_TOPICS` to subscribe (the others' lists stay
    empty). A probe is a Python reader of reliable streams that a lockstep loop publishes
    faster than real time; one that cannot keep up falls seconds behind in its history (on
    make test-stress a probe of all four acted on a move only after its 45 s of sample time
    were over), so a test that follows controller_state alone takes that one.
    """

    def __init__(self, context, topics: tuple[str, ...] = LOOP_TOPICS) -> None:
        import rclpy
        from ptos_msgs.msg import ControllerState, CurrentCommand, MotorState
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        self.node = rclpy.create_node("probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.states: list = []
        self.commands: list = []
        self.encoders: list = []
        self.motor: list = []
        #: per topic, the writer's source timestamp [ns, system clock] of each message kept,
        #: aligned with its store (a delay between two writers free of the probe's own lag)
        self.source_ns: dict[str, list[int]] = {}
        self._readers: dict[str, Any] = {}
        unknown = set(topics) - set(LOOP_TOPICS)
        if unknown:
            raise ValueError(f"topics {sorted(unknown)}: choose from {LOOP_TOPICS}")
        for kind, topic, store in ((ControllerState, "controller_state", self.states),
                                   (CurrentCommand, "iq_command", self.commands),
                                   (JointState, "encoder", self.encoders),
                                   (MotorState, "motor_state", self.motor)):
            if topic in topics:
                self._subscribe(kind, topic, store)
        self.setpoint_pub = self.node.create_publisher(Float64, "setpoint", 10)
        self._encoder_pub: Any = None  # created on demand: a second encoder source is a fault
        self._float = Float64
        self._clients: dict[str, Any] = {}
        self._lifecycles: dict[str, Any] = {}

    @property
    def encoder_pub(self):
        """A publisher on ``encoder`` (the probe as the encoder; created at first use)."""
        if self._encoder_pub is None:
            from sensor_msgs.msg import JointState

            self._encoder_pub = self.node.create_publisher(JointState, "encoder", 10)
        return self._encoder_pub

    def drop_encoder_pub(self) -> None:
        """Stop being an encoder source."""
        if self._encoder_pub is not None:
            self.node.destroy_publisher(self._encoder_pub)
            self._encoder_pub = None

    def await_first_answer(self, position: float = 0.0, timeout: float = 20.0) -> None:
        """As the encoder: publish samples at ``position`` [rad], stamped on the probe's
        clock, until the controller answers one on controller_state (its writers may match
        the probe's readers only after the first samples); bounded by ``timeout`` [s]."""
        from sensor_msgs.msg import JointState

        clock = self.node.get_clock()
        deadline = time.monotonic() + timeout
        while True:
            msg = JointState(name=["rotor"], position=[position])
            msg.header.stamp = clock.now().to_msg()
            self.encoder_pub.publish(msg)
            try:
                self.spin_until(lambda: any(m.header.stamp == msg.header.stamp
                                            for _, m in self.states[-5:]), 0.1, "an answer")
                return
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"the controller answered no sample within {timeout} s") from None

    def reset_fault(self, node_name: str = "controller"):
        """Call /<node>/reset_fault (std_srvs/Trigger) (bounded waits); return the response."""
        from std_srvs.srv import Trigger

        client = self._client(Trigger, f"/{node_name}/reset_fault")
        future = client.call_async(Trigger.Request())
        self.spin_until(future.done, SERVICE_WAIT, "the reset_fault response")
        return future.result()

    def change_state(self, transition: str, node_name: str = "controller",
                     timeout: float = SERVICE_WAIT) -> bool:
        """Trigger the lifecycle transition ``transition`` (its label: configure, activate,
        deactivate, cleanup, shutdown) on /<node> (:class:`LifecycleClient`, on this probe's
        node: its subscriptions keep recording meanwhile); True when it succeeded."""
        return self._lifecycle(node_name, timeout).change(transition)

    def lifecycle_state(self, node_name: str = "controller", timeout: float = SERVICE_WAIT) -> str:
        """The label of /<node>'s lifecycle state, bounded by ``timeout`` [s]."""
        return self._lifecycle(node_name, timeout).state()

    def _lifecycle(self, node_name: str, timeout: float):
        """The lifecycle client of /<node>, created once and kept (as :meth:`_client`)."""
        from ptos_servo.nodes.lifecycle_client import LifecycleClient

        client = self._lifecycles.get(node_name)
        if client is None:
            client = self._lifecycles[node_name] = LifecycleClient(
                node_name, timeout, node=self.node, executor=self.executor)
        client.timeout = timeout
        return client

    def _client(self, kind, service: str):
        """The client of ``service``, created once and kept: a new client per call has its
        response reader discovered anew, and on a loaded machine a response came to none
        (calls timed out after the service was ready); bounded wait for the service."""
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(kind, service)
        self.spin_until(client.service_is_ready, SERVICE_WAIT, service)
        return client

    def _subscribe(self, kind, topic: str, store: list) -> None:
        """Append (receive time, message) to ``store`` and the writer's source timestamp to
        ``source_ns[topic]``, draining the topic at each wake-up
        (:mod:`ptos_servo.nodes.draining`: a lockstep loop runs faster than real time, and a
        probe that falls behind may stay on one topic while others wait: a delay between two
        writers is a difference of their source timestamps, not of receive times)."""
        from ptos_servo.nodes.draining import subscribe_draining

        sources = self.source_ns.setdefault(topic, [])

        def on_message(msg, info) -> None:
            store.append((time.monotonic(), msg))
            sources.append(info["source_timestamp"])

        self._readers[topic] = subscribe_draining(self.node, kind, topic, on_message, PROBE_DEPTH)

    def wait_matched(self, topic: str, timeout: float = 30.0) -> None:
        """Until the probe's reader of ``topic`` (controller_state, iq_command, encoder,
        motor_state) has matched a writer: from then on "nothing received" means nothing
        was published (before it, it may mean discovery has not got there); bounded."""
        reader = self._readers[topic]
        self.spin_until(lambda: reader.get_publisher_count() > 0, timeout,
                        f"a writer on {topic} matched")

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``condition()``; TimeoutError naming ``what`` after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what} "
                                   f"(controller_state: {self.recent_states()})")
            self.executor.spin_once(timeout_sec=0.005)

    def recent_states(self, count: int = 5) -> str:
        """The last ``count`` controller_state received, as "mode/fault_bits setpoint" (for
        the message of a failed wait)."""
        if not self.states:
            return "none received"
        shown = ", ".join(f"{m.mode}/{m.fault_bits} r={m.setpoint:.6g}" for _, m in self.states[-count:])
        runs: list[list] = []  # mode/fault_bits of the last 5000, run-length coded
        for _, m in self.states[-PROBE_DEPTH:]:
            if runs and runs[-1][0] == (m.mode, m.fault_bits):
                runs[-1][1] += 1
            else:
                runs.append([(m.mode, m.fault_bits), 1])
        coded = ", ".join(f"{mode}/{bits} x{n}" for (mode, bits), n in runs[-12:])
        return f"{len(self.states)} received, last {shown}; runs {coded}"

    def wait_speed(self, speed: float, timeout: float) -> None:
        """Until a motor_state received from now on shows the rotor faster than ``speed``
        [rad/s] (any message, not only the last: a probe behind a fast lockstep loop may
        see the cruise only in the messages of one drain), bounded by ``timeout`` [s]."""
        seen = [len(self.motor)]

        def reached() -> bool:
            new = self.motor[seen[0]:]
            seen[0] += len(new)
            return any(m.speed > speed for _, m in new)

        self.spin_until(reached, timeout, f"the rotor faster than {speed} rad/s")

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` of wall time (a measurement window, not a wait for an event)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def publish_setpoint(self, r: float) -> None:
        """Publish the set-point r [rad] once the controller subscribes (bounded wait)."""
        self.spin_until(lambda: self.setpoint_pub.get_subscription_count() > 0, 20.0,
                        "the controller's setpoint subscription")
        self.setpoint_pub.publish(self._float(data=float(r)))

    def set_parameters(self, node_name: str, **values):
        """Call /<node>/set_parameters; return the list of SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self._client(SetParameters, f"/{node_name}/set_parameters")
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        # the same values again are harmless: sent again when the response was lost
        future = answered(self.executor, lambda: client.call_async(request), SERVICE_WAIT)
        if future is None:
            raise TimeoutError(f"no set_parameters response within {SERVICE_WAIT} s")
        return future.result().results

    def reset_until_accepted(self, timeout: float = SERVICE_WAIT, node_name: str = "controller"):
        """Call reset_fault until it is accepted (the cause may persist for a moment, e.g.
        the samples of a loaded realtime loop), bounded by ``timeout`` [s]; return the last
        response. "Nothing to reset" ends it too: the fault seen was cleared already (a
        state published before an accepted reset may reach the probe after it)."""
        deadline = time.monotonic() + timeout
        while (not (response := self.reset_fault(node_name)).success
               and "nothing to reset" not in response.message and time.monotonic() < deadline):
            self.spin_for(0.05)
        return response

    def wait_holding(self, since: int = 0, timeout: float = 60.0) -> None:
        """Until 20 samples of HOLD (the drive's start: holding the first sample's position)
        and every topic of the loop received (a holding controller commands, the simulator
        publishes encoder and motor_state): each of the probe's readers matches its writer
        when discovery gets to it, which can be seconds of wall time after the others, when
        a fast lockstep move is over. A fault latched before that by a stall
        of a loaded machine (not the caller's subject, which comes after) is reset; bounded
        by ``timeout`` [s]."""
        from ptos_servo.drive.state import MODE_FAULT, MODE_HOLD
        from ptos_servo.supervision import FAULT_NO_ENCODER

        topics = {"iq_command": self.commands, "encoder": self.encoders, "motor_state": self.motor}
        deadline = time.monotonic() + timeout
        while (sum(m.mode == MODE_HOLD for _, m in self.states[since:]) <= 20
               or not all(topics.values())):
            if time.monotonic() > deadline:
                silent = [name for name, store in topics.items() if not store]
                raise TimeoutError(f"timed out after {timeout} s waiting for the controller to hold "
                                   f"(controller_state: {self.recent_states()}; nothing yet on "
                                   f"{silent or 'no topic missing'})")
            last = self.states[-1][1] if self.states else None
            if last is not None and last.mode == MODE_FAULT and last.fault_bits != FAULT_NO_ENCODER:
                self.reset_until_accepted()
                since = len(self.states)
            self.spin_for(0.05)

    def state_arrays(self, since: int = 0) -> dict[str, np.ndarray]:
        """controller_state received (from index ``since``) as arrays; t from the stamps."""
        msgs = [m for _, m in self.states[since:]]
        return {
            "t": np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs]),
            "r": np.array([m.setpoint for m in msgs]),
            "y": np.array([m.position for m in msgs]),
            "u": np.array([m.u_applied for m in msgs]),
            "mode": np.array([m.mode for m in msgs]),
            "bits": np.array([m.fault_bits for m in msgs]),
            "latency": np.array([m.command_latency for m in msgs]),
        }

    def close(self) -> None:
        """Shut the executor down and destroy the node."""
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
