"""The brain's gym env on physics + skills, its training, evaluation and rollout measurements."""

from __future__ import annotations

import functools
import importlib.util
import json
import math
import pathlib
import shutil
from dataclasses import replace

import numpy as np
import pytest
import torch

from petcat_brain import posture, rollout
from petcat_brain.attractor import MODES, Outcome
from petcat_brain.brain_core import BrainConfig, RandomPolicy, load_policy
from petcat_brain.decision import PERIOD_HIGH_S, PERIOD_LOW_S
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_brain.installed import installed_skills, mask_uninstalled
from petcat_brain.mood import reward_weights_of
from petcat_brain.observation import OBS_DIM, ObservationInputs, build_brain_observation
from petcat_brain.rewards import HOLD_BONUS
from petcat_msgs_py import robot
from petcat_msgs_py.types import BRAIN_SKILLS, Mode, SkillId
from petcat_runtime import manifest
from petcat_sim.ball import BallRolls

torch.set_num_threads(1)
TICK = robot.CONTROL_DT
SCRIPTED = frozenset({SkillId.HOLD, SkillId.STAY, SkillId.LIE_BELLY})


class Always:
    """A policy that always proposes one skill."""

    def __init__(self, skill: SkillId, seed: int = 0) -> None:
        self.skill = int(skill)
        self.name = f"always-{SkillId(skill).skill_name}"

    def act(self, obs: np.ndarray) -> int:
        return self.skill


def short_env(tmp_path, **kw) -> BrainEnv:
    """An env whose models dir is empty: walk and crouch are not installed."""
    return BrainEnv(BrainEnvConfig(models_dir=tmp_path, **{"max_decisions": 6, **kw}))


def export_standing_walk(models_dir) -> None:
    """A verified walk.pt whose actions are zero: it holds the default pose (stands)."""
    from petcat_skills.policy import PolicyMetadata, export_policy

    class Zero(torch.nn.Module):
        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return obs[:, :12] * 0.0

    meta = PolicyMetadata(skill="walk", command_names=["vx", "vy", "wz"],
                          command_low=[-1, -1, -1], command_high=[1, 1, 1])
    export_policy(Zero(), meta, models_dir / "walk.pt")
    manifest.record("walk.pt", {"command": "test"}, models_dir=models_dir)
    # walk ships with the velocity estimator it observes
    shutil.copyfile(manifest.MODELS_DIR / "velocity_estimator.pt",
                    models_dir / "velocity_estimator.pt")
    manifest.record("velocity_estimator.pt", {"command": "test"}, models_dir=models_dir)


# --------------------------------------------------------------------------- gym API


@pytest.mark.filterwarnings("ignore:.*infinity:UserWarning")  # positions are unbounded
def test_gym_api(tmp_path):
    from gymnasium.utils.env_checker import check_env

    # The ICM learns across episodes, so only a frozen one makes reset(seed) repeat rewards.
    check_env(short_env(tmp_path, max_decisions=3, icm_learning=False), skip_render_check=True)
    env = short_env(tmp_path, max_decisions=3)
    obs, info = env.reset(seed=3)
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert env.action_space.n == len(BRAIN_SKILLS)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        assert not terminated
        if truncated:
            break
    assert steps == 3 and "episode_terms" in info


def test_sb3_accepts_the_env(tmp_path):
    from stable_baselines3.common.env_checker import check_env

    check_env(short_env(tmp_path, max_decisions=2, icm_learning=False), warn=True)


def test_seeded_episodes_are_reproducible(tmp_path):
    def run(seed):
        env = short_env(tmp_path, max_decisions=4)
        out = [env.reset(seed=seed)[0]]
        for a in (1, 3, 4, 0):
            obs, r, *_ = env.step(a)
            out += [obs, np.array([r])]
        return np.concatenate(out)

    a, b, c = run(5), run(5), run(6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_observation_is_the_node_observation_of_the_physics_state(tmp_path):
    env = short_env(tmp_path)
    obs, _ = env.reset(seed=1)
    for action in (3, 0, 4):
        state, ball = env.physics.state(), env.physics.ball_position()
        inputs = ObservationInputs(base=state.base,
                                   time_in_skill=env.runner.time_in_skill(env._now),
                                   play_target=ball)
        expected = build_brain_observation(env.core.mood.values, inputs)
        assert np.array_equal(obs, expected)
        np.testing.assert_allclose(obs[6:8], state.base.position[:2], atol=1e-6)
        np.testing.assert_allclose(obs[13:15], ball[:2] - state.base.position[:2], atol=1e-6)
        obs, *_ = env.step(action)


# --------------------------------------------------------------------------- period


def test_decision_period_is_uniform_1_5_to_4_s_on_the_control_grid(tmp_path):
    env = short_env(tmp_path, max_decisions=None)
    env.reset(seed=2)
    periods = [env.step(0)[4]["period"] for _ in range(40)]
    # Fired on the first 20 ms tick at or after the drawn time, like the node's timer.
    assert all(PERIOD_LOW_S - 1e-9 <= p < PERIOD_HIGH_S + TICK + 1e-9 for p in periods)
    assert min(periods) < 2.0 and max(periods) > 3.5  # spread over the range, not fixed
    assert len({round(p, 2) for p in periods}) > 20


def test_fixed_period_ablation(tmp_path):
    env = short_env(tmp_path, max_decisions=None, brain=BrainConfig(decision_period=2.0))
    env.reset(seed=2)
    periods = [env.step(0)[4]["period"] for _ in range(10)]
    assert all(abs(p - 2.0) < 1e-6 for p in periods)


# --------------------------------------------------------------------------- masks


def test_uninstalled_skills_are_masked_to_hold(tmp_path):
    assert installed_skills(tmp_path) == SCRIPTED
    assert mask_uninstalled(SkillId.WALK, SCRIPTED) is SkillId.HOLD
    assert mask_uninstalled(SkillId.CROUCH, SCRIPTED) is SkillId.HOLD
    assert mask_uninstalled(SkillId.LIE_BELLY, SCRIPTED) is SkillId.LIE_BELLY
    env = short_env(tmp_path, max_decisions=None, record=True)
    env.reset(seed=4)
    for a in [SkillId.WALK, SkillId.CROUCH] * 5:
        info = env.step(int(a))[4]
        assert info["outcome"] == "not_installed" and info["skill"] == "hold"
    assert {s for _, s in env.log.skill_switches} == {"stay"}
    assert env.warnings == []  # the executor was never asked for a missing policy
    assert env.outcomes["not_installed"] == 10


def test_a_skill_that_lands_is_used_without_code_changes(tmp_path):
    export_standing_walk(tmp_path)
    assert installed_skills(tmp_path) == SCRIPTED | {SkillId.WALK}
    env = short_env(tmp_path, max_decisions=None, record=True,
                    brain=BrainConfig(forced_mode=Mode.PLAYING))
    env.reset(seed=0)
    info = env.step(int(SkillId.WALK))[4]
    assert info["skill"] == "walk" and info["outcome"] == Outcome.PASSED.value
    assert info["active_skill"] == "walk"
    assert env.warnings == []


def test_walk_is_never_dispatched_in_resting_or_grooming(tmp_path):
    # All five skills offered (the executor then holds stay for walk and warns): the mode
    # mask alone must keep walk out of RESTING and GROOMING.
    env = short_env(tmp_path, max_decisions=None, record=True, skills=frozenset(SkillId))
    env.reset(seed=9)
    for _ in range(60):
        env.step(int(SkillId.WALK))
    by_mode = {(d["mode"], d["skill"]) for d in env.log.decisions}
    assert {m for m, _ in by_mode} >= {"RESTING", "GROOMING"}
    for mode in ("RESTING", "GROOMING"):
        assert (mode, "walk") not in by_mode
        assert (mode, "hold") in by_mode
    assert ("PLAYING", "walk") in by_mode or ("EXPLORING", "walk") in by_mode
    assert env.outcomes["hard_blocked"] > 0


def test_modes_reach_the_executor(tmp_path):
    env = short_env(tmp_path, max_decisions=None)
    env.reset(seed=1)
    for _ in range(20):
        env.step(0)
        assert env.executor.mode == env.core.mode


# --------------------------------------------------------------------------- rewards, falls


def test_reward_is_the_mood_weighted_composite_and_hold_pays_for_stillness(tmp_path):
    env = short_env(tmp_path, ball_rolls=BallRolls(interval_s=0.0))
    env.reset(seed=7)
    env.step(int(SkillId.STAY))  # settle
    mood_at_decision = env.core.mood.values.copy()
    _, reward, _, _, info = env.step(int(SkillId.STAY))
    t, w = info["terms"], reward_weights_of(mood_at_decision)
    expected = w.curiosity * t["curiosity"] + w.comfort * t["comfort"] + w.play * t["play"] \
        + t["hold"]
    assert reward == pytest.approx(expected)
    assert t["hold"] == pytest.approx(HOLD_BONUS)  # standing still, ball at rest
    assert t["play"] == 0.0 and 0.0 <= t["comfort"] <= 1.0 and t["curiosity"] > 0.0


def test_the_ball_gets_rolled_and_play_can_pay(tmp_path):
    env = short_env(tmp_path, max_decisions=None, record=True,
                    ball_rolls=BallRolls(interval_s=1.0, toward_robot=1.0))
    env.reset(seed=3)
    start = env.physics.ball_position().copy()
    plays = [env.step(0)[4]["terms"]["play"] for _ in range(12)]
    assert len(env.log.ball_rolls) >= 3
    assert np.linalg.norm(env.physics.ball_position()[:2] - start[:2]) > 0.1
    assert max(plays) > 0.0


def flip_over(env: BrainEnv) -> None:
    """Put the robot on its back where it stands, without touching the sim clock."""
    import mujoco

    ph = env.physics
    adr = ph.model.joint("base").qposadr[0]
    ph.data.qpos[adr + 2] = 0.3
    ph.data.qpos[adr + 3:adr + 7] = (0.0, 1.0, 0.0, 0.0)  # rolled 180 degrees
    mujoco.mj_forward(ph.model, ph.data)
    env.state = ph.state()


def test_no_decision_while_get_up_runs(tmp_path):
    # A 0.5 s period makes decisions fall due while get_up (about 1.4 s) is still running.
    env = short_env(tmp_path, max_decisions=None, record=True,
                    brain=BrainConfig(decision_period=0.5))
    env.reset(seed=0)
    flip_over(env)
    info = env.step(int(SkillId.STAY))[4]
    assert "get_up" in [s for _, s in env.log.skill_switches]
    assert env.log.skipped_for_get_up >= 1
    assert info["period"] >= 1.0 - 1e-9  # the step waited through skipped decisions
    assert info["active_skill"] != "get_up" and len(env.log.decisions) == 1

# --------------------------------------------------------------------------- training


def test_smoke_training_resumes_installs_and_beats_nothing_silently(tmp_path):
    from petcat_brain.train import parse_args, train

    models = tmp_path / "models"
    models.mkdir()
    args = replace(parse_args(["--smoke"]), run_dir=str(tmp_path / "run"),
                   total_timesteps=64, eval_episodes=1, episode_decisions=16)
    report = train(args)
    assert report["env_steps"] == 64
    run = tmp_path / "run"
    for name in ("episodes.csv", "ppo.csv", "learning_curve.png", "eval.json", "brain.zip",
                 "brain_icm.pt", "checkpoints/progress.json"):
        assert (run / name).exists(), name
    # The learned skills count only where their models are installed in the project.
    learned = []
    for skill in ("crouch", "walk"):
        try:
            manifest.verified_path(f"{skill}.pt")
            learned.append(skill)
        except manifest.ModelIntegrityError:
            pass
    assert report["skills_installed"] == sorted(["hold", "lie_belly", "stay", *learned])

    resumed = train(replace(args, total_timesteps=128, resume=True, install=True,
                            models_dir=str(models)))
    assert resumed["env_steps"] == 128
    assert json.loads((run / "checkpoints/progress.json").read_text())["step"] == 128
    # SB3's TensorBoard logger: one events file per run of the training, in one directory
    # (the dev extra installs tensorboard; without it the training only prints a note)
    events = sorted((run / "tensorboard").glob("events.out.tfevents.*"))
    if importlib.util.find_spec("tensorboard") is None:
        assert not events
    else:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        assert len(events) == 2, events
        tags = EventAccumulator(str(events[-1])).Reload().Tags()["scalars"]
        assert "time/fps" in tags, tags
    entry = manifest.read_manifest(models)["models"]["brain.zip"]
    assert entry["env_steps"] == 128 and entry["train_wall_s"] > 0
    assert "mean_episode_reward" in entry["eval"]["trained"]
    assert entry["trained_with_skills"] == ["hold", "lie_belly", "stay"]
    manifest.verified_path("brain_learning_curve.png", models)  # the curve is listed too
    policy, warning = load_policy("trained", models_dir=models)
    assert warning is None and policy.act(np.zeros(OBS_DIM, np.float32)) in range(5)


# --------------------------------------------------------------------------- rollouts


def test_short_rollout_measures_modes_dispatches_and_switches():
    _, m = rollout.run_rollout(RandomPolicy(0), 90.0, seed=1)
    assert m["duration_s"] == pytest.approx(90.0, abs=TICK + 1e-6)
    assert set(m["modes"]) == {mode.value for mode in MODES}
    assert sum(v["time_s"] for v in m["modes"].values()) == pytest.approx(m["duration_s"])
    for v in m["modes"].values():
        if v["mean_dwell_s"] is not None:
            assert v["mean_dwell_s"] >= 8.0 - 1e-6
    assert m["walk_decided_in_resting_or_grooming"] == 0
    assert 20 <= m["decisions"] <= 60
    lo, hi = m["decision_period_range_s"]
    assert lo >= PERIOD_LOW_S - 1e-9 and hi < PERIOD_HIGH_S + TICK + 1e-9
    total = sum(n for d in m["skill_dispatches"].values() for n in d.values())
    assert total == m["skill_switches"] > 0
    assert "RESTING" in rollout.table1(m)


def test_walks_a_personality_directs_do_not_fail_the_no_walk_check():
    from petcat_brain.personality import load_personality

    # three executor walks in RESTING/GROOMING, none of them the policy's choice
    m = {"walk_decided_in_resting_or_grooming": 0, "walk_switched_in_resting_or_grooming": 3}
    assert not rollout.checks(m, attractor=False)["no_walk_in_resting_or_grooming"]
    house_cat = load_personality("house_cat")
    assert rollout.checks(m, attractor=False, personality=house_cat)[
        "no_walk_in_resting_or_grooming"]
    m["walk_decided_in_resting_or_grooming"] = 1  # a walk the policy chose there still fails
    assert not rollout.checks(m, attractor=False, personality=house_cat)[
        "no_walk_in_resting_or_grooming"]


def test_attractor_off_rollout_has_no_modes_and_every_proposal_passes():
    _, m = rollout.run_rollout(RandomPolicy(0), 40.0, seed=1, variant=rollout.ATTRACTOR_OFF)
    assert m["modes_visited"] == 0
    assert set(m["decision_outcomes"]) <= {"ungated", "not_installed"}
    assert list(m["skill_dispatches"]) == ["none"]


def rollout_script():
    path = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "brain_rollout.py"
    spec = importlib.util.spec_from_file_location("brain_rollout", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_rollout_script_writes_json(tmp_path):
    script = rollout_script()
    out = tmp_path / "r.json"
    script.main(["--duration", "20", "--seed", "2", "--policy", "random", "--out", str(out)])
    data = json.loads(out.read_text())
    assert data["rollouts"][0]["seed"] == 2 and data["variants"] == ["full"]
    assert "checks" in data["rollouts"][0]
    assert "behaviour" not in data["rollouts"][0]  # only with --budget


def test_rollout_script_budget_prints_the_posture_budget(tmp_path, capsys):
    script = rollout_script()
    out = tmp_path / "r.json"
    script.main(["--duration", "30", "--seed", "2", "--policy", "random", "--budget",
                 "--personality", "house_cat", "--mood-zero", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "| behaviour | this cat | pet cats (Smit et al. 2024) |" in printed
    data = json.loads(out.read_text())
    assert data["variants"] == ["mood_zero"]
    behaviour = data["rollouts"][0]["behaviour"]
    assert sum(behaviour[f"{c}_pct"] for c in posture.CATEGORIES) == pytest.approx(100.0)


def test_evaluation_episodes_are_paired_and_independent_of_order(tmp_path):
    from petcat_brain.evaluate import evaluate, summarize

    env = short_env(tmp_path)
    state = env.icm_state()
    config = BrainEnvConfig(models_dir=tmp_path, max_decisions=5)
    policies = {"random": RandomPolicy, "lie": functools.partial(Always, SkillId.LIE_BELLY)}
    ab = evaluate(policies, [11, 12], config, state)
    ba = evaluate(policies, [12, 11], config, state, workers=2)
    # the ICM and the policy restart every episode: order and processes change nothing
    assert ab["lie"][0].reward == ba["lie"][1].reward
    assert ab["lie"][1].reward == ba["lie"][0].reward
    assert ab["random"][0].reward == ba["random"][1].reward
    assert ab["random"][0].behaviour == ba["random"][1].behaviour
    summary = summarize(ab)
    assert summary["lie"]["paired_diff_vs_random"]["mean"] == pytest.approx(
        np.mean([b.reward - a.reward for a, b in zip(ab["random"], ab["lie"], strict=True)]))


def test_evaluation_masks_are_the_training_skills(tmp_path):
    from petcat_brain.evaluate import trained_skills

    assert trained_skills(tmp_path) is None
    (tmp_path / "brain.zip").write_bytes(b"x")
    manifest.record("brain.zip", {"trained_with_skills": ["crouch", "hold", "lie_belly",
                                                          "stay"]}, models_dir=tmp_path)
    assert trained_skills(tmp_path) == SCRIPTED | {SkillId.CROUCH}


def test_checkpoints_are_kept_for_the_learning_curve():
    from petcat_brain.train import prunable

    paths = [pathlib.Path(f"step_{s:08d}.zip") for s in range(2048, 40_000, 2304)]
    gone = {p.name for p in prunable(paths, 15_000)}
    kept = [p.name for p in paths if p.name not in gone]
    # the first at or after 0, 15000 and 30000, and the newest three
    assert kept == ["step_00002048.zip", "step_00015872.zip", "step_00032000.zip",
                    "step_00034304.zip", "step_00036608.zip", "step_00038912.zip"]
    assert [p.name for p in paths if p.name not in {q.name for q in prunable(paths, 0)}] \
        == kept[-3:]


@pytest.mark.parametrize(("skill", "posture"), [(SkillId.LIE_BELLY, "lying_pct"),
                                                (SkillId.STAY, "standing_pct")])
def test_behaviour_is_read_from_the_robot_state(tmp_path, skill, posture):
    """A cat told to lie spends most of its episode lying by its trunk; one told to stay,
    standing; every metric is reported at the episode's end."""
    from petcat_brain.behaviour import METRICS

    env = short_env(tmp_path, max_decisions=8, record_behaviour=True,
                    brain=BrainConfig(forced_mode=Mode.RESTING))
    env.reset(seed=4)
    policy, info, done = Always(skill), {}, False
    obs = None
    while not done:
        obs, _, _, done, info = env.step(policy.act(obs))
    behaviour = info["behaviour"]
    assert set(METRICS) <= set(behaviour)
    assert behaviour[posture] > 50.0
    assert behaviour["fallen_pct"] == 0.0
    assert behaviour["mode_switches_per_min"] == 0.0  # the mode is forced


def test_the_learning_curve_evaluates_checkpoints_trained_and_random_alike(tmp_path):
    """On a smoke run: every point has both policies on the same seeds (same episode
    count, the same decisions per episode), and --install puts the PNG in the manifest."""
    from petcat_brain import learning_curve
    from petcat_brain.train import parse_args, train

    models = tmp_path / "models"
    models.mkdir()
    run = tmp_path / "run"
    train(replace(parse_args(["--smoke"]), run_dir=str(run), total_timesteps=64,
                  checkpoint_every=32, n_steps=16, eval_episodes=1, episode_decisions=6))
    assert learning_curve.main(["--run-dir", str(run), "--points", "2", "--episodes", "1",
                                "--workers", "1", "--install", "--models-dir",
                                str(models)]) == 0
    curve = json.loads((run / "learning_curve_eval.json").read_text())
    steps = [p["decisions_trained"] for p in curve["points"]]
    assert steps[0] < steps[-1] == 64
    for point in curve["points"]:
        both = point["summary"]
        assert both["trained"]["episodes"] == both["uniform-random"]["episodes"] == 1
        assert both["trained"]["steps_per_episode"] == \
            both["uniform-random"]["steps_per_episode"] == 6
    assert (run / learning_curve.CURVE_PNG).stat().st_size > 10_000
    entry = manifest.read_manifest(models)["models"][learning_curve.INSTALLED_PNG]
    assert [p["decisions_trained"] for p in entry["points"]] == steps
