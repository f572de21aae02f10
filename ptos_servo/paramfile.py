"""ROS 2 parameter files (``<node>: ros__parameters: {...}``), read with PyYAML (pure, no rclpy).

One reader for everything that takes a parameter file: the dataclasses'
``from_yaml`` (:meth:`~ptos_servo.core.params.PtosParams.from_yaml`,
:meth:`~ptos_sim.params.PmsmConfig.from_yaml`) and the ``--config`` of ``ptos controller``,
``ptos simulator`` and ``ptos run``, which check a file here before rclpy parses it (rclpy
reports a malformed file with a traceback and no line number). Every problem raises
:class:`~ptos_servo.errors.ParameterError` with a one-line message naming the file and,
for a YAML syntax error, the line and column.

A section applies to a node as rcl applies it (:func:`node_parameters`): its key is a node
name pattern (``controller``, ``/axis1/controller``, ``/**/controller``, ``/**``), and
every matching section counts, a later one winning. The files this package ships and
writes are keyed ``/**/<node>`` (:func:`section_key`), so they apply in any namespace.
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

from ptos_servo.errors import ParameterError

#: The key under a node's name that holds its parameters.
PARAMETERS_KEY = "ros__parameters"

#: The item types of a parameter list.
SCALARS = (bool, int, float, str)


def unknown_names(unknown: Iterable[str], known: Iterable[str]) -> str:
    """``unknown parameter 'encoder_timout' (did you mean 'encoder_timeout'?)``: every
    unknown name in one line, each with the nearest known name where one is close."""
    candidates = sorted(known)
    parts = []
    for name in sorted(unknown):
        close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
        parts.append(f"'{name}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
    return f"unknown parameter{'s' if len(parts) > 1 else ''} {', '.join(parts)}"


def _one_line(exc: Exception) -> str:
    import yaml

    if isinstance(exc, yaml.MarkedYAMLError):
        where = exc.problem_mark
        at = f"line {where.line + 1}, column {where.column + 1}: " if where is not None else ""
        return f"{at}{exc.problem or exc.context or 'malformed YAML'}"
    return " ".join(str(exc).split())


def _check_values(path: Path, values: Mapping[Any, Any], trail: str) -> None:
    """A ROS parameter value is a scalar, a mapping of further names, or a list whose
    items are scalars of one type (rcl refuses ``[1, 2.5]`` and ``[1, "a"]``)."""
    for key, value in values.items():
        if isinstance(value, Mapping):
            _check_values(path, value, f"{trail}{key}.")
        elif isinstance(value, list) and len({type(item) for item in value}) > 1:
            kinds = sorted({type(item).__name__ for item in value})
            raise ParameterError(f"parameter file {path}: '{trail}{key}' mixes "
                                 f"{' and '.join(kinds)} (a parameter list holds one type)")
        elif isinstance(value, list) and value and not isinstance(value[0], SCALARS):
            raise ParameterError(f"parameter file {path}: '{trail}{key}': a parameter list holds "
                                 "numbers, booleans or strings")


def _check_sections(path: Path, document: Mapping[Any, Any], trail: str = "") -> int:
    """Check every node section under ``document`` (namespaces may nest node names);
    return how many ``ros__parameters`` mappings were found."""
    found = 0
    for key, value in document.items():
        name = f"{trail}{key}"
        if key == PARAMETERS_KEY:
            if not isinstance(value, Mapping):
                raise ParameterError(f"parameter file {path}: '{name}' is not a mapping of names")
            _check_values(path, value, f"{name}.")
            found += 1
        elif isinstance(value, Mapping):
            found += _check_sections(path, value, f"{name}.")
        else:
            raise ParameterError(f"parameter file {path}: '{name}' is not a node section "
                                 f"('<node>: {PARAMETERS_KEY}: ...')")
    return found


def _parse(path: Path) -> Any:
    import yaml

    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"cannot read parameter file {path}: {_one_line(exc)}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path}: malformed YAML: {_one_line(exc)}") from None


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """The document of a ROS 2 parameter file, checked to be well formed.

    Raises:
        ParameterError: unreadable file, a YAML syntax error (with line and column), or a
            document that is not ``<node>: ros__parameters: {name: value}`` sections.
    """
    path = Path(path)
    document = _parse(path)
    if not isinstance(document, dict) or not document:
        found = "nothing" if document is None else type(document).__name__
        raise ParameterError(f"parameter file {path}: expected '<node>: {PARAMETERS_KEY}:' "
                             f"sections, found {found}")
    if _check_sections(path, document) == 0:
        raise ParameterError(f"parameter file {path}: no '<node>: {PARAMETERS_KEY}:' section")
    return document


def section_key(node: str) -> str:
    """The key a file written by this package gives ``node``'s section: ``/**/<node>``,
    which applies in any namespace (``controller:`` alone is the root namespace's only)."""
    return f"/**/{node}"


def _pattern(key: str) -> re.Pattern[str]:
    """The node names a section key applies to, as rcl matches them: a key is a fully
    qualified node name (a leading ``/`` is implied), ``*`` stands for one name token and
    ``/**`` for any number of namespace tokens, none included (``/**/controller`` matches
    ``/controller`` and ``/axis1/controller``; ``/**`` alone every node)."""
    parts = []
    for token in key.strip("/").split("/"):
        if token == "**":
            parts.append("(/[^/]+)*")
        elif token == "*":
            parts.append("/[^/]+")
        else:
            parts.append("/" + re.escape(token))
    return re.compile("".join(parts) + "$")


def _sections(document: Mapping[Any, Any], trail: str = "") -> list[tuple[str, Mapping[str, Any]]]:
    """Every (node key, parameters) of a document in file order; nested keys
    (``axis1: controller: ros__parameters:``) are joined with ``/``."""
    out: list[tuple[str, Mapping[str, Any]]] = []
    for key, value in document.items():
        if key == PARAMETERS_KEY:
            if isinstance(value, Mapping):
                out.append((trail or "/", value))
        elif isinstance(value, Mapping):
            out += _sections(value, f"{trail}/{str(key).strip('/')}")
    return out


def merge_parameters(into: dict[str, Any], values: Mapping[str, Any]) -> None:
    """Merge the parameters ``values`` into ``into`` as rcl applies a later section or file:
    a later value wins, nested groups (``observer: {omega_o: ...}``) merged name by name."""
    for name, value in values.items():
        if isinstance(value, Mapping) and isinstance(into.get(name), dict):
            merge_parameters(into[name], value)
        else:
            into[name] = dict(value) if isinstance(value, Mapping) else value


def node_parameters(document: Mapping[Any, Any], node: str, namespace: str = "/") -> dict[str, Any] | None:
    """The parameters a parameter-file document gives node ``node`` in ``namespace``:
    every section whose key matches the node's fully qualified name (:func:`_pattern`),
    merged in file order (a later value wins), as rcl applies them; None when no section
    matches."""
    fqn = f"/{namespace.strip('/')}/{node}".replace("//", "/")
    matching = [values for key, values in _sections(document) if _pattern(key).match(fqn)]
    if not matching:
        return None
    merged: dict[str, Any] = {}
    for values in matching:
        merge_parameters(merged, values)
    return merged


def node_section(path: str | Path, node: str, namespace: str = "/") -> Mapping[str, Any]:
    """The parameters of ``node`` (in ``namespace``) in a parameter file: every matching
    section merged (``controller:``, ``/**/controller:``, ``/**:``, ...; see
    :func:`node_parameters`).

    Raises:
        ParameterError: the file is unreadable, malformed YAML, or has no such section.
    """
    document = _parse(Path(path))
    section = node_parameters(document, node, namespace) if isinstance(document, Mapping) else None
    if section is None:
        raise ParameterError(f"{path}: no '{node}.{PARAMETERS_KEY}' section "
                             f"(nor '{section_key(node)}.{PARAMETERS_KEY}')")
    return section
