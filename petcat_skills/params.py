"""The skill executor node's parameters (no rclpy): one place for each name, default,
description and valid range, validated before the node uses them.

A ``petcat_runtime.params.ParameterTable``: the node declares it with
``petcat_runtime.ros_params.declare_parameters``, and ``ExecutorConfig.from_values`` raises
``ConfigError`` naming the parameter, the bad value and what is valid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from petcat_msgs_py import robot
from petcat_msgs_py.types import SkillId
from petcat_runtime.params import ConfigError, ParameterTable, param
from petcat_runtime.realtime import realtime_priority_param

#: realtime: tick on fresh state at control_rate_hz; lockstep: one tick per state message;
#: auto: lockstep when the robot republishes one state unchanged, realtime when it advances.
CLOCK_MODES = ("auto", "realtime", "lockstep")
#: Skills the brain (or a user) can ask for at start; HOLD is not a skill.
INITIAL_SKILLS = tuple(s.skill_name for s in SkillId if s != SkillId.HOLD)
#: No request for this long (robot-state s) -> an arrived walk gives way to stay (twice the
#: brain's longest decision period, 4 s); one still on its way to the goal gets
#: ``petcat_skills.executor.WALK_TO_GOAL_FACTOR`` times as long.
DECISION_TIMEOUT = 8.0
#: Where walk's velocity input can come from (petcat_skills.executor reads this too).
WALK_VELOCITY_SOURCES = ("estimator", "odometry")
#: The rate the scripted skills and the policies are timed for (one tick = CONTROL_DT).
NOMINAL_RATE_HZ = 1.0 / robot.CONTROL_DT


@dataclass(frozen=True)
class ExecutorConfig(ParameterTable):
    """Skill executor node parameters."""

    node_name: ClassVar[str] = "skill_executor"

    clock_mode: str = param(
        "auto", "realtime: tick the skills at control_rate_hz on fresh robot state, damping "
        "after stale_timeout without it; lockstep: one tick per robot state message (the sim "
        "advances one 20 ms period per motor command); auto: lockstep if the first robot "
        "state is republished unchanged, realtime if it advances on its own",
        choices=CLOCK_MODES)
    control_rate_hz: float = param(
        NOMINAL_RATE_HZ, "realtime mode: skill ticks per second of robot-state time (ignored "
        "in lockstep). The skills and policies are timed for 50 Hz; other rates speed them up "
        "or slow them down", low=10.0, high=100.0)
    stale_timeout: float = param(
        robot.WATCHDOG_TIMEOUT, "seconds (steady clock) without fresh robot state after which "
        "the executor sends damping (realtime) and reports ERROR on /diagnostics; must exceed "
        "one control period", low=0.02, high=1.0)
    initial_skill: str = param(
        SkillId.STAY.skill_name, "skill requested until the first /petcat/skill",
        choices=INITIAL_SKILLS)
    models_dir: str = param(
        "", "folder holding walk.pt / crouch.pt and MANIFEST.json; '' = the project's models/")
    decision_timeout: float = param(
        DECISION_TIMEOUT, "robot-state seconds without a /petcat/skill request after which a "
        "walk that reached its goal gives way to stay (one still on its way gets 3x as long): "
        "a dead or silent brain never leaves the robot walking. Keep it above the brain's "
        "longest decision period (4 s)", low=1.0, high=600.0)
    walk_velocity: str = param(
        "estimator", "where walk's velocity input comes from: estimator (models/"
        "velocity_estimator.pt, from joint and IMU signals: what a real Go1 has) or odometry "
        "(the /odom twist: the sim's ground truth, which a real Go1 does not measure)",
        choices=WALK_VELOCITY_SOURCES)
    realtime_priority: int = realtime_priority_param()
    diagnostics_rate_hz: float = param(
        1.0, "rate (steady clock) of /diagnostics", low=0.1, high=10.0)

    def check(self) -> None:
        if self.stale_timeout <= self.control_period:
            raise ConfigError(
                f"stale_timeout = {self.stale_timeout:g} s must exceed one control period "
                f"(1 / control_rate_hz = {self.control_period:g} s), or every gap between "
                "two ticks would count as stale", "stale_timeout")

    @property
    def control_period(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def initial_skill_id(self) -> SkillId:
        return SkillId[self.initial_skill.upper()]
