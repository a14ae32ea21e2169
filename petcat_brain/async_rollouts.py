"""PPO whose rollouts are collected by the env processes themselves, not in lockstep.

SB3's PPO steps all envs together: every decision waits for the slowest env, and a brain
decision lasts 1.5-8 s of physics depending on the personality, so with two envs on two
cores one core idles for a good part of every step (``scripts/bench_brain_env.py
--collectors lockstep`` measures it). Here each env process holds a copy of the policy with
the current weights and plays its ``n_steps`` decisions on its own; the learner waits once
per rollout, not once per decision, then fills SB3's rollout buffer and updates as SB3 does.

What stays the same as SB3's ``collect_rollouts``: on-policy data (the weights never change
during a rollout), the values and log-probabilities the behaviour policy gave, the value
bootstrap of episodes cut by the time limit, VecNormalize's reward scaling applied step by
step in time order, and the callback called once per vector step with that step's infos.
What differs: the actions are sampled by each process's own torch generator (seeded by
rank), so a run is reproducible but not the same draw as a lockstep run.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize


def _no_learning(_progress_remaining: float) -> float:
    """The learning-rate schedule of a worker's policy copy (it never trains)."""
    return 0.0


def policy_payload(model: PPO) -> tuple[dict, dict]:
    """What ``RolloutWorker.collect`` needs of ``model``'s policy: how to build a copy, and
    its current weights (numpy, not tensors: a tensor sent through a pipe goes by shared
    memory)."""
    spec = {"policy_class": model.policy_class, "observation_space": model.observation_space,
            "action_space": model.action_space, "policy_kwargs": model.policy_kwargs}
    weights = {k: v.detach().numpy().copy() for k, v in model.policy.state_dict().items()}
    return spec, weights


class RolloutWorker(gym.Wrapper):
    """The outermost wrapper of one training env: plays whole rollouts with a policy copy.

    SB3's SubprocVecEnv reaches ``collect`` through ``env_method``, which sends the call to
    every process before waiting for any, so the envs play their rollouts in parallel.
    """

    def __init__(self, env: gym.Env, sampling_seed: int) -> None:
        super().__init__(env)
        self._sampling = torch.Generator().manual_seed(int(sampling_seed))
        self._policy: Any = None
        self._obs: np.ndarray | None = None
        self._episode_start = True

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kwargs)
        self._obs, self._episode_start = obs, True
        return obs, info

    def _policy_copy(self, spec: dict, weights: dict) -> Any:
        if self._policy is None:
            self._policy = spec["policy_class"](spec["observation_space"],
                                                spec["action_space"], _no_learning,
                                                **spec["policy_kwargs"])
            self._policy.set_training_mode(False)
        self._policy.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()})
        return self._policy

    def collect(self, spec: dict, weights: dict, n_steps: int) -> dict[str, Any]:
        """Play ``n_steps`` decisions from where the last rollout (or reset) left off."""
        if self._obs is None:
            raise RuntimeError("collect before reset: the vec env must be reset first")
        policy = self._policy_copy(spec, weights)
        obs_size = int(np.prod(self.observation_space.shape))
        out = {"obs": np.zeros((n_steps, obs_size), np.float32),
               "actions": np.zeros(n_steps, np.int64),
               "rewards": np.zeros(n_steps, np.float32),
               "episode_starts": np.zeros(n_steps, bool),
               "values": np.zeros(n_steps, np.float32),
               "log_probs": np.zeros(n_steps, np.float32),
               "dones": np.zeros(n_steps, bool),
               "terminal_values": np.zeros(n_steps, np.float32),
               "infos": []}
        for t in range(n_steps):
            obs = self._obs
            with torch.no_grad():
                action, value, log_prob = self._act(policy, obs)
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            done = terminated or truncated
            # the same info keys SB3's vec envs add
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = next_obs
                if info["TimeLimit.truncated"]:
                    with torch.no_grad():
                        out["terminal_values"][t] = float(policy.predict_values(
                            policy.obs_to_tensor(next_obs)[0])[0])
                next_obs, _ = self.env.reset()
            out["obs"][t] = obs.reshape(-1)
            out["actions"][t] = action
            out["rewards"][t] = reward
            out["episode_starts"][t] = self._episode_start
            out["values"][t] = value
            out["log_probs"][t] = log_prob
            out["dones"][t] = done
            out["infos"].append(info)
            self._obs, self._episode_start = next_obs, done
        with torch.no_grad():
            out["last_value"] = float(policy.predict_values(
                policy.obs_to_tensor(self._obs)[0])[0])
        return out

    def _act(self, policy: Any, obs: np.ndarray) -> tuple[int, float, float]:
        tensor = policy.obs_to_tensor(obs)[0]
        distribution = policy.get_distribution(tensor)
        logits = distribution.distribution.logits
        action = torch.multinomial(logits.softmax(-1), 1, generator=self._sampling)[:, 0]
        value = policy.predict_values(tensor)
        return (int(action[0]), float(value[0, 0]),
                float(distribution.log_prob(action)[0]))


class AsyncRolloutPPO(PPO):
    """SB3 PPO with ``collect_rollouts`` replaced: each env process plays its own rollout
    (``RolloutWorker.collect``); the update (``train``) is SB3's. Needs a vec env whose envs
    are ``RolloutWorker``s, optionally inside a reward-only VecNormalize."""

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: Any,
                         n_rollout_steps: int) -> bool:
        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        spec, weights = policy_payload(self)
        parts = env.env_method("collect", spec, weights, n_rollout_steps)
        stacked = {k: np.stack([p[k] for p in parts], axis=1)
                   for k in ("obs", "actions", "rewards", "episode_starts", "values",
                             "log_probs", "dones", "terminal_values")}
        normalize = env if isinstance(env, VecNormalize) and env.norm_reward else None
        for t in range(n_rollout_steps):
            rewards = stacked["rewards"][t].astype(np.float32)
            dones = stacked["dones"][t]
            infos = [p["infos"][t] for p in parts]
            if normalize is not None and normalize.training:
                # VecNormalize.step_wait, in the order the steps happened
                normalize.returns = normalize.returns * normalize.gamma + rewards
                normalize.ret_rms.update(normalize.returns)
                rewards = normalize.normalize_reward(rewards)
                normalize.returns[dones] = 0
            self.num_timesteps += env.num_envs
            callback.update_locals({"infos": infos, "dones": dones, "rewards": rewards})
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            rewards = rewards + self.gamma * stacked["terminal_values"][t]
            rollout_buffer.add(stacked["obs"][t], stacked["actions"][t].reshape(-1, 1),
                               rewards, stacked["episode_starts"][t],
                               torch.as_tensor(stacked["values"][t]),
                               torch.as_tensor(stacked["log_probs"][t]))
        last_values = torch.as_tensor(np.array([p["last_value"] for p in parts],
                                               dtype=np.float32))
        rollout_buffer.compute_returns_and_advantage(last_values=last_values,
                                                     dones=stacked["dones"][-1])
        self._last_episode_starts = stacked["dones"][-1]
        callback.update_locals({"infos": infos, "dones": stacked["dones"][-1]})
        callback.on_rollout_end()
        return True
