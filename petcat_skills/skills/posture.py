"""The cat postures ``sit``, ``groom`` and ``eat``: a scripted ramp into a pose, then a
keyframe loop (a paw licked, lapping at the bowl) for as long as the skill runs.

Like ``lie_belly`` the ramp starts at the measured joint angles, so a posture can be entered
from standing, crouching or lying; the poses and their measured trunk attitude are in
``petcat_skills.keyframes``.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_skills import keyframes
from petcat_skills.skills.base import PoseRamp, Skill, SkillContext


class PostureSkill(Skill):
    """Ramp to ``frames.pose``, then loop ``frames.cycle``."""

    def __init__(self, name: str, frames: keyframes.PostureKeyframes) -> None:
        super().__init__()
        self.name = name
        self.frames = frames
        self._ramp: PoseRamp | None = None
        self._segments: list[PoseRamp] = []
        self._cycle_ticks = sum(ticks for _, ticks in frames.cycle)

    def _on_activate(self, state: RobotState) -> None:
        f = self.frames
        self._ramp = PoseRamp(state.joints.position, np.asarray(f.pose), f.ramp_ticks, f.kp,
                              f.kd)
        previous = np.asarray(f.pose)
        self._segments = []
        for pose, ticks in f.cycle:
            self._segments.append(PoseRamp(previous, np.asarray(pose), ticks, f.kp, f.kd))
            previous = np.asarray(pose)

    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand:
        assert self._ramp is not None, "activate() before step()"
        f = self.frames
        settled = f.ramp_ticks + f.settle_ticks
        self._progress = min(1.0, (self.ticks + 1) / settled)
        self._done = self.ticks + 1 >= settled
        if self.ticks < f.ramp_ticks or not self._segments:
            return self._ramp.command(self.ticks)
        tick = (self.ticks - f.ramp_ticks) % self._cycle_ticks
        for segment, (_, ticks) in zip(self._segments, f.cycle, strict=True):
            if tick < ticks:
                return segment.command(tick)
            tick -= ticks
        raise AssertionError("unreachable: tick is inside the cycle")


def sit() -> PostureSkill:
    return PostureSkill("sit", keyframes.SIT)


def groom() -> PostureSkill:
    return PostureSkill("groom", keyframes.GROOM)


def eat() -> PostureSkill:
    return PostureSkill("eat", keyframes.EAT)
