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
    from petcat_msgs_py.ros.codec import decode_robot_state, encode_robot_state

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


# ---------------------------------------------------------------------------- command map


def _synthetic_calibration() -> dict:
    """A made-up gait: speed = gain * (|c'| - onset) above a per-axis onset, scaled by alpha
    (shorter steps walk slower), on the default grid."""
    from petcat_skills.walk.command_map import CalibrationGrid

    grid = CalibrationGrid()
    onset, gain = (0.28, 0.3, 0.5), (1.1, 1.2, 1.6)
    rows = []
    for axis in range(3):
        for c in grid.commands[axis]:
            for alpha in grid.alphas[axis]:
                speed = max(0.0, gain[axis] * (abs(c) - onset[axis] / alpha ** 0.5) * alpha)
                rows.append({"axis": axis, "command": c, "alpha": alpha,
                             "mean": float(np.sign(c) * speed), "std": 0.0})
    return {"rows": rows}


def _synthetic_speed(axis: int, c: float, alpha: float) -> float:
    onset, gain = (0.28, 0.3, 0.5), (1.1, 1.2, 1.6)
    return float(np.sign(c) * max(0.0, gain[axis] * (abs(c) - onset[axis] / alpha ** 0.5)
                                  * alpha))


def test_command_map_inverts_the_calibration_below_the_dead_zone():
    from petcat_skills.walk.command_map import build_command_map

    cmap = build_command_map(_synthetic_calibration())
    for axis, targets in ((0, (0.1, 0.15, 0.2, 0.3, 0.5, 1.0, -0.5)), (1, (0.3, -0.3, 0.45)),
                          (2, (0.3, -0.3, 1.0, -1.0))):
        for t in targets:
            command = np.zeros(3)
            command[axis] = t
            c_gait, alpha = cmap.numpy(command)
            assert _synthetic_speed(axis, c_gait[axis], alpha) == pytest.approx(t, abs=0.01)
            assert np.all(c_gait[np.arange(3) != axis] == 0.0)
    # slow forward walking uses short steps, sideways never shrinks, standing is standing
    assert cmap.numpy([0.1, 0.0, 0.0])[1] == pytest.approx(0.6)
    assert cmap.numpy([0.0, 0.3, 0.0])[1] == pytest.approx(1.0)
    c_gait, alpha = cmap.numpy([0.0, 0.0, 0.0])
    assert np.all(c_gait == 0.0) and alpha == 1.0


def test_command_map_is_scriptable_batched_and_continuous():
    import torch

    from petcat_skills.walk.command_map import build_command_map

    cmap = build_command_map(_synthetic_calibration())
    scripted = torch.jit.script(cmap)
    rng = np.random.default_rng(0)
    targets = torch.as_tensor(rng.uniform(walk_env.COMMAND_LOW, walk_env.COMMAND_HIGH,
                                          size=(64, 3)), dtype=torch.float32)
    at_rest = torch.zeros_like(targets)
    c_eager, a_eager = cmap(targets, at_rest)
    c_script, a_script = scripted(targets, at_rest)
    assert torch.allclose(c_eager, c_script) and torch.allclose(a_eager, a_script)
    for i in range(5):
        one, alpha = cmap.numpy(targets[i].numpy())
        assert np.allclose(one, c_eager[i].numpy(), atol=1e-6) and alpha == pytest.approx(
            float(a_eager[i, 0]))
    # a sweep of forward speed never jumps by more than the table step allows
    sweep = torch.zeros(400, 3)
    sweep[:, 0] = torch.linspace(0.05, 1.5, 400)
    c_sweep, _ = cmap(sweep, torch.zeros_like(sweep))
    assert torch.max(torch.abs(torch.diff(c_sweep[:, 0]))) < 0.05


def test_alpha_stays_large_while_the_robot_moves_fast():
    """Braking from 1.4 m/s to a slow target needs full-size steps: a measured speed above
    the moving threshold sets alpha as if it were the target."""
    from petcat_skills.walk.command_map import build_command_map

    cmap = build_command_map(_synthetic_calibration())
    slow_back = np.array([-0.14, 0.0, 0.0])
    assert cmap.numpy(slow_back)[1] == pytest.approx(0.6)
    assert cmap.numpy(slow_back, measured=np.array([1.4, 0.0, 0.0]))[1] == pytest.approx(1.0)
    # shoved sideways while stalking forward
    assert cmap.numpy([0.1, 0, 0], measured=np.array([0.1, 0.5, 0.0]))[1] == pytest.approx(1.0)
    # ordinary ripple and sensor noise of slow walking do not count
    assert cmap.numpy([0.1, 0, 0], measured=np.array([0.16, 0.05, 0.2]))[1] == pytest.approx(0.6)


def test_trim_offsets_shift_the_map_at_their_nodes_and_vanish_at_zero():
    from petcat_skills.walk.command_map import build_command_map

    cmap = build_command_map(_synthetic_calibration())
    before = {c: cmap.numpy(c)[0] for c in ((0.0, 0.0, 1.0), (0.0, 0.0, 0.5), (0.4, 0, 0))}
    assert before[(0.0, 0.0, 1.0)][2] < 1.14  # room for the offset below the teacher's limit
    nodes = ((0.4,), (0.3,), (1.0,))
    cmap.set_trim(nodes, [np.array([[0.02, 0.0, 0.0]]), np.zeros((1, 3)),
                          np.array([[-0.05, 0.03, 0.06]])])
    assert np.allclose(cmap.numpy((0.0, 0.0, 1.0))[0] - before[(0.0, 0.0, 1.0)],
                       (-0.05, 0.03, 0.06), atol=1e-3)
    # linear in between (0 at target 0), and each axis' offsets only follow that axis
    assert np.allclose(cmap.numpy((0.0, 0.0, 0.5))[0] - before[(0.0, 0.0, 0.5)],
                       (-0.025, 0.015, 0.03), atol=1e-3)
    assert np.allclose(cmap.numpy((0.4, 0, 0))[0] - before[(0.4, 0, 0)], (0.02, 0, 0),
                       atol=1e-3)
    assert np.all(cmap.numpy((0.0, 0.0, 0.0))[0] == 0.0)


def test_merge_calibrations_keeps_fallback_for_half_axes_that_never_walked():
    from petcat_skills.walk.command_map import merge_calibrations

    good = _synthetic_calibration()
    dead = {"rows": [dict(r, mean=0.0) if r["axis"] == 2 and r["command"] < 0 else r
                     for r in good["rows"]]}
    merged, replaced = merge_calibrations(dead, good)
    assert replaced == ["-wz"]
    assert any(r["axis"] == 2 and r["command"] < 0 and r["mean"] < -0.1 for r in merged["rows"])


# ---------------------------------------------------------------------------- policy + export


def _policy():
    import torch

    from petcat_skills.walk.command_map import build_command_map
    from petcat_skills.walk.network import WalkPolicy

    torch.manual_seed(0)
    return WalkPolicy(build_command_map(_synthetic_calibration())).eval()


def test_policy_shrinks_actions_by_alpha_and_sees_its_unshrunk_last_action():
    import torch

    policy = _policy()
    obs = torch.zeros(2, 48)
    obs[:, 33:45] = 0.3  # last action
    obs[0, 45] = 0.1  # slow: alpha 0.6
    obs[1, 45] = 1.0  # fast: alpha 1
    x, alpha = policy.gait_inputs(obs)
    assert alpha[:, 0].tolist() == pytest.approx([0.6, 1.0])
    assert torch.allclose(x[0, 33:45], torch.full((12,), 0.5))
    with torch.no_grad():
        out = policy(obs)
        gait = torch.clamp(policy.gait_mean(x), -1, 1)
    assert torch.allclose(out, alpha * gait)
    assert float(out.abs().max()) <= 1.0


def test_exported_walk_policy_loads_with_contract_metadata(tmp_path):
    from petcat_runtime import manifest
    from petcat_skills.policy import load_policy, load_policy_file
    from petcat_skills.walk.export import PROVENANCE, export_walk, record_walk

    policy = _policy()
    path = tmp_path / "walk.pt"
    export_walk(policy, path)
    loaded = load_policy_file(path)
    meta = loaded.metadata
    assert meta.skill == "walk" and meta.command_names == ["vx", "vy", "wz"]
    assert meta.kp == [robot.TEACHER_KP] * 12 and meta.kd == [0.0] * 12
    assert meta.action_scale == 0.5 and "Apache-2.0" in meta.provenance
    obs = np.random.default_rng(1).normal(size=48).astype(np.float32)
    assert np.allclose(loaded.act(obs), policy.act(obs), atol=1e-6)
    record_walk({"command": "test"}, models_dir=tmp_path)
    assert manifest.read_manifest(tmp_path)["models"]["walk.pt"]["provenance"] == PROVENANCE
    assert load_policy("walk.pt", tmp_path).metadata.skill == "walk"


def test_dagger_fits_an_expert_and_resumes(tmp_path):
    """A toy expert (a fixed leg posture that depends on the command): the refit student
    matches its labels far better than the untrained one did, and a saved run resumes."""
    from petcat_skills.walk.distill import Dagger, DaggerConfig

    def expert(state, last_action, command):
        return np.full(12, 0.2) * np.tanh(3 * command[0]) - 0.1

    cfg = DaggerConfig(iterations=2, steps_per_iteration=200, updates_per_iteration=150,
                       batch_size=128, episode_seconds=2.0, lr=3e-3)
    dagger = Dagger(cfg, expert, _policy())
    first = dagger.run_iteration()
    second = dagger.run_iteration()
    assert first["beta"] == 1.0 and second["beta"] < 1.0
    assert second["bc_loss"] < first["action_disagreement"] / 3
    dagger.save(tmp_path / "dagger.pt")
    again = Dagger(cfg, expert, _policy())
    again.load(tmp_path / "dagger.pt")
    assert again.iteration == 2 and len(again.data) == 400 and again.done()


@pytest.mark.slow
def test_training_and_eval_smoke(reference_dir, tmp_path):
    """CI's tiny run of every training stage and of the eval script on 2 commands."""
    pytest.importorskip("onnxruntime", reason="the teacher wrapper runs the ONNX graph")
    import importlib.util
    import json
    import pathlib
    import sys

    scripts = pathlib.Path(__file__).resolve().parents[1] / "scripts"

    def load(name):
        spec = importlib.util.spec_from_file_location(f"_script_{name}", scripts / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up there
        spec.loader.exec_module(module)
        return module

    teacher = str(reference_dir / "go1_joystick_teacher.onnx")
    run_dir = tmp_path / "run"
    assert load("train_walk").main(["--smoke", "--teacher", teacher,
                                    "--run-dir", str(run_dir)]) == 0
    assert (run_dir / "walk.pt").exists() and (run_dir / "learning_curve.png").exists()
    entry = json.loads((run_dir / "MANIFEST.json").read_text())["models"]["walk.pt"]
    assert entry["training_wall_time_s"]["distillation"] > 0
    out = tmp_path / "eval.json"
    assert load("eval_walk").main([
        "--policy", str(run_dir / "walk.pt"), "--teacher", teacher, "--commands", "smoke",
        "--seconds", "2", "--settle", "1", "--rollouts", "1", "--rollout-seconds", "2",
        "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert len(result["grid"]["latency_0"]) == 2 and "inference" in result


@pytest.mark.slow
def test_fine_tuning_the_projects_walk_needs_no_teacher(tmp_path):
    """A clone without the third-party teacher can still retrain walk: from models/walk.pt,
    anchored to itself (--anchor init); asking for the teacher's stages says what to do."""
    from petcat_skills.walk import train

    missing = str(tmp_path / "no_teacher.onnx")
    run_dir = tmp_path / "run"
    assert train.main(["--smoke", "--init-from", "models/walk.pt", "--anchor", "init",
                       "--teacher", missing, "--run-dir", str(run_dir),
                       "--stages", "calibrate,finetune,final,trim,export"]) == 0
    assert (run_dir / "walk.pt").exists()
    with pytest.raises(FileNotFoundError, match="no_teacher.onnx"):
        train.main(["--smoke", "--teacher", missing, "--run-dir", str(tmp_path / "r2")])
    with pytest.raises(SystemExit, match="--init-from"):
        train.main(["--smoke", "--anchor", "init", "--run-dir", str(tmp_path / "r3")])
