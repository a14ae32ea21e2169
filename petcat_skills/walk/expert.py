"""Experts the student is distilled from. An expert labels a clean ``RobotState`` (see
``petcat_skills.walk.env.Expert``); the env hands it the state at the moment the student's
action takes effect, so labels are latency-aware.

``TeacherExpert``: the ONNX teacher as it is (dead zone included).
``LowSpeedExpert``: the teacher driven through the command map (command_map.py), so it also
walks where the teacher alone stands still. It is a fixed function of (state, last action,
command), the same map the student carries, so the student can represent it exactly.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py.types import RobotState
from petcat_skills.observation import build_observation
from petcat_skills.walk.command_map import CommandMap, shrunk_observation
from petcat_skills.walk.teacher import TeacherPolicy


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
        self._cached: tuple[bytes, np.ndarray, float] | None = None

    def teacher_command(self, command: np.ndarray) -> tuple[np.ndarray, float]:
        """(c', alpha) for ``command``; commands hold for seconds, so the last is cached."""
        key = np.asarray(command, dtype=np.float64).tobytes()
        if self._cached is None or self._cached[0] != key:
            self._cached = (key, *self.command_map.numpy(command))
        return self._cached[1], self._cached[2]

    def __call__(self, state: RobotState, last_action: np.ndarray,
                 command: np.ndarray) -> np.ndarray:
        gait_command, alpha = self.teacher_command(command)
        obs = build_observation(state, last_action, command)
        return alpha * self.teacher.act(shrunk_observation(obs, gait_command, alpha))
