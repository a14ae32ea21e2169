"""The posture vocabulary (fallen, upright, level, standing) and fall detection.

Every module that asks "has it fallen?", "is it standing?" or "how long was it upright?"
takes the bar from here, so each word has one value.

Fallen is the paper's test, projected gravity z > -0.5 (more than 60 degrees of tilt). The
executor dispatches ``get_up`` the moment it holds, whatever the brain asked for. Standing
again is stricter (z < -0.95, about 18 degrees) and must hold, with the trunk nearly at rest,
for ``STABLE_TICKS`` before control goes back to the requested skill, so one lucky tick
half-way through a roll never ends a recovery.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py.types import RobotState

#: Projected gravity z above this is fallen (paper: proj_grav_z > -0.5).
FALLEN_GRAVITY_Z = -0.5
#: Projected gravity z below this is upright (also the get_up success bar).
UPRIGHT_GRAVITY_Z = -0.95
#: Projected gravity z below this is level, within about 25 degrees: the bar of "time
#: upright" in the soak and rollout reports, and of lying belly-down rather than on a side.
LEVEL_GRAVITY_Z = -0.9
#: Trunk height (m) at or above which an upright robot is standing (home pose 0.278 m): with
#: UPRIGHT_GRAVITY_Z, what the get_up evaluations count as stood up.
STANDING_TRUNK_HEIGHT = 0.25
#: Trunk angular speed (rad/s) below which it counts as at rest.
STABLE_ANGULAR_SPEED = 0.5
#: Consecutive upright, at-rest ticks (20 ms each) that make "upright and stable".
STABLE_TICKS = 10


def is_fallen(state: RobotState) -> bool:
    """More than 60 degrees of tilt."""
    return bool(state.projected_gravity[2] > FALLEN_GRAVITY_Z)


def is_upright(state: RobotState) -> bool:
    return bool(state.projected_gravity[2] < UPRIGHT_GRAVITY_Z)


def is_level(state: RobotState) -> bool:
    return bool(state.projected_gravity[2] < LEVEL_GRAVITY_Z)


def is_standing(state: RobotState) -> bool:
    """Upright with the trunk at standing height."""
    return bool(state.base.position[2] >= STANDING_TRUNK_HEIGHT and is_upright(state))


def is_at_rest(state: RobotState) -> bool:
    return bool(np.linalg.norm(state.imu.angular_velocity) < STABLE_ANGULAR_SPEED)


class StabilityMonitor:
    """Counts consecutive upright, at-rest ticks; ``stable`` once there are enough."""

    def __init__(self, ticks: int = STABLE_TICKS) -> None:
        self.required = int(ticks)
        self.count = 0

    def reset(self) -> None:
        self.count = 0

    def update(self, state: RobotState) -> bool:
        self.count = self.count + 1 if (is_upright(state) and is_at_rest(state)) else 0
        return self.stable

    @property
    def stable(self) -> bool:
        return self.count >= self.required
