"""Policy artifacts: metadata validation names the field; manifest checks before loading."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from petcat_runtime import manifest
from petcat_skills.policy import (
    METADATA_FILE,
    PolicyFormatError,
    PolicyMetadata,
    export_policy,
    load_policy,
    load_policy_file,
)


class TinyPolicy(torch.nn.Module):
    def __init__(self, obs: int = 48) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(obs, 12)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.layer(x))


def _meta(**overrides: object) -> PolicyMetadata:
    fields = dict(skill="walk", command_names=["vx", "vy", "wz"],
                  command_low=[-1.0, -1.0, -1.0], command_high=[1.0, 1.0, 1.0])
    fields.update(overrides)
    return PolicyMetadata(**fields)


def test_export_load_round_trip(tmp_path) -> None:
    path = tmp_path / "walk.pt"
    export_policy(TinyPolicy(), _meta(), path)
    policy = load_policy_file(path)
    assert policy.metadata.skill == "walk"
    action = policy.act(np.zeros(48, dtype=np.float32))
    assert action.shape == (12,)
    np.testing.assert_allclose(policy.joint_targets(np.zeros(12)), policy.default_pose)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"kp": "abc"}, "kp"),
        ({"kd": [9.0] * 12}, "kd"),
        ({"action_scale": "x"}, "action_scale"),
        ({"command_names": 5}, "command_names"),
        ({"command_low": [float("nan")] * 3}, "command_low"),
        ({"command_low": [2.0, 0.0, 0.0]}, "command_low"),
        ({"joint_names": ["a"] * 12}, "joint_names"),
        ({"observation_layout": [["gyro", 3]]}, "observation_layout"),
        ({"control_dt": 0.01}, "control_dt"),
        ({"default_pose": [0.0] * 11}, "default_pose"),
    ],
)
def test_bad_metadata_is_refused_naming_the_field(tmp_path, overrides, field) -> None:
    path = tmp_path / "walk.pt"
    export_policy(TinyPolicy(), _meta(), path)
    # Rewrite the embedded metadata to simulate a foreign or hand-edited file.
    extra = {METADATA_FILE: ""}
    module = torch.jit.load(str(path), _extra_files=extra)
    raw = json.loads(extra[METADATA_FILE])
    raw.update(overrides)
    torch.jit.save(module, str(path), _extra_files={METADATA_FILE: json.dumps(raw)})
    with pytest.raises(PolicyFormatError, match=field):
        load_policy_file(path)


def test_wrong_output_size_is_refused(tmp_path) -> None:
    path = tmp_path / "walk.pt"
    export_policy(TinyPolicy(obs=45), _meta(command_names=[], command_low=[], command_high=[]),
                  path)
    assert load_policy_file(path).metadata.observation_size == 45
    bad = tmp_path / "bad.pt"
    export_policy(TinyPolicy(obs=40), _meta(), bad)
    with pytest.raises(PolicyFormatError, match="does not accept the 48-dim"):
        load_policy_file(bad)


def test_manifest_refuses_missing_unlisted_and_tampered_files(tmp_path) -> None:
    path = tmp_path / "walk.pt"
    with pytest.raises(manifest.ModelIntegrityError, match="missing"):
        load_policy("walk.pt", tmp_path)
    export_policy(TinyPolicy(), _meta(), path)
    with pytest.raises(manifest.ModelIntegrityError, match="not listed"):
        load_policy("walk.pt", tmp_path)
    manifest.record("walk.pt", {"command": "python scripts/train_walk.py"}, tmp_path)
    assert load_policy("walk.pt", tmp_path).metadata.skill == "walk"
    path.write_bytes(path.read_bytes()[:-10])  # truncated
    with pytest.raises(manifest.ModelIntegrityError,
                       match="tampered or truncated.*python scripts/train_walk.py"):
        load_policy("walk.pt", tmp_path)


def test_unparseable_manifest_is_reported(tmp_path) -> None:
    (tmp_path / manifest.MANIFEST_NAME).write_text("{not json")
    with pytest.raises(manifest.ModelIntegrityError, match="does not parse"):
        manifest.verified_path("walk.pt", tmp_path)
