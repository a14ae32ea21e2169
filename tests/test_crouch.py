"""Crouch skill: env API and observation contract, reward terms, nominal stances, export math,
smoke training + export + verified load, the executor running the exported policy, and the
evaluation on a few episodes."""

from __future__ import annotations

import importlib.util
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from petcat_msgs_py import robot
from petcat_msgs_py.types import Mode, SkillId
from petcat_runtime import manifest
from petcat_sim.physics import PhysicsCore
from petcat_skills.crouch import env as crouch_env
from petcat_skills.crouch import evaluate as crouch_eval
from petcat_skills.crouch.env import CrouchEnv, CrouchEnvConfig, eval_config
from petcat_skills.observation import build_observation
from petcat_skills.policy import load_policy
from petcat_skills.skills.policy_skill import PolicySkill

REPO = pathlib.Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------- env API
def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(CrouchEnv(CrouchEnvConfig(episode_seconds=0.5), seed=0), skip_render_check=True)


def test_observation_is_the_shared_function_with_the_height_command():
    env = CrouchEnv(eval_config(), seed=1)
    obs, _ = env.reset(seed=1, options={"height": 0.15})
    assert obs.shape == (46,) and obs.dtype == np.float32
    for _ in range(5):
        obs, *_ = env.step(np.full(robot.NUM_JOINTS, 0.2))
        expected = build_observation(env.core.state(), env.last_action, [0.15],
                                     crouch_env.DEFAULT_POSE)
        assert obs.tobytes() == expected.tobytes()
    assert obs[-1] == pytest.approx(0.15)
    # the last-action block is the total action: nominal stance + residual
    assert np.allclose(env.last_action, crouch_env.nominal_action(0.15) + 0.2)


def test_zero_residual_commands_the_nominal_stance_with_capped_gains():
    for h in (0.12, 0.19, 0.26, 0.5):
        cmd = crouch_env.joint_command(crouch_env.total_action(np.zeros(12), h))
        assert np.allclose(cmd.q, crouch_env.nominal_pose(h))
        assert np.all(cmd.kd <= robot.KD_MAX) and np.all(cmd.kp == crouch_env.KP)
    assert np.allclose(crouch_env.nominal_pose(0.12), crouch_env.LOW_STANCE)
    assert np.allclose(crouch_env.nominal_pose(0.5), crouch_env.HIGH_STANCE)  # clipped
    # residuals are clipped to [-1, 1]: at most ACTION_SCALE rad from the stance
    cmd = crouch_env.joint_command(crouch_env.total_action(np.full(12, 5.0), 0.19))
    assert np.allclose(cmd.q, np.clip(crouch_env.DEFAULT_POSE + crouch_env.ACTION_SCALE,
                                      robot.JOINT_LOWER, robot.JOINT_UPPER))


@pytest.mark.parametrize("h", [crouch_env.HEIGHT_LOW, crouch_env.HEIGHT_HIGH])
def test_calibrated_stances_settle_at_their_heights(h: float):
    z = crouch_env.settled_height(PhysicsCore("flat"), crouch_env.nominal_pose(h))
    assert z == pytest.approx(h, abs=0.003)


def test_height_commands_change_within_an_episode_and_stay_in_the_box():
    env = CrouchEnv(CrouchEnvConfig(episode_seconds=12.0), seed=3)
    env.reset(seed=3)
    heights = []
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(np.zeros(12))
        heights.append(info["height_command"])
        if terminated or truncated:
            break
    assert len(set(np.round(heights, 6))) >= 3
    assert min(heights) >= crouch_env.HEIGHT_LOW and max(heights) <= crouch_env.HEIGHT_HIGH
    # fixed commands (evaluation) never change
    env.reset(seed=3, options={"height": 0.2, "fixed_commands": True})
    for _ in range(300):
        _, _, _, _, info = env.step(np.zeros(12))
        assert info["height_command"] == 0.2


def test_domain_randomisation_and_start_perturbations_differ_per_episode():
    env = CrouchEnv(CrouchEnvConfig(), seed=4)
    frictions, starts = set(), []
    for seed in range(4):
        env.reset(seed=seed, options={"start_height": 0.18})
        frictions.add(round(env.randomization.friction_scale, 6))
        starts.append(env.state.joints.position.copy())
    assert len(frictions) == 4
    assert np.abs(starts[0] - starts[1]).max() > 0.01
    assert np.abs(starts[0] - crouch_env.nominal_pose(0.18)).max() > 0.01
    # every start stands on its feet (placed on the floor, not inside it)
    env.reset(seed=9, options={"start_height": 0.15})
    assert env.foot_positions()[:, 2].min() >= crouch_env.go1_model.FOOT_RADIUS - 1e-6


def test_shoves_move_the_trunk():
    cfg = eval_config(push=crouch_env.PushConfig(speed=(0.6, 0.6), interval=(0.1, 0.1)))
    env = CrouchEnv(cfg, seed=5)
    env.reset(seed=5, options={"height": 0.2})
    speeds = []
    for _ in range(10):
        env.step(np.zeros(12))
        speeds.append(np.linalg.norm(env.state.base.linear_velocity[:2]))
    assert max(speeds) > 0.3


def test_a_fall_terminates_with_the_fall_penalty():
    env = CrouchEnv(eval_config(), seed=6)
    env.reset(seed=6, options={"height": 0.26})
    env.core.push(np.array([0.0, 4.0, 0.0]))
    for _ in range(150):
        _, reward, terminated, _, info = env.step(np.zeros(12))
        if terminated:
            break
    assert terminated and info["fell"] and info["reward_terms"]["fall"] == 1.0
    assert reward < 0


# ---------------------------------------------------------------------- reward terms
def test_reward_terms():
    assert crouch_env.height_tracking(0.2, 0.2, 0.02) == 1.0
    assert crouch_env.height_tracking(0.22, 0.2, 0.02) == pytest.approx(np.exp(-1))
    assert crouch_env.height_tracking(0.25, 0.2, 0.02) < crouch_env.height_tracking(0.21, 0.2,
                                                                                      0.02)
    grounded = np.full(4, 0.020)
    lifted = np.array([0.020, 0.08, 0.020, 0.020])
    assert crouch_env.four_foot_contact(grounded) == 0.0
    assert crouch_env.four_foot_contact(lifted) == 1.0
    # sliding counts only feet on the ground (a swinging foot is not sliding)
    speed = np.array([0.1, 2.0, 0.0, 0.3])
    assert crouch_env.foot_sliding(speed, lifted) == pytest.approx(0.4)
    assert crouch_env.foot_sliding(speed, grounded) == pytest.approx(2.4)
    a = np.zeros(12)
    b = np.full(12, 0.5)
    assert crouch_env.smooth_actions(a, a) == 0.0
    assert crouch_env.smooth_actions(b, a) == pytest.approx(3.0)


def test_upright_energy_and_drift_terms_on_states():
    env = CrouchEnv(eval_config(), seed=7)
    env.reset(seed=7, options={"height": 0.2, "start_height": None})
    level = env.state
    assert crouch_env.upright(level) < 1e-3
    assert crouch_env.trunk_drift(level) < 1e-6
    env.core.push(np.array([0.5, 0.0, 0.0]))
    _, _, _, _, info = env.step(np.zeros(12))
    assert crouch_env.trunk_drift(env.state) > 0.05
    assert crouch_env.energy(env.state) > 0.0
    assert set(info["reward_terms"]) == {
        "height_fine", "height_coarse", "upright", "four_foot_contact", "foot_sliding",
        "trunk_drift", "smooth_actions", "energy", "fall"}


# ---------------------------------------------------------------------- eval helpers
def test_settle_time_and_longest_run():
    z = np.array([0.26, 0.2, 0.17, 0.161, 0.159, 0.16])
    assert crouch_eval.settle_time(z, 0.16) == pytest.approx(2 * robot.CONTROL_DT)
    assert crouch_eval.settle_time(z[2:], 0.16) == 0.0
    assert crouch_eval.settle_time(np.array([0.16, 0.2]), 0.16) is None
    assert crouch_eval.longest_run(np.array([1, 1, 0, 1, 1, 1, 0], bool)) == 3
    assert crouch_eval.longest_run(np.zeros(4, bool)) == 0


# ---------------------------------------------------------------------- export math
def test_exported_module_is_the_sb3_actor_behind_vecnormalize_plus_the_stance():
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from petcat_skills.crouch.export import from_sb3

    venv = VecNormalize(DummyVecEnv([lambda: CrouchEnv(CrouchEnvConfig(episode_seconds=0.2))]))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[16]))
    model.learn(64)  # moves the actor and the normalisation statistics
    module = from_sb3(model, venv.obs_rms, venv.clip_obs, venv.epsilon)
    env = CrouchEnv(eval_config(), seed=8)
    obs, _ = env.reset(seed=8)
    for _ in range(5):
        residual, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        expected = crouch_env.total_action(residual, float(obs[-1]))
        with torch.no_grad():
            got = module(torch.from_numpy(obs[None]))[0].numpy()
        assert np.allclose(got, expected, atol=1e-5)
        obs, *_ = env.step(residual)


# ---------------------------------------------------------------------- smoke pipeline
@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> pathlib.Path:
    run_dir = tmp_path_factory.mktemp("crouch_smoke")
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "train_crouch.py"), "--smoke",
         "--run-dir", str(run_dir)],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return run_dir


def test_smoke_training_exports_a_verified_policy(smoke_run: pathlib.Path):
    for name in ("crouch.pt", "learning_curve.png", "episodes.csv", "ppo.csv", "eval.json",
                 "checkpoints/progress.json"):
        assert (smoke_run / name).exists(), name
    policy = load_policy("crouch.pt", smoke_run)  # sha256-checked against the run's manifest
    meta = policy.metadata
    assert meta.skill == "crouch" and meta.command_names == ["height"]
    assert meta.command_low == [0.12] and meta.command_high == [0.26]
    assert max(meta.kd) <= robot.KD_MAX
    entry = manifest.read_manifest(smoke_run)["models"]["crouch.pt"]
    assert "train_crouch.py --smoke" in entry["command"]
    # SB3's TensorBoard logger writes under the run directory (the dev extra installs it)
    events = list((smoke_run / "tensorboard").glob("events.out.tfevents.*"))
    assert bool(events) == (importlib.util.find_spec("tensorboard") is not None), events
    assert entry["training_wall_time_s"] > 0 and "eval" in entry
    # what the executor's PolicySkill commands is the env's joint command of the action
    env = CrouchEnv(eval_config(), seed=2)
    obs, _ = env.reset(seed=2, options={"height": 0.14})
    action = policy.act(obs)
    residual = action - crouch_env.nominal_action(0.14)
    assert np.all(np.abs(residual) <= 1.0 + 1e-5)
    assert np.allclose(np.clip(policy.joint_targets(action), robot.JOINT_LOWER,
                               robot.JOINT_UPPER),
                       crouch_env.joint_command(action).q)


def test_smoke_training_resumes_from_its_checkpoint(smoke_run: pathlib.Path):
    before = json.loads((smoke_run / "checkpoints" / "progress.json").read_text())["step"]
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "train_crouch.py"), "--smoke", "--resume",
         "--total-timesteps", str(before + 128), "--run-dir", str(smoke_run)],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "resuming" in proc.stdout
    after = json.loads((smoke_run / "checkpoints" / "progress.json").read_text())["step"]
    assert after >= before + 128
    commands = json.loads((smoke_run / "args.json").read_text())["commands"]
    assert len(commands) == 2 and "--resume" in commands[1]


def test_executor_runs_the_exported_crouch_by_mode(smoke_run: pathlib.Path):
    from petcat_skills.executor import SkillExecutorCore

    physics = PhysicsCore("flat")
    state = physics.reset("home")
    ex = SkillExecutorCore(models_dir=smoke_run)
    ex.set_mode(Mode.STALKING)
    ex.request_skill(SkillId.CROUCH)
    for _ in range(100):
        ex.update_state(state, physics.time)
        out = ex.tick(physics.time)
        state = physics.step_control(out.command)
    assert out.active_skill == "crouch" and isinstance(ex.active, PolicySkill)
    assert not crouch_env.is_fallen(state)
    assert state.base.position[2] < robot.HOME_TRUNK_HEIGHT - 0.05  # it crouched


def test_eval_script_on_a_few_episodes(smoke_run: pathlib.Path, tmp_path: pathlib.Path):
    out = tmp_path / "eval.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "eval_crouch.py"), "--episodes", "3",
         "--policy", str(smoke_run / "crouch.pt"), "--models-dir", str(smoke_run),
         "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    assert "executor transitions" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads(out.read_text())
    summary = report["summary"]["policy [nominal]"]
    assert summary["episodes"] == 3 and summary["commands"] == 12
    assert [p["phase"].split(" ")[0] for p in report["transitions"]["phases"]] == [
        "stand", "crouch", "stand", "lie_belly", "get_up", "crouch"]
    assert proc.returncode == (0 if report["passed"] else 1)


def test_installed_crouch_policy_meets_the_bar_on_a_few_episodes():
    try:
        policy = load_policy("crouch.pt")
    except manifest.ModelIntegrityError as exc:
        pytest.skip(f"models/crouch.pt is not installed/verified ({exc}); train it with "
                    "scripts/train_crouch.py")
    summary, _ = crouch_eval.evaluate(policy.act, crouch_eval.EvalConfig(episodes=3, seed=7))
    assert summary["falls"] == 0
    assert summary["passed"], summary
