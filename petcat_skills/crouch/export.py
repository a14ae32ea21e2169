"""Export a trained crouch policy to ``models/crouch.pt`` (TorchScript + embedded metadata)
and record its manifest entry. Only ``petcat_skills.policy.export_policy`` writes the file
and only ``petcat_runtime.manifest.record`` writes the manifest.

The exported module maps the shared observation [B, 46] to the *total* action [B, 12]::

    x   = clamp((obs - mean) / sqrt(var + eps), -clip, clip)    SB3 VecNormalize statistics
    r   = clamp(action_net(policy_net(x)), -1, 1)                the PPO actor's mean
    out = (h - HEIGHT_MID) * STANCE_SLOPE / ACTION_SCALE + r     h = obs[:, -1], env.nominal_action

so ``PolicySkill``'s ``default_pose + action_scale * out`` is ``nominal_pose(h) + 0.5 r``,
exactly the joint target the training env commanded.
"""

from __future__ import annotations

import copy
import pathlib
from typing import Any

import numpy as np
import torch
from torch import nn

from petcat_msgs_py import robot
from petcat_runtime import manifest
from petcat_skills.crouch import env as crouch_env
from petcat_skills.policy import PolicyMetadata, export_policy

PROVENANCE = "trained from scratch by this project (SB3 PPO on CPU, scripts/train_crouch.py)"
MODEL_NAME = "crouch.pt"


class CrouchPolicy(nn.Module):
    """The PPO actor's deterministic action behind the env's observation normalisation and
    in front of the height-dependent nominal stance."""

    def __init__(
        self,
        policy_net: nn.Module,
        action_net: nn.Module,
        obs_mean: np.ndarray,
        obs_var: np.ndarray,
        clip_obs: float,
        epsilon: float,
    ) -> None:
        super().__init__()
        self.policy_net = policy_net
        self.action_net = action_net
        self.register_buffer("obs_mean", torch.as_tensor(obs_mean, dtype=torch.float32))
        self.register_buffer("obs_std", torch.sqrt(
            torch.as_tensor(obs_var, dtype=torch.float32) + float(epsilon)))
        slope = crouch_env.STANCE_SLOPE / crouch_env.ACTION_SCALE
        self.register_buffer("nominal_slope", torch.as_tensor(slope, dtype=torch.float32))
        self.clip_obs: float = float(clip_obs)
        self.height_low: float = crouch_env.HEIGHT_LOW
        self.height_high: float = crouch_env.HEIGHT_HIGH
        self.height_mid: float = crouch_env.HEIGHT_MID

    def residual(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs)
        return torch.clamp(self.action_net(self.policy_net(x)), -1.0, 1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = torch.clamp(obs[:, -1:], self.height_low, self.height_high)
        return (h - self.height_mid) * self.nominal_slope + self.residual(obs)


def from_sb3(model: Any, obs_rms: Any, clip_obs: float, epsilon: float) -> CrouchPolicy:
    """A CrouchPolicy of an SB3 PPO model and its VecNormalize observation statistics."""
    policy = model.policy
    return CrouchPolicy(
        copy.deepcopy(policy.mlp_extractor.policy_net).cpu(),
        copy.deepcopy(policy.action_net).cpu(),
        np.asarray(obs_rms.mean), np.asarray(obs_rms.var), clip_obs, epsilon,
    ).eval()


def crouch_metadata(provenance: str = PROVENANCE) -> PolicyMetadata:
    return PolicyMetadata(
        skill="crouch",
        command_names=list(crouch_env.COMMAND_NAMES),
        command_low=[crouch_env.HEIGHT_LOW],
        command_high=[crouch_env.HEIGHT_HIGH],
        action_scale=crouch_env.ACTION_SCALE,
        default_pose=crouch_env.DEFAULT_POSE.tolist(),
        kp=[crouch_env.KP] * robot.NUM_JOINTS,
        kd=[crouch_env.KD] * robot.NUM_JOINTS,
        provenance=provenance,
    )


def export_crouch(policy: CrouchPolicy, path: pathlib.Path,
                  provenance: str = PROVENANCE) -> PolicyMetadata:
    """Script ``policy`` (eval mode, CPU) and save it with its metadata to ``path``."""
    meta = crouch_metadata(provenance)
    export_policy(policy, meta, path)
    return meta


def record_crouch(entry: dict[str, Any], models_dir: pathlib.Path = manifest.MODELS_DIR,
                  name: str = MODEL_NAME) -> dict[str, Any]:
    """Write the manifest entry of ``models/crouch.pt`` (sha256 computed by the manifest)."""
    return manifest.record(name, {"provenance": PROVENANCE, **entry}, models_dir)
