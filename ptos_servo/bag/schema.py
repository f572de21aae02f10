"""Message definitions in rosbag2's concatenated ``ros2msg`` form, from the ament index.

rosbag2 stores, as the MCAP schema of a topic, the type's ``.msg`` text followed by the text of
every type it depends on (depth first, each once, dependencies of a file in sorted order), each
dependency introduced by a line of 80 ``=`` and ``MSG: pkg/Type``. The ``.msg`` files are found
as ROS finds them: ``<prefix>/share/<pkg>/msg/<Type>.msg`` of the prefix that registers ``pkg`` in
the ament index (``share/ament_index/resource_index/rosidl_interfaces/<pkg>``) on
``AMENT_PREFIX_PATH``; failing that, the prefix of the importable generated Python package
(``<prefix>/lib/pythonX.Y/site-packages/<pkg>``), then the running interpreter's prefix (where
the ROS wheels install). The type hash (``RIHS01_...``) comes from the ``.json`` type
description rosidl installs beside the ``.msg``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from ptos_servo.bag.errors import UnknownTypeError

SEPARATOR = "=" * 80
_TYPE_NAME = re.compile(r"^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVE_TYPES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string"
    " wstring".split()
)


#: Where rosidl registers a package's interfaces in the ament index of a prefix.
INTERFACE_INDEX = Path("share") / "ament_index" / "resource_index" / "rosidl_interfaces"


def ament_prefixes() -> list[Path]:
    """The prefixes on ``AMENT_PREFIX_PATH``, in priority order, then ``sys.prefix``."""
    parts = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    unique: list[Path] = []
    for prefix in [Path(p) for p in parts] + [Path(sys.prefix)]:
        if prefix not in unique:
            unique.append(prefix)
    return unique


def _generated_package_prefix(package: str) -> Path | None:
    """The install prefix of the generated Python package ``package`` (without importing it)."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    location = Path(next(iter(spec.submodule_search_locations)))
    # <prefix>/lib/pythonX.Y/site-packages/<package>
    if location.parent.name not in ("site-packages", "dist-packages") or len(location.parts) < 5:
        return None
    return location.parents[3]


def package_prefixes(package: str) -> list[Path]:
    """Prefixes that may hold ``share/<package>/msg``: ament index first, as ROS resolves it."""
    prefixes = ament_prefixes()
    indexed = [p for p in prefixes if (p / INTERFACE_INDEX / package).is_file()]
    generated = _generated_package_prefix(package)
    ordered = indexed + ([generated] if generated is not None else []) + prefixes
    return list(dict.fromkeys(ordered))


def split_type_name(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``(pkg, Type)``; UnknownTypeError otherwise."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise UnknownTypeError(f"message type name {type_name!r} is not of the form pkg/msg/Type")
    return match.group(1), match.group(2)


@lru_cache(maxsize=None)
def _interface_file(package: str, name: str, suffix: str) -> Path | None:
    for prefix in package_prefixes(package):
        path = prefix / "share" / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


def msg_text(type_name: str) -> str:
    """The verbatim ``.msg`` text of ``type_name``; UnknownTypeError if not installed."""
    package, name = split_type_name(type_name)
    path = _interface_file(package, name, ".msg")
    if path is None:
        raise UnknownTypeError(
            f"no definition of {type_name}: share/{package}/msg/{name}.msg is in no prefix of "
            f"the ament index nor of an importable {package} package "
            f"({os.pathsep.join(str(p) for p in package_prefixes(package))})"
        )
    return path.read_text(encoding="utf-8")


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text as ``pkg/Type``, sorted (rosbag2's order)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


@lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` with all dependent definitions appended."""
    seen: set[str] = set()

    def append(name: str) -> str:
        package, _ = split_type_name(name)
        text = msg_text(name)
        result = text
        for dep in dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep)
        return result

    return append(type_name)


def split_definition(schema_text: str) -> dict[str, str]:
    """Inverse of :func:`full_definition`: ``{"pkg/msg/Type": msg text}`` of every part.

    The first part is keyed by ``""`` (the root, whose name is the schema's name).
    """
    parts = re.split(rf"\n?{SEPARATOR}\nMSG: ([A-Za-z0-9_/]+)\n", schema_text)
    texts = {"": parts[0]}
    for name, text in zip(parts[1::2], parts[2::2]):
        package, msg = split_type_name(name)
        texts[f"{package}/msg/{msg}"] = text
    return texts


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type description hash rosidl installed for ``type_name``, or ``""``."""
    package, name = split_type_name(type_name)
    path = _interface_file(package, name, ".json")
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    wanted = f"{package}/msg/{name}"
    return next((h["hash_string"] for h in hashes if h.get("type_name") == wanted), "")
