"""metadata.yaml and QoS profiles as rosbag2 Jazzy (metadata version 9) writes them.

Version 9 stores a topic's ``offered_qos_profiles`` in metadata.yaml as a YAML sequence of
mappings with policy names (``keep_last``, ``reliable``, ``volatile``, ``automatic``), and in the
MCAP channel metadata as the YAML text of that same sequence. Versions 4 to 8 (older bags) hold
a YAML *string* with the policies as rmw enum integers; both are read here. Durations are
``{sec, nsec}``; rmw's "infinite" is ``{9223372036, 854775807}``. Times are in ns.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ptos_servo.bag.access import exists, read_text
from ptos_servo.bag.errors import BagFormatError, BagNotFoundError

METADATA_FILENAME = "metadata.yaml"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
STORAGE_IDENTIFIER = "mcap"
INFINITE_NS = 9223372036854775807

# rmw enum order (rmw/types.h); index = the integer older metadata versions store
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "", "manual_by_topic", "unknown", "best_available")
_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY,
             "liveliness": LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


@dataclass(frozen=True)
class QosProfile:
    """A QoS profile; policies by rmw name, durations in ns (0 = unspecified)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: int = 0
    lifespan: int = 0
    liveliness: str = "system_default"
    liveliness_lease_duration: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in _POLICIES.items():
            if getattr(self, name) not in allowed or not getattr(self, name):
                raise BagFormatError(f"QoS {name}={getattr(self, name)!r} not one of {allowed}")
        if self.depth < 0:
            raise BagFormatError(f"QoS depth={self.depth} must be >= 0")
        for name in _DURATIONS:
            if not 0 <= getattr(self, name) <= INFINITE_NS:
                raise BagFormatError(f"QoS {name}={getattr(self, name)} ns outside [0, 2^63)")

    def to_yaml_node(self, version: int = METADATA_VERSION) -> dict[str, Any]:
        """The mapping rosbag2 writes for this profile (names for v9, integers before)."""
        node: dict[str, Any] = {}
        for key, value in asdict(self).items():
            if key in _POLICIES:
                value = value if version >= 9 else _POLICIES[key].index(value)
            elif key in _DURATIONS:
                value = {"sec": value // 1_000_000_000, "nsec": value % 1_000_000_000}
            node[key] = value
        return node

    @classmethod
    def from_yaml_node(cls, node: dict[str, Any]) -> QosProfile:
        """Parse one profile mapping of any metadata version (integers or names)."""
        try:
            kwargs: dict[str, Any] = {}
            for key, allowed in _POLICIES.items():
                value = node[key]
                kwargs[key] = allowed[value] if isinstance(value, int) else str(value)
            for key in _DURATIONS:
                ns = int(node[key]["sec"]) * 1_000_000_000 + int(node[key]["nsec"])
                kwargs[key] = min(ns, INFINITE_NS)  # Foxy-era "infinite" values saturate
            kwargs["depth"] = int(node["depth"])
            kwargs["avoid_ros_namespace_conventions"] = bool(
                node.get("avoid_ros_namespace_conventions", False))
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            raise BagFormatError(f"unreadable QoS profile {node!r}: {exc}") from None
        return cls(**kwargs)


def qos_to_yaml(profiles: list[QosProfile] | tuple[QosProfile, ...]) -> str:
    """The channel-metadata string ``offered_qos_profiles`` (YAML text of the sequence)."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_yaml_node() for p in profiles], sort_keys=False).rstrip("\n")


def qos_from_yaml(value: Any) -> tuple[QosProfile, ...]:
    """Parse ``offered_qos_profiles`` given as a YAML string (any version) or a sequence."""
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError as exc:
            raise BagFormatError(f"offered_qos_profiles is not YAML: {exc}") from None
    if value is None:
        return ()
    if not isinstance(value, list):
        raise BagFormatError(f"offered_qos_profiles is not a sequence: {value!r}")
    return tuple(QosProfile.from_yaml_node(node) for node in value)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: rosbag2's TopicMetadata plus its message count."""

    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    message_count: int = 0


@dataclass(frozen=True)
class FileInfo:
    """One storage file of a bag (``files`` entry of metadata.yaml); times in ns."""

    path: str
    starting_time: int
    duration: int
    message_count: int


@dataclass(frozen=True)
class BagMetadata:
    """Contents of metadata.yaml (``rosbag2_bagfile_information``); times in ns."""

    topics: tuple[TopicInfo, ...]
    files: tuple[FileInfo, ...]
    starting_time: int = 0
    duration: int = 0
    message_count: int = 0
    version: int = METADATA_VERSION
    storage_identifier: str = STORAGE_IDENTIFIER
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = ROS_DISTRO

    @property
    def relative_file_paths(self) -> list[str]:
        return [f.path for f in self.files]

    def topic(self, name: str) -> TopicInfo:
        for topic in self.topics:
            if topic.name == name:
                return topic
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping in rosbag2's key order (version 9)."""
        topics = [
            {"topic_metadata": {
                "name": t.name, "type": t.type, "serialization_format": t.serialization_format,
                "offered_qos_profiles": [p.to_yaml_node() for p in t.offered_qos_profiles],
                "type_description_hash": t.type_description_hash},
             "message_count": t.message_count}
            for t in self.topics
        ]
        files = [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.starting_time},
                  "duration": {"nanoseconds": f.duration}, "message_count": f.message_count}
                 for f in self.files]
        return {
            "version": METADATA_VERSION, "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time},
            "message_count": self.message_count, "topics_with_message_count": topics,
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": self.relative_file_paths, "files": files,
            "custom_data": dict(self.custom_data) or None, "ros_distro": self.ros_distro,
        }

    def to_yaml(self) -> str:
        """The serialized metadata (also stored in the MCAP ``rosbag2`` metadata record)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, width=math.inf)

    @classmethod
    def from_dict(cls, info: dict[str, Any], where: str = "metadata") -> BagMetadata:
        """Parse a ``rosbag2_bagfile_information`` mapping of version 4 to 9."""
        try:
            version = int(info["version"])
            if not 1 <= version <= METADATA_VERSION:
                raise BagFormatError(f"{where}: metadata version {version} not supported (<= 9)")
            topics = []
            for entry in info.get("topics_with_message_count") or []:
                meta = entry["topic_metadata"]
                topics.append(TopicInfo(
                    name=meta["name"], type=meta["type"],
                    serialization_format=meta.get("serialization_format", "cdr"),
                    offered_qos_profiles=qos_from_yaml(meta.get("offered_qos_profiles", "")),
                    type_description_hash=meta.get("type_description_hash") or "",
                    message_count=int(entry.get("message_count", 0))))
            paths = list(info.get("relative_file_paths") or [])
            listed = {f["path"]: f for f in info.get("files") or []}
            files = tuple(
                FileInfo(path=p,
                         starting_time=int(listed[p]["starting_time"]["nanoseconds_since_epoch"]),
                         duration=int(listed[p]["duration"]["nanoseconds"]),
                         message_count=int(listed[p]["message_count"]))
                if p in listed else FileInfo(p, 0, 0, 0)
                for p in paths)
            return cls(
                topics=tuple(topics), files=files, version=version,
                starting_time=int(info["starting_time"]["nanoseconds_since_epoch"]),
                duration=int(info["duration"]["nanoseconds"]),
                message_count=int(info["message_count"]),
                storage_identifier=str(info.get("storage_identifier", "")),
                compression_format=info.get("compression_format") or "",
                compression_mode=info.get("compression_mode") or "",
                custom_data=dict(info.get("custom_data") or {}),
                ros_distro=info.get("ros_distro") or "")
        except (KeyError, TypeError, ValueError) as exc:
            raise BagFormatError(f"{where}: malformed rosbag2 metadata ({exc!r})") from None


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Read ``bag_dir/metadata.yaml``; BagNotFoundError / BagFormatError on bad input."""
    path = Path(bag_dir) / METADATA_FILENAME
    if not exists(path):
        raise BagNotFoundError(f"{path} does not exist")
    text = read_text(path)  # BagError: a directory, no permission...
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())  # one line
        raise BagFormatError(f"{path}: not valid YAML ({reason})") from None
    if not isinstance(document, dict) or "rosbag2_bagfile_information" not in document:
        raise BagFormatError(f"{path}: no rosbag2_bagfile_information mapping")
    return BagMetadata.from_dict(document["rosbag2_bagfile_information"], str(path))


def write_metadata(bag_dir: Path, metadata: BagMetadata) -> Path:
    """Write ``bag_dir/metadata.yaml`` (version 9) atomically; return its path."""
    path = Path(bag_dir) / METADATA_FILENAME
    tmp = path.with_suffix(".yaml.tmp")
    text = yaml.safe_dump({"rosbag2_bagfile_information": metadata.to_dict()},
                          sort_keys=False, width=math.inf)
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path
