"""Two "hosts" on one machine for a test: network namespaces joined by a veth pair.

:func:`create_link` makes two namespaces, each holding one end of a veth pair with a private
address of the test's own (a /30 in 10.231.0.0/16) and its loopback up, and nothing else: no
route leaves the pair, so a process started in one (:meth:`Host.argv`) reaches only the
other. :func:`destroy_link` kills what still runs inside them and deletes them (their veth
ends go with them); it is safe to call after a partial :func:`create_link`. Names carry this
process's pid and a random token, so parallel runs never share one. Needs root and
iproute2's ``ip`` (:func:`unavailable_reason`). No rclpy here.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

#: The private /16 the pairs' /30 subnets are taken from (RFC 1918, not routed anywhere).
SUBNET_PREFIX = "10.231"


class LinkError(RuntimeError):
    """An ``ip`` command of the namespace plumbing failed (its stderr in the message)."""


def _ip(*args: str) -> str:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if done.returncode != 0:
        raise LinkError(f"ip {' '.join(args)}: {done.stderr.strip() or done.returncode}")
    return done.stdout


@dataclass(frozen=True)
class Host:
    """One end of the link: its namespace, veth interface and IPv4 address (no prefix)."""

    namespace: str
    interface: str
    address: str

    def argv(self, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside this host's namespace (``ip netns exec`` execs it: same pid)."""
        return ["ip", "netns", "exec", self.namespace, *argv]

    def interfaces(self) -> list[str]:
        """The names of the namespace's network interfaces."""
        return [link["ifname"] for link in json.loads(_ip("-n", self.namespace, "-j", "link", "show"))]

    def routes(self) -> list[str]:
        """The namespace's IPv4 routes (``ip route`` lines)."""
        return [line for line in _ip("-n", self.namespace, "route", "show").splitlines() if line]

    def packets(self) -> tuple[int, int]:
        """(received, sent) packets of the veth end so far."""
        (link,) = json.loads(_ip("-n", self.namespace, "-j", "-s", "link", "show", "dev", self.interface))
        stats = link["stats64"]
        return int(stats["rx"]["packets"]), int(stats["tx"]["packets"])


@dataclass(frozen=True)
class Link:
    """Two hosts joined by a veth pair."""

    a: Host
    b: Host

    @property
    def hosts(self) -> tuple[Host, Host]:
        return self.a, self.b


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (None: they can be tried)."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "iproute2's ip command is not installed"
    return None


def create_link(subnet: int | None = None) -> Link:
    """Two fresh namespaces joined by a veth pair, addresses 10.231.<subnet>.1 and .2 /30.

    ``subnet`` (0-255) defaults to one from this process's pid (the namespaces are separate
    from every other pair, so equal subnets of two runs would not meet either). On failure
    what was made is deleted and LinkError raised.
    """
    token = f"{os.getpid() % 100000:05d}{secrets.token_hex(2)}"  # veth names: <= 15 chars
    third = os.getpid() % 256 if subnet is None else subnet
    link = Link(Host(f"ptos-{token}-a", f"pt{token}a", f"{SUBNET_PREFIX}.{third}.1"),
                Host(f"ptos-{token}-b", f"pt{token}b", f"{SUBNET_PREFIX}.{third}.2"))
    try:
        for host in link.hosts:
            _ip("netns", "add", host.namespace)
        # made inside the namespaces at once: the pair never appears in this namespace
        _ip("link", "add", link.a.interface, "netns", link.a.namespace, "type", "veth",
            "peer", "name", link.b.interface, "netns", link.b.namespace)
        for host in link.hosts:
            _ip("-n", host.namespace, "addr", "add", f"{host.address}/30", "dev", host.interface)
            _ip("-n", host.namespace, "link", "set", host.interface, "up")
            _ip("-n", host.namespace, "link", "set", "lo", "up")
    except (LinkError, OSError, subprocess.SubprocessError):
        destroy_link(link)
        raise
    return link


def _namespaces() -> set[str]:
    return {entry.split()[0] for entry in _ip("netns", "list").splitlines() if entry.strip()}


def destroy_link(link: Link, timeout: float = 10.0) -> list[str]:
    """Kill (SIGKILL, by pid) any process still in the link's namespaces, delete them and
    what is left of the pair; returns what could not be removed (empty: all gone)."""
    left: list[str] = []
    for host in link.hosts:
        if host.namespace not in _namespaces():
            continue
        deadline = time.monotonic() + timeout
        while pids := [int(p) for p in _ip("netns", "pids", host.namespace).split()]:
            for pid in pids:  # only ours can be in a namespace this run named
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            if time.monotonic() > deadline:
                left.append(f"processes {pids} in {host.namespace}")
                break
            time.sleep(0.05)
        try:
            _ip("netns", "del", host.namespace)
        except LinkError as exc:
            left.append(str(exc))
    for host in link.hosts:  # a pair made but not moved (a failed create) is here
        if subprocess.run(["ip", "link", "show", "dev", host.interface],
                          capture_output=True).returncode == 0:
            try:
                _ip("link", "del", host.interface)
            except LinkError as exc:
                left.append(str(exc))
    left += [f"namespace {h.namespace}" for h in link.hosts if h.namespace in _namespaces()]
    return left


def peer_environment(environ: Mapping[str, str], peer: Host) -> dict[str, str]:
    """``environ`` for a ROS 2 (Jazzy, Fast DDS) process that discovers ``peer`` over the
    link: automatic discovery on the subnet, the peer's address as a static peer (unicast
    discovery, no multicast needed), and UDPv4 as Fast DDS's only builtin transport (two
    namespaces share one kernel and /dev/shm: Fast DDS must not take its shared-memory
    transport past the link; it did not here, the pair's packet counts are the check).
    ROS_DOMAIN_ID stays ``environ``'s."""
    env = dict(environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    env["ROS_STATIC_PEERS"] = peer.address
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env
