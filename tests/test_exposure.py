"""What the default run exposes (docs/exposure.md): bringup/run_all.py starts every node on
its own domain id (42) with Fast DDS held to 127.0.0.1 and shared memory unless the user
set a discovery range, static peers or a profile of their own, and it keeps what the user
set (opening it up is deliberate). A default graph binds no socket beyond loopback.

The nodes themselves are replaced by a child that writes its environment down: the run
never joins DDS, so it cannot disturb a graph on domain 42. Discovery really staying on one
host is tests/test_multihost.py::test_localhost_discovery_keeps_the_hosts_apart.
"""

from __future__ import annotations

import ipaddress
import json
import os
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup import run_all  # noqa: E402
from bringup.supervisor import NodeSpec  # noqa: E402
from petcat_runtime import transport  # noqa: E402

ROS_DEFAULT_DOMAIN_ID = "0"


class _QuietMonitor:
    """run_all's Monitor without DDS (the real one joins the domain to read /clock)."""

    sim_time = None

    def __init__(self, live: bool = True) -> None:
        pass

    def spin_once(self, timeout: float) -> None:
        pass

    def tick(self, supervisor) -> None:
        pass

    def close(self) -> None:
        pass

    def summary(self, wall: float, supervisor) -> str:
        return ""


def _child_environment(monkeypatch, tmp_path: pathlib.Path, **env: str) -> dict[str, str]:
    """The ROS_* environment of a node run_all starts, given these variables (others unset)."""
    out = tmp_path / "env.json"
    dump = ("import json, os, sys; json.dump({k: v for k, v in os.environ.items() "
            "if k.startswith(('ROS_', 'FAST', 'PETCAT_'))}, open(sys.argv[1], 'w'))")
    monkeypatch.setattr(run_all, "node_specs", lambda _args: [
        NodeSpec("probe", [sys.executable, "-c", dump, str(out)], respawn=False)])
    monkeypatch.setattr(run_all, "Monitor", _QuietMonitor)
    monkeypatch.setattr(run_all.signal, "signal", lambda *_a: None)  # keep pytest's handlers
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS",
                 transport.MARKER, *transport.PROFILE_VARIABLES):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    # run_all.main sets variables for its children in this process's environment (the
    # domain, the loopback transport, PYTHONPATH): put it back whole afterwards, or later
    # tests would start their nodes on the loopback transport even when they ask for SUBNET.
    saved = dict(os.environ)
    try:
        assert run_all.main(["--duration", "1.5", "--quiet"]) == 0
    finally:
        os.environ.clear()
        os.environ.update(saved)
    assert out.exists(), "the child run_all started never wrote its environment"
    return json.loads(out.read_text())


def test_the_default_run_discovers_on_localhost_only_on_a_private_domain(monkeypatch,
                                                                         tmp_path, capfd):
    env = _child_environment(monkeypatch, tmp_path)
    assert env["ROS_DOMAIN_ID"] == run_all.DEFAULT_DOMAIN_ID != ROS_DEFAULT_DOMAIN_ID
    # Localhost by transport: Fast DDS on 127.0.0.1 and shared memory only (the range is
    # SUBNET over it: rmw_fastrtps's LOCALHOST would reopen a socket on every interface).
    assert env[transport.MARKER] == transport.LOOPBACK
    profile = pathlib.Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(profile)
    assert profile.read_text() == transport.LOOPBACK_PROFILE
    assert "<address>127.0.0.1</address>" in transport.LOOPBACK_PROFILE
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in transport.LOOPBACK_PROFILE
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_STATIC_PEERS"] == ""
    banner = capfd.readouterr().out
    assert "ROS_DOMAIN_ID=42 discovery=LOCALHOST (localhost only" in banner


@pytest.mark.parametrize("env", [
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "17"},
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
     "ROS_STATIC_PEERS": "192.168.1.20;192.168.1.21"},
])
def test_what_the_user_sets_is_kept(monkeypatch, tmp_path, env):
    got = _child_environment(monkeypatch, tmp_path, **env)
    for name, value in env.items():
        assert got[name] == value
    assert got["ROS_DOMAIN_ID"] == env.get("ROS_DOMAIN_ID", run_all.DEFAULT_DOMAIN_ID)
    assert transport.MARKER not in got  # the network setups keep Fast DDS's own transports
    assert not any(v in got for v in transport.PROFILE_VARIABLES)
    # and nothing of run_all's choice stays behind in this process for later tests
    assert transport.MARKER not in os.environ


def test_a_profile_of_the_users_own_is_kept(monkeypatch, tmp_path):
    mine = tmp_path / "my_fastdds.xml"
    got = _child_environment(monkeypatch, tmp_path, FASTRTPS_DEFAULT_PROFILES_FILE=str(mine))
    assert got["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(mine) and transport.MARKER not in got
    assert got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_the_loopback_choice_is_inherited_not_mistaken_for_a_users_subnet():
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert transport.use_loopback_transport(env)
    child = dict(env)  # what a node run_all starts sees: SUBNET, with the marker
    assert transport.wants_loopback(child) and transport.use_loopback_transport(child)
    assert child == env
    assert not transport.wants_loopback({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert not transport.wants_loopback({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    assert not transport.wants_loopback({transport.MARKER: transport.FASTDDS_OWN})


# --------------------------------------------------------------------------- bound sockets


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    fd_dir = pathlib.Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue  # closed meanwhile
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    return inodes


def _hex_address(text: str) -> str:
    raw = bytes.fromhex(text)
    if len(raw) == 4:
        return str(ipaddress.IPv4Address(raw[::-1]))
    # /proc/net/udp6 writes the address as four host-order 32-bit words
    words = [raw[i:i + 4][::-1] for i in range(0, 16, 4)]
    return str(ipaddress.IPv6Address(b"".join(words)))


def bound_udp(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every UDP socket process ``pid`` holds, from /proc/<pid>/net."""
    inodes = _socket_inodes(pid)
    found = []
    for table in ("udp", "udp6"):
        lines = pathlib.Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        for line in lines:
            fields = line.split()
            if fields[9] in inodes:
                address, port = fields[1].split(":")
                found.append((_hex_address(address), int(port, 16)))
    return found


def _loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    return ip.is_loopback or (ip.version == 6 and ip.ipv4_mapped is not None
                              and ip.ipv4_mapped.is_loopback)


def test_bound_udp_reads_this_process_sockets():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as lo, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as anywhere:
        lo.bind(("127.0.0.1", 0))
        anywhere.bind(("0.0.0.0", 0))
        got = bound_udp(os.getpid())
        assert ("127.0.0.1", lo.getsockname()[1]) in got
        assert ("0.0.0.0", anywhere.getsockname()[1]) in got
    assert _loopback("127.0.0.1") and _loopback("::1") and not _loopback("0.0.0.0")


@pytest.mark.ros
def test_no_socket_of_the_default_graph_listens_beyond_loopback(tmp_path):
    """A default run_all (sim, executor, brain and run_all's own monitor): every UDP socket
    of every process is bound to 127.0.0.0/8 (or ::1), none to 0.0.0.0 or the machine's
    address, so no other host can unicast into the graph (docs/exposure.md)."""
    pytest.importorskip("rclpy")
    import subprocess
    import time

    from bringup.child import stop_processes

    env = {k: v for k, v in os.environ.items()
           if k not in ("ROS_STATIC_PEERS", *transport.PROFILE_VARIABLES, transport.MARKER)}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # the default, as a user has it
    out = tmp_path / "run_all.out"
    with open(out, "w") as stdout:
        proc = subprocess.Popen([sys.executable, str(REPO / "bringup" / "run_all.py"),
                                 "--duration", "600", "--quiet"], cwd=REPO, env=env,
                                stdout=stdout, stderr=subprocess.STDOUT)
    sockets: dict[int, list[tuple[str, int]]] = {}
    try:
        deadline = time.monotonic() + 90
        # Wait until the three nodes run and the brain has its sockets (it loads torch
        # first): then every participant of the graph exists.
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
            pids = [proc.pid, *_descendants(proc.pid)]
            sockets = {pid: bound_udp(pid) for pid in pids if _alive(pid)}
            if sum(1 for s in sockets.values() if s) >= 4 and "brain" in out.read_text():
                time.sleep(2.0)  # the brain's participant comes up after its imports
                sockets = {pid: bound_udp(pid) for pid in pids if _alive(pid)}
                break
    finally:
        stop_processes([proc], (10.0, 3.0, 3.0))
    text = out.read_text()
    with_sockets = {pid: s for pid, s in sockets.items() if s}
    assert len(with_sockets) >= 4, f"run_all and its three nodes, with sockets: {sockets}\n{text}"
    outside = {pid: [a for a in s if not _loopback(a[0])] for pid, s in with_sockets.items()}
    assert not any(outside.values()), f"bound beyond loopback: {outside}\n{text}"
    assert "localhost only" in text, text


def _descendants(root: int) -> list[int]:
    children = {}
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            children.setdefault(int(stat.rsplit(")", 1)[1].split()[1]), []).append(
                int(entry.name))
    found, frontier = [], [root]
    while frontier:
        frontier = [c for p in frontier for c in children.get(p, [])]
        found += frontier
    return found


def _alive(pid: int) -> bool:
    try:
        return pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
