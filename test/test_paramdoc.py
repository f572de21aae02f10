"""The parameter table of doc/ros-interface.md is generated from the FieldSpecs and is up to date."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from ptos_servo import paramdoc
from ptos_servo.validation import FieldSpec


def test_page_parameter_table_is_up_to_date() -> None:
    text = paramdoc.PAGE.read_text(encoding="utf-8")
    assert paramdoc.render(text) == text, \
        "doc/ros-interface.md's parameter table is stale: run python -m ptos_servo.paramdoc --write"


def test_check_command_fails_on_a_stale_page(tmp_path) -> None:
    stale = tmp_path / "page.md"
    stale.write_text(f"# x\n\n{paramdoc.BEGIN}\n| node | old |\n{paramdoc.END}\n", encoding="utf-8")
    check = [sys.executable, "-m", "ptos_servo.paramdoc", "--check", "--page", str(stale)]
    assert subprocess.run(check, capture_output=True, timeout=60).returncode == 1
    assert subprocess.run([*check[:3], "--write", "--page", str(stale)], timeout=60).returncode == 0
    assert subprocess.run(check, capture_output=True, timeout=60).returncode == 0
    assert stale.read_text(encoding="utf-8").startswith("# x\n\n" + paramdoc.BEGIN)
    with pytest.raises(ValueError, match="markers"):
        paramdoc.render("no markers")


def test_rows_state_unit_default_range_and_read_only() -> None:
    table = paramdoc.table()
    assert "| controller | `b` | rad/(s^2 A) | 1120.0 | (0, 1e6] | plant gain b = k_t / J of (1) |" in table
    assert "| controller | `T` (RO) | s | 0.002 | [1e-5, 1] |" in table
    assert "| controller | `v_max` | rad/s | .inf | (0, inf] |" in table
    assert "| controller | `observer` | – | zoh | zoh \\| paper |" in table
    assert "| controller | `current_limit` (RO) | A | 2.7 | (0, 100] |" in table
    assert "| simulator | `encoder.counts_per_rev` (RO) | – | 10000 | [1, 2147483648] |" in table


@pytest.mark.parametrize("spec, text", [
    (FieldSpec("x", low=0.0, high=1.0, low_open=True, high_open=True), "(0, 1)"),
    (FieldSpec("x", low=1e-5, high=1e6), "[1e-5, 1e6]"),
    (FieldSpec("x", low=-1e3, high=1e3), "[-1000, 1000]"),
    (FieldSpec("x", low=0.0, high=math.inf, low_open=True, allow_inf=True), "(0, inf]"),
    (FieldSpec("x", low=0.0), "[0, inf)"),
    (FieldSpec("x", kind="int", low=1, high=2**31), "[1, 2147483648]"),
    (FieldSpec("x", low=0.0, high=62831.853071795864), "[0, 6.28319e4]"),
    (FieldSpec("x", kind="bool"), "true | false"),
    (FieldSpec("x", kind="str", choices=("a", "b")), "a | b"),
])
def test_allowed_text(spec: FieldSpec, text: str) -> None:
    assert paramdoc.allowed_text(spec) == text
