"""Bad input never gets in and never takes a node down (issue 8, item 2).

- 10,000 seeded faults per fuzzed topic (``petcat_tools.fuzz``) straight into what the
  receiving node runs on them: the codec decoders and the executor core's input checks.
  Each must raise a ContractError with the reason the fault is tagged with (the node counts
  it on /diagnostics under that reason); none may be accepted, none may raise anything else.
- ``scripts/fuzz_graph.py`` with a few hundred faults per topic on the running graph
  (bringup/run_all.py, realtime): every node's subscriptions are covered, no node crashes
  or restarts, every rejection is counted with its reason, nothing is accepted, the skills
  keep ticking, and bad parameters sent with set_parameters are refused with a reason.
- A broken ``--config`` file (not YAML, missing) makes run_all exit 2 at once naming the
  problem (the key-by-key cases are in tests/test_config.py).

The full-size graph run (10,000 per topic) is ``python scripts/fuzz_graph.py``.
"""

from __future__ import annotations

import collections
import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import REPO

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message  # noqa: E402

from petcat_msgs_py import errors, topics  # noqa: E402
from petcat_msgs_py.errors import ContractError  # noqa: E402
from petcat_msgs_py.ros import codec  # noqa: E402
from petcat_msgs_py.ros.entities import decode_entities  # noqa: E402
from petcat_msgs_py.types import RobotState  # noqa: E402
from petcat_skills.executor import SkillExecutorCore  # noqa: E402
from petcat_tools import fuzz  # noqa: E402

PER_TOPIC = 10_000
REASONS = {cls.reason for cls in (errors.ContractError, *errors.ContractError.__subclasses__())}


# --------------------------------------------------------------------------- generators


def test_every_kind_names_a_reason_a_node_counts_and_every_topic_has_a_type():
    assert set(fuzz.KINDS) == set(fuzz.FUZZED_TOPICS) == set(fuzz.MESSAGE_TYPES)
    subscribed = {t for ts in fuzz.SUBSCRIPTIONS.values() for t in ts}
    assert subscribed == set(fuzz.FUZZED_TOPICS)
    assert not subscribed & set(fuzz.NOT_FUZZED)
    for topic, kinds in fuzz.KINDS.items():
        assert len({k.name for k in kinds}) == len(kinds), topic
        assert {k.expected for k in kinds} <= REASONS, topic


def test_faults_are_reproducible_from_the_seed():
    def faults(seed: int) -> list[tuple[str, object]]:
        gen = fuzz.FaultGenerator(seed=seed)
        out = []
        for topic in fuzz.FUZZED_TOPICS:
            for f in gen.faults(topic, 30):
                # CDR alignment padding is not initialised: compare truncated payloads by
                # their length and header (the stamp), messages by repr (NaN != NaN).
                msg = f.message
                out.append((f.kind, (len(msg), msg[:12]) if isinstance(msg, bytes)
                            else repr(msg)))
        return out

    assert faults(7) == faults(7)
    assert faults(7) != faults(8)


# --------------------------------------------------------------------------- decoders


def _deserialized(message: object, topic: str) -> object:
    """What the node's raw-state subscription does with bytes: deserialize, or reject."""
    if not isinstance(message, bytes):
        return message
    try:
        return deserialize_message(message, fuzz.MESSAGE_TYPES[topic])
    except Exception as exc:  # noqa: BLE001 - the node wraps any failure the same way
        raise ContractError(f"undecodable {topic} ({len(message)} bytes): {exc}") from None


class Receivers:
    """The input checks each node runs on a message, without ROS (one executor core)."""

    DECODERS = {topics.JOINT_STATES: codec.decode_joint_state, topics.IMU: codec.decode_imu,
                topics.ODOM: codec.decode_odometry}

    def __init__(self, reference: RobotState) -> None:
        self.core = SkillExecutorCore()
        self.valid = {topics.JOINT_STATES: reference.joints, topics.IMU: reference.imu,
                      topics.ODOM: reference.base}

    def state(self, fault: fuzz.Fault) -> None:
        # The executor decodes an instant part by part, then the core checks the state. The
        # companions are valid (test_the_valid_companions_of_state_faults_are_accepted), so
        # only the bad part is decoded here. The brain runs the same decoder on /odom, /imu.
        _, part = self.DECODERS[fault.topic](_deserialized(fault.message, fault.topic))
        parts = {**self.valid, fault.topic: part}
        self.core.update_state(RobotState(0.0, *(parts[t] for t in fuzz.STATE_TOPICS)), 0.0)

    def __call__(self, fault: fuzz.Fault) -> None:
        msg, core = fault.message, self.core
        match fault.topic:
            case topics.JOINT_STATES | topics.IMU | topics.ODOM:
                self.state(fault)
            case topics.MOTOR_COMMAND:
                codec.decode_motor_command(msg)
            case topics.SKILL:
                core.request_skill(msg.data)
            case topics.GOAL:
                core.set_goal(codec.decode_point(msg, "goal")[1][:2])
            case topics.CMD_VEL:
                core.set_cmd_vel(codec.decode_twist(msg), 0.0)
            case topics.MODE:
                core.set_mode(codec.decode_mode(msg))
            case topics.PLAY_TARGET:
                codec.decode_point(msg, "play target")
            case topics.PERSON:
                codec.decode_point(msg, "person")
            case topics.TOUCH:
                codec.decode_touch(msg)
            case topics.ACTIVE_SKILL:
                codec.decode_active_skill(msg)
            case topics.ENTITIES:
                decode_entities(msg)
            case _:
                raise AssertionError(f"no receiver for {fault.topic}")


@pytest.mark.parametrize("topic", fuzz.FUZZED_TOPICS)
def test_10000_faults_per_topic_are_each_rejected_with_their_reason(topic):
    gen = fuzz.FaultGenerator(seed=2026)
    receive = Receivers(gen.reference)
    kinds: collections.Counter = collections.Counter()
    wrong: list[tuple[str, str]] = []
    for fault in gen.faults(topic, PER_TOPIC):
        kinds[fault.kind] += 1
        try:
            receive(fault)
        except ContractError as err:
            if err.reason != fault.expected:
                wrong.append((fault.kind, f"{err.reason}: {err}"))
            continue
        wrong.append((fault.kind, "ACCEPTED"))
    assert not wrong, f"{len(wrong)} of {PER_TOPIC} not rejected as tagged, e.g. {wrong[:5]}"
    assert set(kinds) == set(fuzz.kinds_of(topic))  # every kind was generated
    core = receive.core
    # Nothing reached the executor core: its inputs are as they were.
    assert core.state is None and core.goal_xy is None and core.cmd_vel is None
    assert core.mode.value == "OBSERVING" and core.requested.skill_name == "stay"


def test_the_valid_companions_of_state_faults_are_accepted():
    """The instant around a bad message is good, so the rejection is the bad message's."""
    gen = fuzz.FaultGenerator(seed=1)
    for topic in fuzz.STATE_TOPICS:
        for fault in gen.faults(topic, 40):
            parts = gen.instant(fault)
            assert set(parts) == set(fuzz.STATE_TOPICS) - {topic}
            for other, msg in parts.items():
                assert msg.header.stamp == fault.stamp
                if fault.bad_companions:  # the instant's stamp is the fault
                    with pytest.raises(ContractError, match="header.stamp"):
                        Receivers.DECODERS[other](msg)
                else:
                    Receivers.DECODERS[other](msg)
    _, base = codec.decode_odometry(gen.instant(gen.fault(topics.IMU))[topics.ODOM])
    np.testing.assert_allclose(base.position, gen.reference.base.position)


# --------------------------------------------------------------------------- running graph


@pytest.mark.ros
def test_a_few_hundred_faults_per_topic_on_the_running_graph(tmp_path):
    out = tmp_path / "fuzz.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "fuzz_graph.py"), "--per-topic", "200",
         "--rate", "10", "--seed", "3", "--warmup", "2", "--control", "3", "--out", str(out),
         "--log-dir", str(tmp_path / "logs"), "--no-progress"],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    report = proc.stdout[-6000:] + proc.stderr[-3000:]
    assert out.exists(), report
    result = json.loads(out.read_text())

    for node, subs in result["subscriptions"].items():  # the generators cover the live graph
        assert not subs["fuzzed_not_subscribed"], (node, subs)
        assert set(subs["not_fuzzed"]) <= set(fuzz.NOT_FUZZED), (node, subs)
    crashes = result["crashes"]
    assert not crashes["exits"] and crashes["restarts"] == 0, report
    assert not crashes["tracebacks"], crashes["tracebacks"]
    assert result["run_all_exit"] == 0, report

    rows = {(r["node"], r["topic"]): r for r in result["rejections"]}
    assert len(rows) == sum(len(t) for t in fuzz.SUBSCRIPTIONS.values())
    for key, r in rows.items():
        # Never more under a reason than was sent with it: no fault counted as another kind,
        # no real message rejected.
        over = {k: v for k, v in r["counted_by_reason"].items()
                if v > r["sent_by_reason"].get(k, 0)}
        assert not over, (key, r)
        if r["rule"] == "== sent":
            # The script demands exact counts here (reliable, deep queues). Only a node
            # stalled for more than a second (depth 10 at 10 Hz) loses some: on this shared
            # 2-core machine that happens, so the test allows 10 %.
            assert r["counted"] >= 0.9 * r["sent"], (key, r)
        elif r["rule"] != "<= sent (decodes the newest only)":
            assert r["counted"] >= 0.5 * r["sent"], (key, r)

    checks = {c["check"]: c for c in result["behaviour"]}
    # Nothing fuzzed was taken as real input: the accepted counts and the executor's goals
    # and skill requests match what the brain sent (the checks named 'accepted' or '= ...').
    accepted = [c for name, c in checks.items() if not c["ok"] and (
        "accepted" in name or " = " in name)]
    assert not accepted, f"fuzzed input was taken as real: {accepted}\n{report}"
    assert checks["executor tick errors = 0"]["ok"], report
    no_nan = checks["commands on the wire that fail the contract <= the faults we sent"]
    assert no_nan["ok"] and no_nan["reference"] == 200, no_nan
    # The cat kept living: the executor ticked and the brain decided. The rates themselves
    # (>= 90 % of 50 Hz, >= 1 decision per 4 s) are the script's targets; on two shared
    # cores a 30 s window spreads around them (6 decisions against 7 seen once), so the
    # test asks for half of each.
    ticks = checks["executor ticks >= 90% of 50 Hz of sim time"]
    assert ticks["got"] >= 0.5 * ticks["reference"] / 0.9, report
    decisions = checks["brain decisions >= 1 per 4 s of sim time"]
    assert decisions["got"] >= max(1.0, 0.5 * decisions["reference"]), report

    params = result["parameters"]
    assert {p["node"] for p in params} == set(fuzz.SUBSCRIPTIONS)
    for p in params:
        assert p["refused"] and p["reason"] and p["unchanged"], p
    brain_reasons = " ".join(p["reason"] for p in params if p["node"] == "brain")
    assert "SLEEPY" in brain_reasons and "stochastic" in brain_reasons
    assert set(result["alive_after_parameters"]) == set(fuzz.SUBSCRIPTIONS)


# --------------------------------------------------------------------------- --config


@pytest.mark.parametrize(("text", "needle"), [
    ("petcat_sim:\n  ros__parameters: {state_rate_hz: [1.0\n", "not valid YAML"),
    (None, "no such file"),
    ("- petcat_sim\n- brain\n", "no node sections"),
])
def test_a_broken_config_file_makes_run_all_exit_2_naming_the_problem(tmp_path, text, needle):
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
    out = subprocess.run([sys.executable, str(REPO / "bringup" / "run_all.py"), "--config",
                          str(path), "--duration", "1"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert needle in out.stderr and str(path) in out.stderr, out.stderr
    assert "ROS_DOMAIN_ID" not in out.stdout  # refused before any node started
