"""DAgger: distil an expert (the ONNX teacher, or the low-speed expert built on it) into the
project's MLP.

Each iteration rolls out a mixture of the student and the expert (per control step the
expert's action is executed with probability beta, which decays to 0), labels every visited
state with the expert's action for the clean state at the moment the action takes effect
(sensor noise and latency are the student's problem, not the expert's), aggregates the data
and refits the student on all of it.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from petcat_skills.walk.env import Expert, WalkEnv, WalkEnvConfig
from petcat_skills.walk.network import WalkPolicy


@dataclass
class DaggerConfig:
    iterations: int = 10
    """DAgger iterations (collect, aggregate, refit)"""
    steps_per_iteration: int = 20_000
    """control steps collected per iteration"""
    updates_per_iteration: int = 600
    """minibatch gradient steps on the aggregate dataset per iteration"""
    batch_size: int = 2048
    lr: float = 1e-3
    lr_final: float = 2e-4
    beta0: float = 1.0
    """probability of executing the expert's action in iteration 0"""
    beta_decay: float = 0.4
    """beta_i = beta0 * beta_decay**i, and 0 from ``beta_zero_after`` on"""
    beta_zero_after: int = 4
    episode_seconds: float = 10.0
    seed: int = 0
    env: WalkEnvConfig = field(default_factory=WalkEnvConfig)


class ReplayDataset:
    """Growing (obs, expert action) arrays."""

    def __init__(self) -> None:
        self.obs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []

    def add(self, obs: np.ndarray, actions: np.ndarray) -> None:
        self.obs.append(obs.astype(np.float32))
        self.actions.append(actions.astype(np.float32))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.concatenate(self.obs), np.concatenate(self.actions)

    def __len__(self) -> int:
        return sum(len(o) for o in self.obs)


class Dagger:
    """The DAgger loop with resumable state (student, optimiser, dataset, history)."""

    def __init__(self, config: DaggerConfig, expert: Expert, student: WalkPolicy) -> None:
        self.config = config
        self.expert = expert
        self.student = student
        self.optimizer = torch.optim.Adam(self.student.parameters(), lr=config.lr)
        env_cfg = dataclasses.replace(config.env, episode_seconds=config.episode_seconds)
        self.env = WalkEnv(env_cfg, seed=config.seed)
        self.rng = np.random.default_rng(config.seed + 1)
        self.data = ReplayDataset()
        self.iteration = 0
        self.history: list[dict] = []
        self.wall_time = 0.0
        self._normalised = False

    def beta(self, i: int) -> float:
        c = self.config
        return 0.0 if i >= c.beta_zero_after else c.beta0 * c.beta_decay**i

    # ------------------------------------------------------------------ collection
    def collect(self, beta: float) -> dict:
        """Roll out for ``steps_per_iteration`` steps; return on-policy statistics."""
        env, cfg = self.env, self.config
        n = cfg.steps_per_iteration
        obs_buf = np.zeros((n, env.observation_space.shape[0]), np.float32)
        act_buf = np.zeros((n, 12), np.float32)
        falls = episodes = 0
        own_err, own_steps, disagreement = 0.0, 0, 0.0
        obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
        self.student.eval()
        student = torch.jit.script(self.student)
        for k in tqdm(range(n), desc=f"dagger {self.iteration} collect", leave=False,
                      mininterval=2.0):
            with torch.no_grad():
                student_action = student(torch.from_numpy(obs)[None])[0].numpy()
            follow = bool(self.rng.uniform() < beta)
            next_obs, _, fell, truncated, info = env.step(
                student_action, expert=self.expert, follow_expert=follow)
            obs_buf[k], act_buf[k] = obs, info["expert_action"]
            disagreement += float(np.mean((student_action - info["expert_action"]) ** 2))
            if not follow:
                err = info["velocity"] - info["command"]
                own_err += float(np.sum(err[:2] ** 2))
                own_steps += 1
            obs = next_obs
            if fell or truncated:
                falls += int(fell)
                episodes += 1
                obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
        self.data.add(obs_buf, act_buf)
        return {
            "beta": beta,
            "falls": falls,
            "episodes": episodes,
            "student_linear_rmse": float(np.sqrt(own_err / own_steps)) if own_steps else None,
            "action_disagreement": disagreement / n,
        }

    # ------------------------------------------------------------------ fitting
    def fit(self) -> float:
        cfg = self.config
        obs, actions = self.data.arrays()
        act_t = torch.from_numpy(actions)
        with torch.no_grad():
            x_t, alpha_t = self.student.gait_inputs(torch.from_numpy(obs))
        if not self._normalised:
            self.student.set_normalization(x_t.mean(0), x_t.std(0))
            self._normalised = True
        frac = self.iteration / max(cfg.iterations - 1, 1)
        lr = cfg.lr * (cfg.lr_final / cfg.lr) ** frac
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.student.train()
        gen = torch.Generator().manual_seed(cfg.seed + self.iteration)
        losses = []
        for _ in range(cfg.updates_per_iteration):
            idx = torch.randint(len(x_t), (cfg.batch_size,), generator=gen)
            # the error of the executed action: alpha * gait action vs the expert's
            pred = alpha_t[idx] * self.student.gait_mean(x_t[idx])
            loss = torch.mean((pred - act_t[idx]) ** 2)
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            losses.append(loss.item())
        self.student.eval()
        return float(np.mean(losses[-50:]))

    def run_iteration(self) -> dict:
        t0 = time.perf_counter()
        stats = self.collect(self.beta(self.iteration))
        stats["bc_loss"] = self.fit()
        stats["iteration"] = self.iteration
        stats["samples"] = len(self.data)
        stats["seconds"] = time.perf_counter() - t0
        self.wall_time += stats["seconds"]
        stats["wall_time"] = self.wall_time
        self.history.append(stats)
        self.iteration += 1
        return stats

    def done(self) -> bool:
        return self.iteration >= self.config.iterations

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: pathlib.Path) -> None:
        obs, actions = self.data.arrays() if len(self.data) else (np.zeros(0), np.zeros(0))
        np.savez(path.with_suffix(".data.npz"), obs=obs, actions=actions)
        torch.save({
            "student": self.student.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "iteration": self.iteration,
            "history": self.history,
            "wall_time": self.wall_time,
            "rng": self.rng.bit_generator.state,
            "normalised": self._normalised,
        }, path)

    def load(self, path: pathlib.Path) -> None:
        ckpt = torch.load(path, weights_only=False)
        self.student.load_state_dict(ckpt["student"])
        self.optimizer.load_state_dict(ckpt["optimizer"])
        self.iteration = ckpt["iteration"]
        self.history = ckpt["history"]
        self.wall_time = ckpt["wall_time"]
        self.rng.bit_generator.state = ckpt["rng"]
        self._normalised = ckpt["normalised"]
        data = np.load(path.with_suffix(".data.npz"))
        self.data = ReplayDataset()
        if data["obs"].size:
            self.data.add(data["obs"], data["actions"])

    def history_json(self) -> str:
        return json.dumps(self.history, indent=1)
