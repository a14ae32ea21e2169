"""Someone in the room who rolls the ball now and then: the same in training and on the graph.

Roll events arrive as a Poisson process (mean every ``interval_s`` of sim time), checked
once per control period, and only a ball at rest is rolled. A roll gives the ball a speed
U(``speed``), aimed at the robot (+-0.5 rad) a ``toward_robot`` fraction of the time and in
a uniformly random direction otherwise. The brain env (``petcat_brain.env``) and the sim
node (``SimRunner``, parameter ``ball_roll_interval_s``) both use this class, so the ball a
deployed brain sees moves as the ball it was trained with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import robot
from petcat_sim.physics import PhysicsCore
from petcat_sim.scene import BALL_RADIUS

#: Mean time between roll events of a resting ball, sim seconds (the training default).
ROLL_INTERVAL_S = 15.0
#: Ball at rest below this speed (m/s): only a resting ball is rolled.
BALL_REST_SPEED = 0.05
#: A roll aimed at the robot misses its centre by up to this much, rad.
AIM_SPREAD = 0.5


@dataclass(frozen=True)
class BallRolls:
    """How the person rolls the ball."""

    interval_s: float = ROLL_INTERVAL_S
    """mean sim time between roll events of a resting ball (Poisson); 0: never"""
    speed: tuple[float, float] = (0.4, 1.2)
    """roll speed U(low, high), m/s"""
    toward_robot: float = 0.5
    """fraction of rolls aimed at the robot"""


class BallRoller:
    """Rolls ``physics``' ball per ``rolls``, drawing from ``rng``; ``tick()`` once per
    control period."""

    def __init__(self, rolls: BallRolls, rng: np.random.Generator) -> None:
        self.rolls = rolls
        self.rng = rng
        self.count = 0

    def tick(self, physics: PhysicsCore, robot_xy: Callable[[], np.ndarray]) -> bool:
        """Maybe roll the ball now (``robot_xy()`` is read only to aim); whether it rolled."""
        rolls = self.rolls
        if not physics.has_ball or rolls.interval_s <= 0:
            return False
        if self.rng.random() >= robot.CONTROL_DT / rolls.interval_s:
            return False
        ball, v = physics.ball_position(), physics.ball_velocity()
        if np.hypot(v[0], v[1]) > BALL_REST_SPEED:
            return False
        if self.rng.random() < rolls.toward_robot:
            d = robot_xy() - ball[:2]
            heading = np.arctan2(d[1], d[0]) + self.rng.uniform(-AIM_SPREAD, AIM_SPREAD)
        else:
            heading = self.rng.uniform(-np.pi, np.pi)
        speed = self.rng.uniform(*rolls.speed)
        velocity = np.array([np.cos(heading), np.sin(heading), 0.0]) * speed
        physics.place_ball(np.array([ball[0], ball[1], BALL_RADIUS]), velocity)
        self.count += 1
        return True
