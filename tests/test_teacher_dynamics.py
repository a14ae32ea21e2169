"""The project's model reproduces the dynamics the walking teacher was trained on.

Runs the third-party Go1 teacher (../shared/reference, never part of the project) through the
project's physics core, with the observation and joint-target mapping of reference/README.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from petcat_msgs_py import MotorCommand, robot
from petcat_sim.physics import PhysicsCore
from petcat_skills.observation import build_observation

ACTION_SCALE = 0.5


def _rollout(reference_dir, command: tuple[float, float, float], seconds: float = 10.0):
    ort = pytest.importorskip("onnxruntime", reason="onnxruntime comes with the dev extra")
    session = ort.InferenceSession(str(reference_dir / "go1_joystick_teacher.onnx"))
    name = session.get_inputs()[0].name
    core = PhysicsCore("flat")
    state = core.reset()
    action = np.zeros(12)
    measured, heights = [], []
    for step in range(int(seconds / robot.CONTROL_DT)):
        obs = build_observation(state, action, np.array(command))
        action = session.run(None, {name: obs[None]})[0][0].astype(np.float64)
        target = np.clip(robot.HOME_POSE + ACTION_SCALE * action,
                         robot.JOINT_LOWER, robot.JOINT_UPPER)
        state = core.step_control(MotorCommand.create(q=target, kp=robot.TEACHER_KP, kd=0.0))
        heights.append(state.base.position[2])
        if step * robot.CONTROL_DT >= 2.0:
            v, w = state.base.linear_velocity, state.base.angular_velocity
            measured.append([v[0], v[1], w[2]])
    return np.array(measured), np.array(heights)


def test_teacher_tracks_one_metre_per_second(reference_dir) -> None:
    measured, heights = _rollout(reference_dir, (1.0, 0.0, 0.0))
    rmse = float(np.sqrt(np.mean((measured[:, 0] - 1.0) ** 2)))
    assert rmse <= 0.06, f"vx RMSE {rmse:.3f} m/s"
    assert heights.min() > 0.2, "the robot fell"


def test_teacher_stands_still_at_zero_command(reference_dir) -> None:
    measured, heights = _rollout(reference_dir, (0.0, 0.0, 0.0), seconds=5.0)
    assert np.abs(measured[:, :2]).max() < 0.05
    assert heights.min() > 0.25
