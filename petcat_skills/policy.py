"""Learned-policy artifacts: TorchScript files with their contract metadata embedded.

A policy file is a ``torch.jit.ScriptModule`` mapping an observation ``[B, N]`` float32
tensor to actions ``[B, 12]``; joint targets are ``default_pose + action_scale * action``.
The metadata (``petcat_policy.json`` inside the file's extra files) says how to build the
observation and drive the motors, and ``load_policy`` checks it against the contract before
the policy may touch the robot.
"""

from __future__ import annotations

import io
import json
import pathlib
from dataclasses import asdict, dataclass, field

import numpy as np

from petcat_msgs_py import robot
from petcat_runtime import manifest
from petcat_skills.observation import PROPRIO_LAYOUT, ActionDecoder

METADATA_FILE = "petcat_policy.json"
FORMAT = "petcat-policy/1"


class PolicyFormatError(ValueError):
    """A policy file whose metadata does not match the contract; names the field."""


@dataclass
class PolicyMetadata:
    skill: str
    command_names: list[str]
    command_low: list[float]
    command_high: list[float]
    action_scale: float = 0.5
    default_pose: list[float] = field(default_factory=lambda: robot.HOME_POSE.tolist())
    kp: list[float] = field(default_factory=lambda: [robot.TEACHER_KP] * robot.NUM_JOINTS)
    kd: list[float] = field(default_factory=lambda: [0.0] * robot.NUM_JOINTS)
    control_dt: float = robot.CONTROL_DT
    joint_names: list[str] = field(default_factory=lambda: list(robot.JOINT_NAMES))
    observation_layout: list[list] = field(
        default_factory=lambda: [[n, s] for n, s in PROPRIO_LAYOUT]
    )
    provenance: str = ""
    format: str = FORMAT

    @property
    def observation_size(self) -> int:
        return sum(int(s) for _, s in self.observation_layout) + len(self.command_names)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str, source: str = "policy") -> PolicyMetadata:
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise PolicyFormatError(f"{source}: metadata is not JSON ({exc})") from None
        known = set(cls.__dataclass_fields__)
        missing = [k for k in ("skill", "command_names", "command_low", "command_high")
                   if k not in raw]
        if missing:
            raise PolicyFormatError(f"{source}: metadata lacks field(s) {missing}")
        if not isinstance(raw, dict):
            raise PolicyFormatError(f"{source}: metadata is not a JSON object")
        meta = cls(**{k: v for k, v in raw.items() if k in known})
        try:
            meta.validate(source)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, PolicyFormatError):
                raise
            raise PolicyFormatError(f"{source}: metadata has a field of the wrong type "
                                    f"({exc})") from None
        return meta

    def validate(self, source: str = "policy") -> None:
        """Raise PolicyFormatError naming the first field that breaks the contract."""
        n = robot.NUM_JOINTS

        def fail(name: str, why: str) -> None:
            raise PolicyFormatError(f"{source}: metadata field '{name}' {why}")

        if self.format != FORMAT:
            fail("format", f"is {self.format!r}, this release reads {FORMAT!r}")
        if list(self.joint_names) != list(robot.JOINT_NAMES):
            fail("joint_names", f"is {self.joint_names}, the contract order is "
                 f"{list(robot.JOINT_NAMES)}")
        if [list(x) for x in self.observation_layout] != [[a, b] for a, b in PROPRIO_LAYOUT]:
            fail("observation_layout", f"is {self.observation_layout}, the shared observation "
                 f"function builds {[[a, b] for a, b in PROPRIO_LAYOUT]}")
        if not isinstance(self.skill, str) or not self.skill:
            fail("skill", f"is {self.skill!r}, expected a skill name such as 'walk'")
        if not isinstance(self.command_names, list) or not all(
                isinstance(c, str) for c in self.command_names):
            fail("command_names", f"is {self.command_names!r}, expected a list of names")
        k = len(self.command_names)
        for name in ("command_low", "command_high"):
            arr = _numeric(getattr(self, name))
            if arr is None or arr.shape != (k,) or not np.all(np.isfinite(arr)):
                fail(name, f"must be {k} finite numbers like command_names")
        if np.any(np.asarray(self.command_low, float) > np.asarray(self.command_high, float)):
            fail("command_low", "exceeds command_high")
        if not isinstance(self.action_scale, (int, float)) or isinstance(self.action_scale, bool):
            fail("action_scale", f"is {self.action_scale!r}, expected a number")
        if not isinstance(self.control_dt, (int, float)) or isinstance(self.control_dt, bool):
            fail("control_dt", f"is {self.control_dt!r}, expected a number")
        if abs(self.control_dt - robot.CONTROL_DT) > 1e-9:
            fail("control_dt", f"is {self.control_dt}, the executor runs at {robot.CONTROL_DT}")
        for name, values, lo, hi in (
            ("default_pose", self.default_pose, robot.JOINT_LOWER, robot.JOINT_UPPER),
            ("kp", self.kp, np.zeros(n), np.full(n, robot.KP_MAX)),
            ("kd", self.kd, np.zeros(n), np.full(n, robot.KD_MAX)),
        ):
            arr = _numeric(values)
            if arr is None:
                fail(name, f"is {values!r}, expected {n} numbers")
            if arr.shape != (n,):
                fail(name, f"has shape {arr.shape}, expected ({n},)")
            if not np.all(np.isfinite(arr)) or np.any(arr < lo) or np.any(arr > hi):
                fail(name, "has values outside the contract's limits")
        if not (0.0 < self.action_scale <= 2.0):
            fail("action_scale", f"is {self.action_scale}, expected (0, 2]")


def _numeric(values: object) -> np.ndarray | None:
    """``values`` as a float64 array, or None when it is not numeric."""
    if isinstance(values, (str, bytes)):
        return None
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None


def export_policy(module: object, metadata: PolicyMetadata, path: pathlib.Path) -> None:
    """Script ``module`` (an ``nn.Module`` is first put in eval mode on the CPU; a
    ScriptModule is kept as it is) and save it with ``metadata`` embedded at ``path``
    (its folder is made if need be)."""
    import torch

    metadata.validate(str(path))
    if isinstance(module, torch.jit.ScriptModule):
        scripted = module
    else:
        if isinstance(module, torch.nn.Module):
            module = module.cpu().eval()
        scripted = torch.jit.script(module)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.save(scripted, str(path), _extra_files={METADATA_FILE: metadata.to_json()})


class LoadedPolicy:
    """A verified policy: ``act(obs) -> action`` (numpy float32 in, float64 out)."""

    def __init__(self, module: object, metadata: PolicyMetadata, source: str) -> None:
        import torch

        self._torch = torch
        self.module = module
        self.metadata = metadata
        self.source = source
        self.default_pose = np.asarray(metadata.default_pose, dtype=np.float64)
        self.kp = np.asarray(metadata.kp, dtype=np.float64)
        self.kd = np.asarray(metadata.kd, dtype=np.float64)
        self.command_low = np.asarray(metadata.command_low, dtype=np.float64)
        self.command_high = np.asarray(metadata.command_high, dtype=np.float64)
        #: what an action means (the same decoder the training env used)
        self.actions = ActionDecoder(self.default_pose, metadata.action_scale, self.kp, self.kd)
        try:
            probe = self.act(np.zeros(metadata.observation_size, dtype=np.float32))
        except RuntimeError as exc:
            raise PolicyFormatError(
                f"{source}: policy does not accept the {metadata.observation_size}-dim "
                f"observation its metadata describes ({str(exc).splitlines()[-1]})"
            ) from None
        if probe.shape != (robot.NUM_JOINTS,):
            raise PolicyFormatError(
                f"{source}: policy returns {probe.shape} actions for the "
                f"{metadata.observation_size}-dim observation, expected ({robot.NUM_JOINTS},)"
            )

    def act(self, obs: np.ndarray) -> np.ndarray:
        torch = self._torch
        # forward() rather than __call__: the same TorchScript graph without nn.Module's
        # hook dispatch (10 us of walk's 58 us per tick)
        with torch.inference_mode():
            out = self.module.forward(
                torch.from_numpy(np.asarray(obs, dtype=np.float32)[None]))
        return out[0].numpy().astype(np.float64)

    def joint_targets(self, action: np.ndarray) -> np.ndarray:
        return self.actions.joint_targets(action)


def load_policy_file(path: pathlib.Path) -> LoadedPolicy:
    """Load a TorchScript policy and validate its metadata (no manifest check)."""
    try:
        data = pathlib.Path(path).read_bytes()
    except OSError as exc:
        raise PolicyFormatError(f"{path}: not a loadable TorchScript policy ({exc})") from None
    return load_policy_bytes(data, str(path))


def load_policy_bytes(data: bytes, path: str) -> LoadedPolicy:
    """A TorchScript policy from its file's bytes (``path`` names it in errors)."""
    import torch

    extra = {METADATA_FILE: ""}
    try:
        module = torch.jit.load(io.BytesIO(data), map_location="cpu", _extra_files=extra)
    except (OSError, RuntimeError) as exc:
        raise PolicyFormatError(f"{path}: not a loadable TorchScript policy ({exc})") from None
    if not extra[METADATA_FILE]:
        raise PolicyFormatError(f"{path}: no embedded {METADATA_FILE}; export it with "
                                "petcat_skills.policy.export_policy")
    meta = PolicyMetadata.from_json(extra[METADATA_FILE], str(path))
    module.eval()
    return LoadedPolicy(module, meta, str(path))


def load_policy(name: str, models_dir: pathlib.Path = manifest.MODELS_DIR) -> LoadedPolicy:
    """Load ``models/<name>`` after verifying its sha256 against models/MANIFEST.json."""
    # The bytes that were hashed are the bytes that are loaded.
    return load_policy_bytes(manifest.verified_bytes(name, models_dir), str(models_dir / name))
