"""The sim loop core without ROS: schedules, lockstep, watchdog, rejections, parameters,
and the reused state messages (checked against the contract codec)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from petcat_msgs_py import robot
from petcat_msgs_py.diagnostics import Level
from petcat_msgs_py.errors import NonFiniteError, RangeError
from petcat_msgs_py.types import MotorCommand
from petcat_runtime.params import ConfigError
from petcat_sim.runner import SimConfig, SimRunner

HOLD = MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.5)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


class RecordingSink:
    def __init__(self) -> None:
        self.states, self.balls, self.entities, self.logs = [], [], [], []

    def publish_state(self, state):
        self.states.append(state)

    def publish_play_target(self, position, stamp):
        self.balls.append((stamp, position))

    def publish_entities(self, stamp):
        self.entities.append(stamp)


def make(**config) -> tuple[SimRunner, RecordingSink, FakeClock]:
    sink, clock = RecordingSink(), FakeClock()
    runner = SimRunner(SimConfig.from_values(config), sink, clock=clock, sleep=clock.sleep,
                       log=sink.logs.append)
    runner.reset()
    return runner, sink, clock


def test_reset_publishes_entities_and_a_state():
    runner, sink, _ = make()
    assert sink.entities == [0.0] and len(sink.states) == 1
    assert sink.states[0].stamp == 0.0
    runner.reset()
    assert len(sink.entities) == 2 and runner.resets == 2


@pytest.mark.parametrize(("rate", "every"), [(250.0, 1), (125.0, 2), (50.0, 5)])
def test_realtime_state_schedule(rate, every):
    runner, sink, _ = make(state_rate_hz=rate)
    sink.states.clear()
    for _ in range(100):
        runner.step_realtime()
    stamps = np.array([s.stamp for s in sink.states])
    assert len(stamps) == 100 // every
    np.testing.assert_allclose(np.diff(stamps), every * robot.PHYSICS_DT, atol=1e-9)


def test_uneven_rate_keeps_the_average():
    runner, sink, _ = make(state_rate_hz=100.0)
    sink.states.clear()
    for _ in range(250):  # 1 s of sim time
        runner.step_realtime()
    assert len(sink.states) == 100
    assert sink.balls and len(sink.balls) in (20, 21)  # play target 20 Hz


def test_realtime_loop_is_paced_to_the_wall_clock():
    runner, sink, clock = make(real_time_factor=2.0)
    stop = threading.Event()
    start_wall, start_sim = clock.t, runner.core.time

    def sleep(dt):
        clock.sleep(dt)
        if clock.t - start_wall >= 0.5:
            stop.set()

    runner._sleep = sleep
    runner.run_realtime(stop)
    assert (runner.core.time - start_sim) / (clock.t - start_wall) == pytest.approx(2.0, rel=0.01)
    level, _, values, _ = runner.status()
    assert values["real_time_factor"] == pytest.approx(2.0, rel=0.02)


def test_lockstep_advances_one_control_period_per_command():
    runner, sink, clock = make(clock_mode="lockstep")
    for i in range(1, 6):
        state = runner.on_command(HOLD)
        assert state.stamp == pytest.approx(i * robot.CONTROL_DT, abs=1e-12)
    assert [s.stamp for s in sink.states[1:]] == pytest.approx(
        [i * robot.CONTROL_DT for i in range(1, 6)])
    # Idle: republish the same instant only after LOCKSTEP_IDLE_REPUBLISH of wall time.
    assert not runner.idle_tick()
    clock.t += 0.25
    assert runner.idle_tick()
    assert sink.states[-1].stamp == sink.states[-2].stamp
    assert not runner.core.damping_engaged


def test_watchdog_engages_100ms_after_the_last_command_and_releases():
    runner, sink, _ = make()
    runner.on_command(HOLD)
    t_cmd = runner.last_command_at
    steps = round(robot.WATCHDOG_TIMEOUT / robot.PHYSICS_DT)
    for _ in range(steps):  # the hold runs for exactly 100 ms of physics...
        runner.step_realtime()
        assert not runner.core.damping_engaged
    runner.step_realtime()  # ...and the next step runs in damping
    assert runner.core.damping_engaged
    level, message, values, _ = runner.status()
    assert level == Level.WARN and "watchdog" in message
    assert values["watchdog_engaged_at"] - t_cmd == pytest.approx(robot.WATCHDOG_TIMEOUT)
    assert len(sink.logs) == 1 and "damping" in sink.logs[0] and "t=0.100" in sink.logs[0]
    runner.on_command(HOLD)
    assert not runner.core.damping_engaged
    assert runner.status()[2]["watchdog_engaged"] is False
    assert len(sink.logs) == 2 and "released" in sink.logs[1]


def test_rejections_are_counted_and_throttled():
    runner, _, clock = make()
    first = runner.on_rejected("/petcat/motor_command", NonFiniteError("nan at 3"))
    assert first and "non_finite" in first and "nan at 3" in first
    assert runner.on_rejected("/petcat/motor_command", NonFiniteError("nan at 4")) is None
    assert runner.on_rejected("/petcat/motor_command", RangeError("kp 500")) is not None
    clock.t += 1.5
    again = runner.on_rejected("/petcat/motor_command", NonFiniteError("nan at 5"))
    assert again and "1 more since the last warning" in again
    _, message, _, rejections = runner.status()
    assert rejections.by_reason() == {"non_finite": 3, "out_of_range": 1}
    assert "4 messages rejected" in message


def test_duration_counts_sim_time_across_resets():
    runner, _, _ = make(duration=1.0)
    for _ in range(100):
        runner.step_realtime()
    runner.reset()
    for _ in range(50):
        runner.step_realtime()
    assert runner.sim_elapsed == pytest.approx(150 * robot.PHYSICS_DT)


def test_flat_scene_has_no_play_target():
    runner, sink, _ = make(scene="flat")
    for _ in range(50):
        runner.step_realtime()
    assert not sink.balls


def test_fallen_initial_pose_is_seeded():
    a, _, _ = make(initial_pose="fallen", seed=3)
    b, _, _ = make(initial_pose="fallen", seed=3)
    c, _, _ = make(initial_pose="fallen", seed=4)
    qa, qb, qc = (r.core.state().joints.position for r in (a, b, c))
    np.testing.assert_array_equal(qa, qb)
    assert not np.allclose(qa, qc)


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"clock_mode": "fast"}, "clock_mode"),
        ({"state_rate_hz": 500.0}, "outside"),
        ({"state_rate_hz": math.nan}, "finite"),
        ({"seed": 1.5}, "integer"),
        ({"scene": "kitchen"}, "living_room"),
        ({"initial_pose": "sitting"}, "fallen"),
        ({"viewer": "yes"}, "true or false"),
        ({"duration": -1.0}, "duration"),
        ({"bogus": 1}, "unknown"),
    ],
)
def test_config_errors_name_the_parameter(values, needle):
    with pytest.raises(ConfigError, match=needle):
        SimConfig.from_values(values)


def test_every_parameter_has_a_doc_and_a_range_or_choices():
    for spec in SimConfig.specs():
        name, default, low, high, choices = (spec.name, spec.default, spec.low, spec.high,
                                             spec.choices)
        assert len(spec.doc) > 10, name
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            assert low is not None and high is not None and low <= default <= high, name
        if isinstance(default, str):
            assert choices and default in choices, name


def test_reused_state_messages_match_the_codec():
    pytest.importorskip("rclpy")
    from petcat_msgs_py.ros.codec import decode_robot_state, encode_robot_state
    from petcat_sim.node import StateMessages

    runner, _, _ = make()
    messages = StateMessages()
    for _ in range(3):  # refilling the same objects must not leave stale values
        for _ in range(7):
            runner.step_realtime()
        state = runner.core.state()
        messages.fill(state)
        got = decode_robot_state(messages.joint, messages.imu, messages.odom)
        want = decode_robot_state(*encode_robot_state(state))
        assert got.stamp == want.stamp == pytest.approx(state.stamp)
        for part in ("joints", "imu", "base"):
            for name, value in vars(getattr(want, part)).items():
                np.testing.assert_array_equal(getattr(getattr(got, part), name), value)
        assert messages.clock.clock == messages.joint.header.stamp


@pytest.mark.parametrize("clock_mode", ["lockstep", "realtime"])
def test_someone_rolls_the_ball_as_in_training(clock_mode):
    """A roll every ~0.5 s of sim time (the default is 15 s): over 10 s the ball moves,
    and every roll is counted on /diagnostics; with the interval at 0 it never moves."""
    runner, sink, _ = make(clock_mode=clock_mode, ball_roll_interval_s=0.5)
    start = runner.core.ball_position()
    for _ in range(500):  # 10 s
        if clock_mode == "lockstep":
            runner.on_command(HOLD)
        else:
            for _ in range(robot.SUBSTEPS):
                runner.step_realtime()
    assert runner.ball_roller.count >= 2  # a rolled ball takes seconds to come to rest
    assert np.linalg.norm(runner.core.ball_position()[:2] - start[:2]) > 0.2
    assert runner.status()[2]["ball_rolls"] == runner.ball_roller.count

    still, _, _ = make(clock_mode="lockstep", ball_roll_interval_s=0.0)
    start = still.core.ball_position()
    for _ in range(500):
        still.on_command(HOLD)
    assert still.ball_roller.count == 0
    np.testing.assert_allclose(still.core.ball_position()[:2], start[:2], atol=1e-4)
