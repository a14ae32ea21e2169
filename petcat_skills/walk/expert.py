"""Experts the student is distilled from. An expert labels a clean ``RobotState`` (see
``petcat_skills.walk.env.Expert``); the env hands it the state at the moment the student's
action takes effect, so labels are latency-aware.

``TeacherExpert``: the ONNX teacher as it is (dead zone included).
``LowSpeedExpert``: the teacher driven through the command map (command_map.py), so it also
walks where the teacher alone stands still. It is a fixed function of (state, last action,
command), the same map the student carries, so the student can represent it exactly.
``FrozenPolicyExpert``: a frozen copy of a walk policy, the anchor of a fine-tune that starts
from the project's own walk.pt and needs no third-party file.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np

from petcat_msgs_py.types import RobotState
from petcat_skills.observation import build_observation
from petcat_skills.walk.command_map import CommandMap, shrunk_observation
from petcat_skills.walk.teacher import TeacherPolicy

if TYPE_CHECKING:
    from petcat_skills.walk.network import WalkPolicy


class TeacherExpert:
    """The teacher, fed the shared observation of the labelled state."""

    def __init__(self, teacher: TeacherPolicy) -> None:
        self.teacher = teacher

    def __call__(self, state: RobotState, last_action: np.ndarray,
                 command: np.ndarray) -> np.ndarray:
        return self.teacher.act(build_observation(state, last_action, command))


class LowSpeedExpert:
    """alpha(c) * teacher(observation with last action / alpha and command c'(c))."""

    def __init__(self, teacher: TeacherPolicy, command_map: CommandMap) -> None:
        self.teacher = teacher
        self.command_map = command_map

    def __call__(self, state: RobotState, last_action: np.ndarray,
                 command: np.ndarray) -> np.ndarray:
        obs = build_observation(state, last_action, command)
        gait_command, alpha = self.command_map.of_observation(obs)
        return alpha * self.teacher.act(shrunk_observation(obs, gait_command, alpha))


class FrozenPolicyExpert:
    """A walk policy as it was when this expert was made (later training does not move it)."""

    def __init__(self, policy: WalkPolicy) -> None:
        self.policy = copy.deepcopy(policy).eval()
        for parameter in self.policy.parameters():
            parameter.requires_grad_(False)

    def __call__(self, state: RobotState, last_action: np.ndarray,
                 command: np.ndarray) -> np.ndarray:
        return self.policy.act(build_observation(state, last_action, command))
