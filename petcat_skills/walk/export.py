"""Export the walk student to ``models/walk.pt`` (TorchScript + embedded metadata) and record
its manifest entry. Only ``petcat_skills.policy.export_policy`` writes the file and only
``petcat_runtime.manifest.record`` writes the manifest."""

from __future__ import annotations

import pathlib
from typing import Any

from petcat_msgs_py import robot
from petcat_runtime import manifest
from petcat_skills.policy import PolicyMetadata, export_policy
from petcat_skills.walk import env as walk_env
from petcat_skills.walk.network import WalkPolicy

PROVENANCE = (
    "distilled from the MuJoCo Playground Go1 joystick policy, Apache-2.0, then fine-tuned"
)


def walk_metadata(provenance: str = PROVENANCE) -> PolicyMetadata:
    return PolicyMetadata(
        skill="walk",
        command_names=list(walk_env.COMMAND_NAMES),
        command_low=walk_env.COMMAND_LOW.tolist(),
        command_high=walk_env.COMMAND_HIGH.tolist(),
        action_scale=walk_env.ACTION_SCALE,
        default_pose=robot.HOME_POSE.tolist(),
        kp=[walk_env.KP] * robot.NUM_JOINTS,
        kd=[walk_env.KD] * robot.NUM_JOINTS,
        provenance=provenance,
    )


def export_walk(student: WalkPolicy, path: pathlib.Path,
                provenance: str = PROVENANCE) -> PolicyMetadata:
    """Script ``student`` (eval mode, CPU) and save it with its metadata to ``path``."""
    meta = walk_metadata(provenance)
    export_policy(student, meta, path)
    return meta


def record_walk(entry: dict[str, Any], models_dir: pathlib.Path = manifest.MODELS_DIR,
                name: str = "walk.pt") -> dict[str, Any]:
    """Write the manifest entry of ``models/walk.pt`` (sha256 computed by the manifest)."""
    return manifest.record(name, {"provenance": PROVENANCE, **entry}, models_dir)
