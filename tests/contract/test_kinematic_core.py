"""The kinematic driver's joint model and watchdog without ROS (``KinematicRobot``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")  # the module also holds the node

from petcat_msgs_py import robot  # noqa: E402
from petcat_msgs_py.types import MotorCommand  # noqa: E402
from petcat_sim.kinematic_driver import (  # noqa: E402
    DriverConfig,
    KinematicRobot,
    trunk_height,
)

HOLD = MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.5)


def _run(r: KinematicRobot, cmd: MotorCommand | None, until: float, tick: float = 0.01,
         command_every: float = 0.02) -> None:
    t, next_cmd = r.time, r.time
    while t < until - 1e-12:
        t = min(until, t + tick)
        if cmd is not None and t >= next_cmd:
            r.on_command(cmd, t)
            next_cmd += command_every
        r.advance(t)


def test_starts_limp_and_the_legs_fold_without_commands():
    r = KinematicRobot("home", start=0.0)
    assert r.damping_engaged
    _run(r, None, 3.0)
    assert trunk_height(robot.HOME_POSE) > 0.25 and r.height < 0.1  # lying on its belly
    assert np.all(r.q >= robot.JOINT_LOWER) and np.all(r.q <= robot.JOINT_UPPER)


def test_a_hold_stands_it_up_and_efforts_are_the_motor_law():
    r = KinematicRobot("belly", start=0.0)
    _run(r, HOLD, 3.0)
    assert not r.damping_engaged
    np.testing.assert_allclose(r.effort, HOLD.torque(r.q, r.dq), atol=1e-9)
    assert np.abs(r.q - robot.HOME_POSE).max() < 0.2  # offset by the load only
    assert r.height == pytest.approx(robot.HOME_TRUNK_HEIGHT, abs=0.03)
    assert r.commands_accepted > 100


@pytest.mark.parametrize("tick", [0.002, 0.013, 0.05])
def test_watchdog_trips_exactly_100ms_after_the_last_command(tick):
    r = KinematicRobot("home", start=0.0)
    r.on_command(HOLD, 0.5)
    t = 0.5
    while t < 0.9:
        t += tick
        r.advance(t)
    assert r.damping_engaged and r.watchdog_trips == 1
    assert r.watchdog_engaged_at == pytest.approx(0.5 + robot.WATCHDOG_TIMEOUT, abs=1e-12)
    np.testing.assert_allclose(r.effort, -robot.DAMPING_KD * r.dq, atol=1e-9)
    assert r.on_command(HOLD, t) and not r.damping_engaged  # released


def test_stiff_gains_stay_stable_with_long_ticks():
    stiff = MotorCommand.create(q=robot.HOME_POSE, kp=robot.KP_MAX, kd=0.0)
    r = KinematicRobot("belly", start=0.0)
    _run(r, stiff, 2.0, tick=0.05, command_every=0.05)
    assert np.all(np.isfinite(r.q))
    assert np.abs(r.effort).max() <= robot.EFFORT_LIMIT.max()
    assert np.abs(r.q - robot.HOME_POSE).max() < 0.05


def test_saturated_motors_move_at_the_speed_their_torque_allows():
    far = robot.HOME_POSE.copy()
    far[2::3] = robot.JOINT_UPPER[2::3]  # calves straight: a large error
    cmd = MotorCommand.create(q=far, kp=robot.KP_MAX, kd=0.0)
    r = KinematicRobot("belly", start=0.0)
    r.on_command(cmd, 0.0)
    r.advance(0.005)
    calves = slice(2, None, 3)
    # On the torque-speed line: what the motor gives at the speed it reached.
    _, upper = robot.torque_limits(r.dq)
    assert np.all(r.dq[calves] > 1.0)
    np.testing.assert_allclose(r.effort[calves], upper[calves])
    assert np.all(r.effort[calves] < robot.EFFORT_LIMIT[calves])
    assert np.all(np.abs(r.dq) <= robot.VELOCITY_LIMIT)


def test_config_rejects_bad_values_by_name():
    assert DriverConfig.from_values({}).state_rate_hz == 100.0
    with pytest.raises(ValueError, match="state_rate_hz"):
        DriverConfig.from_values({"state_rate_hz": 10.0})
    with pytest.raises(ValueError, match="initial_pose"):
        DriverConfig.from_values({"initial_pose": "sitting"})
    with pytest.raises(ValueError, match="duration"):
        DriverConfig.from_values({"duration": float("nan")})
