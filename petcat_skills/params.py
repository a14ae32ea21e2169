"""The skill executor node's parameters (no rclpy): one place for each name, default,
description and valid range, validated before the node uses them.

Same pattern as ``petcat_sim.runner.SimConfig``: the node declares every entry of
``ExecutorConfig.specs()`` with a ParameterDescriptor built from it and then calls
``ExecutorConfig.from_values``, which raises ``ConfigError`` naming the parameter, the bad
value and what is valid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import SkillId

#: realtime: tick on fresh state at control_rate_hz; lockstep: one tick per state message;
#: auto: lockstep when the robot republishes one state unchanged, realtime when it advances.
CLOCK_MODES = ("auto", "realtime", "lockstep")
#: Skills the brain (or a user) can ask for at start; HOLD is not a skill.
INITIAL_SKILLS = tuple(s.skill_name for s in SkillId if s != SkillId.HOLD)
#: The rate the scripted skills and the policies are timed for (one tick = CONTROL_DT).
NOMINAL_RATE_HZ = 1.0 / robot.CONTROL_DT


class ConfigError(ValueError):
    """A parameter with a bad value; the message names it and the valid values."""


def _param(default: object, doc: str, *, low: float | None = None, high: float | None = None,
           choices: tuple[str, ...] | None = None) -> object:
    return field(default=default, metadata={"doc": doc, "low": low, "high": high,
                                            "choices": choices})


@dataclass(frozen=True)
class ExecutorConfig:
    """Skill executor node parameters."""

    clock_mode: str = _param(
        "auto", "realtime: tick the skills at control_rate_hz on fresh robot state, damping "
        "after stale_timeout without it; lockstep: one tick per robot state message (the sim "
        "advances one 20 ms period per motor command); auto: lockstep if the first robot "
        "state is republished unchanged, realtime if it advances on its own",
        choices=CLOCK_MODES)
    control_rate_hz: float = _param(
        NOMINAL_RATE_HZ, "realtime mode: skill ticks per second of robot-state time (ignored "
        "in lockstep). The skills and policies are timed for 50 Hz; other rates speed them up "
        "or slow them down", low=10.0, high=100.0)
    stale_timeout: float = _param(
        robot.WATCHDOG_TIMEOUT, "seconds (steady clock) without fresh robot state after which "
        "the executor sends damping (realtime) and reports ERROR on /diagnostics; must exceed "
        "one control period", low=0.02, high=1.0)
    initial_skill: str = _param(
        SkillId.STAY.skill_name, "skill requested until the first /petcat/skill",
        choices=INITIAL_SKILLS)
    models_dir: str = _param(
        "", "folder holding walk.pt / crouch.pt and MANIFEST.json; '' = the project's models/")
    diagnostics_rate_hz: float = _param(
        1.0, "rate (steady clock) of /diagnostics", low=0.1, high=10.0)

    @classmethod
    def specs(cls) -> list[tuple[str, object, str, float | None, float | None,
                                 tuple[str, ...] | None]]:
        """(name, default, doc, low, high, choices) of every parameter, in order."""
        return [(f.name, f.default, f.metadata["doc"], f.metadata["low"], f.metadata["high"],
                 f.metadata["choices"]) for f in fields(cls)]

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> ExecutorConfig:
        """Validate ``values`` (missing names take defaults)."""
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise ConfigError(f"unknown skill executor parameters {unknown}; valid: "
                              f"{[f.name for f in fields(cls)]}")
        out: dict[str, object] = {}
        for name, default, _doc, low, high, choices in cls.specs():
            value = values.get(name, default)
            if isinstance(default, float):
                if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                    raise ConfigError(f"{name} = {value!r} must be a number")
                value = float(value)
                if not math.isfinite(value):
                    raise ConfigError(f"{name} = {value!r} must be finite")
            else:
                value = str(value)
            if choices is not None and value not in choices:
                raise ConfigError(f"{name} = {value!r} is not one of {list(choices)}")
            if low is not None and value < low or high is not None and value > high:
                raise ConfigError(f"{name} = {value!r} is outside [{low:g}, {high:g}]")
            out[name] = value
        config = cls(**out)
        if config.stale_timeout <= config.control_period:
            raise ConfigError(
                f"stale_timeout = {config.stale_timeout:g} s must exceed one control period "
                f"(1 / control_rate_hz = {config.control_period:g} s), or every gap between "
                "two ticks would count as stale")
        return config

    @property
    def control_period(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def initial_skill_id(self) -> SkillId:
        return SkillId[self.initial_skill.upper()]
