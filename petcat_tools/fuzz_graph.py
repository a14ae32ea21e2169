#!/usr/bin/env python3
"""Fuzz the running cat: malformed messages on every subscribed topic, bad parameters.

    python scripts/fuzz_graph.py                                 # 10,000 per topic, realtime
    python scripts/fuzz_graph.py --per-topic 300 --seed 1 --out runs/fuzz/ci.json
    python scripts/fuzz_graph.py --clock lockstep

Starts bringup/run_all.py (sim, skill executor, brain), lets the cat run for ``--warmup``
seconds, then publishes ``--per-topic`` seeded faults (``petcat_tools.fuzz``) on every
topic a node subscribes to, round robin at ``--rate`` faults per second per topic, while
the cat keeps living. Robot-state faults go out as whole instants (one bad message, two
valid companions, one stamp far from the robot's), the way the executor assembles state.
Then it sets bad parameters on each node, stops the graph and checks:

* **no crash**: no node exited or was restarted, no traceback in any node's log, run_all
  exits 0;
* **every rejection counted**: each node's ``rejected/<topic>/<reason>`` counters on
  /diagnostics grew by exactly what was sent to it, reason by reason (the brain decodes
  only the newest /odom and /imu/data at each decision: there, at most what was sent);
* **nothing accepted**: the nodes' accepted-input counters grew only by the graph's own
  traffic (sim commands accepted = commands the executor published; skill requests and
  goals = brain decisions; no /cmd_vel, no mode the brain did not publish, one entity set);
* **behaviour kept**: the executor ticked at >= 90% of 50 Hz of sim time without a failed
  tick, the brain kept deciding, the mode kept changing (when the window is >= 30 s of sim
  time), and no command on the wire failed the contract beyond the faults we sent (no NaN
  torque from the executor). Falls, watchdog damping and commands lost before the sim are
  reported per sim minute next to a control window of normal running: they happen without
  faults too on a loaded machine (``--no-faults`` makes a reference run of the same length);
* **bad parameters refused** with a reason, values unchanged, the node still reporting.

Prints a table and writes JSON (``--out``). Runs on a private ROS_DOMAIN_ID, localhost
discovery. Exit status 0 when every check passes.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import pathlib
import platform
import re
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import stop_processes  # noqa: E402
from petcat_tools import measure  # noqa: E402

NODE_STATUS = {"petcat_sim": "petcat_sim: sim", "skill_executor": "skill_executor",
               "brain": "brain"}
#: Topics every rclpy node subscribes to by itself (not petcat's).
ROS_OWN_TOPICS = {"/parameter_events"}
CONTROL_RATE_HZ = 50.0
MIN_TICK_FRACTION = 0.9
MODE_WINDOW_S = 30.0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--per-topic", type=int, default=10_000, help="faults per fuzzed topic")
    p.add_argument("--seed", type=int, default=0, help="fault seed (and run_all --seed)")
    p.add_argument("--rate", type=float, default=100.0,
                   help="faults per second per topic (wall clock)")
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    p.add_argument("--warmup", type=float, default=8.0,
                   help="wall seconds of normal running before the faults")
    p.add_argument("--control", type=float, default=None,
                   help="wall seconds of normal running measured as the control window "
                   "(default: as long as the faults take, at most 60)")
    p.add_argument("--drain", type=float, default=6.0,
                   help="wall seconds after the last fault before the final counts (a reliable "
                   "sample lost on the way is resent after Fast DDS's 3 s heartbeat)")
    p.add_argument("--out", type=pathlib.Path, default=REPO / "runs" / "fuzz" /
                   "fuzz_graph.json", help="JSON results")
    p.add_argument("--log-dir", type=pathlib.Path, default=None,
                   help="node logs (default: a temporary folder, kept on failure)")
    p.add_argument("--skip-topic", action="append", default=[], metavar="TOPIC",
                   help="leave this topic out (repeatable), e.g. to see what one topic's "
                   "faults do to the behaviour")
    p.add_argument("--no-faults", action="store_true",
                   help="publish nothing: a reference run of the same length, to compare "
                   "the behaviour with (falls, damping, lost commands happen without faults)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    return p.parse_args(argv)


# --------------------------------------------------------------------------- probe node


class Probe:
    """This process's view of the graph: diagnostics, modes, skills, the real robot state;
    and the fuzz publishers."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64MultiArray, String

        from petcat_msgs_py import topics
        from petcat_msgs_py.ros import qos
        from petcat_tools import fuzz

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("petcat_fuzzer", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.reports: dict[str, object] = {}
        self.report_times: dict[str, float] = {}
        self.modes: list[tuple[float, str]] = []
        self.skills: list[tuple[float, str]] = []
        self.poses: list[tuple[float, float]] = []  # (sim time, projected gravity z)
        self.reference = None
        n = self.node
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.DEFAULT)
        # Deeper than the contract's depth 1: our own faults on these topics must not push
        # the real values out of this probe's queue.
        latched_deep = QoSProfile(history=qos.LATCHED.history, depth=200,
                                  reliability=qos.LATCHED.reliability,
                                  durability=qos.LATCHED.durability)
        n.create_subscription(String, topics.MODE, self._on_mode, latched_deep)
        n.create_subscription(String, topics.ACTIVE_SKILL, self._on_skill, latched_deep)
        n.create_subscription(Odometry, topics.ODOM, self._on_odom, qos.SENSOR)
        # Every command on the wire, ours included (ours all fail to decode): more invalid
        # ones than we sent means the executor sent one (a NaN torque, say).
        self.commands = collections.Counter()
        n.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, self._on_command,
                              QoSProfile(depth=1000, reliability=qos.COMMAND.reliability))
        self.publishers = {}
        for topic, msg_type in fuzz.MESSAGE_TYPES.items():
            profile = qos.for_topic(topic)
            if profile.durability != qos.LATCHED.durability:
                # Deep on the sending side: losses, if any, are the receiver's queue.
                profile = QoSProfile(history=profile.history, depth=max(profile.depth, 200),
                                     reliability=profile.reliability,
                                     durability=profile.durability)
            self.publishers[topic] = n.create_publisher(msg_type, topic, profile)

    def _on_diag(self, msg) -> None:
        from petcat_msgs_py.errors import ContractError
        from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array

        try:
            parsed = parse_diagnostic_array(msg)
        except ContractError:
            return
        for name, report in parsed.items():
            self.reports[name] = report
            self.report_times[name] = time.monotonic()

    def _on_command(self, msg) -> None:
        from petcat_msgs_py.errors import ContractError
        from petcat_msgs_py.ros import codec

        try:
            codec.decode_motor_command(msg)
        except ContractError as exc:
            self.commands[f"invalid/{exc.reason}"] += 1
            return
        self.commands["valid"] += 1

    def _on_mode(self, msg) -> None:
        from petcat_msgs_py.types import Mode

        if msg.data in {m.value for m in Mode}:  # our own faults come back here too
            self.modes.append((time.monotonic(), msg.data))

    def _on_skill(self, msg) -> None:
        from petcat_msgs_py.types import ACTIVE_SKILLS

        if msg.data in ACTIVE_SKILLS:
            self.skills.append((time.monotonic(), msg.data))

    def _on_odom(self, msg) -> None:
        from petcat_msgs_py.errors import ContractError
        from petcat_msgs_py.ros import codec
        from petcat_msgs_py.types import RobotState, projected_gravity
        from petcat_tools import fuzz

        try:
            stamp, base = codec.decode_odometry(msg)
        except ContractError:
            return
        if stamp <= 0.0 or abs(stamp - self.sim_time_hint()) > 5.0:
            return  # one of our instants' companions (stamped far from the robot's time)
        self.poses.append((stamp, float(projected_gravity(base.orientation)[2])))
        ref = self.reference or fuzz.default_reference()
        self.reference = RobotState(ref.stamp, ref.joints, ref.imu, base)

    def sim_time_hint(self) -> float:
        report = self.reports.get(NODE_STATUS["petcat_sim"])
        return float(report.values.get("sim_time", 0.0)) if report else 0.0

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def spin_until(self, done, timeout: float, what: str, alive=None) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            if alive is not None:
                alive()
            self.executor.spin_once(timeout_sec=0.05)

    def fresh_reports(self, after: float, timeout: float = 5.0) -> dict[str, object]:
        """A /diagnostics report from each node received after ``after`` (monotonic)."""
        self.spin_until(lambda: all(self.report_times.get(s, -1.0) > after
                                    for s in NODE_STATUS.values()), timeout,
                        "a fresh /diagnostics report from every node")
        return {node: self.reports[status] for node, status in NODE_STATUS.items()}

    def settled_reports(self, timeout: float = 20.0) -> dict[str, object]:
        """Reports taken once every node's rejection total has stopped growing (two reports
        in a row agree): a node still working through a backlog is not read too early."""
        deadline = time.monotonic() + timeout
        last = self.fresh_reports(time.monotonic())
        while True:
            now = self.fresh_reports(time.monotonic())
            if all(now[n].rejected_total == last[n].rejected_total for n in now):
                return now
            if time.monotonic() > deadline:
                raise TimeoutError(f"rejection counts still growing after {timeout:.0f} s")
            last = now

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


# --------------------------------------------------------------------------- phases


def check_subscriptions(probe: Probe) -> dict[str, dict[str, list[str]]]:
    """Each node's subscribed topics on the live graph vs what the generators cover."""
    from petcat_tools import fuzz

    out = {}
    for node, expected in fuzz.SUBSCRIPTIONS.items():
        names = probe.node.get_subscriber_names_and_types_by_node(node, "/")
        live = {name for name, _ in names} - ROS_OWN_TOPICS
        out[node] = {"live": sorted(live),
                     "not_fuzzed": sorted(live - set(expected)),
                     "fuzzed_not_subscribed": sorted(set(expected) - live)}
    return out


def publish_faults(probe: Probe, args: argparse.Namespace, alive) -> dict[str, object]:
    """Round robin over the fuzzed topics at ``args.rate`` per topic; what was sent."""
    from petcat_tools import fuzz

    gen = fuzz.FaultGenerator(seed=args.seed)
    fuzzed = [t for t in fuzz.FUZZED_TOPICS if t not in args.skip_topic]
    sent = {t: collections.Counter() for t in fuzz.FUZZED_TOPICS}
    kinds = {t: collections.Counter() for t in fuzz.FUZZED_TOPICS}
    bad_companions = {t: collections.Counter() for t in fuzz.STATE_TOPICS}
    pubs = probe.publishers
    period = 1.0 / args.rate
    total = args.per_topic * len(fuzzed)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit="msg", desc="faults", mininterval=1.0)
    started = time.monotonic()
    next_round = started
    for _ in range(args.per_topic):
        if probe.reference is not None:
            gen.reference = probe.reference
        for topic in fuzzed:
            fault = gen.fault(topic)
            if topic in fuzz.STATE_TOPICS:
                instant = gen.instant(fault)
                # The bad message last: its instant completes on it, wherever it is read.
                for other, msg in instant.items():
                    pubs[other].publish(msg)
                    if fault.bad_companions:
                        bad_companions[other][fault.expected] += 1
            pubs[topic].publish(fault.message)
            sent[topic][fault.expected] += 1
            kinds[topic][fault.kind] += 1
        if bar is not None:
            bar.update(len(fuzzed))
        next_round += period
        while True:
            left = next_round - time.monotonic()
            if left <= 0:
                break
            probe.executor.spin_once(timeout_sec=min(left, 0.01))
        alive()
    if bar is not None:
        bar.close()
    wall = time.monotonic() - started
    return {"sent": {t: dict(c) for t, c in sent.items()},
            "kinds": {t: dict(c) for t, c in kinds.items()},
            "bad_companions": {t: dict(c) for t, c in bad_companions.items()},
            "wall_s": wall, "messages_per_s": total / wall if wall else 0.0}


BAD_PARAMETERS: dict[str, list[tuple[str, object]]] = {
    "petcat_sim": [("state_rate_hz", 500.0), ("clock_mode", "fast"), ("warp_drive", 1.0)],
    "skill_executor": [("control_rate_hz", -5.0), ("stale_timeout", "soon"),
                       ("initial_skill", 7)],
    "brain": [("forced_mode", "SLEEPY"), ("forced_mode", 5), ("decision_period", "soon"),
              ("decision_period", 0.001), ("seed", -1), ("warp_drive", True)],
}


def set_bad_parameters(probe: Probe) -> list[dict[str, object]]:
    """Each bad value via the node's set_parameters service: refused, with a reason, and
    the value it had before is still there."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    results = []
    for node, cases in BAD_PARAMETERS.items():
        client = AsyncParameterClient(probe.node, node)
        probe.spin_until(client.services_are_ready, 15.0, f"{node}'s parameter services")
        for name, value in cases:
            before = client.get_parameters([name])
            probe.spin_until(before.done, 5.0, f"get {node}.{name}")
            future = client.set_parameters([Parameter(name, value=value)])
            probe.spin_until(future.done, 5.0, f"set {node}.{name}")
            result = future.result().results[0]
            after = client.get_parameters([name])
            probe.spin_until(after.done, 5.0, f"get {node}.{name}")
            unchanged = before.result().values == after.result().values
            results.append({"node": node, "parameter": name, "value": repr(value),
                            "refused": not result.successful, "reason": result.reason,
                            "unchanged": unchanged})
    return results


# --------------------------------------------------------------------------- accounting


def rejected_counts(report) -> dict[str, dict[str, int]]:
    from petcat_msgs_py.diagnostics import REJECTED_PREFIX

    out: dict[str, dict[str, int]] = collections.defaultdict(dict)
    for key, value in report.values.items():
        if key.startswith(REJECTED_PREFIX):
            topic, _, reason = key[len(REJECTED_PREFIX):].rpartition("/")
            out[topic][reason] = int(value)
    return out


def _value(report, key: str, default: float = 0.0) -> float:
    try:
        return float(report.values.get(key, default))
    except ValueError:
        return default


#: How each (node, topic) must account for what it was sent (see ``account``).
EXACT = "== sent"
QUEUE_OF_ONE = "<= sent (depth-1 queue)"
INSTANTS = "<= sent (instants, best effort)"
NEWEST_ONLY = "<= sent (decodes the newest only)"


def accounting_rule(node: str, topic: str) -> str:
    """Exact where every message sent reaches the node's callback: the subscription queue
    is deep enough (depth 10 reliable, depth 50 sensor) at the fuzz rate. Otherwise the
    node can only count what its queue let through:

    * depth-1 subscriptions (/petcat/motor_command: only the newest command matters;
      latched /petcat/mode, /petcat/active_skill, /petcat/entities) keep only the newest
      message, so one overwritten before the node takes it is never seen;
    * the executor assembles /joint_states, /imu/data and /odom into instants: a partial
      instant (a message lost on the best-effort sensor QoS, or one older than the instant
      that completes) is dropped unread (``state_rounds_incomplete``);
    * the brain deserializes only the newest /odom and /imu/data at each decision.
    """
    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos

    if node == "brain" and topic in (topics.ODOM, topics.IMU):
        return NEWEST_ONLY
    if node == "skill_executor" and topic in (topics.JOINT_STATES, topics.IMU, topics.ODOM):
        return INSTANTS
    if qos.for_topic(topic).depth == 1:
        return QUEUE_OF_ONE
    return EXACT


def account(before: dict, after: dict, faults: dict) -> list[dict[str, object]]:
    """One row per (node, topic): sent, counted (by reason), and whether they agree. A
    count above what was sent for a reason is always a failure (a fault counted under the
    wrong reason, or real traffic rejected)."""
    from petcat_tools import fuzz

    rows = []
    for node, subscribed in fuzz.SUBSCRIPTIONS.items():
        b, a = rejected_counts(before[node]), rejected_counts(after[node])
        for topic in subscribed:
            rule = accounting_rule(node, topic)
            sent = collections.Counter(faults["sent"][topic])
            if rule == NEWEST_ONLY:  # whole-instant stamp faults spoil the companions too
                sent.update(faults["bad_companions"].get(topic, {}))
            reasons = set(sent) | set(a.get(topic, {}))
            counted = {r: a.get(topic, {}).get(r, 0) - b.get(topic, {}).get(r, 0)
                       for r in reasons}
            unexpected = {r: c for r, c in counted.items() if c > sent.get(r, 0)}
            ok = not unexpected
            if rule == EXACT:
                ok = ok and all(counted.get(r, 0) == n for r, n in sent.items())
            rows.append({"node": node, "topic": topic, "sent": sum(sent.values()),
                         "counted": sum(counted.values()), "rule": rule, "ok": ok,
                         "sent_by_reason": dict(sent), "counted_by_reason": counted})
    # Reported, not checked: the incomplete instants also count the real robot's (a lost
    # best-effort message), and one fuzzed instant can be dropped in two halves.
    dropped = (_value(after["skill_executor"], "state_rounds_incomplete")
               - _value(before["skill_executor"], "state_rounds_incomplete"))
    for r in rows:
        if r["rule"] == INSTANTS:
            r["instants_dropped_unread"] = dropped
    return rows


def window_metrics(before: dict, after: dict, probe: Probe,
                   wall: tuple[float, float]) -> dict[str, float]:
    """What the graph did between two sets of reports (counter deltas, sim seconds); ``wall``
    is the window in this process's monotonic time (for what the probe heard)."""
    from petcat_msgs_py.types import GET_UP_SKILL
    from petcat_skills.fall import FALLEN_GRAVITY_Z

    w0, w1 = wall
    def delta(node: str, key: str) -> float:
        return _value(after[node], key) - _value(before[node], key)

    sim, skills, brain = "petcat_sim", "skill_executor", "brain"
    t0, t1 = _value(before[sim], "sim_time"), _value(after[sim], "sim_time")
    # The sim's and the executor's 1 Hz reports are not taken at one instant: their
    # counters cover windows whose ends differ by this many sim seconds (both are stamped
    # in sim time), more when a loaded machine delays a report.
    skew = (abs(before[sim].stamp - before[skills].stamp)
            + abs(after[sim].stamp - after[skills].stamp))
    return {
        "sim_s": t1 - t0,
        "report_skew_s": skew,
        "sim_commands_accepted": delta(sim, "commands_accepted"),
        "executor_commands_published": delta(skills, "commands_published"),
        "executor_ticks": delta(skills, "ticks"),
        "executor_tick_errors": delta(skills, "tick_errors"),
        "executor_skill_requests": delta(skills, "skill_requests"),
        "executor_goals": delta(skills, "goals"),
        "executor_cmd_vel": delta(skills, "cmd_vel"),
        "executor_modes": delta(skills, "modes"),
        "executor_stale_episodes": delta(skills, "stale_episodes"),
        "brain_decisions": delta(brain, "decisions"),
        # Skill messages the brain sent: its decisions, and a stay when a mode change blocks
        # the running skill.
        "brain_skill_messages": delta(brain, "decisions") + delta(brain, "held_skill_replaced"),
        "brain_waiting_for_odom": delta(brain, "waiting_for_odom"),
        "brain_mode_changes": delta(brain, "mode_changes"),
        "brain_entity_updates": delta(brain, "entity_updates"),
        "sim_watchdog_trips": delta(sim, "watchdog_trips"),
        "fallen_samples": float(sum(1 for t, z in probe.poses
                                    if t0 <= t <= t1 and z > FALLEN_GRAVITY_Z)),
        "mode_changes_seen": float(sum(1 for t, _ in probe.modes if w0 <= t <= w1)),
        "get_up_episodes": float(sum(1 for t, s in probe.skills if w0 <= t <= w1
                                     and s == GET_UP_SKILL)),
    }


def behaviour_checks(fuzzed: dict[str, float], clock: str) -> list[dict[str, object]]:
    """Nothing fuzzed was taken as input, and the cat kept living."""
    m = fuzzed
    checks = []
    if clock == "realtime":
        # Nothing extra accepted (commands in flight at a report make a few of slack). In
        # lockstep the sim steps several times real time, and the nodes' reports are up to
        # a second apart: their counters cannot be compared; the wire check below still is.
        # The two counters' windows differ by the reports' skew: the executor publishes
        # 50 commands per sim second of it.
        slack = 3 + math.ceil(CONTROL_RATE_HZ * m.get("report_skew_s", 0.0))
        checks.append(("sim commands accepted <= executor commands published (+ skew)",
                       m["sim_commands_accepted"], m["executor_commands_published"] + slack,
                       m["sim_commands_accepted"] <= m["executor_commands_published"] + slack))
    checks += [
        ("executor skill requests = brain skill messages (+-2)", m["executor_skill_requests"],
         m["brain_skill_messages"],
         abs(m["executor_skill_requests"] - m["brain_skill_messages"]) <= 2),
        ("executor goals = brain decisions (+-2)", m["executor_goals"], m["brain_decisions"],
         abs(m["executor_goals"] - m["brain_decisions"]) <= 2),
        ("executor /cmd_vel accepted = 0", m["executor_cmd_vel"], 0.0,
         m["executor_cmd_vel"] == 0),
        ("executor modes accepted = brain mode changes (+-1)", m["executor_modes"],
         m["brain_mode_changes"], abs(m["executor_modes"] - m["brain_mode_changes"]) <= 1),
        ("brain entity sets accepted = 0", m["brain_entity_updates"], 0.0,
         m["brain_entity_updates"] == 0),
        # Behaviour kept.
        ("executor ticks >= 90% of 50 Hz of sim time", m["executor_ticks"],
         MIN_TICK_FRACTION * CONTROL_RATE_HZ * m["sim_s"],
         m["executor_ticks"] >= MIN_TICK_FRACTION * CONTROL_RATE_HZ * m["sim_s"]),
        ("executor tick errors = 0", m["executor_tick_errors"], 0.0,
         m["executor_tick_errors"] == 0),
        ("brain decisions >= 1 per 4 s of sim time", m["brain_decisions"],
         math.floor(m["sim_s"] / 4.0), m["brain_decisions"] >= math.floor(m["sim_s"] / 4.0)),
        ("commands on the wire that fail the contract <= the faults we sent",
         m.get("invalid_commands_seen", 0.0), m.get("command_faults_sent", 0.0),
         m.get("invalid_commands_seen", 0.0) <= m.get("command_faults_sent", 0.0)),
    ]
    if m["sim_s"] >= MODE_WINDOW_S:
        checks.append(("mode changes seen >= 1", m["mode_changes_seen"], 1.0,
                       m["mode_changes_seen"] >= 1))
    return [{"check": name, "got": got, "reference": ref, "ok": bool(ok)}
            for name, got, ref, ok in checks]


# --------------------------------------------------------------------------- main


def _start_graph(args: argparse.Namespace, log_dir: pathlib.Path) -> subprocess.Popen:
    cmd = [sys.executable, str(REPO / "bringup" / "run_all.py"), "--clock", args.clock,
           "--seed", str(args.seed), "--quiet", "--log-dir", str(log_dir)]
    return subprocess.Popen(cmd, cwd=REPO, stdout=(log_dir / "run_all.log").open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop_graph(proc: subprocess.Popen) -> int:
    # run_all stops its nodes on SIGINT (within 3 s); the whole group only if it hangs
    stop_processes([proc], grace=(20.0, 3.0, 3.0), whole_group=True)
    return proc.returncode


def _crash_evidence(log_dir: pathlib.Path) -> dict[str, object]:
    run_all = (log_dir / "run_all.log").read_text(errors="replace")
    exits = re.findall(r"\[supervisor\] (\S+) exited with ([^;]+);", run_all)
    restarts = re.search(r"node restarts: (\d+)", run_all)
    tracebacks = {}
    for path in sorted(log_dir.glob("*.log")):
        text = path.read_text(errors="replace")
        if "Traceback (most recent call last)" in text:
            tracebacks[path.name] = text[text.index("Traceback"):][:2000]
    return {"exits": exits, "restarts": int(restarts.group(1)) if restarts else None,
            "tracebacks": tracebacks}


def _load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def print_table(result: dict) -> None:
    print("\n== fuzz_graph: malformed messages per subscribed topic ==")
    print(f"{'node':15s} {'topic':24s} {'sent':>7s} {'counted':>8s}  rule{'':30s} ok")
    for r in result["rejections"]:
        print(f"{r['node']:15s} {r['topic']:24s} {r['sent']:7d} {r['counted']:8d}  "
              f"{r['rule']:34s} {'yes' if r['ok'] else 'NO'}")
        if not r["ok"]:
            print(f"{'':17s}sent {r['sent_by_reason']} counted {r['counted_by_reason']}")
    dropped = [r["instants_dropped_unread"] for r in result["rejections"]
               if "instants_dropped_unread" in r]
    if dropped:
        print(f"executor: {dropped[0]:.0f} partial robot-state instants (real or fuzzed) "
              "dropped unread")
    print("\n== nothing accepted, behaviour kept (fuzz window) ==")
    for c in result["behaviour"]:
        print(f"  {'ok ' if c['ok'] else 'NO '} {c['check']}: {c['got']:g} (vs "
              f"{c['reference']:g})")
    control, fuzzed = result["control_window"], result["fuzz_window"]
    print(f"\n{'per sim minute':32s} {'control':>9s} {'fuzzed':>9s}")
    for key in ("sim_watchdog_trips", "executor_stale_episodes", "brain_decisions",
                "brain_waiting_for_odom", "brain_mode_changes", "get_up_episodes",
                "fallen_samples"):
        rates = [w[key] * 60.0 / w["sim_s"] if w["sim_s"] else 0.0 for w in (control, fuzzed)]
        print(f"{key:32s} {rates[0]:9.2f} {rates[1]:9.2f}")
    lost = [w["executor_commands_published"] - w["sim_commands_accepted"]
            for w in (control, fuzzed)]
    print(f"{'commands lost before the sim':32s} {lost[0]:9.0f} {lost[1]:9.0f}  (of "
          f"{control['executor_commands_published']:.0f} / "
          f"{fuzzed['executor_commands_published']:.0f} published)")
    print(f"{'sim seconds':32s} {control['sim_s']:9.1f} {fuzzed['sim_s']:9.1f}")
    print("\n== bad parameters (set_parameters) ==")
    for p in result["parameters"]:
        ok = p["refused"] and p["reason"] and p["unchanged"]
        print(f"  {'ok ' if ok else 'NO '} {p['node']}.{p['parameter']} = {p['value']}: "
              f"{p['reason'][:90]!r}")
    c = result["crashes"]
    print(f"\ncrashes: node exits {len(c['exits'])}, restarts {c['restarts']}, tracebacks "
          f"{len(c['tracebacks'])}, run_all exit {result['run_all_exit']}")
    f = result["faults"]
    print(f"faults: {result['faults_total']} in {f['wall_s']:.1f} s wall "
          f"({f['messages_per_s']:.0f} faults/s, plus instant companions); load "
          f"{result['load_before']} -> {result['load_after']}; {result['clock']} clock")
    print(f"RESULT: {'PASS' if result['passed'] else 'FAIL'}")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    measure.use_private_ros_domain(100, 100)
    from petcat_msgs_py import topics
    from petcat_tools import fuzz

    if args.no_faults:
        args.skip_topic = list(fuzz.FUZZED_TOPICS)
    log_dir = args.log_dir or pathlib.Path(tempfile.mkdtemp(prefix="petcat_fuzz_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    load_before = _load()
    proc = _start_graph(args, log_dir)
    probe = Probe()
    result: dict[str, object] = {"seed": args.seed, "per_topic": args.per_topic,
                                 "rate_per_topic_hz": args.rate, "clock": args.clock,
                                 "domain_id": os.environ["ROS_DOMAIN_ID"],
                                 "host": platform.node(), "cpus": os.cpu_count(),
                                 "load_before": load_before, "log_dir": str(log_dir),
                                 "not_fuzzed": fuzz.NOT_FUZZED}

    def alive() -> None:
        if proc.poll() is not None:
            raise RuntimeError(f"run_all exited early with {proc.returncode}; see {log_dir}")

    try:
        probe.spin_until(lambda: all(s in probe.reports for s in NODE_STATUS.values())
                         and probe.modes and probe.skills, 90.0,
                         "diagnostics from every node, a mode and an active skill", alive)
        probe.spin(args.warmup)
        result["subscriptions"] = check_subscriptions(probe)
        control_start = probe.fresh_reports(time.monotonic(), timeout=5.0)
        c0 = time.monotonic()
        control_s = args.control if args.control is not None else min(
            60.0, args.per_topic / args.rate)
        probe.spin(control_s)
        before = probe.fresh_reports(time.monotonic(), timeout=5.0)
        c1 = time.monotonic()
        commands_before = collections.Counter(probe.commands)
        result["faults"] = publish_faults(probe, args, alive)
        result["faults_total"] = sum(sum(c.values()) for c in result["faults"]["sent"].values())
        result["skipped_topics"] = args.skip_topic
        probe.spin(args.drain)
        after = probe.settled_reports()
        f1 = time.monotonic()
        result["rejections"] = account(before, after, result["faults"])
        result["control_window"] = window_metrics(control_start, before, probe, (c0, c1))
        result["fuzz_window"] = window_metrics(before, after, probe, (c1, f1))
        seen = probe.commands - commands_before
        result["commands_seen"] = dict(seen)
        result["fuzz_window"]["invalid_commands_seen"] = float(
            sum(v for k, v in seen.items() if k.startswith("invalid/")))
        result["fuzz_window"]["command_faults_sent"] = float(
            sum(result["faults"]["sent"][topics.MOTOR_COMMAND].values()))
        result["behaviour"] = behaviour_checks(result["fuzz_window"], args.clock)
        result["parameters"] = set_bad_parameters(probe)
        final = probe.fresh_reports(time.monotonic(), timeout=5.0)
        result["alive_after_parameters"] = {n: r.level.name for n, r in final.items()}
        result["load_after"] = _load()
    finally:
        probe.close()
        result["run_all_exit"] = _stop_graph(proc)
    result["crashes"] = _crash_evidence(log_dir)
    result["wall_s"] = time.monotonic() - started
    subs_ok = all(not s["not_fuzzed"] or set(s["not_fuzzed"]) <= set(fuzz.NOT_FUZZED)
                  for s in result["subscriptions"].values()) and all(
        not s["fuzzed_not_subscribed"] for s in result["subscriptions"].values())
    c = result["crashes"]
    result["passed"] = bool(
        subs_ok and all(r["ok"] for r in result["rejections"])
        and all(b["ok"] for b in result["behaviour"])
        and all(p["refused"] and p["reason"] and p["unchanged"] for p in result["parameters"])
        and not c["exits"] and not c["restarts"] and not c["tracebacks"]
        and result["run_all_exit"] == 0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print_table(result)
    print(f"JSON: {args.out}; node logs: {log_dir}; wall {result['wall_s']:.0f} s")
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
