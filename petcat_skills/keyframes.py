"""Keyframes and timing of the scripted skills (``lie_belly``, ``get_up``) and ``stay``'s gains.

Poses are 12-vectors in JOINT_NAMES order (FR, FL, RR, RL x hip, thigh, calf). Durations
are control ticks (20 ms). The ``get_up`` numbers were tuned in simulation by
``scripts/tune_get_up.py`` on training seeds disjoint from the evaluation seeds of
``scripts/eval_skills.py``; the provenance of each tuned value is in ``GET_UP``'s comment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from petcat_msgs_py import robot

#: Standing (the walking teacher's default pose; trunk z 0.278 m).
STAND_POSE = robot.HOME_POSE
#: Lying on the belly with the legs folded under (Playground ``pre_recovery``; trunk z 0.058 m).
BELLY_POSE = robot.BELLY_POSE
#: A low four-footed crouch (trunk z about 0.19 m); a pose to test ``stay`` in until the
#: learned ``crouch`` skill exists.
CROUCH_POSE = np.array([0.1, 1.25, -2.45, -0.1, 1.25, -2.45, 0.1, 1.25, -2.45, -0.1, 1.25, -2.45])


def legs_over_pose(hip: float, thigh: float, calf: float) -> np.ndarray:
    """Every leg at the same (hip, thigh, calf): with |hip| large and the thigh past
    vertical, all four legs swing over the trunk to one side, which rolls it over.
    The sign of ``hip`` picks the side (+ rolls a robot lying on its right side, body -y
    down, onto its belly; - the left side)."""
    return np.array([hip, thigh, calf] * len(robot.LEG_NAMES))


@dataclass(frozen=True)
class StayGains:
    """``stay``: a stiff PD on the frozen pose plus the torque that held it at activation."""

    kp: float = 80.0
    kd: float = 2.0


@dataclass(frozen=True)
class LieBellyKeyframes:
    """``lie_belly``: one smooth ramp to BELLY_POSE, then hold until settled."""

    pose: tuple[float, ...] = tuple(BELLY_POSE)
    ramp_ticks: int = 100
    kp: float = 60.0
    kd: float = 2.0
    #: ticks after the ramp before ``done`` (the trunk settles on the floor)
    settle_ticks: int = 50


@dataclass(frozen=True)
class GetUpKeyframes:
    """``get_up``: a closed-loop keyframe sequence (see skills/get_up.py for the phases).

    Tuned by ``python scripts/tune_get_up.py --start hand_set --generations 16 --popsize 10
    --n 80 --seed 1000`` (CMA-ES, 160 candidates x 80 training falls, 18 min on one shared
    core; cost = failures, mean time-to-stand and joint over-speed). GET_UP_HAND_SET -> tuned,
    re-checked on 200 fresh falls (seed 2000): success 99.5 % -> 100 %, mean time-to-stand
    2.63 s -> 1.38 s. The righting pose ends up at the joint limits: every leg as far over the
    body as it goes. (The tuning ran before skills/get_up.py learned to roll free legs pinned
    under the trunk; that rule only acts after two failed stands.)
    """

    # righting: legs over the body toward the side that is down
    right_hip: float = 0.863
    right_thigh: float = 4.45
    right_calf: float = -2.8
    right_ramp_ticks: int = 9
    right_hold_ticks: int = 5
    right_kp: float = 80.218
    # fold back under the belly after a righting swing, then look again
    fold_ramp_ticks: int = 10
    fold_hold_ticks: int = 0
    # belly-down: tuck into BELLY_POSE before standing
    tuck_ramp_ticks: int = 13
    tuck_hold_ticks: int = 0
    tuck_kp: float = 58.51
    # stand: BELLY_POSE -> STAND_POSE
    stand_ramp_ticks: int = 15
    stand_hold_ticks: int = 23
    stand_kp: float = 82.545
    #: joint damping of every phase (explicit Euler is stable here up to KD_MAX = 5)
    kd: float = 3.0
    #: projected gravity z below this counts as belly-down (ready to tuck and stand)
    belly_down_gravity_z: float = -0.738
    #: |projected gravity y| below this counts as flat on the back (no side to roll to)
    back_gravity_y: float = 0.02
    tuck_pose: tuple[float, ...] = field(default=tuple(BELLY_POSE))
    stand_pose: tuple[float, ...] = field(default=tuple(STAND_POSE))


#: The hand-set start point of the tuning (kept for comparison: eval and tuner take it).
GET_UP_HAND_SET = GetUpKeyframes(
    right_hip=0.86, right_thigh=3.5, right_calf=-2.7, right_ramp_ticks=10, right_hold_ticks=25,
    right_kp=80.0, fold_ramp_ticks=15, fold_hold_ticks=10, tuck_ramp_ticks=15,
    tuck_hold_ticks=20, tuck_kp=80.0, stand_ramp_ticks=40, stand_hold_ticks=25, stand_kp=80.0,
    kd=2.0, belly_down_gravity_z=-0.8, back_gravity_y=0.1,
)


STAY = StayGains()
LIE_BELLY = LieBellyKeyframes()
GET_UP = GetUpKeyframes()
