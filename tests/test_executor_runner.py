"""ExecutorRunner without ROS: clock-mode detection, the realtime tick grid, the stale
watchdog (damping in realtime, none in lockstep), collapse at start, bad state messages.

Messages are plain-CDR headers (what ``peek_stamp_ns`` reads) with a key; a fake decoder
looks the key up, so the runner is driven exactly as the node drives it, on a fake clock."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from petcat_msgs_py import robot
from petcat_msgs_py.diagnostics import Level
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_sim.physics import PhysicsCore
from petcat_skills.executor import SkillExecutorCore
from petcat_skills.params import ExecutorConfig
from petcat_skills.runner import STATE_TOPICS, ExecutorRunner

MS = 1_000_000


class Sink:
    def __init__(self) -> None:
        self.commands: list[MotorCommand] = []
        self.active: list[str] = []

    def send_command(self, command: MotorCommand) -> bool:
        self.commands.append(command)
        return True

    def send_active_skill(self, name: str) -> None:
        self.active.append(name)


class Decoder:
    """Looks up the parts of the state a message's key names."""

    def __init__(self) -> None:
        self.states: dict[int, RobotState] = {}
        self.decoded = 0

    def stamp_ns(self, topic: str, data: bytes) -> int:
        raise ContractError(f"undecodable {topic} ({len(data)} bytes)")

    def decode(self, topic: str, data: bytes) -> object:
        self.decoded += 1
        key = struct.unpack_from("<q", data, 12)[0]
        if key not in self.states:
            raise ContractError(f"{topic}: no such state")
        state = self.states[key]
        return {STATE_TOPICS[0]: state.joints, STATE_TOPICS[1]: state.imu,
                STATE_TOPICS[2]: state.base}[topic]


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, message: str) -> None:
        self.lines.append(("info", message))

    def warning(self, message: str) -> None:
        self.lines.append(("warning", message))

    def error(self, message: str) -> None:
        self.lines.append(("error", message))


class Rig:
    def __init__(self, tmp_path, clock_mode: str = "auto", initial_pose: str = "home") -> None:
        (tmp_path / "MANIFEST.json").write_text('{"models": {}}\n')
        self.config = ExecutorConfig.from_values({"clock_mode": clock_mode})
        self.core = SkillExecutorCore(models_dir=tmp_path)
        self.sink, self.decoder, self.log = Sink(), Decoder(), Log()
        self.now = 100.0
        self.runner = ExecutorRunner(self.config, self.core, self.sink, self.decoder,
                                     self.log, clock=lambda: self.now)
        self.physics = PhysicsCore("flat")
        self.physics.reset(pose=initial_pose)

    def publish(self, stamp_ns: int, key: int | None = None) -> None:
        """The three state messages of one instant (the physics state at ``stamp_ns``)."""
        if key is None:  # a known state; an explicit key is one the decoder does not know
            key = stamp_ns
            self.decoder.states.setdefault(key, self.physics.state())
        data = b"\x00\x01\x00\x00" + struct.pack("<iI", stamp_ns // 10**9, stamp_ns % 10**9)
        data += struct.pack("<q", key)
        for topic in STATE_TOPICS:
            self.runner.on_state_message(topic, data, 0.0)


def test_auto_detects_realtime_and_ticks_once_per_control_period_on_a_250_hz_robot(tmp_path):
    rig = Rig(tmp_path)
    for i in range(51):  # 0 .. 200 ms of robot time at 4 ms
        rig.publish(i * 4 * MS)
    assert rig.runner.clock_mode == "realtime"
    # the first state only starts detection; the second (4 ms) ticks, then every state
    # stamped at a multiple of 20 ms: 20 .. 200 ms
    ticked = len(rig.sink.commands)
    assert ticked == 11, ticked
    assert rig.core.state.stamp == pytest.approx(0.2)
    assert rig.decoder.decoded == 3 * ticked  # only ticked states are decoded
    assert rig.sink.active == ["stay"]
    assert rig.runner.status()[0] == Level.OK


def test_auto_detects_lockstep_from_a_republished_state_and_ticks_on_every_state(tmp_path):
    rig = Rig(tmp_path)
    rig.publish(0)
    rig.publish(0)  # republished unchanged: lockstep
    assert rig.runner.clock_mode == "lockstep"
    for i in range(1, 6):
        rig.publish(i * 20 * MS)
    assert len(rig.sink.commands) == 6


def test_stale_state_damps_in_realtime_and_only_reports_in_lockstep(tmp_path):
    for mode, damps in (("realtime", True), ("lockstep", False)):
        rig = Rig(tmp_path, clock_mode=mode)
        for i in range(5):
            rig.publish(i * 20 * MS)
            rig.now += 0.02
        sent = len(rig.sink.commands)
        rig.now += rig.config.stale_timeout + 0.01
        rig.runner.on_watchdog()
        level, message, values = rig.runner.status()
        assert level == Level.ERROR and "no fresh robot state" in message, (mode, message)
        assert values["stale_state"] is True and rig.runner.counts["stale_episodes"] == 1
        if damps:
            assert len(rig.sink.commands) == sent + 1
            assert rig.sink.commands[-1].kp.max() == 0.0  # damping
            assert rig.sink.active[-1] == "damping"
        else:
            assert len(rig.sink.commands) == sent
            assert any("frozen" in line for _, line in rig.log.lines)
        rig.now += 0.01
        rig.publish(200 * MS)  # fresh state again
        assert rig.runner.status()[0] == Level.OK
        assert any("fresh robot state again" in line for _, line in rig.log.lines)


def test_a_robot_lying_collapsed_at_the_first_realtime_state_gets_up_first(tmp_path):
    rig = Rig(tmp_path, clock_mode="realtime", initial_pose="belly")
    rig.publish(0)
    assert rig.core.stats.collapse_get_ups == 1
    assert rig.sink.active == ["get_up"]
    assert any("get_up first" in line for _, line in rig.log.lines)


def test_a_bad_state_is_rejected_counted_and_not_ticked(tmp_path):
    rig = Rig(tmp_path, clock_mode="realtime")
    rig.publish(0, key=-1)  # the decoder knows no such state
    assert rig.sink.commands == []
    assert rig.runner.rejections.total == 1
    rig.runner.on_state_message(STATE_TOPICS[0], b"\x07garbage", 0.0)  # no readable stamp
    assert rig.runner.rejections.total == 2
    warnings = [line for level, line in rig.log.lines if level == "warning"]
    assert len(warnings) == 1  # one topic and reason within a second: one line
    assert "the robot driver must publish" in warnings[0]
    rig.publish(20 * MS)
    assert len(rig.sink.commands) == 1


def test_a_failing_tick_sends_damping_and_is_reported(tmp_path, monkeypatch):
    rig = Rig(tmp_path, clock_mode="lockstep")
    rig.publish(0)

    def broken(now: float) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(rig.core, "tick", broken)
    for i in range(1, 4):
        rig.publish(i * 20 * MS)
    assert rig.runner.counts["tick_errors"] == 3
    assert all(np.all(c.kp == 0.0) for c in rig.sink.commands[1:])
    assert [level for level, _ in rig.log.lines].count("error") == 1  # throttled
    level, message, _ = rig.runner.status()
    assert level == Level.ERROR and "3 skill ticks failed (last: RuntimeError: boom)" in message


@pytest.mark.parametrize("rate", [25.0, 50.0])
def test_startup_lines_warn_about_a_control_rate_the_skills_were_not_timed_for(tmp_path, rate):
    rig = Rig(tmp_path)
    config = ExecutorConfig.from_values({"control_rate_hz": rate})
    runner = ExecutorRunner(config, rig.core, rig.sink, rig.decoder, rig.log)
    levels = [level for level, _ in runner.startup_lines()]
    assert levels == (["info"] if rate == 1.0 / robot.CONTROL_DT else ["warning", "info"])
