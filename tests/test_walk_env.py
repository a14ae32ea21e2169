"""Walk training env: the observation contract, latency, randomisation and the teacher wiring."""

from __future__ import annotations

import numpy as np
import pytest

from petcat_msgs_py import robot
from petcat_sim.physics import PhysicsCore
from petcat_sim.randomization import ModelRandomizer, RandomizationConfig
from petcat_skills.observation import build_observation
from petcat_skills.walk import env as walk_env
from petcat_skills.walk.env import WalkEnv, eval_config


def _random_walk_states(n: int = 60, seed: int = 3):
    """States of a robot driven by random joint offsets (tilting, moving, contacts)."""
    rng = np.random.default_rng(seed)
    env = WalkEnv(walk_env.WalkEnvConfig(), seed=seed)
    env.reset(seed=seed)
    states = []
    for _ in range(n):
        action = rng.uniform(-0.6, 0.6, size=robot.NUM_JOINTS)
        env.step(action)
        states.append((env.state, env.last_action.copy(), env.command.copy()))
    return states


def test_observation_through_ros_messages_is_byte_identical():
    """What the policy sees in training is what the executor builds from ROS messages."""
    pytest.importorskip("sensor_msgs.msg", reason="needs the ROS 2 message wheels "
                        "(ros-jazzy-common-interfaces) to round-trip the state")
    from petcat_msgs_py.codec import decode_robot_state, encode_robot_state

    for state, last_action, command in _random_walk_states():
        direct = build_observation(state, last_action, command)
        decoded = decode_robot_state(*encode_robot_state(state))
        via_ros = build_observation(decoded, last_action, command)
        assert direct.dtype == np.float32 and direct.shape == (48,)
        assert direct.tobytes() == via_ros.tobytes()


def test_env_observation_is_the_shared_function_of_the_core_state():
    env = WalkEnv(eval_config(fixed_command=(0.3, 0.0, 0.2)), seed=1)
    obs, _ = env.reset(seed=1)
    for _ in range(5):
        obs, *_ = env.step(np.full(robot.NUM_JOINTS, 0.1))
        expected = build_observation(env.core.state(), env.last_action, env.command)
        assert obs.tobytes() == expected.tobytes()
    assert np.allclose(obs[-3:], (0.3, 0.0, 0.2))


def test_sensor_noise_perturbs_observation_but_not_the_state():
    env = WalkEnv(walk_env.WalkEnvConfig(), seed=2)
    env.reset(seed=2)
    clean = build_observation(env.state, env.last_action, env.command)
    noisy = env.observe()
    assert not np.array_equal(clean, noisy)
    # the command and the last action are exact: the policy set them itself
    assert np.array_equal(clean[-15:], noisy[-15:])
    assert np.array_equal(env.state.joints.position, env.core.state().joints.position)


@pytest.mark.parametrize("latency", [0, robot.SUBSTEPS])
def test_latency_delays_the_new_action(latency: int):
    """With a full control step of latency the new action cannot move the joints yet."""
    finals = []
    for action in (np.zeros(robot.NUM_JOINTS), np.full(robot.NUM_JOINTS, 0.8)):
        env = WalkEnv(eval_config(latency_steps=latency), seed=0)
        env.reset(seed=0)
        env.step(np.zeros(robot.NUM_JOINTS))
        _, _, _, _, info = env.step(action)
        finals.append(env.state.joints.position.copy())
        if latency:
            assert info["label_state"].stamp == pytest.approx(env.state.stamp)
        else:
            assert info["label_state"].stamp == pytest.approx(env.state.stamp - robot.CONTROL_DT)
    moved = np.abs(finals[1] - finals[0]).max()
    if latency == robot.SUBSTEPS:
        assert moved == 0.0
    else:
        assert moved > 1e-3


def test_random_latency_covers_zero_to_one_control_step():
    env = WalkEnv(walk_env.WalkEnvConfig(), seed=0)
    seen = set()
    for s in range(40):
        env.reset(seed=s)
        seen.add(env.latency)
    assert seen == set(range(robot.SUBSTEPS + 1))


@pytest.mark.parametrize("scene", ["flat", "living_room"])
def test_randomizer_changes_parameters_within_ranges_and_restores(scene: str):
    core = PhysicsCore(scene)
    m = core.model
    nominal = (m.geom_friction.copy(), m.body_mass.copy(), m.body_ipos.copy(),
               m.actuator_gear.copy())
    cfg = RandomizationConfig()
    randomizer = ModelRandomizer(m, cfg)
    trunk = m.body("trunk").id
    for seed in range(5):
        sample = randomizer.sample(np.random.default_rng(seed), core.data)
        ratio = m.geom_friction[:, 0] / nominal[0][:, 0]
        assert np.allclose(ratio, sample.friction_scale)
        assert cfg.friction_scale[0] <= sample.friction_scale <= cfg.friction_scale[1]
        gear = m.actuator_gear[:, 0] / nominal[3][:, 0]
        assert np.all((gear >= cfg.motor_strength[0]) & (gear <= cfg.motor_strength[1]))
        assert np.abs(m.body_ipos[trunk] - nominal[2][trunk]).max() <= cfg.com_offset
        assert not np.allclose(m.body_mass, nominal[1])
        # the physics still runs and the robot stands on the randomised model
        core.reset()
        for _ in range(25):
            core.step_control(walk_env.joint_command(np.zeros(robot.NUM_JOINTS)))
        assert not walk_env.is_fallen(core.state())
    randomizer.restore(core.data)
    for before, after in zip(nominal, (m.geom_friction, m.body_mass, m.body_ipos,
                                       m.actuator_gear), strict=True):
        assert np.array_equal(before, after)


def test_sampled_commands_stay_in_the_box_and_cover_slow_and_standing():
    rng = np.random.default_rng(0)
    cfg = walk_env.CommandConfig()
    cmds = np.array([walk_env.sample_command(rng, cfg) for _ in range(3000)])
    assert np.all(cmds >= walk_env.COMMAND_LOW) and np.all(cmds <= walk_env.COMMAND_HIGH)
    assert np.mean(np.all(cmds == 0, axis=1)) > 0.03
    slow = (np.abs(cmds[:, 0]) > 0.05) & (np.abs(cmds[:, 0]) < 0.25)
    assert slow.mean() > 0.1


def test_tracking_reward_prefers_walking_at_the_command_over_standing():
    w = walk_env.RewardWeights()
    c = np.array([0.15, 0.0])
    standing = walk_env.tracking_linear(np.zeros(2), c, w.linear_sigma)
    walking = walk_env.tracking_linear(np.array([0.14, 0.01]), c, w.linear_sigma)
    assert walking > 0.9 and standing < 0.2


def test_teacher_walks_through_the_env(reference_dir):
    """The teacher, fed the env's observation, walks at its command on our physics core:
    the observation layout, action scale and gains all match its training setup."""
    pytest.importorskip("onnxruntime", reason="the teacher wrapper runs the ONNX graph")
    from petcat_skills.walk.teacher import TeacherPolicy

    teacher = TeacherPolicy(reference_dir / "go1_joystick_teacher.onnx")
    env = WalkEnv(eval_config(fixed_command=(1.0, 0.0, 0.0)), seed=0)
    obs, _ = env.reset(seed=0)
    vx = []
    for k in range(200):
        obs, _, fell, _, info = env.step(teacher.act(obs))
        assert not fell
        if k >= 100:
            vx.append(info["velocity"][0])
    assert np.mean(vx) == pytest.approx(1.0, abs=0.1)
