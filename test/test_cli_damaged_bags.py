"""The bag commands on a damaged or truncated run bag: one line of error, exit 2, no traceback.

The bag is a run's (``encoder`` JointState, ``iq_command`` answering each sample, stamped
with it) of a noise-free double integrator driven by a square wave of current, written with
small chunks so that a cut keeps a known number of them. The whole bag identifies b; cut to
its first chunks it is too short to fit (said so); cut inside its header, or with a corrupt
chunk, every command (``identify``, ``analyze``, ``bag info``, ``bag reindex``) answers in one
line: an error, or each lost part a warning line ``ptos: warning: ...`` beside its result. Every command runs in process (:mod:`cli_helpers`).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import cli_helpers
import numpy as np
import pytest
from mcap.reader import make_reader

from ptos_servo.bag.writer import BagWriter

T = 0.002  # s
B = 1000.0  # rad/(s^2 A)
N = 1500  # samples: 3 s
T0 = 1_700_000_000_000_000_000  # ns
HALF_PERIOD = 200  # samples of each sign of the command


def run_bag(path: Path) -> Path:
    """The run bag of the module docstring; its only .mcap file."""
    from builtin_interfaces.msg import Time
    from ptos_msgs.msg import CurrentCommand
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    # a quarter period first: the speed swings +-B HALF_PERIOD T / 2 about 0
    u = np.where(((np.arange(N) + HALF_PERIOD // 2) // HALF_PERIOD) % 2 == 0, 1.0, -1.0)
    y, v = np.zeros(N), 0.0
    for k in range(1, N):  # exact zero-order hold of y'' = b u
        y[k] = y[k - 1] + v * T + 0.5 * B * u[k - 1] * T * T
        v += B * u[k - 1] * T
    with BagWriter(path, chunk_size=4_000) as writer:
        writer.add_topic("/encoder", "sensor_msgs/msg/JointState")
        writer.add_topic("/iq_command", "ptos_msgs/msg/CurrentCommand")
        for k in range(N):
            stamp_ns = T0 + round(k * T * 1e9)
            stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
            sample = JointState(name=["axis"], position=[float(y[k])])
            sample.header.stamp = stamp
            command = CurrentCommand(iq=float(u[k]))
            command.header.stamp = stamp
            writer.write("/encoder", serialize_message(sample), stamp_ns)
            writer.write("/iq_command", serialize_message(command), stamp_ns + 100_000)
    (mcap,) = sorted(path.glob("*.mcap"))
    return mcap


def one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> str:
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("ptos: error: ")]
    assert result.returncode == 2 and len(errors) == 1, result.stderr
    # beside it, what the reader lost: a warning line each
    assert all(line.startswith("ptos: warning: ") for line in lines if line not in errors), lines
    for word in words:
        assert word in errors[0], errors[0]
    return errors[0]


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_bag(tmp_path_factory.mktemp("bags") / "run")


def cut_copy(source: Path, target_dir: Path, size: int) -> Path:
    target_dir.mkdir()
    for file in source.parent.iterdir():
        data = file.read_bytes()
        (target_dir / file.name).write_bytes(data[:size] if file == source else data)
    return target_dir


def test_the_whole_bag_identifies_b(whole: Path) -> None:
    result = cli_helpers.ptos("identify", whole.parent, "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["b"] == pytest.approx(B, rel=1e-6)


def test_a_bag_cut_to_its_first_chunks_is_too_short_to_fit(whole: Path, tmp_path: Path) -> None:
    with open(whole, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    # the first chunks up to 30 samples or more, within the first quarter period: one direction
    held = [(c, (c.message_end_time - T0) // round(T * 1e9) + 1) for c in chunks]
    last, samples = next((c, n) for c, n in held if n >= 30)
    assert samples < HALF_PERIOD // 2 - 2, samples
    bag = cut_copy(whole, tmp_path / "cut", last.chunk_start_offset + last.chunk_length + 10)
    line = one_line_error(cli_helpers.ptos("identify", bag), "too short to fit", "do not tell")
    assert "s)" in line  # the run's length is named
    # shorter still: too few windows, said the same way
    first = chunks[0]
    bag = cut_copy(whole, tmp_path / "shorter", first.chunk_start_offset + first.chunk_length + 10)
    one_line_error(cli_helpers.ptos("identify", bag), "too short to fit")


@pytest.mark.parametrize("damage", ["header", "chunk", "half"])
def test_every_bag_command_on_a_damaged_bag_is_one_line(whole: Path, tmp_path: Path,
                                                        damage: str) -> None:
    data = whole.read_bytes()
    if damage == "header":
        bag = cut_copy(whole, tmp_path / "bag", 12)
    elif damage == "half":
        bag = cut_copy(whole, tmp_path / "bag", len(data) // 2)
    else:
        with open(whole, "rb") as stream:
            chunk = make_reader(stream).get_summary().chunk_indexes[1]
        bag = cut_copy(whole, tmp_path / "bag", len(data))
        broken = bytearray(data)
        start = chunk.chunk_start_offset + 40
        broken[start:start + 200] = bytes(200)
        (bag / whole.name).write_bytes(bytes(broken))
    for command in (("identify",), ("analyze",), ("bag", "info"), ("bag", "reindex")):
        result = cli_helpers.ptos(*command, bag)
        if result.returncode == 0:  # read what is intact: each loss one line, as documented
            assert "Traceback" not in result.stderr
            assert all(line.startswith(("ptos: warning: ", "ptos analyze: "))
                       for line in result.stderr.splitlines()), result.stderr
        else:
            one_line_error(result)
