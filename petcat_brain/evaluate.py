"""Mean episode reward of brain policies in the brain env, on common seeds.

Each policy plays the same episodes (same spawn, ball rolls, mood path and mode sequence
seeds) through the same masks, so the comparison is paired. Every episode starts the
curiosity model from the state training left it in; by default it then learns online from
the episode, exactly as the reward is computed in training (a frozen ICM would favour
whatever policy it was NOT fitted to: the trained policy's own transitions are the ones it
predicts best).
"""

from __future__ import annotations

import io
import pathlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from petcat_brain.behaviour import METRICS
from petcat_brain.brain_core import BrainPolicy
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_msgs_py.types import SkillId
from petcat_runtime import manifest

ICM_MODEL = "brain_icm.pt"
TERMS = ("reward", "curiosity", "comfort", "play", "hold")


@dataclass
class EpisodeResult:
    seed: int
    reward: float
    """sum of the step rewards"""
    steps: int
    terms: dict[str, float]
    """per-step means of the reward streams"""
    outcomes: dict[str, int]
    behaviour: dict[str, float] = field(default_factory=dict)
    """what the robot did (``petcat_brain.behaviour.METRICS``)"""


def run_episode(env: BrainEnv, policy: BrainPolicy, seed: int,
                icm_state: dict | None = None) -> EpisodeResult:
    """One episode; the ICM starts from ``icm_state`` when given (then learns as configured)."""
    if icm_state is not None:
        env.load_icm_state(icm_state)
    obs, _ = env.reset(seed=seed)
    env.outcomes.clear()
    total, steps, done = 0.0, 0, False
    info: dict = {}
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += reward
        steps += 1
        done = terminated or truncated
    terms = dict(info.get("episode_terms", {}))
    return EpisodeResult(seed=seed, reward=total, steps=steps, terms=terms,
                         outcomes=dict(env.outcomes), behaviour=info.get("behaviour", {}))


PolicyFactory = Callable[[int], BrainPolicy]
"""A fresh policy for an episode, seeded with the episode's seed (picklable for workers)."""


def _episode(task: tuple) -> EpisodeResult:
    make_policy, seed, config, icm_state = task
    env = BrainEnv(config)
    try:
        return run_episode(env, make_policy(seed), seed, icm_state)
    finally:
        env.close()


def _worker_init() -> None:
    torch.set_num_threads(1)


def evaluate(policies: dict[str, PolicyFactory], seeds: list[int], config: BrainEnvConfig,
             icm_state: dict | None, icm_learning: bool = True, workers: int = 1
             ) -> dict[str, list[EpisodeResult]]:
    """Every policy on every seed, each episode in a fresh env with a fresh policy seeded by
    the episode's seed (so an episode's result depends on nothing else, and ``workers``
    processes give the same numbers as one). Each episode starts its ICM from
    ``icm_state`` (the state training ended in); with ``icm_learning`` it then learns from
    that episode's transitions as in training, else it stays frozen."""
    config = replace(config, icm_learning=icm_learning, record_behaviour=True)
    tasks = [(name, (factory, s, config, icm_state))
             for name, factory in policies.items() for s in seeds]
    if workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("forkserver"),
                                 initializer=_worker_init) as pool:
            done = list(pool.map(_episode, [t for _, t in tasks]))
    else:
        done = [_episode(t) for _, t in tasks]
    results: dict[str, list[EpisodeResult]] = {name: [] for name in policies}
    for (name, _), result in zip(tasks, done, strict=True):
        results[name].append(result)
    return results


def summarize(results: dict[str, list[EpisodeResult]]) -> dict[str, dict]:
    """Mean and standard error of the episode reward and of each stream, per policy; and the
    paired difference of every policy to the first one."""
    out: dict[str, dict] = {}
    names = list(results)
    base = np.array([r.reward for r in results[names[0]]])
    for name in names:
        rs = results[name]
        rewards = np.array([r.reward for r in rs])
        entry = {
            "episodes": len(rs),
            "steps_per_episode": float(np.mean([r.steps for r in rs])),
            "mean_episode_reward": float(rewards.mean()),
            "sem_episode_reward": float(rewards.std(ddof=1) / np.sqrt(len(rs)))
            if len(rs) > 1 else 0.0,
            "per_step_means": {t: float(np.mean([r.terms.get(t, np.nan) for r in rs]))
                               for t in TERMS},
            "behaviour": {m: _mean_sem([r.behaviour.get(m) for r in rs])
                          for m in METRICS},
        }
        if name != names[0]:
            diff = rewards - base
            entry[f"paired_diff_vs_{names[0]}"] = {
                "mean": float(diff.mean()),
                "sem": float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0,
                "episodes_better": int(np.sum(diff > 0)),
            }
            entry[f"behaviour_diff_vs_{names[0]}"] = {
                m: _mean_sem([_difference(a.behaviour.get(m), b.behaviour.get(m))
                              for a, b in zip(rs, results[names[0]], strict=True)])
                for m in METRICS}
        out[name] = entry
    return out


def _difference(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def _mean_sem(values: list[float]) -> dict[str, float]:
    """Mean and standard error over the episodes where the metric exists (NaN: none)."""
    v = np.asarray([np.nan if x is None else x for x in values], dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"mean": None, "sem": None, "n": 0}
    sem = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0
    return {"mean": float(v.mean()), "sem": sem, "n": int(len(v))}


def format_behaviour_table(summary: dict[str, dict]) -> str:
    """Behaviour metrics per policy (mean +- sem over episodes) and the paired difference."""
    names = list(summary)
    diff_key = f"behaviour_diff_vs_{names[0]}"
    head = f"{'behaviour (per episode)':<26}" + "".join(f"{n:>20}" for n in names) + \
        f"{'paired diff':>22}"
    lines = [head, "-" * len(head)]
    for m in METRICS:
        row = f"{m:<26}"
        for n in names:
            b = summary[n]["behaviour"][m]
            row += (f"{b['mean']:>12.2f} +- {b['sem']:<5.2f}" if b["n"] else f"{'-':>20}")
        d = summary[names[-1]].get(diff_key, {}).get(m)
        if d is not None and d["n"]:
            row += f"{d['mean']:>+13.2f} +- {d['sem']:<5.2f}"
        lines.append(row)
    return "\n".join(lines)


def format_table(summary: dict[str, dict]) -> str:
    head = (f"{'policy':<22} {'episodes':>8} {'ep reward':>16} {'curiosity':>10} "
            f"{'comfort':>8} {'play':>8} {'hold':>7}")
    lines = [head, "-" * len(head)]
    for name, s in summary.items():
        m = s["per_step_means"]
        lines.append(
            f"{name:<22} {s['episodes']:>8} "
            f"{s['mean_episode_reward']:>9.3f} +- {s['sem_episode_reward']:<4.3f} "
            f"{m['curiosity']:>10.4f} {m['comfort']:>8.4f} {m['play']:>8.4f} {m['hold']:>7.4f}")
        for key, d in s.items():
            if key.startswith("paired_diff"):
                lines.append(f"  {key}: {d['mean']:+.3f} +- {d['sem']:.3f} "
                             f"({d['episodes_better']}/{s['episodes']} episodes better)")
    return "\n".join(lines)


def save_icm(state: dict, path: pathlib.Path) -> None:
    """ICM weights and optimiser state (tensors and numbers only: loads with weights_only)."""
    torch.save({"model": state["model"], "optimizer": state["optimizer"]}, path)


def load_icm(models_dir: pathlib.Path = manifest.MODELS_DIR) -> dict:
    """The committed curiosity model, sha256-checked (weights only, no code is unpickled)."""
    data = manifest.verified_bytes(ICM_MODEL, models_dir)  # loaded as checked
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)


def trained_skills(models_dir: pathlib.Path = manifest.MODELS_DIR) -> frozenset[SkillId] | None:
    """The skills the committed brain was trained with (its manifest entry), or None."""
    entry = manifest.read_manifest(models_dir)["models"].get("brain.zip", {})
    names = entry.get("trained_with_skills")
    if names is None:
        return None
    return frozenset(SkillId[n.upper()] for n in names)


def trained_personalities(models_dir: pathlib.Path = manifest.MODELS_DIR) -> str:
    """The personalities the committed brain was trained with ("" = paper only)."""
    entry = manifest.read_manifest(models_dir)["models"].get("brain.zip", {})
    return str(entry.get("hyperparameters", {}).get("personalities", ""))
