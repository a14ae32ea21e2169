"""Learned skills (``walk``, ``crouch``) as ``Skill``s: a verified TorchScript policy
(``petcat_skills.policy``) fed by the one shared observation function.

Each tick the skill turns the brain's request (goal, mode) or the user's ``/cmd_vel`` into
the policy's command vector, by the names in the policy's metadata, clipped to the ranges
the policy was trained on. The goal-following and per-mode numbers here are a first
version; the walk and crouch issues own and tune them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.errors import NonFiniteError
from petcat_msgs_py.types import Mode, MotorCommand, RobotState, yaw_of
from petcat_skills.observation import build_observation
from petcat_skills.policy import LoadedPolicy
from petcat_skills.skills.base import Skill, SkillContext

#: A /cmd_vel younger than this overrides the goal (manual driving).
CMD_VEL_TIMEOUT = 0.5
#: Within this distance (m) of the goal, walk stands still. Smaller than the 0.15 m the walk
#: issue asks for: stopping takes a few centimetres (measured 0.00-0.02 m overshoot).
GOAL_TOLERANCE = 0.08
#: Walking speed (m/s) toward a goal, by mode.
WALK_SPEED = {Mode.STALKING: 0.2, Mode.OBSERVING: 0.3, Mode.EXPLORING: 0.5,
              Mode.PLAYING: 1.0, Mode.RESTING: 0.3, Mode.GROOMING: 0.3}
#: Crouch trunk height (m), by mode.
CROUCH_HEIGHT = {Mode.RESTING: 0.14, Mode.STALKING: 0.16, Mode.OBSERVING: 0.20,
                 Mode.EXPLORING: 0.20, Mode.PLAYING: 0.18, Mode.GROOMING: 0.16}
#: Heading error (rad) beyond which walk turns on the spot before moving.
TURN_IN_PLACE = math.pi / 3

CommandFn = Callable[[RobotState, SkillContext], Mapping[str, float]]


def walk_command(state: RobotState, context: SkillContext) -> dict[str, float]:
    """(vx, vy, wz): a fresh /cmd_vel, else turn toward and approach the goal, else stand."""
    if context.cmd_vel is not None and context.cmd_vel_age < CMD_VEL_TIMEOUT:
        vx, vy, wz = (float(v) for v in context.cmd_vel)
        return {"vx": vx, "vy": vy, "wz": wz}
    if context.goal_xy is None:
        return {"vx": 0.0, "vy": 0.0, "wz": 0.0}
    delta = np.asarray(context.goal_xy, dtype=np.float64) - state.base.position[:2]
    distance = float(np.hypot(*delta))
    if distance < GOAL_TOLERANCE:
        return {"vx": 0.0, "vy": 0.0, "wz": 0.0}
    heading = math.atan2(delta[1], delta[0]) - yaw_of(state.base.orientation)
    heading = math.atan2(math.sin(heading), math.cos(heading))
    wz = float(np.clip(2.0 * heading, -1.0, 1.0))
    speed = WALK_SPEED.get(context.mode, 0.3)
    vx = 0.0 if abs(heading) > TURN_IN_PLACE else speed * math.cos(heading)
    return {"vx": min(vx, distance), "vy": 0.0, "wz": wz}


def crouch_command(state: RobotState, context: SkillContext) -> dict[str, float]:
    return {"height": CROUCH_HEIGHT.get(context.mode, 0.18)}


DEFAULT_COMMANDS: dict[str, CommandFn] = {"walk": walk_command, "crouch": crouch_command}


class PolicySkill(Skill):
    """A learned skill driven by a ``LoadedPolicy``."""

    def __init__(self, name: str, policy: LoadedPolicy, command_fn: CommandFn | None = None,
                 estimated_velocity: bool = False):
        super().__init__()
        self.name = name
        self.policy = policy
        #: observe the context's estimated velocity (when it has one) instead of the twist
        self.estimated_velocity = estimated_velocity
        self.command_fn = command_fn or DEFAULT_COMMANDS.get(name, lambda s, c: {})
        self.last_action = np.zeros(robot.NUM_JOINTS)

    def command_vector(self, values: Mapping[str, float]) -> np.ndarray:
        """The policy's command, in its metadata's order; unnamed entries at mid-range."""
        p = self.policy
        names = p.metadata.command_names
        mid = (p.command_low + p.command_high) / 2
        vec = np.array([float(values.get(n, mid[i])) for i, n in enumerate(names)])
        return np.clip(vec, p.command_low, p.command_high)

    def _on_activate(self, state: RobotState) -> None:
        self.last_action = np.zeros(robot.NUM_JOINTS)
        self._progress = 1.0
        self._done = True

    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand:
        command = self.command_vector(self.command_fn(state, context))
        velocity = context.imu_velocity if self.estimated_velocity else None
        obs = build_observation(state, self.last_action, command, self.policy.default_pose,
                                imu_velocity=velocity)
        action = self.policy.act(obs)
        if not np.all(np.isfinite(action)):
            raise NonFiniteError(f"{self.name} policy ({self.policy.source}) returned a "
                                 "non-finite action; check the model file")
        self.last_action = action
        return self.policy.actions.command(action)
