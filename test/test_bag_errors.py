"""A bag that cannot be read: one line ``ptos: error: ...`` and exit 2 from every bag command.

Missing, a directory where a file belongs, a truncated or empty file, a cut metadata.yaml and
a file without read permission; for ``ptos analyze``, ``ptos bag info``, ``ptos bag reindex``
and ``ptos replay``. The reader raises the BagError; the commands only print it.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterator

import pytest

from bag_fixtures import write_reference_bag
from ptos_servo.bag.reader import BagReader
from ptos_servo.bag.reindex import reindex
from ptos_servo.errors import BagError
from ros_helpers import isolated_ros_environment

COMMANDS = (("analyze",), ("bag", "info"), ("bag", "reindex"), ("replay",))


def ptos(*args: str, user: int | None = None) -> subprocess.CompletedProcess[str]:
    """``ptos ARGS``: in this process (:func:`ptos_servo.cli.main.main`, output captured),
    or as a process of ``user``."""
    if user is not None:
        return subprocess.run([sys.executable, "-m", "ptos_servo.cli.main", *map(str, args)],
                              env=isolated_ros_environment(), capture_output=True, text=True,
                              timeout=60, user=user)
    from ptos_servo.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in args])
    return subprocess.CompletedProcess(["ptos", *map(str, args)], status, out.getvalue(), err.getvalue())


def assert_one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ptos: error:"), result.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


def check_everywhere(bag: Path, *words: str, user: int | None = None) -> None:
    """The reader and every bag command report ``bag`` with ``words`` in one line."""
    if user is None:
        with pytest.raises(BagError) as raised:
            BagReader(bag)
        assert all(w in str(raised.value) for w in words), str(raised.value)
        assert "\n" not in str(raised.value)
    for command in COMMANDS:
        assert_one_line_error(ptos(*command, bag, user=user), *words)


def damaged_bag(tmp_path: Path, damage: Callable[[Path], None]) -> Path:
    written = write_reference_bag(tmp_path / "bag", n=50)
    damage(written.path)
    return written.path


def test_missing_bag(tmp_path: Path) -> None:
    check_everywhere(tmp_path / "nothing", "nothing", "does not exist")


def test_directory_where_the_mcap_file_belongs(tmp_path: Path) -> None:
    def replace_file_by_directory(bag: Path) -> None:
        (bag / "bag_0.mcap").unlink()
        (bag / "bag_0.mcap").mkdir()

    bag = damaged_bag(tmp_path, replace_file_by_directory)
    check_everywhere(bag, "bag_0.mcap", "is a directory")
    (bag / "metadata.yaml").unlink()  # found by listing the directory instead
    check_everywhere(bag, "bag_0.mcap", "is a directory")


def test_directory_where_metadata_yaml_belongs(tmp_path: Path) -> None:
    def replace_metadata_by_directory(bag: Path) -> None:
        (bag / "metadata.yaml").unlink()
        (bag / "metadata.yaml").mkdir()

    bag = damaged_bag(tmp_path, replace_metadata_by_directory)
    for command in COMMANDS[:2] + COMMANDS[3:]:  # reindex rewrites metadata.yaml: see below
        assert_one_line_error(ptos(*command, bag), "metadata.yaml", "is a directory")
    assert_one_line_error(ptos("bag", "reindex", bag), "metadata.yaml")


def test_truncated_and_empty_files(tmp_path: Path) -> None:
    bag = damaged_bag(tmp_path / "cut", lambda b: (b / "bag_0.mcap").write_bytes(
        (b / "bag_0.mcap").read_bytes()[:20]))
    check_everywhere(bag, "bag_0.mcap", "not a readable MCAP")
    empty = damaged_bag(tmp_path / "empty", lambda b: (b / "bag_0.mcap").write_bytes(b""))
    check_everywhere(empty, "bag_0.mcap", "not a readable MCAP")


def test_cut_or_foreign_metadata_yaml(tmp_path: Path) -> None:
    def cut(bag: Path) -> None:
        text = (bag / "metadata.yaml").read_text()
        (bag / "metadata.yaml").write_text(text[: len(text) // 3] + "\n  - [unclosed")

    bag = damaged_bag(tmp_path / "cut", cut)
    for command in COMMANDS[:2] + COMMANDS[3:]:
        assert_one_line_error(ptos(*command, bag), "metadata.yaml", "not valid YAML")
    foreign = damaged_bag(tmp_path / "foreign",
                          lambda b: (b / "metadata.yaml").write_bytes(b"\xff\xfe binary"))
    assert_one_line_error(ptos("bag", "info", foreign), "metadata.yaml", "not UTF-8")
    # reindex rebuilds metadata.yaml from the files: the bag is readable again
    assert ptos("bag", "reindex", bag).returncode == 0
    assert len(list(BagReader(bag).messages())) == 50 * 4 + 5


@pytest.fixture
def unreadable_bag() -> Iterator[Path]:
    """A bag whose .mcap file has mode 000, in a directory anyone may enter."""
    base = Path(tempfile.mkdtemp(prefix="ptos-unreadable-"))
    try:
        base.chmod(0o755)
        bag = write_reference_bag(base / "bag", n=50).path
        bag.chmod(0o755)
        (bag / "metadata.yaml").chmod(0o644)
        (bag / "bag_0.mcap").chmod(0o000)
        yield bag
    finally:
        shutil.rmtree(base)


def test_file_without_read_permission(unreadable_bag: Path) -> None:
    try:
        (unreadable_bag / "bag_0.mcap").open("rb").close()
    except PermissionError:
        check_everywhere(unreadable_bag, "bag_0.mcap", "permission denied")
        with pytest.raises(BagError, match="permission denied"):
            reindex(unreadable_bag)
    else:
        pytest.skip("this user (root) reads a mode-000 file; see the unprivileged variant")


#: ``ptos ARGS`` as root without the capabilities that override file permissions
#: (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH; capset(2) through libc): the process stays the
#: owner of the checkout, the interpreter and the bag, and mode 000 then means no access as
#: it does for any user. Everything the command imports stays readable wherever the checkout
#: sits (a mode-700 folder too), so nothing needs loading beforehand.
WITHOUT_OVERRIDE = """
import ctypes, os, sys
libc = ctypes.CDLL(None, use_errno=True)
class Header(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]
class Data(ctypes.Structure):
    _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                ("inheritable", ctypes.c_uint32)]
header, data = Header(0x20080522, 0), (Data * 2)()  # _LINUX_CAPABILITY_VERSION_3
if libc.capget(ctypes.byref(header), data) != 0:
    raise OSError(ctypes.get_errno(), "capget")
keep = ~((1 << 1) | (1 << 2)) & 0xFFFFFFFF  # CAP_DAC_OVERRIDE = 1, CAP_DAC_READ_SEARCH = 2
for field in ("effective", "permitted", "inheritable"):
    setattr(data[0], field, getattr(data[0], field) & keep)
if libc.capset(ctypes.byref(header), data) != 0:
    raise OSError(ctypes.get_errno(), "capset")
from ptos_servo.cli import main as cli
sys.exit(cli.main(sys.argv[1:]))
"""


def ptos_without_override(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", WITHOUT_OVERRIDE, *map(str, args)],
                          env=isolated_ros_environment(), capture_output=True, text=True,
                          timeout=60)


@pytest.mark.ros
def test_no_read_permission_for_an_unprivileged_user(unreadable_bag: Path) -> None:
    """As root: the commands run without the capabilities that override file permissions,
    so that mode 000 means no access, as for any user."""
    if os.geteuid() != 0:
        pytest.skip("needs root to drop to another user (as a user, see the test above)")
    for command in COMMANDS:
        assert_one_line_error(ptos_without_override(*command, unreadable_bag), "bag_0.mcap",
                              "permission denied")
    (unreadable_bag / "bag_0.mcap").chmod(0o644)
    (unreadable_bag / "metadata.yaml").chmod(0o000)
    for command in COMMANDS[:2] + COMMANDS[3:]:
        assert_one_line_error(ptos_without_override(*command, unreadable_bag), "metadata.yaml",
                              "permission denied")
    (unreadable_bag / "metadata.yaml").unlink()
    unreadable_bag.chmod(0o311)  # the owner may enter the directory but not list it
    for command in COMMANDS:
        assert_one_line_error(ptos_without_override(*command, unreadable_bag), str(unreadable_bag),
                              "permission denied")
