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

An action's messages on topics (``pkg/action/Name_Goal``, ``_Result``, ``_Feedback`` and the
feedback topic's ``pkg/action/Name_FeedbackMessage``) have no ``.msg`` file: their text is the
matching section of ``share/<pkg>/action/<Name>.action`` (sections split by ``---``), and
``Name_FeedbackMessage`` is rosidl's ``unique_identifier_msgs/UUID goal_id`` and
``Name_Feedback feedback``; a dependency of an action part is introduced as
``MSG: pkg/action/Name_Part`` (readers resolve a relative field type of an action message in
the action's namespace). The services of an action (``_SendGoal_...``, ``_GetResult_...``) and
action sections with relative message fields (which readers would resolve in the action's
namespace, not the package's ``msg``) have no such text: UnknownTypeError.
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
_TYPE_NAME = re.compile(r"^([A-Za-z0-9_]+)/(?:(msg|action)/)?([A-Za-z0-9_]+)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+")
#: the parts of an action that are messages on topics, and their section of the .action file
#: (None: composed, the feedback topic's message)
ACTION_PARTS: dict[str, int | None] = {"Goal": 0, "Result": 1, "Feedback": 2,
                                       "FeedbackMessage": None}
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


def parse_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type``, ``pkg/Type`` or ``pkg/action/Type`` -> ``(pkg, "msg" or "action",
    Type)``; UnknownTypeError otherwise."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise UnknownTypeError(f"message type name {type_name!r} is not of the form pkg/msg/Type "
                               "or pkg/action/Type")
    return match.group(1), match.group(2) or "msg", match.group(3)


def split_type_name(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type``, ``pkg/Type`` or ``pkg/action/Type`` -> ``(pkg, Type)``."""
    package, _, name = parse_type_name(type_name)
    return package, name


def split_action_part(name: str) -> tuple[str, str]:
    """``Name_Part`` of an action's message -> ``(Name, Part)``, Part one of
    :data:`ACTION_PARTS`; UnknownTypeError for anything else (an action's service parts)."""
    action, _, part = name.rpartition("_")
    if not action or part not in ACTION_PARTS:
        raise UnknownTypeError(
            f"action type {name!r} is not a message on a topic (Name_{'/'.join(ACTION_PARTS)})")
    return action, part


@lru_cache(maxsize=None)
def _interface_file(package: str, name: str, suffix: str, folder: str = "msg") -> Path | None:
    for prefix in package_prefixes(package):
        path = prefix / "share" / package / folder / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


def _missing(type_name: str, package: str, relative: str) -> UnknownTypeError:
    return UnknownTypeError(
        f"no definition of {type_name}: share/{package}/{relative} is in no prefix of "
        f"the ament index nor of an importable {package} package "
        f"({os.pathsep.join(str(p) for p in package_prefixes(package))})"
    )


def _action_text(type_name: str, package: str, name: str) -> str:
    action, part = split_action_part(name)
    path = _interface_file(package, action, ".action", "action")
    if path is None:
        raise _missing(type_name, package, f"action/{action}.action")
    section = ACTION_PARTS[part]
    if section is None:
        return f"unique_identifier_msgs/UUID goal_id\n{action}_Feedback feedback\n"
    sections = re.split(r"^---[ \t]*$\n?", path.read_text(encoding="utf-8"), flags=re.MULTILINE)
    if len(sections) != 3:
        raise UnknownTypeError(f"{path} has {len(sections)} sections, not 3 (goal, result, "
                               "feedback)")
    text = sections[section]
    relative = [t for t in _field_types(text) if "/" not in t]
    if relative:
        raise UnknownTypeError(
            f"cannot write the definition of {type_name}: its relative field types "
            f"{', '.join(relative)} would be read as {package}/action/... types")
    return text


def msg_text(type_name: str) -> str:
    """The verbatim ``.msg`` text of ``type_name`` (of an action's message: its section of the
    ``.action`` file); UnknownTypeError if not installed or not a message on a topic."""
    package, namespace, name = parse_type_name(type_name)
    if namespace == "action":
        return _action_text(type_name, package, name)
    path = _interface_file(package, name, ".msg")
    if path is None:
        raise _missing(type_name, package, f"msg/{name}.msg")
    return path.read_text(encoding="utf-8")


def _field_types(text: str) -> set[str]:
    """The non-primitive field types of a ``.msg`` text, as written."""
    return {m.group(1) for m in _FIELD_TYPE.finditer(text) if m.group(1) not in PRIMITIVE_TYPES}


def dependencies(text: str, package: str, namespace: str = "msg") -> list[str]:
    """Non-primitive field types of a ``.msg`` text as ``pkg/Type`` (a relative type of an
    action's message: ``pkg/action/Type``), sorted (rosbag2's order)."""
    prefix = f"{package}/" if namespace == "msg" else f"{package}/{namespace}/"
    return sorted(t if "/" in t else prefix + t for t in _field_types(text))


@lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` with all dependent definitions appended."""
    seen: set[str] = set()

    def append(name: str) -> str:
        package, namespace, _ = parse_type_name(name)
        text = msg_text(name)
        result = text
        for dep in dependencies(text, package, namespace):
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
        package, namespace, msg = parse_type_name(name)
        texts[f"{package}/{namespace}/{msg}"] = text
    return texts


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type description hash rosidl installed for ``type_name``, or ``""``."""
    package, namespace, name = parse_type_name(type_name)
    try:
        file_name = name if namespace == "msg" else split_action_part(name)[0]
    except UnknownTypeError:
        return ""
    path = _interface_file(package, file_name, ".json", namespace)
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    wanted = f"{package}/{namespace}/{name}"
    return next((h["hash_string"] for h in hashes if h.get("type_name") == wanted), "")
