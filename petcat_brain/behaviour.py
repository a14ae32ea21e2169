"""What a brain env episode looked like, from the robot's state (no skill labels).

Sampled with the reward streams (10 Hz of sim time): the posture from the trunk
and the legs (``petcat_brain.posture``: lying, sitting, crouched, standing, grooming,
eating, active, fallen), whether the trunk is
in a comfort spot, how near the ball is and whether a paw touches it; per decision, whether
the walk goal was reached and the mode. ``summary()`` gives the episode's metrics, the same
for every policy, so a trained brain and a random one can be compared on what they do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from petcat_brain import posture
from petcat_brain.decision import in_nap_spot
from petcat_brain.geometry import distance_to_footprint
from petcat_sim.scene import BALL_RADIUS

#: Trunk centre within this distance (m) of a soft footprint: in a comfort spot.
COMFORT_SPOT_DISTANCE = 0.3
#: Trunk within this distance (m) of the ball: at the ball.
NEAR_BALL = 0.6
#: A paw this close (m) to the ball's surface touches it.
PAW_TOUCH = 0.04
#: A walk goal counts as reached when the trunk ends its decision this close (m) to it.
GOAL_REACHED = 0.35

METRICS = (*(f"{c}_pct" for c in posture.CATEGORIES),
           "comfort_spot_pct", "lying_in_nap_spot_pct", "near_ball_pct", "ball_touch_pct",
           "ball_moved_m", "ball_pushed_m",
           "walk_goals_reached_pct", "mode_switches_per_min", "skill_switches_per_min")


@dataclass
class BehaviourTracker:
    """One episode's samples; ``soft`` are the comfort footprints of the room."""

    soft: list = field(default_factory=list)
    nap_spots: list = field(default_factory=list)
    """footprints of the comfort spots a cat naps in (``decision.nap_footprints``)"""
    bowl: np.ndarray | None = None
    """the food bowl's xy (eating is counted there only), None without one"""
    times: list[float] = field(default_factory=list)
    height: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    gravity_z: list[float] = field(default_factory=list)
    gravity_x: list[float] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    xy: list[np.ndarray] = field(default_factory=list)
    ball_xy: list[np.ndarray] = field(default_factory=list)
    in_comfort: list[bool] = field(default_factory=list)
    near_ball: list[bool] = field(default_factory=list)
    touching: list[bool] = field(default_factory=list)
    ball_path_m: float = 0.0
    walk_goals: int = 0
    walk_goals_reached: int = 0
    mode_switches: int = 0
    skill_switches: int = 0
    _last_ball: np.ndarray | None = None
    _last_mode: str | None = None

    def sample(self, t: float, position: np.ndarray, planar_speed: float, gravity_z: float,
               ball: np.ndarray | None, paws: np.ndarray, gravity_x: float = 0.0,
               joints: np.ndarray | None = None) -> None:
        self.times.append(t)
        self.height.append(float(position[2]))
        self.speed.append(planar_speed)
        self.gravity_z.append(gravity_z)
        xy = position[:2]
        self.gravity_x.append(gravity_x)
        self.xy.append(np.array(xy, dtype=float))
        if joints is not None:
            self.joints.append(np.array(joints, dtype=float))
        self.in_comfort.append(any(distance_to_footprint(xy, f) <= COMFORT_SPOT_DISTANCE
                                   for f in self.soft))
        self.ball_xy.append(np.full(2, np.nan) if ball is None else np.array(ball[:2], float))
        if ball is None:
            self.near_ball.append(False)
            self.touching.append(False)
            return
        self.near_ball.append(bool(np.hypot(*(ball[:2] - xy)) < NEAR_BALL))
        gap = np.min(np.linalg.norm(paws - ball, axis=1)) - BALL_RADIUS
        self.touching.append(bool(gap < PAW_TOUCH))
        if self._last_ball is not None:
            self.ball_path_m += float(np.hypot(*(ball[:2] - self._last_ball[:2])))
        self._last_ball = ball.copy()

    def decision(self, mode: str, walked_to: np.ndarray | None,
                 position: np.ndarray) -> None:
        """After a decision's period: its mode, and the walk goal it had (if it walked)."""
        if self._last_mode is not None and mode != self._last_mode:
            self.mode_switches += 1
        self._last_mode = mode
        if walked_to is not None:
            self.walk_goals += 1
            self.walk_goals_reached += int(np.hypot(*(position[:2] - walked_to[:2]))
                                           < GOAL_REACHED)

    def summary(self) -> dict[str, float | None]:
        """The episode's metrics (METRICS), percentages of the sampled time; None where
        there is nothing to measure (no walk decision, no samples)."""
        t = np.asarray(self.times)
        minutes = (t[-1] - t[0]) / 60.0 if len(t) > 1 else float("nan")
        out: dict[str, float | None] = {}
        if len(t):
            legs = len(self.joints) == len(t)
            cats = posture.classify(
                np.asarray(self.height), np.asarray(self.speed), np.asarray(self.gravity_z),
                gravity_x=np.asarray(self.gravity_x) if legs else None,
                joints=np.asarray(self.joints) if legs else None,
                xy=np.asarray(self.xy), bowl_xy=self.bowl)
            for c in posture.CATEGORIES:
                out[f"{c}_pct"] = 100.0 * float(np.mean(cats == c))
        else:
            out.update({f"{c}_pct": None for c in posture.CATEGORIES})

        def pct(flags: list[bool]) -> float:
            return 100.0 * float(np.mean(flags)) if flags else None

        out["comfort_spot_pct"] = pct(self.in_comfort)
        if len(t):
            lying = cats == "lying"
            spot = np.array([in_nap_spot(xy, self.nap_spots) for xy in self.xy])
            out["lying_in_nap_spot_pct"] = (100.0 * float(np.mean(spot[lying]))
                                            if lying.any() else None)
        else:
            out["lying_in_nap_spot_pct"] = None
        out["near_ball_pct"] = pct(self.near_ball)
        out["ball_touch_pct"] = pct(self.touching)
        out["ball_moved_m"] = self.ball_path_m
        seen = [i for i, b in enumerate(self.ball_xy) if np.isfinite(b).all()]
        out["ball_pushed_m"] = posture.ball_pushed_m(
            np.asarray([self.ball_xy[i] for i in seen]).reshape(-1, 2),
            np.asarray([self.xy[i] for i in seen]).reshape(-1, 2),
            np.asarray([self.speed[i] for i in seen]))
        out["walk_goals_reached_pct"] = (100.0 * self.walk_goals_reached / self.walk_goals
                                         if self.walk_goals else None)  # (JSON: no NaN)
        out["mode_switches_per_min"] = self.mode_switches / minutes
        out["skill_switches_per_min"] = self.skill_switches / minutes
        return out
