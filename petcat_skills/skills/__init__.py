"""The skill library: one ``Skill`` interface, scripted and learned skills, switch blending."""

from petcat_skills.skills.base import PoseRamp, Skill, SkillContext
from petcat_skills.skills.blend import GAIN_BLEND_TICKS, MAX_BLEND_STEP, Blender
from petcat_skills.skills.get_up import GetUpSkill
from petcat_skills.skills.lie_belly import LieBellySkill
from petcat_skills.skills.policy_skill import PolicySkill
from petcat_skills.skills.posture import PostureSkill
from petcat_skills.skills.stay import StaySkill

__all__ = [
    "GAIN_BLEND_TICKS",
    "MAX_BLEND_STEP",
    "Blender",
    "GetUpSkill",
    "LieBellySkill",
    "PolicySkill",
    "PoseRamp",
    "PostureSkill",
    "Skill",
    "SkillContext",
    "StaySkill",
]
