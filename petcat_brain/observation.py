"""THE 15-dim brain observation of the paper (section 3.3), used by the node and the env.

    [0:6]   mood m (energy, alertness, sociability, curiosity, comfort, play), in [-1, 1]
    [6:8]   trunk x, y in odom, m
    [8:10]  cos(yaw), sin(yaw)
    [10]    body (trunk) height, m
    [11]    horizontal speed of the trunk in odom, m/s
    [12]    time in the current skill / TIME_IN_SKILL_SCALE, clipped to [0, 1]
    [13:15] play target x, y minus trunk x, y in odom, m; zeros when no target is seen
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from petcat_msgs_py.types import MOOD_LABELS, BaseSample, RobotState, quat_to_matrix, yaw_of

OBS_DIM = 15
#: Time-in-skill is normalised by this many seconds (the longest decision period is 4 s; a
#: skill kept across several decisions saturates at 1 after 10 s).
TIME_IN_SKILL_SCALE = 10.0

OBS_LABELS: tuple[str, ...] = (
    *(f"mood_{m}" for m in MOOD_LABELS),
    "trunk_x", "trunk_y", "cos_yaw", "sin_yaw", "body_height", "horizontal_speed",
    "time_in_skill", "play_target_dx", "play_target_dy",
)
assert len(OBS_LABELS) == OBS_DIM


@dataclass(frozen=True)
class ObservationInputs:
    """What the brain observes besides its own mood (the node fills it from topics)."""

    base: BaseSample
    """trunk pose in odom and twist in base_link (/odom)"""
    time_in_skill: float
    """seconds since /petcat/active_skill last changed"""
    play_target: np.ndarray | None = None
    """play target position in odom (x, y[, z]), None when none is seen"""
    person: np.ndarray | None = None
    """a person's position in odom (/petcat/person), None when none is known; steers walk
    goals (``Personality.approach_person``), not part of the observation"""

    @classmethod
    def from_state(
        cls, state: RobotState, time_in_skill: float, play_target: np.ndarray | None = None
    ) -> ObservationInputs:
        return cls(base=state.base, time_in_skill=time_in_skill, play_target=play_target)


def horizontal_speed(base: BaseSample) -> float:
    """Speed of the trunk in the odom xy plane (the twist is in base_link)."""
    v_world = quat_to_matrix(base.orientation) @ np.asarray(base.linear_velocity, dtype=float)
    return float(np.hypot(v_world[0], v_world[1]))


def build_brain_observation(mood_values: np.ndarray, inputs: ObservationInputs) -> np.ndarray:
    """The 15-dim float32 observation (layout in the module docstring)."""
    mood = np.clip(np.asarray(mood_values, dtype=np.float64).reshape(-1), -1.0, 1.0)
    if mood.size != len(MOOD_LABELS):
        raise ValueError(f"mood must have {len(MOOD_LABELS)} values, got {mood.size}")
    base = inputs.base
    xy = np.asarray(base.position[:2], dtype=np.float64)
    yaw = yaw_of(np.asarray(base.orientation, dtype=np.float64))
    target = np.zeros(2)
    if inputs.play_target is not None:
        target = np.asarray(inputs.play_target, dtype=np.float64)[:2] - xy
    time_in_skill = float(np.clip(inputs.time_in_skill / TIME_IN_SKILL_SCALE, 0.0, 1.0))
    obs = np.concatenate(
        [
            mood,
            xy,
            [np.cos(yaw), np.sin(yaw), float(base.position[2]), horizontal_speed(base)],
            [time_in_skill],
            target,
        ]
    ).astype(np.float32)
    if not np.all(np.isfinite(obs)):
        raise ValueError(f"brain observation is not finite: {obs.tolist()}")
    return obs
