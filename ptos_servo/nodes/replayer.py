"""Replayer: republish a bag's serialized messages with their recorded timing.

One publisher a topic, with the QoS the bag recorded (first offered profile; rclpy defaults if
none), publishing the raw CDR bytes (``Publisher.publish(bytes)``). Timing follows
:func:`ptos_servo.bag.playback.playback_schedule`; ``/clock`` (rosgraph_msgs/Clock, best effort
depth 1 as rclpy's time source subscribes) when ``clock_hz > 0``.

Before playing, :meth:`ReplayerNode.wait_for_matched` waits (bounded) until every publisher has
matched a subscription: a message published before its reader is matched is lost (volatile
durability), and discovery on a loaded machine takes seconds. :meth:`ReplayerNode.wait_for_subscribers`
requires given counts (a live loop replayed into, a recorder); after playing,
:meth:`ReplayerNode.wait_for_acked` waits until reliable subscribers hold every message.

``remap`` rules (``FROM:=TO``, rcl's topic remapping, local to this node) publish a bag topic
under another name: ``/setpoint:=/axis2/setpoint``. Pause and resume (services of
``std_srvs/srv/Trigger``, named as ``ros2 bag play``'s player names its own): ``~/pause``,
``~/resume``, ``~/toggle_paused`` and ``~/is_paused`` (its ``success`` is True while paused,
its message ``paused`` or ``playing``); the playback time stands still while paused
(:class:`~ptos_servo.bag.playclock.PlayClock`). The services need the node spun (the replay
command spins it on a thread of its own while it plays).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Iterable

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ptos_servo.bag.decode import message_class
from ptos_servo.bag.errors import UnknownTypeError
from ptos_servo.bag.metadata import QosProfile
from ptos_servo.bag.playclock import PlayClock
from ptos_servo.bag.playback import playback_end, playback_schedule
from ptos_servo.bag.reader import BagReader
from ptos_servo.errors import PtosError
from ptos_servo.nodes.qos import to_rclpy, wait_all_acked

#: Publisher history depth at least: a bag's burst (many messages at one time) is not dropped.
REPLAY_DEPTH = 1000
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


@dataclass
class ReplayStats:
    """Messages published and how late each was against its schedule [s]."""

    published: int = 0
    clock_ticks: int = 0
    lateness: list[float] = field(default_factory=list)


class ReplayerNode(Node):
    """Publishers for a bag's topics; :meth:`play` runs one or more passes."""

    def __init__(self, reader: BagReader, topics: Iterable[str] | None = None,
                 clock: bool = False, node_name: str = "ptos_replayer",
                 remap: Iterable[str] = (), start_paused: bool = False):
        rules = [word for rule in remap for word in ("-r", rule)]
        super().__init__(node_name, cli_args=["--ros-args", *rules] if rules else None)
        self.reader = reader
        self.play_clock = PlayClock(paused=start_paused)
        self._add_pause_services()
        names = list(reader.topics) if topics is None else list(topics)
        missing = [n for n in names if n not in reader.topics]
        if missing:
            raise UnknownTypeError(f"bag {reader.path} has no topic {', '.join(missing)} "
                                   f"(topics: {', '.join(sorted(reader.topics))})")
        self._topic_publishers: dict[str, Any] = {}
        for name in names:
            info = reader.topics[name]
            cls = message_class(info.type) if info.type else None
            if cls is None:
                problem = (f"cannot replay {name}: type {info.type or '?'} is not installed "
                           "(a publisher needs its type support)")
                if topics is not None:
                    raise UnknownTypeError(problem)
                self.get_logger().warning(f"{problem}; skipping its {info.message_count} messages")
                continue
            offered = info.offered_qos_profiles[0] if info.offered_qos_profiles else QosProfile()
            self._topic_publishers[name] = self.create_publisher(
                cls, name, to_rclpy(offered, min_depth=REPLAY_DEPTH))
        self.topics = list(self._topic_publishers)
        self._clock_publisher = None
        if clock:
            from rosgraph_msgs.msg import Clock

            self._clock_msg = Clock()
            self._clock_publisher = self.create_publisher(Clock, "/clock", CLOCK_QOS)

    def _add_pause_services(self) -> None:
        """``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/is_paused`` (std_srvs/Trigger)."""
        from std_srvs.srv import Trigger

        clock = self.play_clock

        def state() -> str:
            return "paused" if clock.paused else "playing"

        def answer(changed: bool, response: Any) -> Any:
            response.success, response.message = changed, state()
            return response

        def toggle(_request: Any, response: Any) -> Any:
            clock.toggle()
            return answer(True, response)

        # success: pause / resume changed the state; is_paused: paused
        handlers = {
            "pause": lambda _req, res: answer(clock.pause(), res),
            "resume": lambda _req, res: answer(clock.resume(), res),
            "toggle_paused": toggle,
            "is_paused": lambda _req, res: answer(clock.paused, res),
        }
        for name, handler in handlers.items():
            self.create_service(Trigger, f"~/{name}", handler)

    def wait_for_subscribers(self, counts: dict[str, int], timeout: float,
                             stop: threading.Event, poll: float = 0.02) -> bool:
        """Wait until each topic of ``counts`` has at least that many subscriptions: matched
        by its publisher for a replayed topic, else in the graph (any topic: e.g. a node's
        input, proving the node is up). Relative names resolve against the node's namespace.

        Returns False if ``stop`` was set; raises PtosError after ``timeout`` [s].
        """
        short = self._wait_for_counts(counts, timeout, stop, poll)
        if short is None:
            return False
        if short:
            raise PtosError(f"subscribers missing after {timeout} s ({', '.join(short)})")
        return True

    def wait_for_matched(self, timeout: float, stop: threading.Event,
                         poll: float = 0.02) -> list[str] | None:
        """Wait until every publisher (``/clock`` too) has matched at least one subscription,
        at most ``timeout`` [s]. Returns the topics still unmatched then (``[]``: all matched),
        or None if ``stop`` was set."""
        counts = {p.topic_name: 1 for p in self._publishers_by_name().values()}
        return self._wait_for_counts(counts, timeout, stop, poll)

    def wait_for_acked(self, timeout: float) -> bool:
        """Wait until every matched reliable subscription acknowledged every published message
        (best-effort publishers: at once), at most ``timeout`` [s] in all; False on timeout."""
        return wait_all_acked(self._publishers_by_name().values(), timeout)

    def _wait_for_counts(self, counts: dict[str, int], timeout: float, stop: threading.Event,
                         poll: float) -> list[str] | None:
        """Poll until each topic has its count; the topics short of it after ``timeout``
        (``[]``: none), or None if ``stop`` was set."""
        wanted = {self.resolve_topic_name(t): n for t, n in counts.items()}
        publishers = self._publishers_by_name()
        give_up = time.monotonic() + timeout
        while True:
            have = {t: self._subscriptions_of(publishers.get(t), t) for t in wanted}
            short = [f"{t}: {have[t]} of {n}" for t, n in wanted.items() if have[t] < n]
            if not short or time.monotonic() > give_up:
                return short
            if stop.wait(poll):
                return None

    def _publishers_by_name(self) -> dict[str, Any]:
        """Every publisher of the replay by its resolved name (a bag's relative ``AAA`` is
        published as ``/AAA``, the name the graph and ``--wait-subscribers`` use)."""
        publishers = list(self._topic_publishers.values())
        if self._clock_publisher is not None:
            publishers.append(self._clock_publisher)
        return {p.topic_name: p for p in publishers}

    def _subscriptions_of(self, publisher: Any, topic: str) -> int:
        """Subscriptions matched by ``publisher`` (not merely in the graph: a reader the
        writer has not matched yet misses what is published now); else the graph's count."""
        return publisher.get_subscription_count() if publisher else self.count_subscribers(topic)

    def play(self, *, rate: float = 1.0, start_offset: float = 0.0, loop: bool = False,
             clock_hz: float = 40.0, to_end: bool = False,
             stop: threading.Event | None = None) -> ReplayStats:
        """Publish the bag (again and again with ``loop``) until done or ``stop`` is set, on
        :attr:`play_clock` (paused: nothing is published, the schedule waits).

        ``to_end``: a pass lasts until the bag's last message of any topic is due, so a
        replay of some topics lasts as long as the recorded run.
        """
        stop = stop or threading.Event()
        stats = ReplayStats()
        hz = clock_hz if self._clock_publisher is not None else 0.0
        clock = self.play_clock
        while not stop.is_set():
            clock.restart()
            pass_published = stats.published
            for event in playback_schedule(self.reader, rate=rate, topics=self.topics,
                                           start_offset=start_offset, clock_hz=hz):
                if not clock.wait_until(event.at, stop):
                    break
                if event.message is None:
                    self._publish_clock(event.bag_time)
                    stats.clock_ticks += 1
                    continue
                self._topic_publishers[event.message.topic].publish(event.message.data)
                stats.lateness.append(clock.elapsed() - event.at)
                stats.published += 1
            if to_end and not stop.is_set():
                clock.wait_until(playback_end(self.reader, rate=rate, start_offset=start_offset),
                                 stop)
            if not loop or pass_published == stats.published:
                break  # one pass, or a loop over nothing to publish
        return stats

    def _publish_clock(self, bag_time: int) -> None:
        assert self._clock_publisher is not None
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(bag_time, 10**9)
        self._clock_publisher.publish(self._clock_msg)
