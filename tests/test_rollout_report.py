"""The rollout report (petcat_tools/rollout_report.py) on a synthetic MCAP with known answers."""

from __future__ import annotations

import math

import pytest

from bringup.record import message_definition, schema_name
from petcat_msgs_py import topics
from petcat_tools.rollout_report import analyse, load_recording, plot_timeline, table_markdown

BASE_NS = 1_000_000_000_000
MODES = [(0.0, "RESTING"), (8.0, "STALKING"), (17.0, "RESTING")]
SKILLS = [(0.0, "stay"), (2.0, "crouch"), (10.0, "get_up"), (12.0, "walk"), (18.0, "lie_belly")]
TILTED = (10.0, 12.0)  # on its side (projected gravity z = 0) while getting up
FOLDED = (4.0, 6.0)  # calves commanded to -2.80 rad (past a Go1's -2.721) with kp > 0
LIMP_FOLDED = (6.0, 7.0)  # the same targets with kp 0: no position term, not counted
WALKING = (12.0, 18.0)  # the trunk walks from x = 0 to 3 m at 0.5 m/s
SITTING = (0.0, 4.0)  # the legs in the sit pose, the trunk 21 degrees nose-up
BALL_ROLLED_BY = (0.0, 2.0)  # the person's ball rolls past the still cat, 0.02 m a sample
BALL_PUSHED = (15.0, 18.0)  # the walking cat pushes the ball ahead of it, 0.05 m a sample


def _command(t: float):
    import numpy as np

    from petcat_msgs_py import robot
    from petcat_msgs_py.ros import codec
    from petcat_msgs_py.types import MotorCommand

    q = robot.HOME_POSE.copy()
    if FOLDED[0] <= t < LIMP_FOLDED[1]:
        q[2::3] = -2.80
    kp = 0.0 if LIMP_FOLDED[0] <= t < LIMP_FOLDED[1] else 35.0
    return codec.encode_motor_command(MotorCommand.create(q=np.asarray(q), kp=kp, kd=1.0))


def _odom(t: float, stamp):
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = topics.ODOM_FRAME
    msg.pose.pose.position.z = 0.10 if t >= 18.0 else 0.28  # lies down at 18 s
    msg.pose.pose.position.x = 0.5 * (min(max(t, WALKING[0]), WALKING[1]) - WALKING[0])
    msg.twist.twist.linear.x = 0.5 if WALKING[0] <= t < WALKING[1] else 0.0
    return msg


def _joint_states(t: float, stamp):
    from sensor_msgs.msg import JointState

    from petcat_msgs_py import robot
    from petcat_skills import keyframes

    pose = keyframes.SIT_POSE if SITTING[0] <= t < SITTING[1] else robot.HOME_POSE
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(reversed(robot.JOINT_NAMES))  # read by name, not by position
    msg.position = [float(q) for q in reversed(pose)]
    return msg


def _ball(t: float, stamp):
    from geometry_msgs.msg import PointStamped

    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = topics.ODOM_FRAME
    if t < BALL_ROLLED_BY[1]:
        x = 0.1 + 0.2 * t  # past the still cat, then on until it stops at 1.8 m
    elif t < BALL_PUSHED[0]:
        x = min(0.5 + 0.5 * (t - BALL_ROLLED_BY[1]), 1.8)
    else:  # 0.3 m ahead of the walking trunk, then at rest where it left it
        x = 0.3 + 0.5 * (min(t, BALL_PUSHED[1]) - WALKING[0])
    msg.point.x = x
    return msg


def _write(path) -> None:
    from builtin_interfaces.msg import Time
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    from std_msgs.msg import String

    # Raw CDR with the message definition as schema, as bringup.record.McapRecorder writes.
    channels = {}
    with open(path, "wb") as f:
        mcap = Writer(f)
        mcap.start(profile="ros2", library="test")
        for topic in (topics.CLOCK, topics.MODE, topics.ACTIVE_SKILL, topics.IMU,
                      topics.MOTOR_COMMAND, topics.ODOM, topics.JOINT_STATES,
                      topics.PLAY_TARGET):
            t = topics.BY_NAME[topic].msg_type
            schema = mcap.register_schema(name=schema_name(t), encoding="ros2msg",
                                          data=message_definition(t).encode())
            channels[topic] = mcap.register_channel(topic=topic, message_encoding="cdr",
                                                    schema_id=schema)

        def write(topic: str, msg: object, log_time: int) -> None:
            mcap.add_message(channel_id=channels[topic], log_time=log_time,
                             publish_time=log_time, data=serialize_message(msg))
        modes, skills = list(MODES), list(SKILLS)
        for i in range(200):
            t = i / 10
            log = BASE_NS + i * 7_000_000  # lockstep-like: wall time unrelated to sim time
            stamp = Time(sec=int(t), nanosec=round((t - int(t)) * 1e9))
            write(topics.CLOCK, Clock(clock=stamp),
                                 log_time=log)
            imu = Imu()
            imu.header.stamp = stamp
            imu.header.frame_id = topics.IMU_FRAME
            tilted = TILTED[0] <= t < TILTED[1]
            imu.orientation.w = math.cos(math.pi / 4) if tilted else 1.0
            imu.orientation.x = math.sin(math.pi / 4) if tilted else 0.0
            if SITTING[0] <= t < SITTING[1]:  # pitched nose-up 21 degrees
                imu.orientation.w = math.cos(math.radians(-21) / 2)
                imu.orientation.y = math.sin(math.radians(-21) / 2)
            write(topics.JOINT_STATES, _joint_states(t, stamp), log_time=log + 11)
            write(topics.PLAY_TARGET, _ball(t, stamp), log_time=log + 13)
            write(topics.IMU, imu, log_time=log + 10)
            write(topics.MOTOR_COMMAND, _command(t), log_time=log + 15)
            write(topics.ODOM, _odom(t, stamp), log_time=log + 12)
            for events, topic in ((modes, topics.MODE), (skills, topics.ACTIVE_SKILL)):
                if events and events[0][0] <= t + 1e-9:
                    value = events.pop(0)[1]
                    write(topic, String(data=value),
                                         log_time=log + 20)
            if i % 50 == 0:  # a latched republish of the same mode is not a visit
                write(topics.MODE, String(data="RESTING" if t < 8 or t >= 17 else "STALKING"),
                                     log_time=log + 30)
        mcap.finish()


@pytest.fixture
def report_and_recording(tmp_path):
    path = tmp_path / "synthetic.mcap"
    _write(path)
    rec = load_recording(path)
    return analyse(rec, start=0.0, duration=20.0), rec


def test_table_counts_visits_dwell_and_dispatches(report_and_recording) -> None:
    report, rec = report_and_recording
    assert rec.modes == MODES
    rows = {r["mode"]: r for r in report["table"]}
    # the second RESTING visit (17 .. 19.9 s) is cut by the window: time, not dwell
    assert rows["RESTING"]["visits"] == 2 and rows["RESTING"]["completed"] == 1
    assert rows["RESTING"]["time_s"] == pytest.approx(8.0 + 2.9)
    assert rows["RESTING"]["mean_dwell_s"] == pytest.approx(8.0)
    assert rows["RESTING"]["std_dwell_s"] == pytest.approx(0.0)
    assert rows["STALKING"]["visits"] == 1
    assert rows["STALKING"]["mean_dwell_s"] == pytest.approx(9.0)
    assert rows["PLAYING"]["visits"] == 0
    assert dict(rows["RESTING"]["top_dispatches"]) == {"crouch": 1, "lie_belly": 1}
    assert dict(rows["STALKING"]["top_dispatches"]) == {"get_up": 1, "walk": 1}
    assert report["mode_switches"] == 2
    assert report["skill_switches"] == 4
    assert report["skill_switches_per_min"] == pytest.approx(4 / (19.9 / 60))


def test_run_length_upright_and_falls(report_and_recording, tmp_path) -> None:
    report, rec = report_and_recording
    # stay 2, crouch 8, get_up 2, walk 6; lie_belly (18 .. 19.9 s) is cut by the window
    assert report["median_skill_run_length_s"] == pytest.approx(4.0)
    assert report["skill_run_length_s"]["n"] == 4
    assert report["upright_fraction"] == pytest.approx(180 / 200)
    assert report["falls"] == 1
    assert report["get_up_time_s"]["mean"] == pytest.approx(2.0)
    assert not report["last_get_up_unfinished"]
    assert report["motor_commands"] == 200
    assert report["motor_commands_outside_go1_range"] == 20  # t = 4.0 .. 5.9
    md = table_markdown(report)
    assert "outside the Go1 range: 20 of 200" in md
    assert "| RESTING | 2 | 8.0 | 0.0 | `crouch:1, lie_belly:1` |" in md
    assert "| PLAYING | 0 | - | - | `-` |" in md
    png = tmp_path / "timeline.png"
    plot_timeline(report, rec, png)
    assert png.stat().st_size > 10_000


def test_window_clips_segments(report_and_recording) -> None:
    _, rec = report_and_recording
    report = analyse(rec, start=5.0, duration=10.0)
    rows = {r["mode"]: r for r in report["table"]}
    # RESTING began before the window and STALKING ends after it: time, no dwell
    assert rows["RESTING"]["time_s"] == pytest.approx(3.0)  # 5 .. 8
    assert rows["STALKING"]["time_s"] == pytest.approx(7.0)  # 8 .. 15
    assert rows["RESTING"]["mean_dwell_s"] is None and rows["STALKING"]["mean_dwell_s"] is None
    assert report["mode_switches"] == 1
    assert report["skill_switches"] == 2  # get_up at 10, walk at 12
    assert report["falls"] == 1


def test_posture_budget_from_the_recorded_trunk(report_and_recording, tmp_path) -> None:
    report, _ = report_and_recording
    pose = report["posture"]
    assert pose["samples"] == 200
    share = pose["budget_percent"]
    # sitting 0-4 s (legs and pitch), standing 4-10, fallen (tilted) 10-12, walking 12-18,
    # lying 18-19.9 (the last clock)
    assert share["sitting"] == pytest.approx(100 * 4.0 / 19.9, abs=1.0)
    assert share["fallen"] == pytest.approx(100 * 2.0 / 19.9, abs=1.0)
    assert share["active"] == pytest.approx(100 * 6.0 / 19.9, abs=1.0)
    assert share["lying"] == pytest.approx(100 * 1.9 / 19.9, abs=1.0)
    assert share["standing"] == pytest.approx(100 * 6.0 / 19.9, abs=1.0)
    assert pose["lying_bouts"]["n"] == 1 and pose["sitting_bouts"]["n"] == 1
    # the ball the walking cat pushed ahead of it (1.5 m), not the person's roll past it
    # while it sat still (0.4 m within 0.5 m of the trunk) nor the rest of that roll
    assert pose["ball_pushed_m"] == pytest.approx(1.5, abs=0.011)
    assert pose["head_down_away_from_bowl_s"] == 0.0
    assert "| active | 30.2 % | 2.8 % |" in table_markdown(report)
    from petcat_tools.rollout_report import plot_budget

    png = tmp_path / "budget.png"
    plot_budget(report, png)
    assert png.stat().st_size > 10_000


def test_runs_are_summarized_side_by_side_against_smit(report_and_recording, tmp_path,
                                                        capsys) -> None:
    import json

    from petcat_tools.behaviour_budget import summarize

    report, _ = report_and_recording
    dirs = []
    for seed in (1, 2):
        d = tmp_path / f"run{seed}"
        d.mkdir()
        (d / "rollout.json").write_text(json.dumps(
            {"args": {"personality": "house_cat", "seed": str(seed)}, "report": report}))
        dirs.append(d)
    png = tmp_path / "both.png"
    assert summarize(dirs, png) == 0
    out = capsys.readouterr().out
    sitting = 100 * 4.0 / 19.9
    assert f"| sitting | {sitting:.1f} | {sitting:.1f} | {sitting:.1f} | 36.6 | " \
           f"{sitting - 36.6:+.1f} |" in out
    assert "house_cat seed 1" in out and "house_cat seed 2" in out
    assert png.stat().st_size > 10_000
    with pytest.raises(SystemExit, match="no rollout.json"):
        summarize([tmp_path / "nowhere"])
