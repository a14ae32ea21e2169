"""RL fine-tune of the distilled walk policy: PPO on the velocity-tracking reward, anchored to
the expert.

A plain PPO fine-tune of a distilled walker collapsed to standing still here (an early
experiment of this project), so this one keeps the student anchored: every update adds a
behaviour-cloning term to the expert's latency-aware labels of the very states the rollout
visited, the exploration noise is small, and the critic is warmed up on the distilled
policy's returns before the actor moves. Only the gait MLP trains; the command map (the part
that makes the policy walk slowly) and the input normalisation stay fixed.

Written as its own small PPO (CleanRL's ppo_continuous_action layout) rather than SB3's,
because SB3's PPO has no hook for an auxiliary loss on the rollout batch.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from petcat_skills.walk.env import Expert, WalkEnv, WalkEnvConfig
from petcat_skills.walk.network import OBS_SIZE, WalkPolicy, mlp


@dataclass
class FinetuneConfig:
    total_steps: int = 1_000_000
    """environment steps (all envs together)"""
    num_envs: int = 8
    """envs stepped in turn in this process; the policy runs batched over them"""
    rollout_steps: int = 128
    """steps per env per update"""
    epochs: int = 4
    minibatches: int = 4
    actor_lr: float = 2e-5
    critic_lr: float = 5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    init_log_std: float = math.log(0.05)
    """exploration noise on the action (actions are in [-1, 1])"""
    bc_coef: float = 2.0
    """weight of the behaviour-cloning anchor (MSE to the expert's labels)"""
    value_warmup_updates: int = 10
    """updates that train only the critic, on the distilled policy's rollouts"""
    max_grad_norm: float = 1.0
    episode_seconds: float = 20.0
    seed: int = 0
    env: WalkEnvConfig = field(default_factory=WalkEnvConfig)


class ActorCritic(nn.Module):
    """The walk policy as a Gaussian actor (state-independent std) plus a critic."""

    def __init__(self, policy: WalkPolicy, init_log_std: float) -> None:
        super().__init__()
        self.policy = policy
        self.log_std = nn.Parameter(torch.full((12,), init_log_std))
        self.critic = mlp((OBS_SIZE, 256, 128, 1))
        self.register_buffer("critic_mean", policy.obs_mean.clone())
        self.register_buffer("critic_std", policy.obs_std.clone())

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        x, _ = self.policy.gait_inputs(obs)
        return self.critic((x - self.critic_mean) / self.critic_std)[:, 0]

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(self.policy.mean_action(obs), self.log_std.exp())


class Finetuner:
    def __init__(self, config: FinetuneConfig, policy: WalkPolicy, expert: Expert) -> None:
        self.config = config
        c = config
        torch.manual_seed(c.seed)
        self.model = ActorCritic(policy, c.init_log_std)
        self.expert = expert
        actor_params = list(policy.net.parameters()) + [self.model.log_std]
        self.actor_opt = torch.optim.Adam(actor_params, lr=c.actor_lr)
        self.critic_opt = torch.optim.Adam(self.model.critic.parameters(), lr=c.critic_lr)
        env_cfg = dataclasses.replace(c.env, episode_seconds=c.episode_seconds)
        self.envs = [WalkEnv(env_cfg, seed=c.seed * 1000 + i) for i in range(c.num_envs)]
        self.rng = np.random.default_rng(c.seed)
        self.obs = np.stack([e.reset(seed=int(self.rng.integers(2**31)))[0] for e in self.envs])
        self.steps = 0
        self.updates = 0
        self.history: list[dict] = []
        self.wall_time = 0.0
        self._episode_return = np.zeros(c.num_envs)
        self._episode_len = np.zeros(c.num_envs, dtype=int)

    # ------------------------------------------------------------------ rollout
    def collect(self) -> dict[str, torch.Tensor | float]:
        c, n = self.config, self.config.num_envs
        t_steps = c.rollout_steps
        obs_b = np.zeros((t_steps, n, OBS_SIZE), np.float32)
        act_b = np.zeros((t_steps, n, 12), np.float32)
        logp_b = np.zeros((t_steps, n), np.float32)
        rew_b = np.zeros((t_steps, n), np.float32)
        done_b = np.zeros((t_steps, n), np.float32)
        val_b = np.zeros((t_steps, n), np.float32)
        label_b = np.zeros((t_steps, n, 12), np.float32)
        finished_returns, finished_lengths, falls = [], [], 0
        track_err, track_n = 0.0, 0
        for t in range(t_steps):
            obs_t = torch.from_numpy(self.obs)
            with torch.no_grad():
                dist = self.model.distribution(obs_t)
                action = dist.sample()
                logp = dist.log_prob(action).sum(-1)
                value = self.model.value(obs_t)
            obs_b[t], act_b[t] = self.obs, action.numpy()
            logp_b[t], val_b[t] = logp.numpy(), value.numpy()
            for i, env in enumerate(self.envs):
                next_obs, reward, fell, truncated, info = env.step(action[i].numpy(),
                                                                   expert=self.expert)
                label_b[t, i] = info["expert_action"]
                rew_b[t, i] = reward
                err = info["velocity"] - info["command"]
                track_err += float(np.sum(err[:2] ** 2))
                track_n += 1
                self._episode_return[i] += reward
                self._episode_len[i] += 1
                if fell or truncated:
                    # a time limit is not a terminal state: bootstrap it with the value
                    if truncated and not fell:
                        with torch.no_grad():
                            rew_b[t, i] += c.gamma * float(
                                self.model.value(torch.from_numpy(next_obs)[None])[0])
                    done_b[t, i] = 1.0
                    falls += int(fell)
                    finished_returns.append(self._episode_return[i])
                    finished_lengths.append(self._episode_len[i])
                    self._episode_return[i] = 0.0
                    self._episode_len[i] = 0
                    next_obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
                self.obs[i] = next_obs
        with torch.no_grad():
            last_value = self.model.value(torch.from_numpy(self.obs)).numpy()
        adv = np.zeros_like(rew_b)
        gae = np.zeros(n, np.float32)
        for t in reversed(range(t_steps)):
            next_value = last_value if t == t_steps - 1 else val_b[t + 1]
            nonterminal = 1.0 - done_b[t]
            delta = rew_b[t] + c.gamma * next_value * nonterminal - val_b[t]
            gae = delta + c.gamma * c.gae_lambda * nonterminal * gae
            adv[t] = gae
        self.steps += t_steps * n
        flat = lambda a: torch.from_numpy(a.reshape(t_steps * n, *a.shape[2:]))  # noqa: E731
        return {
            "obs": flat(obs_b), "actions": flat(act_b), "logp": flat(logp_b),
            "advantages": flat(adv), "returns": flat(adv + val_b), "labels": flat(label_b),
            "episode_return": float(np.mean(finished_returns)) if finished_returns else math.nan,
            "episode_length": float(np.mean(finished_lengths)) if finished_lengths else math.nan,
            "episodes": len(finished_returns),
            "falls": falls,
            "linear_rmse": math.sqrt(track_err / max(track_n, 1)),
        }

    # ------------------------------------------------------------------ update
    def update(self, batch: dict) -> dict[str, float]:
        c = self.config
        warmup = self.updates < c.value_warmup_updates
        n = batch["obs"].shape[0]
        mb = n // c.minibatches
        gen = torch.Generator().manual_seed(c.seed * 7919 + self.updates)
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "bc_loss": 0.0, "kl": 0.0,
                 "clip_frac": 0.0}
        count = 0
        for _ in range(c.epochs):
            perm = torch.randperm(n, generator=gen)
            for start in range(0, n, mb):
                idx = perm[start:start + mb]
                obs = batch["obs"][idx]
                value_loss = 0.5 * torch.mean((self.model.value(obs) - batch["returns"][idx]) ** 2)
                self.critic_opt.zero_grad()
                value_loss.backward()
                nn.utils.clip_grad_norm_(self.model.critic.parameters(), c.max_grad_norm)
                self.critic_opt.step()
                stats["value_loss"] += value_loss.item()
                if not warmup:
                    dist = self.model.distribution(obs)
                    logp = dist.log_prob(batch["actions"][idx]).sum(-1)
                    ratio = torch.exp(logp - batch["logp"][idx])
                    adv = batch["advantages"][idx]
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                    policy_loss = -torch.min(
                        ratio * adv, torch.clamp(ratio, 1 - c.clip, 1 + c.clip) * adv).mean()
                    bc_loss = torch.mean((dist.mean - batch["labels"][idx]) ** 2)
                    loss = policy_loss + c.bc_coef * bc_loss
                    self.actor_opt.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(
                        [p for g in self.actor_opt.param_groups for p in g["params"]],
                        c.max_grad_norm)
                    self.actor_opt.step()
                    with torch.no_grad():
                        stats["kl"] += float(((ratio - 1) - torch.log(ratio)).mean())
                        stats["clip_frac"] += float(((ratio - 1).abs() > c.clip).float().mean())
                    stats["policy_loss"] += policy_loss.item()
                    stats["bc_loss"] += bc_loss.item()
                count += 1
        self.updates += 1
        out = {k: v / count for k, v in stats.items()}
        out["warmup"] = float(warmup)
        out["std"] = float(self.model.log_std.exp().mean().detach())
        return out

    def run_update(self) -> dict:
        t0 = time.perf_counter()
        batch = self.collect()
        stats = self.update(batch)
        for k in ("episode_return", "episode_length", "episodes", "falls", "linear_rmse"):
            stats[k] = batch[k]
        stats["steps"] = self.steps
        stats["update"] = self.updates
        self.wall_time += time.perf_counter() - t0
        stats["wall_time"] = self.wall_time
        self.history.append(stats)
        return stats

    def done(self) -> bool:
        return self.steps >= self.config.total_steps

    def train(self, checkpoint: pathlib.Path | None = None, every: int = 10) -> None:
        bar = tqdm(total=self.config.total_steps, initial=self.steps, desc="finetune",
                   mininterval=5.0)
        while not self.done():
            before = self.steps
            s = self.run_update()
            bar.update(self.steps - before)
            bar.set_postfix(ret=f"{s['episode_return']:.2f}", rmse=f"{s['linear_rmse']:.3f}",
                            falls=s["falls"], bc=f"{s['bc_loss']:.4f}")
            if checkpoint is not None and self.updates % every == 0:
                self.save(checkpoint)
        bar.close()
        if checkpoint is not None:
            self.save(checkpoint)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: pathlib.Path) -> None:
        torch.save({
            "model": self.model.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "steps": self.steps, "updates": self.updates,
            "history": self.history, "wall_time": self.wall_time,
            "rng": self.rng.bit_generator.state,
        }, path)

    def load(self, path: pathlib.Path) -> None:
        ckpt = torch.load(path, weights_only=False)
        self.model.load_state_dict(ckpt["model"])
        self.actor_opt.load_state_dict(ckpt["actor_opt"])
        self.critic_opt.load_state_dict(ckpt["critic_opt"])
        self.steps, self.updates = ckpt["steps"], ckpt["updates"]
        self.history, self.wall_time = ckpt["history"], ckpt["wall_time"]
        self.rng.bit_generator.state = ckpt["rng"]
