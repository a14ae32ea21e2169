"""``lie_belly``: a scripted PD ramp from whatever pose it starts in to lying on the belly.

The target pose is Playground's ``pre_recovery`` keyframe (belly on the floor, legs folded
under, trunk z 0.058 m). The ramp starts at the measured joint angles, so the skill can be
entered from standing, crouching or half-way down.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_skills import keyframes
from petcat_skills.skills.base import PoseRamp, Skill, SkillContext


class LieBellySkill(Skill):
    name = "lie_belly"

    def __init__(self, frames: keyframes.LieBellyKeyframes = keyframes.LIE_BELLY) -> None:
        super().__init__()
        self.frames = frames
        self._ramp: PoseRamp | None = None

    def _on_activate(self, state: RobotState) -> None:
        f = self.frames
        self._ramp = PoseRamp(state.joints.position, np.asarray(f.pose), f.ramp_ticks, f.kp, f.kd)

    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand:
        assert self._ramp is not None, "activate() before step()"
        f = self.frames
        total = f.ramp_ticks + f.settle_ticks
        self._progress = min(1.0, (self.ticks + 1) / total)
        self._done = self.ticks + 1 >= total
        return self._ramp.command(self.ticks)
