"""Body velocity from what a real Go1 measures: a learned estimator on the robot side.

A real Go1 has no sensor for its trunk's linear velocity; the walk policy observes one (the
IMU point's velocity in the body frame, the first block of the shared observation). The
estimator recovers it from the last ``HISTORY`` control periods of joint position,
velocity and torque and the IMU's gyro, orientation and accelerometer, as a small MLP
(``scripts/train_velocity_estimator.py`` fits it on walk rollouts, with the estimate in the
loop). The skill executor updates it every tick, whatever skill runs, so its history is
warm when walk starts; the walk env does the same in training and evaluation.

The file is TorchScript with its metadata embedded, like the policies, and is loaded after
its sha256 is checked against ``models/MANIFEST.json``.
"""

from __future__ import annotations

import io
import json
import pathlib
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from petcat_msgs_py import robot
from petcat_msgs_py.types import RobotState
from petcat_runtime import manifest

METADATA_FILE = "petcat_velocity_estimator.json"
FORMAT = "petcat-velocity-estimator/1"
MODEL_NAME = "velocity_estimator.pt"

#: What one control period contributes, in order: every entry is measured on a Go1.
FRAME_LAYOUT: tuple[tuple[str, int], ...] = (
    ("gyro", 3),
    ("projected_gravity", 3),
    ("accelerometer", 3),
    ("joint_position_offset", robot.NUM_JOINTS),
    ("joint_velocity", robot.NUM_JOINTS),
    ("joint_effort", robot.NUM_JOINTS),
)
FRAME_SIZE = sum(n for _, n in FRAME_LAYOUT)
#: Control periods the estimator sees (0.2 s: about half a trot cycle at the walk's pace).
HISTORY = 10


class EstimatorFormatError(ValueError):
    """An estimator file that does not match this release; names the field."""


def frame_features(state: RobotState) -> np.ndarray:
    """One control period's measurements, in FRAME_LAYOUT order (float32)."""
    return np.concatenate([
        state.imu.angular_velocity,
        state.projected_gravity,
        state.imu.linear_acceleration,
        state.joints.position - robot.HOME_POSE,
        state.joints.velocity,
        state.joints.effort,
    ]).astype(np.float32)


@dataclass
class EstimatorMetadata:
    frame_layout: list[list] = field(default_factory=lambda: [[n, s] for n, s in FRAME_LAYOUT])
    history: int = HISTORY
    control_dt: float = robot.CONTROL_DT
    joint_names: list[str] = field(default_factory=lambda: list(robot.JOINT_NAMES))
    output: str = "imu_linear_velocity"
    provenance: str = ""
    format: str = FORMAT

    def validate(self, source: str) -> None:
        def fail(name: str, why: str) -> None:
            raise EstimatorFormatError(f"{source}: metadata field '{name}' {why}")

        if self.format != FORMAT:
            fail("format", f"is {self.format!r}, this release reads {FORMAT!r}")
        if [list(x) for x in self.frame_layout] != [[a, b] for a, b in FRAME_LAYOUT]:
            fail("frame_layout", f"is {self.frame_layout}, this release measures "
                 f"{[[a, b] for a, b in FRAME_LAYOUT]}")
        if self.history != HISTORY:
            fail("history", f"is {self.history}, this release keeps {HISTORY} frames")
        if abs(float(self.control_dt) - robot.CONTROL_DT) > 1e-9:
            fail("control_dt", f"is {self.control_dt}, the executor runs at {robot.CONTROL_DT}")
        if list(self.joint_names) != list(robot.JOINT_NAMES):
            fail("joint_names", "is not the contract's joint order")


class VelocityNet(nn.Module):
    """Window [B, HISTORY * FRAME_SIZE] -> IMU-point velocity [B, 3], normalising inside."""

    def __init__(self, hidden: tuple[int, ...] = (256, 128)) -> None:
        super().__init__()
        size = HISTORY * FRAME_SIZE
        self.register_buffer("input_mean", torch.zeros(size))
        self.register_buffer("input_std", torch.ones(size))
        layers: list[nn.Module] = []
        sizes = (size, *hidden, 3)
        for i in range(len(sizes) - 1):
            layers.append(nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                layers.append(nn.ELU())
        self.net = nn.Sequential(*layers)

    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.input_mean.copy_(mean)
        self.input_std.copy_(torch.clamp(std, min=1e-3))

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        return self.net((window - self.input_mean) / self.input_std)


def export_estimator(module: object, metadata: EstimatorMetadata, path: pathlib.Path) -> None:
    """Script ``module`` and save it with ``metadata`` embedded."""
    metadata.validate(str(path))
    scripted = torch.jit.script(module.cpu().eval())
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.save(scripted, str(path),
                   _extra_files={METADATA_FILE: json.dumps(asdict(metadata), indent=1)})


class VelocityEstimator:
    """The runtime estimator: ``update(state)`` once per control period -> the IMU point's
    body-frame velocity (m/s, 3). With no module it only keeps the history (``window``),
    which is how training collects its first data."""

    def __init__(self, module: object | None = None, source: str = "") -> None:
        self.module = module
        self.source = source
        self._frames = np.zeros((HISTORY, FRAME_SIZE), dtype=np.float32)
        self._filled = 0
        self._velocity = np.zeros(3)
        self._pending = False  # a frame arrived that no estimate has seen yet
        if module is not None:
            probe = self._infer(self._frames.reshape(-1))
            if probe.shape != (3,):
                raise EstimatorFormatError(f"{source}: estimator returns {probe.shape}, "
                                           "expected (3,)")

    def reset(self) -> None:
        self._filled = 0
        self._velocity = np.zeros(3)
        self._pending = False

    @property
    def velocity(self) -> np.ndarray:
        """The estimate for the newest frame (the last finite one if it is not finite).

        Inferred when read, not on every update: the history must advance every control
        period, but only walk reads the estimate, and one inference per tick was 14 % of
        the brain env's time. The estimate is a function of the window alone, so reading
        it late gives the same numbers."""
        if self._pending and self.module is not None:
            self._pending = False
            estimate = self._infer(self._frames.reshape(-1))
            if np.all(np.isfinite(estimate)):
                self._velocity = estimate
        return self._velocity

    @property
    def window(self) -> np.ndarray:
        """The flattened history, oldest frame first (what the network sees)."""
        return self._frames.reshape(-1).copy()

    def update(self, state: RobotState) -> None:
        """Add the control period's frame (``velocity`` then estimates from it)."""
        frame = frame_features(state)
        if not np.all(np.isfinite(frame)):
            return  # a non-finite sensor reading leaves the history as it was
        if self._filled == 0:
            self._frames[:] = frame  # a fresh start: as if it had stood like this for 0.2 s
        else:
            self._frames[:-1] = self._frames[1:]
            self._frames[-1] = frame
        self._filled = min(self._filled + 1, HISTORY)
        self._pending = True

    def _infer(self, window: np.ndarray) -> np.ndarray:
        with torch.inference_mode():  # forward(): as LoadedPolicy.act
            out = self.module.forward(torch.from_numpy(window[None]))
        return out[0].numpy().astype(np.float64)


def load_estimator_bytes(data: bytes, source: str) -> VelocityEstimator:
    extra = {METADATA_FILE: ""}
    try:
        module = torch.jit.load(io.BytesIO(data), map_location="cpu", _extra_files=extra)
    except (OSError, RuntimeError) as exc:
        raise EstimatorFormatError(f"{source}: not a loadable TorchScript estimator "
                                   f"({exc})") from None
    if not extra[METADATA_FILE]:
        raise EstimatorFormatError(f"{source}: no embedded {METADATA_FILE}; export it with "
                                   "petcat_skills.velocity_estimator.export_estimator")
    try:
        raw = json.loads(extra[METADATA_FILE])
        meta = EstimatorMetadata(**raw)
    except (json.JSONDecodeError, TypeError) as exc:
        raise EstimatorFormatError(f"{source}: unreadable metadata ({exc})") from None
    meta.validate(source)
    module.eval()
    return VelocityEstimator(module, source)


def load_estimator_file(path: pathlib.Path) -> VelocityEstimator:
    """An estimator from a file (no manifest check: for files you just trained)."""
    try:
        data = pathlib.Path(path).read_bytes()
    except OSError as exc:
        raise EstimatorFormatError(f"{path}: cannot read the estimator ({exc})") from None
    return load_estimator_bytes(data, str(path))


def load_estimator(name: str = MODEL_NAME,
                   models_dir: pathlib.Path = manifest.MODELS_DIR) -> VelocityEstimator:
    """``models/<name>`` after its sha256 is checked against models/MANIFEST.json."""
    return load_estimator_bytes(manifest.verified_bytes(name, models_dir),
                                str(models_dir / name))
