"""Which skills a brain decision can use: the ones the skill executor can run from the same
``models/`` folder. Training (the env), evaluation and the node mask with this one rule, so a
brain trained without walk never asks for it and one trained with walk is not silently
held in stay by an executor that lacks it."""

from __future__ import annotations

import pathlib

from petcat_msgs_py.types import BRAIN_SKILLS, SkillId
from petcat_runtime import manifest


def installed_skills(models_dir: pathlib.Path = manifest.MODELS_DIR) -> frozenset[SkillId]:
    """The skills a decision can use: HOLD, stay and lie_belly always; walk and crouch only
    when their TorchScript policy verifies against the manifest and loads."""
    # Imported here: they pull in torch, which the brain node loads in the background.
    from petcat_skills.executor import POLICY_FILES
    from petcat_skills.policy import PolicyFormatError, load_policy

    found = {s for s in BRAIN_SKILLS if s not in POLICY_FILES}
    for skill, name in POLICY_FILES.items():
        try:
            load_policy(name, pathlib.Path(models_dir))
        except (manifest.ModelIntegrityError, PolicyFormatError, ValueError, TypeError,
                OSError, RuntimeError):  # what the executor also treats as "not installed"
            continue
        found.add(skill)
    return frozenset(found)


def mask_uninstalled(action: int | SkillId, available: frozenset[SkillId]) -> SkillId:
    """An action whose skill is not installed becomes HOLD (keep what runs)."""
    skill = SkillId.parse(action)
    return skill if skill in available else SkillId.HOLD
