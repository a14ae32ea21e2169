"""Gymnasium ids of the skill training envs: ``petcat/Walk-v0`` (``WalkEnv``) and
``petcat/Crouch-v0`` (``CrouchEnv``), registered when this module is imported::

    import gymnasium as gym
    import petcat_skills.gym_envs  # noqa: F401  (registers the ids)
    env = gym.make("petcat/Walk-v0", render_mode="rgb_array")
    # or in one go, without the import:
    env = gym.make("petcat_skills.gym_envs:petcat/Crouch-v0")

Keyword arguments of ``gym.make`` go to the env (``config=``, ``seed=``, ``render_mode=``).
The envs end their own episodes (``episode_seconds`` of their config), so the ids carry no
``max_episode_steps``. ``import petcat_skills`` alone registers nothing: the skill executor
node imports that package on the robot, where gymnasium has no business loading.
(gymnasium >= 1.0 no longer reads a ``gymnasium.envs`` entry-point group, so an import is
the way in.) ``petcat_brain.gym_envs`` registers these and ``petcat/Brain-v0``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from petcat_skills.walk.env import WalkEnv

WALK_ID = "petcat/Walk-v0"
CROUCH_ID = "petcat/Crouch-v0"
ENTRY_POINTS = {
    WALK_ID: "petcat_skills.gym_envs:GymWalkEnv",
    CROUCH_ID: "petcat_skills.crouch.env:CrouchEnv",
}


class GymWalkEnv(WalkEnv):
    """``WalkEnv`` whose step info holds numbers and arrays only: without
    ``info["label_state"]``, the ``RobotState`` the distillation's expert labels (tools
    that compare or log infos, gymnasium's ``check_env`` among them, cannot compare it).
    The training code uses ``WalkEnv`` itself."""

    def step(self, action: np.ndarray, *args: Any, **kwargs: Any
             ) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = super().step(action, *args, **kwargs)
        info.pop("label_state", None)
        return obs, reward, terminated, truncated, info


def register_envs() -> None:
    """Register the skill env ids (again is a no-op, so re-imports and reloads are safe)."""
    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)


register_envs()
