"""The graph across two hosts: two Linux network namespaces joined by a veth pair.

The "workstation" namespace runs the brain and a probe; the "robot" namespace runs the sim
and the skill executor. Each namespace has only its loopback and one end of the veth pair,
addressed inside a /30 of 10.231.0.0/16 that exists nowhere else: no traffic can leave the
two namespaces this test creates.

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (what a user sets on both machines): the graph
  works across. The brain's clock is the sim's /clock from the other side, so its modes
  change only if that arrives; the skill executor reports (over the link) the mode and
  skills the brain sent it; the sim reports the executor's commands; and the veth
  carries megabytes (Fast DDS is held to UDP here, so a same-kernel shared-memory shortcut
  cannot stand in for the network).
- ``ROS_STATIC_PEERS`` with localhost discovery: the same with unicast discovery only (for
  networks without multicast, e.g. many Wi-Fi setups).
- The default ``LOCALHOST`` discovery: the two sides do not see each other.

Skips, naming the reason, where ``ip netns`` cannot run (not root, no iproute2, no network
namespaces in this container). Namespaces are always deleted, processes always stopped.

Run as a script it is the probe: ``python tests/test_multihost.py probe --help``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.supervisor import NodeSpec, Supervisor  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SUBNET_PREFIX = "10.231"
#: Brain seed whose attractor leaves its first mode at the first chance (8 s of sim time).
BRAIN_SEED = 1


# --------------------------------------------------------------------------- namespaces


@dataclass(frozen=True)
class HostPair:
    """Two namespaces ("workstation", "robot") and the veth addresses between them."""

    workstation: str
    robot: str
    workstation_if: str
    robot_if: str
    workstation_ip: str
    robot_ip: str

    def exec_prefix(self, ns: str) -> list[str]:
        return ["ip", "netns", "exec", ns]

    def rx_bytes(self, ns: str) -> int:
        """Bytes received on this namespace's end of the veth pair."""
        dev = self.workstation_if if ns == self.workstation else self.robot_if
        out = subprocess.run(["ip", "-n", ns, "-s", "-j", "link", "show", "dev", dev],
                             capture_output=True, text=True, check=True, timeout=10)
        return int(json.loads(out.stdout)[0]["stats64"]["rx"]["bytes"])


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


def _why_no_netns() -> str | None:
    """None where this process can create network namespaces, else the precise reason."""
    if not sys.platform.startswith("linux"):
        return f"network namespaces are Linux only (platform {sys.platform})"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed (Debian: apt-get install iproute2)"
    if os.geteuid() != 0:
        return (f"`ip netns add` needs root (CAP_SYS_ADMIN and CAP_NET_ADMIN); this runs as "
                f"uid {os.geteuid()}")
    return None


def _kill_namespace_processes(ns: str) -> None:
    """SIGKILL whatever still runs in a namespace this test created (only its own nodes)."""
    out = _ip("netns", "pids", ns)
    for pid in out.stdout.split():
        try:
            os.kill(int(pid), 9)
        except (ProcessLookupError, ValueError):
            pass


def _remove_leftovers() -> None:
    """Delete namespaces an earlier run of this test left behind when it was killed
    (named petcat-<pid>-..., with that test process gone)."""
    out = _ip("netns", "list")
    for line in out.stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        parts = name.split("-")
        if len(parts) == 3 and parts[0] == "petcat" and parts[1].isdigit():
            if not pathlib.Path(f"/proc/{parts[1]}").exists():
                _kill_namespace_processes(name)
                _ip("netns", "del", name)


@pytest.fixture
def hosts() -> Iterator[HostPair]:
    reason = _why_no_netns()
    if reason:
        pytest.skip(reason)
    _remove_leftovers()
    n = os.getpid() % 16384  # a /30 of our own per test process
    pair = HostPair(
        workstation=f"petcat-{os.getpid()}-ws", robot=f"petcat-{os.getpid()}-robot",
        workstation_if=f"pc{os.getpid()}w", robot_if=f"pc{os.getpid()}r",
        workstation_ip=f"{SUBNET_PREFIX}.{n // 64}.{n % 64 * 4 + 1}",
        robot_ip=f"{SUBNET_PREFIX}.{n // 64}.{n % 64 * 4 + 2}")
    created: list[str] = []
    try:
        for ns in (pair.workstation, pair.robot):
            out = _ip("netns", "add", ns)
            if out.returncode != 0:
                pytest.skip(f"`ip netns add` is not allowed here: {out.stderr.strip()}")
            created.append(ns)
        steps = [
            ("link", "add", pair.workstation_if, "type", "veth", "peer", "name", pair.robot_if),
            ("link", "set", pair.workstation_if, "netns", pair.workstation),
            ("link", "set", pair.robot_if, "netns", pair.robot),
            ("-n", pair.workstation, "addr", "add", f"{pair.workstation_ip}/30", "dev",
             pair.workstation_if),
            ("-n", pair.robot, "addr", "add", f"{pair.robot_ip}/30", "dev", pair.robot_if),
            ("-n", pair.workstation, "link", "set", "lo", "up"),
            ("-n", pair.robot, "link", "set", "lo", "up"),
            ("-n", pair.workstation, "link", "set", pair.workstation_if, "up"),
            ("-n", pair.robot, "link", "set", pair.robot_if, "up"),
        ]
        for step in steps:
            out = _ip(*step)
            if out.returncode != 0:
                pytest.skip(f"`ip {' '.join(step)}` failed: {out.stderr.strip()}")
        yield pair
    finally:
        for ns in created:
            _kill_namespace_processes(ns)
            _ip("netns", "del", ns)  # also destroys the veth pair
        _ip("link", "del", pair.workstation_if)  # if it never moved into a namespace


# --------------------------------------------------------------------------- graph runs


def _discovery_env(mode: str, peer: str) -> dict[str, str]:
    """Environment of every process on one side for a discovery setting."""
    if mode == "subnet":
        # UDP only: shared memory between processes of one kernel would otherwise carry the
        # data, and the test would not show the network doing it.
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "",
                "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    if mode == "static_peers":
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": peer,
                "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    if mode == "localhost":  # the project's default, nothing else set
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": ""}
    raise ValueError(mode)


#: A transport choice inherited from this process (a parent petcat process sets them) must
#: not decide the discovery setting under test.
NO_INHERITED_TRANSPORT = {"PETCAT_DDS_TRANSPORT": "", "FASTRTPS_DEFAULT_PROFILES_FILE": "",
                          "FASTDDS_DEFAULT_PROFILES_FILE": ""}


def _node(hosts: HostPair, ns: str, name: str, argv: list[str], mode: str) -> NodeSpec:
    peer = hosts.robot_ip if ns == hosts.workstation else hosts.workstation_ip
    env = {**NO_INHERITED_TRANSPORT, **_discovery_env(mode, peer), "PYTHONUNBUFFERED": "1",
           "PYTHONPATH": str(REPO)}
    return NodeSpec(name, [*hosts.exec_prefix(ns), sys.executable, *argv], env=env,
                    respawn=False)


def _run_probe(hosts: HostPair, mode: str, out: pathlib.Path, probe_args: list[str],
               timeout: float) -> dict:
    spec = _node(hosts, hosts.workstation, "probe",
                 [str(pathlib.Path(__file__)), "probe", "--out", str(out), *probe_args], mode)
    env = {**os.environ, **spec.env}
    done = subprocess.run(spec.argv, env=env, capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(out.read_text())


def _logs(log_dir: pathlib.Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-2500:]}"
                     for p in sorted(log_dir.glob("*.log")))


def _graph(tmp_path: pathlib.Path, nodes: list[NodeSpec]) -> Supervisor:
    """Start ``nodes`` (each already wrapped in ``ip netns exec``), logs in tmp_path/logs."""
    sup = Supervisor(nodes, max_restarts=0, log_dir=str(tmp_path / "logs"),
                     logger=lambda _line: None)
    sup.start()
    return sup


def _robot_nodes(hosts: HostPair, mode: str) -> list[NodeSpec]:
    return [_node(hosts, hosts.robot, "sim", ["-m", "petcat_sim"], mode),
            _node(hosts, hosts.robot, "skills",
                  ["-m", "petcat_skills", "--ros-args", "-p", "use_sim_time:=true"], mode)]


def _brain(hosts: HostPair, mode: str) -> NodeSpec:
    return _node(hosts, hosts.workstation, "brain",
                 ["-m", "petcat_brain", "--ros-args", "-p", "use_sim_time:=true",
                  "-p", f"seed:={BRAIN_SEED}"], mode)


def _stop(sup: Supervisor, tmp_path: pathlib.Path) -> str:
    codes = sup.stop()
    return f"exit codes {codes}\n{_logs(tmp_path / 'logs')}"


@pytest.mark.parametrize("mode", ["subnet", "static_peers"])
def test_graph_works_across_hosts(hosts, tmp_path, mode):
    sup = _graph(tmp_path, [*_robot_nodes(hosts, mode), _brain(hosts, mode)])
    rx_before = hosts.rx_bytes(hosts.workstation)
    report, logs = None, ""
    try:
        report = _run_probe(hosts, mode, tmp_path / "probe.json",
                            ["--seconds", "60", "--want-modes", "2"], timeout=120)
    finally:
        logs = _stop(sup, tmp_path)
    rx = hosts.rx_bytes(hosts.workstation) - rx_before
    context = f"probe report {json.dumps(report, indent=1)[:3000]}\n{logs}"

    # Both sides in one graph, seen from the workstation.
    assert {"petcat_sim", "skill_executor", "brain"} <= set(report["nodes"]), context
    # The brain runs on the robot's /clock: its modes change only if that crosses over.
    assert len(set(report["modes"])) >= 2, context
    # The executor (robot side) got the brain's mode and skill requests over the link, and
    # its report came back; it ticks, and the sim runs its commands (no watchdog damping).
    assert {"skill_executor", "brain", "petcat_sim: sim"} <= set(report["status"]), context
    skills = report["status"]["skill_executor"]
    assert skills["values"]["mode"] in report["modes"], context
    assert int(skills["values"].get("skill_requests", "0")) > 0, context
    assert int(skills["values"]["ticks"]) > 100, context
    sim = report["status"]["petcat_sim: sim"]
    assert int(sim["values"]["commands_accepted"]) > 100, context
    # The 50 Hz command stream may stall past the 100 ms watchdog on a loaded machine (seen in
    # a full-suite run: 7 short trips in 9 s); what must hold is that commands from across the
    # link release it again.
    if int(sim["values"]["watchdog_trips"]) > 0:
        assert float(sim["values"]["watchdog_released_at"]) > 0.0, context
    assert report["odom"]["count"] > 100, context
    brain = report["status"]["brain"]
    assert brain["values"]["active_skill"], context  # /petcat/active_skill crossed over
    assert brain["message"] != "waiting for /odom", context
    # The state stream really went over the veth pair.
    assert rx > 1_000_000, f"only {rx} bytes crossed the link\n{context}"


def test_localhost_discovery_keeps_the_hosts_apart(hosts, tmp_path):
    mode = "localhost"
    sup = _graph(tmp_path, [*_robot_nodes(hosts, mode)[:1], _brain(hosts, mode)])
    rx_before = hosts.rx_bytes(hosts.workstation)
    report, logs = None, ""
    try:
        time.sleep(3.0)  # the sim is up and publishing on its side
        report = _run_probe(hosts, mode, tmp_path / "probe.json", ["--seconds", "6"],
                            timeout=60)
    finally:
        logs = _stop(sup, tmp_path)
    rx = hosts.rx_bytes(hosts.workstation) - rx_before
    context = f"probe report {json.dumps(report, indent=1)[:3000]}\n{logs}"
    assert "brain" in report["nodes"], f"the probe must see its own side\n{context}"
    assert "petcat_sim" not in report["nodes"], context
    assert report["odom"]["count"] == 0 and report["clock_count"] == 0, context
    assert rx < 50_000, f"{rx} bytes crossed the link\n{context}"


def test_a_sender_on_the_other_host_cannot_reach_a_default_graph(hosts, tmp_path):
    """The robot runs as by default (nothing set): its nodes listen on loopback only. A
    sender on the workstation aims unicast discovery straight at the robot's address
    (static peers, what an attacker on the LAN would do) and publishes walk requests and
    /cmd_vel: no subscriber ever matches, and the executor, read from the robot side,
    accepted none of it. (Before the loopback transport its sockets were bound to every
    interface and this unicast was obeyed.)"""
    robot = _robot_nodes(hosts, "localhost")
    sup = _graph(tmp_path, robot)
    injected, report, logs = None, None, ""
    try:
        time.sleep(3.0)  # the nodes are up on their side
        inject = [*hosts.exec_prefix(hosts.workstation), sys.executable,
                  str(pathlib.Path(__file__)), "inject", "--out", str(tmp_path / "inject.json"),
                  "--seconds", "12"]
        env = {**os.environ, **NO_INHERITED_TRANSPORT,
               **_discovery_env("static_peers", hosts.robot_ip),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "PYTHONPATH": str(REPO)}
        sender = subprocess.Popen(inject, env=env, cwd=REPO, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
        # Meanwhile, on the robot: what did the executor accept? (default environment)
        probe = _node(hosts, hosts.robot, "probe",
                      [str(pathlib.Path(__file__)), "probe", "--out",
                       str(tmp_path / "probe.json"), "--seconds", "14"], "localhost")
        done = subprocess.run(probe.argv, env={**os.environ, **probe.env}, cwd=REPO,
                              capture_output=True, text=True, timeout=60)
        sender_out = sender.communicate(timeout=60)[0]
        assert sender.returncode == 0 and done.returncode == 0, (sender_out, done.stdout
                                                                  + done.stderr)
        injected = json.loads((tmp_path / "inject.json").read_text())
        report = json.loads((tmp_path / "probe.json").read_text())
    finally:
        logs = _stop(sup, tmp_path)
    context = f"injector {injected}\nprobe {json.dumps(report, indent=1)[:3000]}\n{logs}"
    assert injected["sent"] > 50, context
    assert injected["matched"] == {"skill": 0, "cmd_vel": 0}, context
    skills = report["status"].get("skill_executor")
    assert skills is not None, f"the robot-side probe must hear its own executor\n{context}"
    assert int(skills["values"]["ticks"]) > 100, context  # it ran all along
    assert int(skills["values"].get("skill_requests", "0")) == 0, context
    assert int(skills["values"].get("cmd_vel", "0")) == 0, context


def test_the_cat_walks_on_commands_from_the_other_host(hosts, tmp_path):
    from petcat_runtime.manifest import ModelIntegrityError, verified_path

    try:
        verified_path("walk.pt")
    except ModelIntegrityError as exc:
        pytest.skip(f"no walk policy to walk with: {exc}")
    mode = "subnet"
    sup = _graph(tmp_path, _robot_nodes(hosts, mode))
    report, logs = None, ""
    try:
        report = _run_probe(hosts, mode, tmp_path / "probe.json",
                            ["--seconds", "40", "--walk-to", "1.5", "0.0",
                             "--want-distance", "0.5"], timeout=90)
    finally:
        logs = _stop(sup, tmp_path)
    context = f"probe report {json.dumps(report, indent=1)[:3000]}\n{logs}"
    # The commands crossed the link and the cat walked. Whether it is still standing at the
    # end is not this test's matter: here the nodes run at normal priority on a shared
    # machine and a fall while walking was seen once (falls are measured by the skill and
    # transition evaluations).
    assert report["odom"]["distance"] >= 0.5, context
    assert report["odom"]["last_z"] is not None, context


# --------------------------------------------------------------------------- the probe


def probe_main(argv: list[str]) -> int:
    """Listen on the workstation side; optionally drive walk; write what was seen as JSON."""
    p = argparse.ArgumentParser(prog="test_multihost.py probe", description=probe_main.__doc__)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--seconds", type=float, default=30.0, help="listen at most this long")
    p.add_argument("--want-modes", type=int, default=0,
                   help="stop early once this many distinct modes came and the reports "
                        "show the executor and the sim running on the brain's requests")
    p.add_argument("--walk-to", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="once the executor drives the sim: reset the sim to its standing "
                        "pose, then request walk to this goal (odom) once a second")
    p.add_argument("--want-distance", type=float, default=0.0,
                   help="stop early once the trunk moved this far (m)")
    args = p.parse_args(argv)

    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String, UInt8
    from std_srvs.srv import Trigger

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import codec, qos
    from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array
    from petcat_msgs_py.types import SkillId

    rclpy.init()
    node = rclpy.create_node("multihost_probe")
    executor = EventsExecutor()
    executor.add_node(node)
    seen = {"nodes": set(), "modes": [], "active_skills": [], "status": {}, "clock_count": 0}
    odom: list[tuple[float, float, float]] = []

    def on_mode(msg: String) -> None:
        if not seen["modes"] or seen["modes"][-1] != msg.data:
            seen["modes"].append(msg.data)

    def on_active(msg: String) -> None:
        seen["active_skills"].append(msg.data)

    def on_odom(msg: Odometry) -> None:
        p = msg.pose.pose.position
        odom.append((p.x, p.y, p.z))

    def on_clock(_msg: Clock) -> None:
        seen["clock_count"] += 1

    def on_diag(msg: DiagnosticArray) -> None:
        for name, status in parse_diagnostic_array(msg).items():
            seen["status"][name] = {"level": int(status.level), "message": status.message,
                                    "values": status.values}

    node.create_subscription(String, topics.MODE, on_mode, qos.LATCHED)
    node.create_subscription(String, topics.ACTIVE_SKILL, on_active, qos.LATCHED)
    node.create_subscription(Odometry, topics.ODOM, on_odom, qos.SENSOR)
    node.create_subscription(Clock, topics.CLOCK, on_clock, qos.CLOCK)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, qos.DEFAULT)
    skill_pub = node.create_publisher(UInt8, topics.SKILL, qos.DECISION)
    goal_pub = node.create_publisher(PointStamped, topics.GOAL, qos.DECISION)

    reset_client = node.create_client(Trigger, "/petcat_sim/reset")
    walk = {"resets": [], "from": 0}  # (sent at, future) per reset; odom index walking starts at

    def distance() -> float:
        if len(odom) < walk["from"] + 2:
            return 0.0
        return float(np.linalg.norm(np.subtract(odom[-1][:2], odom[walk["from"]][:2])))

    def executor_drives_sim() -> bool:
        sim = seen["status"].get("petcat_sim: sim")
        return sim is not None and int(sim["values"].get("commands_accepted", "0")) > 0

    def drive_walk() -> None:
        # The sim went limp before the executor's first command arrived (discovery takes
        # longer than its 100 ms watchdog): stand it up again, then walk from there.
        # A reply the sim sends before it has matched our reply reader is dropped: ask
        # again every 3 s (a second reset only stands it up again).
        if not walk["resets"]:
            if executor_drives_sim() and reset_client.service_is_ready():
                walk["resets"].append((time.monotonic(), reset_client.call_async(
                    Trigger.Request())))
            return
        if not any(f.done() for _, f in walk["resets"]):
            if time.monotonic() - walk["resets"][-1][0] > 3.0:
                walk["resets"].append((time.monotonic(), reset_client.call_async(
                    Trigger.Request())))
            return
        if not walk["from"]:
            walk["from"] = max(1, len(odom))
        skill_pub.publish(codec.encode_skill(SkillId.WALK))
        goal_pub.publish(codec.encode_point(np.array([*args.walk_to, 0.0]), 0.0))

    def count(status: str, key: str) -> int:
        report = seen["status"].get(status)
        return int(report["values"].get(key, "0")) if report else 0

    def graph_ran() -> bool:
        """What the test asserts, seen in the reports (1 Hz each): wait for it, not for a
        fixed time, since discovery across the link takes a varying few seconds."""
        return (len(set(seen["modes"])) >= args.want_modes
                and count("skill_executor", "skill_requests") > 0
                and count("skill_executor", "ticks") > 100
                and count("petcat_sim: sim", "commands_accepted") > 100
                and "brain" in seen["status"] and len(odom) > 100)

    def satisfied() -> bool:
        if args.want_modes and not graph_ran():
            return False
        if args.want_distance and distance() < args.want_distance:
            return False
        return bool(args.want_modes or args.want_distance)

    start = time.monotonic()
    next_request = start
    try:
        while time.monotonic() - start < args.seconds and not satisfied():
            executor.spin_once(timeout_sec=0.05)
            seen["nodes"].update(node.get_node_names())
            if args.walk_to is not None and time.monotonic() >= next_request:
                next_request += 1.0 if walk["from"] else 0.1
                drive_walk()
        # One more skills report after the condition, so its counters include the last mode.
        if args.want_modes:
            deadline = time.monotonic() + 2.5
            n = dict(seen["status"]).get("skill_executor")
            while time.monotonic() < deadline and seen["status"].get("skill_executor") is n:
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    report = {
        "seconds": time.monotonic() - start,
        "nodes": sorted(seen["nodes"]),
        "modes": seen["modes"],
        "active_skills": seen["active_skills"],
        "status": seen["status"],
        "clock_count": seen["clock_count"],
        "odom": {"count": len(odom), "last_z": odom[-1][2] if odom else None,
                 "distance": distance(), "walk_requested": bool(walk["from"])},
    }
    args.out.write_text(json.dumps(report, indent=1))
    return 0


def inject_main(argv: list[str]) -> int:
    """From the other host: publish walk requests and /cmd_vel at a peer for a while; write
    how many of the graph's subscribers ever matched (JSON)."""
    p = argparse.ArgumentParser(prog="test_multihost.py inject", description=inject_main.__doc__)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--seconds", type=float, default=10.0)
    args = p.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import Twist
    from std_msgs.msg import UInt8

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import codec, qos
    from petcat_msgs_py.types import SkillId

    rclpy.init()
    node = rclpy.create_node("multihost_injector")
    skill_pub = node.create_publisher(UInt8, topics.SKILL, qos.DECISION)
    cmd_pub = node.create_publisher(Twist, topics.CMD_VEL, qos.DECISION)
    matched = {"skill": 0, "cmd_vel": 0}
    sent = 0
    start = time.monotonic()
    try:
        while time.monotonic() - start < args.seconds:
            skill_pub.publish(codec.encode_skill(SkillId.WALK))
            twist = Twist()
            twist.linear.x = 0.5
            cmd_pub.publish(twist)
            sent += 1
            matched["skill"] = max(matched["skill"], skill_pub.get_subscription_count())
            matched["cmd_vel"] = max(matched["cmd_vel"], cmd_pub.get_subscription_count())
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    args.out.write_text(json.dumps({"sent": sent, "matched": matched}))
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["probe"]:
        sys.exit(probe_main(sys.argv[2:]))
    if sys.argv[1:2] == ["inject"]:
        sys.exit(inject_main(sys.argv[2:]))
    sys.exit(f"usage: {sys.argv[0]} probe|inject --help (the test itself runs under pytest)")
