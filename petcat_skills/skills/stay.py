"""``stay``: freeze the joint configuration captured at activation.

The captured angles are clipped into the Go1's command range first: lying, the trunk's
weight folds the calves past the -2.721 rad a Go1 may be sent, and stay then holds them at
the limit (they move back ~0.06 rad as it starts).

A plain PD on the captured angles sags under load by tau / kp (about 0.08 rad at the knee
of a standing Go1 with kp 80), so the skill also feeds forward the joint torques measured
at activation: the load that was holding the pose keeps holding it, and the PD only has to
reject disturbances. Torques are clipped to the motor limits.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_skills import keyframes
from petcat_skills.skills.base import Skill, SkillContext, clip_to_go1_range


class StaySkill(Skill):
    name = "stay"

    def __init__(self, gains: keyframes.StayGains = keyframes.STAY) -> None:
        super().__init__()
        self.gains = gains
        self.pose = robot.HOME_POSE.copy()
        self.hold_torque = np.zeros(robot.NUM_JOINTS)

    def _on_activate(self, state: RobotState) -> None:
        self.pose = clip_to_go1_range(state.joints.position.copy())
        self.hold_torque = np.clip(
            np.nan_to_num(state.joints.effort), -robot.EFFORT_LIMIT, robot.EFFORT_LIMIT
        )
        self._progress = 1.0
        self._done = True

    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand:
        return MotorCommand.create(
            q=self.pose, kp=self.gains.kp, kd=self.gains.kd, tau=self.hold_torque
        )
