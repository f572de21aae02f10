"""Start child processes as a group and make sure every one of them ends.

Used for every child: ``ptos run`` (simulator, controller, set-point driver, recorder as
separate nodes), ``ptos demo`` (one ``ptos run`` per scenario), ``ptos record`` as a child
(:class:`~ptos_servo.cli.record.RecordProcess`), the tests and the benchmarks. Each child gets its own session (process group), so stopping it also
stops anything it started; :meth:`ProcessGroup.stop` sends SIGINT (a node's clean
shutdown: last command 0 A, bag closed), then SIGTERM, then SIGKILL after timeouts.
No rclpy here.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Mapping, Sequence


#: Set by :meth:`ProcessGroup.start` to the parent's pid; see :func:`die_with_parent`.
PARENT_VARIABLE = "PTOS_PARENT_PID"
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent() -> None:
    """In a child started by :class:`ProcessGroup`: get SIGTERM when the parent dies.

    A supervisor killed with SIGKILL (a test's timeout, the OOM killer) cannot stop its
    children; the kernel's parent-death signal does it for them, so no node is orphaned.
    Linux only; elsewhere nothing happens. Called first thing by ``ptos``.
    """
    parent = os.environ.pop(PARENT_VARIABLE, None)
    if parent is None or not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != int(parent):  # the parent died before the signal was armed
        os.kill(os.getpid(), signal.SIGTERM)


#: Lock files that reserve a ROS domain for this process, see :func:`reserved_domain`.
DOMAIN_LOCK_DIR = Path(os.environ.get("PTOS_DOMAIN_LOCK_DIR", "/tmp"))
_DOMAINS = range(1, 101)
_reserved: tuple[int, IO[str]] | None = None


def reserved_domain() -> int:
    """A ROS domain id in 1..100 that no other process on this machine holds.

    The first call takes an exclusive ``flock`` on ``DOMAIN_LOCK_DIR/ptos-ros-domain-<id>.lock``
    (trying ids from the pid onwards) and keeps it open for the life of the process, so two
    test runs at once never share a domain (a pid-derived id alone collided); the kernel
    releases the lock when the process ends, however it ends. Later calls return the same id.
    """
    global _reserved
    if _reserved is not None:
        return _reserved[0]
    import fcntl

    start = os.getpid() % len(_DOMAINS)
    for i in range(len(_DOMAINS)):
        domain = _DOMAINS[(start + i) % len(_DOMAINS)]
        handle = open(DOMAIN_LOCK_DIR / f"ptos-ros-domain-{domain}.lock", "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _reserved = (domain, handle)
        return domain
    raise RuntimeError(f"every ROS domain {_DOMAINS.start}..{_DOMAINS.stop - 1} is held by another run")


def isolated_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default: this process's) for a ROS 2 run that sees no other: its own
    ``ROS_DOMAIN_ID`` (1..100, reserved for this process by :func:`reserved_domain`, so two
    runs at once differ) and localhost-only discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
    no static peers)."""
    env = dict(os.environ if environ is None else environ)
    env["ROS_DOMAIN_ID"] = str(reserved_domain())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_STATIC_PEERS"] = ""
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def ros_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default: this process's) with the workspace's paths
    (:func:`~ptos_servo.workspace.workspace_environment`), so that a child finds ``ptos_msgs``
    without re-executing itself."""
    from ptos_servo.workspace import GUARD_VARIABLE, install_base, workspace_environment

    env = workspace_environment(install_base(), dict(os.environ if environ is None else environ))
    env[GUARD_VARIABLE] = str(install_base())
    return env


def isolated_ros_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a test's or benchmark's ROS children: the workspace's paths
    (:func:`ros_environment`), this process's own domain and localhost discovery
    (:func:`isolated_environment`), unbuffered Python output."""
    env = isolated_environment(ros_environment(environ))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def ptos_argv(*args: str) -> list[str]:
    """The argv that runs ``ptos ARGS...`` with this interpreter."""
    return [sys.executable, "-m", "ptos_servo.cli.main", *args]


def ptos_node_argv(name: str, *params: str, configs: Sequence[Path] | None = None) -> list[str]:
    """The argv of ``ptos NAME --config FILE... --ros-args -p P...`` (node ``name`` with the
    parameter files ``configs``, default the paper's, and the overrides ``params``,
    ``"name:=value"`` each)."""
    from ptos_servo.workspace import default_configs

    files = [w for path in (default_configs() if configs is None else configs)
             for w in ("--config", str(path))]
    return ptos_argv(name, *files, "--ros-args", *(w for p in params for w in ("-p", p)))


@dataclass
class Child:
    """One started process and where its output goes."""

    name: str
    popen: subprocess.Popen
    log_path: Path | None = None

    @property
    def running(self) -> bool:
        return self.popen.poll() is None


@dataclass
class ProcessGroup:
    """A set of child processes that are all stopped together (also on error).

    Use as a context manager; leaving the block stops every child still running.
    """

    log_dir: Path | None = None
    env: Mapping[str, str] | None = None
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: Sequence[str], *, stdout: IO | int | None = None,
              capture: bool = False, pass_fds: Sequence[int] = ()) -> Child:
        """Start ``argv`` in a new session; its output goes to ``<log_dir>/<name>.log``
        when a log directory is set, else to ``stdout`` (default: inherited). A ``ptos``
        child also ends when this process dies (:func:`die_with_parent`). ``capture``: its
        stdout and stderr are pipes (text), for ``child.popen.communicate()``. ``pass_fds``:
        file descriptors the child inherits (:class:`subprocess.Popen`)."""
        if capture:
            return self._start(name, argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               pass_fds=tuple(pass_fds))
        log_path = None
        out: IO | int | None = stdout
        if self.log_dir is not None and stdout is None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.log_dir / f"{name}.log"
            out = open(log_path, "wb")  # noqa: SIM115 - closed with the child
        child = self._start(name, argv, stdout=out,
                            stderr=subprocess.STDOUT if out is not None else None, log_path=log_path,
                            pass_fds=tuple(pass_fds))
        if log_path is not None:
            out.close()  # type: ignore[union-attr]  # the log file; the child holds its own descriptor
        return child

    def _start(self, name: str, argv: Sequence[str], *, log_path: Path | None = None,
               **streams: object) -> Child:
        env = dict(self.env if self.env is not None else os.environ)
        env[PARENT_VARIABLE] = str(os.getpid())
        popen = subprocess.Popen(list(argv), stdin=subprocess.DEVNULL, env=env,
                                 start_new_session=True, **streams)  # type: ignore[call-overload]
        child = Child(name, popen, log_path)
        self.children.append(child)
        return child

    def stop(self, child: Child, timeout: float = 5.0) -> int | None:
        """Stop one child: SIGINT, then SIGTERM, then SIGKILL, each after ``timeout`` [s].

        Signals go to the child's whole process group. Returns its exit status.
        """
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if child.popen.poll() is not None:
                break
            _signal_group(child.popen.pid, sig)
            try:
                child.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        # the leader may be gone while others of its group live on
        _signal_group(child.popen.pid, signal.SIGKILL)
        return child.popen.returncode

    def stop_all(self, timeout: float = 5.0) -> None:
        """Stop every child, the last started first."""
        for child in reversed(self.children):
            self.stop(child, timeout)

    def __enter__(self) -> "ProcessGroup":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


def _signal_group(pid: int, sig: signal.Signals) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass
