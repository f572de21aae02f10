"""Recorder node: raw subscriptions to topics, written to a :class:`BagWriter` by a thread.

Topics are the given names, or every topic in the graph (polled every ``poll_period`` s, so
topics that appear later are recorded too). A topic that cannot be recorded (its type not
installed, or a definition the bag cannot hold: see :mod:`ptos_servo.bag.schema`) is skipped
with one warning naming it and the reason; the others are recorded. Each subscription takes serialized messages
(``raw=True``) with a QoS matching the publishers' offers; the offers are recorded as
``offered_qos_profiles`` and the graph's type hash as ``topic_type_hash``. The executor's
callback only queues ``(topic, bytes, receive time, source time)``; a writer thread empties the
queue into the bag, so compression and file I/O never block the reception of messages.
While the queue is empty the thread wakes when the chunk in progress is due
(:meth:`BagWriter.flush_if_due`), so a message is on disk ``max_chunk_duration`` after it was
written also when no other message follows (a SIGKILL loses no more than that).

``expect`` (topic -> count) and ``on_complete``: once the bag holds at least that many
messages of every expected topic, ``on_complete()`` is called once (from the writer thread):
a run that knows how many samples its loop published learns that the recorder has them all.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any, Callable, Iterable, Mapping

from rclpy.node import Node

from ptos_servo.bag.decode import message_class
from ptos_servo.bag.errors import UnknownTypeError
from ptos_servo.bag.schema import full_definition
from ptos_servo.bag.metadata import BagMetadata
from ptos_servo.bag.writer import BagWriter
from ptos_servo.nodes.draining import take_pending
from ptos_servo.nodes.qos import from_rclpy, request_for_offers

#: Subscription history depth of a best-effort topic (a reliable one keeps all:
#: :func:`~ptos_servo.nodes.qos.request_for_offers`): absorbs bursts while the executor is busy.
QUEUE_DEPTH = 1000


class RecorderNode(Node):
    """Record ``topics`` (all discovered if None) into ``writer`` until :meth:`close`."""

    def __init__(self, writer: BagWriter, topics: Iterable[str] | None = None, *,
                 poll_period: float = 0.2, queue_depth: int = QUEUE_DEPTH,
                 node_name: str = "ptos_recorder", context: Any = None,
                 expect: Mapping[str, int] | None = None,
                 on_complete: Callable[[], None] | None = None):
        super().__init__(node_name, context=context)
        self._writer = writer
        # relative names ("setpoint") resolve against the node's namespace, as a publisher's do
        self._wanted = None if topics is None else {self.resolve_topic_name(t) for t in topics}
        self._depth = queue_depth
        self._topic_subscriptions: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._queue: queue.SimpleQueue[tuple[str, bytes, int, int] | None] = queue.SimpleQueue()
        self.received = 0
        self.counts: dict[str, int] = {}  # messages written per topic
        self._expected = {self.resolve_topic_name(t): n for t, n in (expect or {}).items()}
        self._on_complete = on_complete
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="bag-writer", daemon=True)
        self._thread.start()
        self._poll_timer = self.create_timer(poll_period, self.poll_graph)
        self.poll_graph()

    def poll_graph(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not yet subscribed."""
        for name, types in self.get_topic_names_and_types():
            if name in self._topic_subscriptions or name in self._skipped:
                continue
            if self._wanted is not None and name not in self._wanted:
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers or not types:
                continue  # QoS is matched to publishers: wait until one exists
            try:
                self._subscribe(name, types[0], publishers)
            except Exception as exc:  # noqa: BLE001 - one topic never ends the recording
                self.get_logger().warning(f"not recording {name} [{types[0]}]: {exc}")
                self._skipped.add(name)

    def _subscribe(self, name: str, type_name: str, publishers: list[Any]) -> None:
        """Add ``name`` to the bag and subscribe to it; an exception leaves neither done."""
        full_definition(type_name)  # UnknownTypeError naming why the bag cannot hold it
        cls = message_class(type_name)
        if cls is None:
            raise UnknownTypeError(f"type {type_name} not installed")
        offers = [from_rclpy(p.qos_profile) for p in publishers]
        subscription = self.create_subscription(
            cls, name, self._callback_for(name), request_for_offers(offers, self._depth), raw=True)
        type_hash = publishers[0].topic_type_hash
        try:
            self._writer.add_topic(name, type_name, offers,
                                   str(type_hash) if type_hash.version > 0 else None)
        except BaseException:
            self.destroy_subscription(subscription)
            raise
        self._topic_subscriptions[name] = subscription
        self.get_logger().info(f"recording {name} [{type_name}]")

    def _queuer(self, topic: str) -> Callable[[bytes, dict[str, int]], None]:
        """``queue_message(data, info)`` of ``topic``: to the writer thread, with its times."""
        put = self._queue.put

        def queue_message(data: bytes, info: dict[str, int]) -> None:
            received = info.get("received_timestamp") or time.time_ns()
            put((topic, data, received, info.get("source_timestamp") or received))

        return queue_message

    def _callback_for(self, topic: str):  # noqa: ANN202 - rclpy inspects the arity
        queue_message = self._queuer(topic)

        def callback(data: bytes, info: dict[str, int]) -> None:
            queue_message(data, info)
            # and whatever else waits on this topic: one executor wake-up per burst, not per
            # message (rclpy's wait costs far more than a take; a loaded machine fell behind)
            subscription = self._topic_subscriptions.get(topic)
            if subscription is not None:
                take_pending(subscription, queue_message, raw=True)

        return callback

    def _drain(self) -> None:
        due: float | None = None  # s until the chunk in progress must be closed
        while True:
            try:
                try:
                    item = self._queue.get(timeout=due)
                except queue.Empty:
                    pass  # nothing arrived before the chunk in progress is due
                else:
                    if item is None:
                        return
                    self._writer.write(item[0], item[1], item[2], item[3])
                    self.received += 1
                    self.counts[item[0]] = self.counts.get(item[0], 0) + 1
                    if self._on_complete is not None and self._complete():
                        self._on_complete()
                        self._on_complete = None
                due = self._writer.flush_if_due()
            except BaseException as exc:  # noqa: BLE001 - reported by close()
                self._error = exc
                return

    def _complete(self) -> bool:
        counts = self.counts
        return all(counts.get(topic, 0) >= n for topic, n in self._expected.items())

    def close(self) -> BagMetadata:
        """Take what DDS delivered but the executor has not handed over yet, stop subscribing,
        write what is queued, close the bag; return its metadata."""
        for topic, subscription in self._topic_subscriptions.items():
            take_pending(subscription, self._queuer(topic), raw=True)  # delivered, not yet taken
            self.destroy_subscription(subscription)
        self._topic_subscriptions.clear()
        self.destroy_timer(self._poll_timer)
        self._queue.put(None)
        self._thread.join()
        metadata = self._writer.close()
        if self._error is not None:
            raise self._error
        return metadata


def open_recorder(out: str, topics: Iterable[str] | None = None, *, context: Any = None,
                  **writer_options: Any) -> RecorderNode:
    """In-process recording: a RecorderNode writing a new bag ``out`` (after ``rclpy.init``).

    Add it to the run's executor; at the end ``node.close()`` (returns the BagMetadata) and
    ``node.destroy_node()``. ``writer_options`` go to :class:`BagWriter` (max_bag_size...);
    ``context`` is the rclpy context (default: the global one).
    """
    return RecorderNode(BagWriter(out, **writer_options), topics, context=context)
