"""The interface every skill follows, and the pose ramp the scripted skills are made of.

A skill is activated on the ``RobotState`` it starts from, then stepped once per control
period (50 Hz); each step returns the ``MotorCommand`` for the next 20 ms and updates
``progress`` (0 -> 1) and ``done``. A skill keeps returning sensible commands after it is
done (a finished ``lie_belly`` keeps lying) until the executor switches to another one.
Nothing here imports rclpy: the executor node, the brain's training env, the evaluation
scripts and the tests all drive skills through this interface.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import Mode, MotorCommand, RobotState


@dataclass(frozen=True)
class SkillContext:
    """What the brain and the user asked for, as the skills see it on one tick.

    ``goal_xy`` is a point in odom (``None`` until the brain sends one); ``cmd_vel`` is
    (vx, vy, wz) and ``cmd_vel_age`` how long ago it arrived (``inf`` when never).
    """

    now: float = 0.0
    goal_xy: np.ndarray | None = None
    cmd_vel: np.ndarray | None = None
    cmd_vel_age: float = float("inf")
    mode: Mode = Mode.OBSERVING
    #: the velocity estimator's body-frame velocity of the IMU point, or None when the
    #: executor walks on the odometry twist
    imu_velocity: np.ndarray | None = None


class Skill(abc.ABC):
    """One mid-level competence: activate on a state, step at 50 Hz, report progress."""

    #: the name published on /petcat/active_skill (one of types.ACTIVE_SKILLS)
    name: str = "skill"
    #: whether the skill reads the velocity estimate (``SkillContext.imu_velocity``)
    estimated_velocity: bool = False

    def __init__(self) -> None:
        self.ticks = 0
        self._progress = 0.0
        self._done = False

    @property
    def progress(self) -> float:
        """Fraction of the skill's work done, in [0, 1]."""
        return self._progress

    @property
    def done(self) -> bool:
        """True once the skill reached what it is for (and holds it)."""
        return self._done

    def activate(self, state: RobotState) -> None:
        """Start (or restart) from ``state``; the executor calls this on every switch."""
        self.ticks = 0
        self._progress = 0.0
        self._done = False
        self._on_activate(state)

    def step(self, state: RobotState, context: SkillContext | None = None) -> MotorCommand:
        """One 20 ms control period: the command to send now."""
        cmd = self._on_step(state, context or SkillContext())
        self.ticks += 1
        return cmd

    @abc.abstractmethod
    def _on_activate(self, state: RobotState) -> None: ...

    @abc.abstractmethod
    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand: ...


def smoothstep(a: float) -> float:
    """0 -> 1 with zero slope at both ends (no velocity step at keyframe boundaries)."""
    a = min(max(a, 0.0), 1.0)
    return a * a * (3.0 - 2.0 * a)


def clip_to_go1_range(q: np.ndarray) -> np.ndarray:
    """Inside the range a real Go1 may be commanded to (``robot.ENFORCE_LOWER/UPPER``)."""
    return np.clip(q, robot.ENFORCE_LOWER, robot.ENFORCE_UPPER)


class PoseRamp:
    """Move the joint targets from a start pose to a goal pose over ``ticks``, then hold.

    The targets follow a smoothstep in joint space, inside the Go1's range (a pose outside
    it is a design error the keyframe tests catch; here it is clipped); the gains are the
    ramp's own.
    """

    def __init__(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        ticks: int,
        kp: float | np.ndarray,
        kd: float | np.ndarray,
        smooth: bool = True,
    ) -> None:
        self.start = clip_to_go1_range(np.asarray(start, dtype=np.float64))
        self.goal = clip_to_go1_range(np.asarray(goal, dtype=np.float64))
        self.ticks = max(int(ticks), 1)
        self.kp, self.kd = kp, kd
        self.smooth = smooth

    def fraction(self, tick: int) -> float:
        a = (tick + 1) / self.ticks
        return smoothstep(a) if self.smooth else min(max(a, 0.0), 1.0)

    def target(self, tick: int) -> np.ndarray:
        return self.start + self.fraction(tick) * (self.goal - self.start)

    def command(self, tick: int) -> MotorCommand:
        return MotorCommand.create(q=self.target(tick), kp=self.kp, kd=self.kd)
