"""Physics core: motor law, watchdog timing, resets, sensors, ball."""

from __future__ import annotations

import numpy as np
import pytest

from petcat_msgs_py import MotorCommand, robot
from petcat_sim.physics import PhysicsCore


@pytest.fixture(scope="module")
def core() -> PhysicsCore:
    return PhysicsCore("living_room", seed=0)


def _stand() -> MotorCommand:
    return MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.0)


def test_stand_holds_height_and_level(core) -> None:
    core.reset()
    for _ in range(100):
        state = core.step_control(_stand())
    assert state.stamp == pytest.approx(2.0)
    assert 0.25 < state.base.position[2] < 0.32
    assert state.projected_gravity[2] < -0.99
    # kp 35 is a soft servo: the knees sag about 0.2 rad under the trunk's weight.
    assert np.abs(state.joints.position - robot.HOME_POSE).max() < 0.25


def test_motor_torque_follows_the_pd_law_and_limits(core) -> None:
    core.reset()
    cmd = MotorCommand.create(q=robot.HOME_POSE + 0.05, kp=60.0, kd=1.5, tau=0.4)
    core.apply_command(cmd)
    core.step(1)
    s = core.state()
    # After a step, actuator_force holds what the motors applied during it, computed from the
    # state at the start of that step.
    q, dq = s.joints.position, s.joints.velocity
    core.step(1)
    expected = cmd.torque(q, dq)
    np.testing.assert_allclose(core.state().joints.effort, expected, atol=1e-9)
    core.apply_command(MotorCommand.create(q=robot.JOINT_UPPER, kp=robot.KP_MAX, kd=0.0))
    core.step(1)
    assert np.all(np.abs(core.state().joints.effort) <= robot.EFFORT_LIMIT + 1e-9)


def test_torque_speed_line_of_the_go1_motors() -> None:
    lower, upper = robot.torque_limits(np.zeros(12))
    np.testing.assert_array_equal(upper, robot.EFFORT_LIMIT)
    np.testing.assert_array_equal(lower, -robot.EFFORT_LIMIT)
    half = 0.5 * robot.VELOCITY_LIMIT
    lower, upper = robot.torque_limits(half)
    np.testing.assert_allclose(upper, 0.5 * robot.EFFORT_LIMIT)  # driving: half is left
    np.testing.assert_array_equal(lower, -robot.EFFORT_LIMIT)  # braking: all of it
    lower, upper = robot.torque_limits(-2.0 * robot.VELOCITY_LIMIT)
    np.testing.assert_array_equal(lower, np.zeros(12))  # past no-load speed: no drive
    np.testing.assert_array_equal(upper, robot.EFFORT_LIMIT)


def test_a_joint_driven_hard_never_gets_more_torque_than_its_speed_allows() -> None:
    core = PhysicsCore("living_room", seed=0)
    # Lying on its back, legs free: kp 200 towards the far stops swings them fast.
    core.reset()
    core.data.qpos[core._base_q + 2] = 0.6
    core.data.qpos[core._base_q + 3:core._base_q + 7] = [0.0, 1.0, 0.0, 0.0]
    far = np.where(np.arange(12) % 3 == 2, robot.JOINT_UPPER, robot.JOINT_LOWER)
    core.apply_command(MotorCommand.create(q=far, kp=robot.KP_MAX, kd=0.0))
    fastest, at_speed = 0.0, 0
    for _ in range(60):
        dq = core.data.qvel[core._vadr].copy()
        core.step(1)
        lower, upper = robot.torque_limits(dq)
        effort = core.state().joints.effort
        assert np.all(effort <= upper + 1e-9) and np.all(effort >= lower - 1e-9)
        ratio = np.abs(dq) / robot.VELOCITY_LIMIT
        fastest = max(fastest, float(ratio.max()))
        at_speed += int(np.sum(ratio > 0.3))
    assert at_speed > 0, "the legs never got fast enough for the line to matter"
    assert fastest < 1.0  # the motors cannot drive a free leg past no-load speed


def test_watchdog_engages_exactly_after_100ms_and_releases(core) -> None:
    core.reset()
    core.apply_command(_stand())
    t_cmd = core.time
    trips = core.watchdog.trips
    core.step(24)  # 96 ms
    assert not core.damping_engaged
    core.step(1)  # 100 ms
    core.step(1)
    assert core.damping_engaged
    assert core.watchdog.trips == trips + 1
    assert core.watchdog.engaged_at - t_cmd == pytest.approx(robot.WATCHDOG_TIMEOUT, abs=1e-9)
    assert np.all(core.command.kp == 0) and np.all(core.command.kd > 0)
    core.apply_command(_stand())
    assert not core.damping_engaged
    assert core.command.kp[0] == robot.TEACHER_KP


def test_damping_lets_the_robot_sink(core) -> None:
    core.reset()
    core.apply_command(_stand())
    for _ in range(150):  # 3 s with no command: damping, the legs fold
        core.step(robot.SUBSTEPS)
    assert core.damping_engaged
    assert core.state().base.position[2] < 0.2


def test_fallen_reset_is_seeded_and_varied() -> None:
    a = PhysicsCore("flat", seed=5)
    b = PhysicsCore("flat", seed=5)
    sa, sb = a.reset_fallen(), b.reset_fallen()
    np.testing.assert_array_equal(sa.joints.position, sb.joints.position)
    gz = [a.reset_fallen().projected_gravity[2] for _ in range(12)]
    assert max(gz) > 0.0  # some land on their backs or sides
    assert min(gz) < -0.5
    settled = a.state()
    assert np.abs(settled.base.linear_velocity).max() < 0.5


def test_body_frame_velocity_and_imu(core) -> None:
    core.reset(yaw=np.pi / 2)
    core.push(np.array([0.0, 1.0, 0.0]))  # world +y = body +x when facing +y
    s = core.state()
    assert s.base.linear_velocity[0] == pytest.approx(1.0, abs=1e-6)
    assert abs(s.base.linear_velocity[1]) < 1e-6
    np.testing.assert_allclose(s.imu.orientation, s.base.orientation, atol=1e-9)
    core.reset()
    for _ in range(25):
        s = core.step_control(_stand())
    # Standing still, the accelerometer reads +g upwards.
    assert s.imu.linear_acceleration[2] == pytest.approx(9.81, abs=0.5)


def test_ball_rolls_when_bumped_and_stops(core) -> None:
    core.reset()
    core.place_ball(np.array([1.0, 0.0, 0.06]), velocity=np.array([1.0, 0.0, 0.0]))
    core.apply_command(_stand())
    core.step(50)
    moved = core.ball_position()[0] - 1.0
    assert moved > 0.1
    for _ in range(40):
        core.apply_command(_stand())
        core.step(125)  # 20 s in all
    assert np.linalg.norm(core.ball_velocity()) < 0.05


def test_unknown_pose_is_refused(core) -> None:
    with pytest.raises(ValueError, match="home"):
        core.reset(pose="sitting")


def test_robot_holds_its_initial_pose_until_the_first_command(core) -> None:
    core.reset()
    for _ in range(100):  # 2 s with no command at all: a late controller finds it standing
        core.step(robot.SUBSTEPS)
    assert not core.damping_engaged
    assert core.state().base.position[2] > 0.24
    core.apply_command(_stand())
    core.step(30)  # 120 ms after the first command: the watchdog is armed now
    assert core.damping_engaged


def test_state_stamps_stay_on_the_physics_step_grid_for_hours():
    """MuJoCo's time is a float sum of timesteps; the stamps must not drift off the grid
    (20 ms tick states 1 ns off were missed by the benchmarks after ~400 s)."""
    from petcat_msgs_py.ros import codec

    core = PhysicsCore(scene="flat", seed=0)
    drifted = 0.0
    for _ in range(250_000):  # 1000 s of steps, summed the way mj_step sums them
        drifted += core.model.opt.timestep
    core.data.time = drifted
    stamp = codec.stamp_to_msg(core.state().stamp)
    ns = stamp.sec * 1_000_000_000 + stamp.nanosec
    assert ns % 4_000_000 == 0 and ns == 1000 * 1_000_000_000
