"""PPO rollouts collected by the env processes (petcat_brain.async_rollouts): the buffer SB3
updates from is what lockstep collection would have given for the same decisions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from petcat_brain.async_rollouts import AsyncRolloutPPO, RolloutWorker, policy_payload
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_skills.sb3_training import vec_env

torch.set_num_threads(1)
N_STEPS = 8
GAMMA = 0.99


def collected(models_dir, subprocesses: bool, normalize: bool = False) -> AsyncRolloutPPO:
    """One rollout of N_STEPS decisions per env from 2 short-episode envs (no walk or crouch
    installed), collected and not yet trained on."""
    config = BrainEnvConfig(models_dir=models_dir, max_decisions=5)
    venv = vec_env(lambda rank: BrainEnv(config), 2, seed=11, subprocesses=subprocesses,
                   outer=lambda env, rank: RolloutWorker(env, sampling_seed=100 + rank))
    if normalize:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=GAMMA)
    model = AsyncRolloutPPO("MlpPolicy", venv, n_steps=N_STEPS, batch_size=8, gamma=GAMMA,
                            seed=0, device="cpu")
    _, callback = model._setup_learn(N_STEPS * 2, callback=None)
    callback.on_training_start(locals(), globals())
    assert model.collect_rollouts(venv, callback, model.rollout_buffer, N_STEPS)
    return model


@pytest.fixture(scope="module")
def rollout(tmp_path_factory):
    model = collected(tmp_path_factory.mktemp("models"), subprocesses=False)
    yield model
    model.env.close()


def test_values_and_log_probs_are_the_policys(rollout):
    buf = rollout.rollout_buffer
    obs = torch.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]))
    actions = torch.as_tensor(buf.actions.reshape(-1))
    with torch.no_grad():
        values, log_probs, _ = rollout.policy.evaluate_actions(obs, actions)
    np.testing.assert_allclose(buf.values.reshape(-1), values.numpy().reshape(-1), atol=1e-5)
    np.testing.assert_allclose(buf.log_probs.reshape(-1), log_probs.numpy(), atol=1e-5)
    assert set(np.unique(buf.actions)) <= set(range(rollout.action_space.n))


def test_episodes_start_after_dones_and_truncation_is_bootstrapped(tmp_path):
    """Episodes of 5 decisions in rollouts of 8: every env ends one inside the rollout."""
    config = BrainEnvConfig(models_dir=tmp_path, max_decisions=5)
    worker = RolloutWorker(Monitor(BrainEnv(config)), sampling_seed=3)
    model = AsyncRolloutPPO("MlpPolicy", DummyVecEnv([lambda: worker]), n_steps=N_STEPS,
                            batch_size=8, gamma=GAMMA, seed=0, device="cpu")
    worker.reset(seed=4)
    spec, weights = policy_payload(model)
    part = worker.collect(spec, weights, N_STEPS)
    assert part["dones"].tolist() == [False] * 4 + [True] + [False] * 3
    assert part["episode_starts"].tolist() == [True] + [False] * 4 + [True] + [False] * 2
    info = part["infos"][4]
    assert info["TimeLimit.truncated"] and "episode" in info
    # Monitor's episode return is the sum of the rewards the rollout recorded
    assert info["episode"]["r"] == pytest.approx(part["rewards"][:5].sum(), abs=1e-4)
    with torch.no_grad():
        terminal = model.policy.predict_values(
            model.policy.obs_to_tensor(info["terminal_observation"])[0])[0]
    assert part["terminal_values"][4] == pytest.approx(float(terminal), abs=1e-5)
    assert np.count_nonzero(part["terminal_values"]) == 1
    # the next rollout continues the episode where this one stopped
    again = worker.collect(spec, weights, 2)
    assert not again["episode_starts"][0] and again["dones"].tolist() == [False, True]


def test_subprocesses_collect_what_one_process_does(tmp_path, rollout):
    """Each process samples with its own seeded generator: the processes give the same
    buffer as one process stepping the envs in turn."""
    parallel = collected(tmp_path, subprocesses=True)
    try:
        a, b = rollout.rollout_buffer, parallel.rollout_buffer
        for field in ("observations", "actions", "rewards", "episode_starts", "values",
                      "log_probs", "returns", "advantages"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    finally:
        parallel.env.close()


class ScriptedRewards(gym.Env):
    """Replays a reward and done sequence (to run SB3's own VecNormalize on it); the
    observation is constant and not zero, so the value bootstrap of a truncation is not
    zero either."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, rewards: np.ndarray, dones: np.ndarray) -> None:
        self.rewards, self.dones, self.t = rewards, dones, 0

    def reset(self, *, seed=None, options=None):
        return np.full(1, 0.5, np.float32), {}

    def step(self, action):
        r, d = float(self.rewards[self.t]), bool(self.dones[self.t])
        self.t += 1
        return np.full(1, 0.5, np.float32), r, False, d, {}


def test_the_buffer_is_sb3s_for_the_same_rewards(tmp_path):
    """Envs whose rewards and episode ends do not depend on the actions: SB3's lockstep PPO
    and the async collector must fill the same buffer (VecNormalize's reward scaling step by
    step, the bootstrap of truncated episodes, returns and advantages)."""
    rng = np.random.default_rng(0)
    rewards = rng.normal(2.0, 1.5, size=(2, 3 * N_STEPS))
    dones = np.zeros((2, 3 * N_STEPS), bool)
    dones[0, [3, 12, 13]] = True
    dones[1, [7, 20]] = True

    def venv(async_workers: bool):
        def make(i):
            def env():
                monitored = Monitor(ScriptedRewards(rewards[i], dones[i]))
                return RolloutWorker(monitored, sampling_seed=i) if async_workers else monitored
            return env
        return VecNormalize(DummyVecEnv([make(0), make(1)]), norm_obs=False, gamma=GAMMA)

    buffers = []
    for algo, async_workers in ((PPO, False), (AsyncRolloutPPO, True)):
        model = algo("MlpPolicy", venv(async_workers), n_steps=N_STEPS, batch_size=8,
                     gamma=GAMMA, seed=0, device="cpu")
        _, callback = model._setup_learn(N_STEPS * 6, callback=None)
        callback.on_training_start(locals(), globals())
        rollouts = []
        for _ in range(3):  # the return statistics carry over from rollout to rollout
            assert model.collect_rollouts(model.env, callback, model.rollout_buffer, N_STEPS)
            b = model.rollout_buffer
            rollouts.append({f: getattr(b, f).copy() for f in
                             ("rewards", "episode_starts", "values", "returns", "advantages")})
        buffers.append(rollouts)
    for lockstep, async_ in zip(*buffers, strict=True):
        for field, value in lockstep.items():
            np.testing.assert_allclose(async_[field], value, rtol=1e-5, atol=1e-5,
                                       err_msg=field)
