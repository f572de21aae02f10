"""``ptos_servo.cli.main``: ``main()`` runs a command in this process and never re-executes
it; ``program()``, the console-script entry point, re-executes with the workspace paths
when the interface package cannot be imported."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from ptos_servo import workspace
from ptos_servo.cli import main as cli_main


class Reexecuted(Exception):
    """Raised by the stand-in for os.execve."""


@pytest.fixture
def missing_interface(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[tuple]:
    """A workspace whose interface package is built but not importable; os.execve recorded."""
    (tmp_path / "ptos_msgs_missing").mkdir()
    monkeypatch.setattr(workspace, "INTERFACE_PACKAGE", "ptos_msgs_missing")
    monkeypatch.setattr(workspace, "install_base", lambda root=None: tmp_path)
    monkeypatch.delenv(workspace.GUARD_VARIABLE, raising=False)
    calls: list[tuple] = []

    def execve(path: str, args: list[str], env: dict[str, str]) -> None:
        calls.append((path, args, env))
        raise Reexecuted

    monkeypatch.setattr(workspace.os, "execve", execve)
    return calls


def test_main_as_a_function_does_not_reexecute(missing_interface, capsys) -> None:
    assert cli_main.main([]) == 0  # no command: the help, in this process
    assert "usage: ptos" in capsys.readouterr().out
    assert missing_interface == []


def test_program_reexecutes_once_with_the_workspace_paths(missing_interface, monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", ["ptos", "--help"])
    with pytest.raises(Reexecuted):
        cli_main.program()
    ((path, args, env),) = missing_interface
    assert path == sys.executable and args == sys.orig_argv
    assert env[workspace.GUARD_VARIABLE] == str(workspace.install_base())  # no second re-exec


def test_program_prefixes_the_node_command(monkeypatch) -> None:
    seen: list[list[str]] = []
    monkeypatch.setattr(cli_main, "ensure_environment", lambda: None)
    monkeypatch.setattr(cli_main, "main", lambda argv: seen.append(list(argv)) or 0)
    monkeypatch.setattr(sys, "argv", ["controller", "--config", "c.yaml"])
    assert cli_main.program(["controller"]) == 0
    assert seen == [["controller", "--config", "c.yaml"]]
