"""Parameter files: one reader, one-line errors naming file, line and column (no rclpy)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ptos_servo.errors import ParameterError
from ptos_servo.paramfile import load_parameter_file, node_section, unknown_names

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", ["ptos_paper.yaml", "pmsm_60cb020c.yaml"])
def test_the_shipped_files_are_well_formed(name: str) -> None:
    assert load_parameter_file(REPO / "config" / name)


@pytest.mark.parametrize("text, fragment", [
    ("controller:\n  ros__parameters:\n    zeta: 0.8\n   y_l: 1.2\n", "line 4, column 4"),
    ("controller:\n  ros__parameters:\n    zeta: [0.8\n", "malformed YAML"),
    ("controller: {ros__parameters: {zeta: 0.8}\n", "malformed YAML"),
    ("", "found nothing"),
    ("- zeta\n", "found list"),
    ("zeta: 0.8\n", "'zeta' is not a node section"),
    ("controller:\n  ros__parameters: 3\n", "'controller.ros__parameters' is not a mapping"),
    ("controller:\n  zeta: 0.8\n", "'controller.zeta' is not a node section"),
    ("controller: {}\n", "no '<node>: ros__parameters:' section"),
    ("controller:\n  ros__parameters:\n    w: [1, 2.5]\n", "'controller.ros__parameters.w' mixes float and int"),
    ("c:\n  ros__parameters:\n    m: {w: [true, a]}\n", "'c.ros__parameters.m.w' mixes bool and str"),
    ("c:\n  ros__parameters:\n    w: [[1], [2]]\n", "a parameter list holds numbers"),
])
def test_malformed_files_are_one_line_errors(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        load_parameter_file(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and fragment in message, message


def test_namespaces_and_wildcards_are_node_sections(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters: {use_sim_time: true}\n"
                    "/axis1:\n  controller:\n    ros__parameters: {zeta: 0.7}\n")
    assert load_parameter_file(path)["/axis1"]["controller"]["ros__parameters"] == {"zeta": 0.7}


def test_node_section(tmp_path: Path) -> None:
    assert node_section(REPO / "config" / "ptos_paper.yaml", "controller")["b"] == 1120.0
    with pytest.raises(ParameterError, match="no 'simulator.ros__parameters' section"):
        node_section(REPO / "config" / "ptos_paper.yaml", "simulator")
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        node_section(tmp_path / "missing.yaml", "controller")
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        node_section(tmp_path / "binary.yaml", "controller")


def test_unknown_names_suggest_the_nearest_known_name() -> None:
    known = ["encoder_timeout", "position_min", "position_max", "motor.k_t"]
    assert unknown_names(["encoder_timout"], known) == \
        "unknown parameter 'encoder_timout' (did you mean 'encoder_timeout'?)"
    assert unknown_names(["zzz", "motor.kt"], known) == \
        "unknown parameters 'motor.kt' (did you mean 'motor.k_t'?), 'zzz'"


def test_sections_apply_as_rcl_matches_node_names(tmp_path: Path) -> None:
    """``/**/controller`` applies in any namespace, ``controller`` only in the root one;
    every matching section applies, a later one winning (rcl's rule)."""
    from ptos_servo.paramfile import node_parameters

    document = {"/**": {"ros__parameters": {"use_sim_time": True, "zeta": 0.5}},
                "/**/controller": {"ros__parameters": {"zeta": 0.7, "motor": {"b": 1.0}}},
                "controller": {"ros__parameters": {"y_l": 1.0}},
                "/axis1": {"controller": {"ros__parameters": {"motor": {"k_t": 2.0}}}},
                "/*/simulator": {"ros__parameters": {"plant": "pmsm"}}}
    root = node_parameters(document, "controller")
    assert root == {"use_sim_time": True, "zeta": 0.7, "motor": {"b": 1.0}, "y_l": 1.0}
    axis1 = node_parameters(document, "controller", "/axis1")
    assert axis1 == {"use_sim_time": True, "zeta": 0.7, "motor": {"b": 1.0, "k_t": 2.0}}
    assert node_parameters(document, "controller", "/a/b") == {
        "use_sim_time": True, "zeta": 0.7, "motor": {"b": 1.0}}
    assert node_parameters(document, "simulator", "/axis2") == {
        "use_sim_time": True, "zeta": 0.5, "plant": "pmsm"}
    assert node_parameters(document, "simulator") == {"use_sim_time": True, "zeta": 0.5}
    assert node_parameters({"controller": {"ros__parameters": {}}}, "simulator") is None
    assert document["/**/controller"]["ros__parameters"]["motor"] == {"b": 1.0}  # not modified


def test_the_shipped_files_apply_under_a_namespace() -> None:
    from ptos_servo.paramfile import section_key

    for name, node in (("ptos_paper.yaml", "controller"), ("pmsm_60cb020c.yaml", "simulator")):
        assert section_key(node) in load_parameter_file(REPO / "config" / name)
        assert node_section(REPO / "config" / name, node, "/axis1") == \
            node_section(REPO / "config" / name, node)
