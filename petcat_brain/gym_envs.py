"""Gymnasium ids of every petcat training env: ``petcat/Brain-v0`` (``BrainEnv``) here, and
``petcat/Walk-v0`` / ``petcat/Crouch-v0`` from ``petcat_skills.gym_envs``, all registered
when this module is imported::

    import gymnasium as gym
    import petcat_brain.gym_envs  # noqa: F401  (registers the three ids)
    env = gym.make("petcat/Brain-v0", render_mode="rgb_array", max_decisions=32)

Keyword arguments of ``gym.make("petcat/Brain-v0", ...)`` other than ``render_mode`` and
``config`` replace fields of ``BrainEnvConfig`` (``max_decisions``, ``icm_learning``,
``scene``...). The defaults are the training settings, including the online curiosity model
(ICM): it learns from every step, so two episodes of one seed are not reward-identical;
``icm_learning=False`` freezes it and makes a seed replay exactly (what gymnasium's
``check_env`` verifies).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym

from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_skills.gym_envs import register_envs as register_skill_envs

BRAIN_ID = "petcat/Brain-v0"


def make_brain_env(render_mode: str | None = None, config: BrainEnvConfig | None = None,
                   **overrides: Any) -> BrainEnv:
    """A ``BrainEnv`` of ``config`` (default: the training settings) with ``overrides``
    replacing its fields; what ``gym.make(BRAIN_ID, ...)`` calls."""
    cfg = dataclasses.replace(config or BrainEnvConfig(), **overrides)
    return BrainEnv(cfg, render_mode=render_mode)


def register_envs() -> None:
    """Register the brain id and the skill ids (again is a no-op)."""
    register_skill_envs()
    if BRAIN_ID not in gym.registry:
        gym.register(id=BRAIN_ID, entry_point=make_brain_env)


register_envs()
