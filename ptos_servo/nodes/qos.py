"""Conversion between rclpy QoS profiles and the bag core's :class:`QosProfile`."""

from __future__ import annotations

import time
from typing import Any, Iterable

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)

from ptos_servo.bag.metadata import INFINITE_NS, QosProfile

_ENUMS = {"history": HistoryPolicy, "reliability": ReliabilityPolicy,
          "durability": DurabilityPolicy, "liveliness": LivelinessPolicy}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def from_rclpy(profile: QoSProfile) -> QosProfile:
    """The core profile of an rclpy one (as a publisher offers it in the graph)."""
    kwargs: dict[str, Any] = {key: getattr(profile, key).name.lower() for key in _ENUMS}
    for key in _DURATIONS:
        kwargs[key] = min(max(getattr(profile, key).nanoseconds, 0), INFINITE_NS)
    return QosProfile(depth=int(profile.depth),
                      avoid_ros_namespace_conventions=bool(
                          profile.avoid_ros_namespace_conventions), **kwargs)


def to_rclpy(profile: QosProfile, min_depth: int = 10) -> QoSProfile:
    """An rclpy profile to publish with a recorded one ("unknown" policies -> defaults).

    Infinite durations become 0 ("unspecified", the same meaning) and the depth is at least
    ``min_depth`` so a replay burst is not dropped by the publisher's own history.
    """
    def policy(key: str, default: str) -> object:
        value = getattr(profile, key)
        return _ENUMS[key][(default if value == "unknown" else value).upper()]

    def duration(key: str) -> Duration:
        ns = getattr(profile, key)
        return Duration(nanoseconds=0 if ns >= INFINITE_NS else ns)

    history = policy("history", "keep_last")
    return QoSProfile(
        history=history, depth=max(profile.depth, min_depth),
        reliability=policy("reliability", "reliable"),
        durability=policy("durability", "volatile"),
        liveliness=policy("liveliness", "system_default"),
        deadline=duration("deadline"), lifespan=duration("lifespan"),
        liveliness_lease_duration=duration("liveliness_lease_duration"),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def request_for_offers(offers: Iterable[QosProfile], depth: int) -> QoSProfile:
    """Subscription QoS matching every publisher (rosbag2's adapt_request_to_offers).

    Reliable only if all publishers are, transient-local only if all are. A reliable request
    keeps all: a keep-last reader acknowledges a sample as it enters its history and drops
    the oldest not yet taken when a burst (a writer's repair after a stall) overflows it,
    so the writer counts as delivered what the node never got; a keep-all reader withholds
    the acknowledgement while its history is full and the writer sends the sample again.
    Best effort: keep-last ``depth``.
    """
    offered = list(offers)
    reliable = bool(offered) and all(p.reliability == "reliable" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


#: History depth of the loop's publishers (encoder, iq_command, controller_state,
#: motor_state): a second at 500 Hz, so that a recorder that stalls for a while (a busy
#: machine) still receives every sample once it catches up, instead of the publisher
#: overwriting what was not yet acknowledged.
LOOP_DEPTH = 500

#: QoS of the loop's publishers: reliable, keep-last LOOP_DEPTH and transient-local, so that
#: a recorder whose reader the writer matched late (discovery on a busy machine can take
#: most of a second after the recorder subscribed, longer than a short lockstep move)
#: still gets the samples published before, up to LOOP_DEPTH of them (a volatile
#: reader, such as the controller's and the simulator's own, gets no history).
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOOP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def wait_all_acked(publishers: Iterable[Any], timeout: float) -> bool:
    """Wait until every matched reliable subscription of each of ``publishers`` has
    acknowledged every sample published (a reader acknowledges at the writer's heartbeat,
    and asks there for a sample it lost: Fast DDS every 3 s), at most ``timeout`` [s] in all
    (0: do not wait); False if time ran out first."""
    if timeout <= 0.0:
        return True
    give_up = time.monotonic() + timeout
    for publisher in publishers:
        left = max(0.0, give_up - time.monotonic())
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            return False
    return True
