"""The workspace set-up: executables found as `ros2 run` finds them, isolation, process groups."""

from __future__ import annotations

import importlib.metadata
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ptos_servo.processes import ProcessGroup
from ptos_servo.workspace import workspace_environment

REPO_ROOT = Path(__file__).resolve().parent.parent


def registered_executables() -> list[str]:
    dist = importlib.metadata.distribution("ptos_servo")
    return sorted(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


def ros2_run_path(package: str, executable: str) -> Path:
    """Resolve an executable the way `ros2 run` does: <ament prefix of package>/lib/<package>/<exe>."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(package)) / "lib" / package / executable


def test_ptos_is_registered() -> None:
    assert "ptos" in registered_executables()


@pytest.mark.ros
@pytest.mark.parametrize("executable", registered_executables())
def test_executable_resolves_like_ros2_run_and_shows_help(executable: str) -> None:
    path = ros2_run_path("ptos_servo", executable)
    assert path.is_file() and os.access(path, os.X_OK), path
    result = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout


@pytest.mark.ros
def test_venv_ptos_works_without_sourcing(tmp_path: Path) -> None:
    """`.venv/bin/ptos` from a shell that sourced nothing still finds ptos_msgs."""
    ptos = REPO_ROOT / ".venv" / "bin" / "ptos"
    if not ptos.exists():
        pytest.skip("no project venv (system ROS install)")
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "LD_LIBRARY_PATH", "AMENT_PREFIX_PATH",
                        "CMAKE_PREFIX_PATH", "PTOS_WORKSPACE_ENV",
                        "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    probe = "import ptos_servo.workspace as w, importlib.util as u; print(bool(u.find_spec('ptos_msgs')))"
    result = subprocess.run([str(ptos), "--version"], capture_output=True, text=True,
                            env=env, cwd=tmp_path, timeout=60)
    assert result.returncode == 0 and "ptos" in result.stdout
    # the re-exec gives the child what it needs to import the messages
    wrapped = subprocess.run(
        [str(REPO_ROOT / ".venv" / "bin" / "python"), "-m", "ptos_servo.workspace",
         str(REPO_ROOT / ".venv" / "bin" / "python"), "-c",
         probe + "; from ptos_msgs.msg import CurrentCommand; print(CurrentCommand().iq)"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=60)
    assert wrapped.returncode == 0, wrapped.stderr
    assert wrapped.stdout.split() == ["True", "0.0"]


def test_workspace_environment_lists_every_prefix(tmp_path: Path) -> None:
    for pkg in ("ptos_msgs", "ptos_servo"):
        (tmp_path / pkg / "share").mkdir(parents=True)
    (tmp_path / "not_a_package").mkdir()
    env = workspace_environment(tmp_path, {"LD_LIBRARY_PATH": "/opt/x/lib"})
    ament = env["AMENT_PREFIX_PATH"].split(os.pathsep)
    assert ament[:2] == [str(tmp_path / "ptos_msgs"), str(tmp_path / "ptos_servo")]
    assert env["LD_LIBRARY_PATH"].split(os.pathsep) == [
        str(tmp_path / "ptos_msgs" / "lib"), str(tmp_path / "ptos_servo" / "lib"), "/opt/x/lib"]
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    # ptos_servo itself runs from source: its installed copy stays off the Python path
    assert env["PYTHONPATH"].split(os.pathsep) == [str(tmp_path / "ptos_msgs" / "lib" / py / "site-packages")]


def test_ptos_runs_from_source() -> None:
    import ptos_servo

    assert Path(ptos_servo.__file__).resolve().parent == REPO_ROOT / "ptos_servo"


def test_run_is_isolated() -> None:
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.ros
def test_process_group_kills_children_even_when_the_test_fails(tmp_path: Path) -> None:
    # a child that ignores SIGINT and SIGTERM and has a grandchild of its own
    script = ("import signal, subprocess, time; signal.signal(signal.SIGINT, signal.SIG_IGN);"
              "signal.signal(signal.SIGTERM, signal.SIG_IGN);"
              "subprocess.Popen(['sleep', '300']); time.sleep(300)")
    with pytest.raises(RuntimeError):
        with ProcessGroup(log_dir=tmp_path) as group:
            child = group.start("stubborn", [sys.executable, "-c", script])
            time.sleep(0.5)
            raise RuntimeError("the test failed")
    assert child.popen.poll() == -signal.SIGKILL
    deadline = time.monotonic() + 5.0  # the orphaned grandchild is reaped by init
    while time.monotonic() < deadline and _group_alive(child.popen.pid):
        time.sleep(0.05)
    assert not _group_alive(child.popen.pid), "the grandchild outlived its group"


def _group_alive(pgid: int) -> bool:
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


@pytest.mark.ros
def test_setup_is_idempotent() -> None:
    """A second `make setup` with nothing changed has nothing to do."""
    if not (REPO_ROOT / ".venv").exists():
        pytest.skip("no project venv")
    result = subprocess.run(["make", "-q", "setup"], cwd=REPO_ROOT, capture_output=True, text=True)
    assert result.returncode == 0, "make setup would rebuild: " + result.stdout


@pytest.mark.ros
def test_ptos_child_ends_when_its_supervisor_is_killed(tmp_path: Path) -> None:
    """A supervisor killed with SIGKILL cannot clean up: the parent-death signal does."""
    supervisor = (
        "import sys, time\n"
        "from ptos_servo.processes import ProcessGroup, ptos_argv\n"
        "group = ProcessGroup()\n"
        "child = group.start('setpoint', ptos_argv('setpoint', '1.0', '--wait', '120'))\n"
        "print(child.popen.pid, flush=True)\n"
        "time.sleep(300)\n")
    parent = subprocess.Popen([sys.executable, "-c", supervisor], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        child_pid = int(parent.stdout.readline())
        time.sleep(3.0)  # the child is up and has armed its parent-death signal
        assert _alive(child_pid)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and _alive(child_pid):
            time.sleep(0.1)
        assert not _alive(child_pid), "the ptos child outlived its supervisor"
    finally:
        for pid in (parent.pid,):
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
