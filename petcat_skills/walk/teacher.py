"""The MuJoCo Playground Go1 joystick policy (ONNX) as a training-time teacher.

Third-party (Apache-2.0) and never needed at run time: training and evaluation scripts pass
its path in (``--teacher``). Its observation is exactly the shared observation function's
layout with a 3-dim command (vx, vy, wz), and its joint targets are
``HOME_POSE + 0.5 * action`` with kp 35 (its 0.5 joint damping lives in our model, so its
motor commands carry kd 0).
"""

from __future__ import annotations

import pathlib

import numpy as np

from petcat_skills.observation import PROPRIO_SIZE

#: Where the reference data lives beside the project (tests and script defaults look here).
DEFAULT_TEACHER_PATH = (
    pathlib.Path(__file__).resolve().parents[2].parent
    / "shared" / "reference" / "go1_joystick_teacher.onnx"
)
TEACHER_OBS_SIZE = PROPRIO_SIZE + 3
#: The teacher's joint-target scale: q* = q_home + ACTION_SCALE * action.
ACTION_SCALE = 0.5


class TeacherPolicy:
    """``act(obs [B, 48] or [48]) -> action`` with onnxruntime on one thread."""

    def __init__(self, path: str | pathlib.Path) -> None:
        import onnxruntime as ort

        path = pathlib.Path(path)
        if not path.exists():
            raise FileNotFoundError(
                f"teacher ONNX {path} not found; pass --teacher with the path to "
                "go1_joystick_teacher.onnx (../shared/reference/ beside the project)"
            )
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(
            str(path), sess_options=opts, providers=["CPUExecutionProvider"]
        )
        inp = self.session.get_inputs()[0]
        if inp.shape[-1] != TEACHER_OBS_SIZE:
            raise ValueError(f"{path}: input {inp.name} has shape {inp.shape}, expected "
                             f"[1, {TEACHER_OBS_SIZE}] (the Go1 joystick teacher)")
        self._input = inp.name
        self.path = path

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1] for one observation or a batch (run row by row: the graph's
        batch dimension is fixed at 1)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim == 1:
            return self.session.run(None, {self._input: obs[None]})[0][0].astype(np.float64)
        return np.stack([self.act(o) for o in obs])
