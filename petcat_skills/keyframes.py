"""Keyframes and timing of the scripted skills (``lie_belly``, ``get_up``, the cat postures
``sit``, ``groom`` and ``eat``) and ``stay``'s gains.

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


def righting_pose(side: int, over: tuple[float, float, float],
                  push: tuple[float, float, float]) -> np.ndarray:
    """The righting swing for a robot lying on its ``side`` (+1 right, body -y down; -1
    left): the legs of the upper side reach ``over`` the trunk, those underneath take
    ``push`` (hip angles signed for side +1, mirrored for -1). A positive hip angle swings a
    foot toward body +y, so with |hip| large and the thigh past vertical the legs go over
    the trunk and roll it onto its belly."""
    down = "R" if side > 0 else "L"
    pose = []
    for leg in robot.LEG_NAMES:
        hip, thigh, calf = push if leg.endswith(down) else over
        pose += [side * hip, thigh, calf]
    return np.array(pose)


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

    Every pose lies inside the range a real Go1 may be sent (``robot.ENFORCE_LOWER/UPPER``;
    tests/test_skills.py checks it). Tuned inside it by CMA-ES (the ``cma`` package) in the
    physics with the motors' torque-speed line: ``python scripts/tune_get_up.py
    --generations 6 --popsize 8 --n 100 --sigma 0.1`` (48 candidates x 100 training falls,
    seed 1000, 34 min niced on a shared machine; cost = failures, falls over the Go1
    joint-speed limit, mean time-to-stand), started from the keyframes before it (themselves
    tuned without the torque-speed line, then kd raised by hand to 3.5). On 800 falls
    never used in tuning (seeds 0, 2000 and 5) both stand up from every one; falls taking a
    joint past its no-load speed: 3 of 800 (before: 10 of 800), all back-driven while the
    motor brakes.
    """

    # righting: the upper legs reach over the body toward the side that is down ...
    right_hip: float = 0.663
    right_thigh: float = 2.367
    right_calf: float = -2.06
    right_ramp_ticks: int = 4
    right_hold_ticks: int = 40
    right_kp: float = 78.016
    # ... and the legs underneath push (hip signed as for the right side down)
    push_hip: float = 0.014
    push_thigh: float = 2.813
    push_calf: float = -2.245
    # fold back under the belly after a righting swing, then look again
    fold_ramp_ticks: int = 4
    fold_hold_ticks: int = 0
    # belly-down: tuck into BELLY_POSE before standing
    tuck_ramp_ticks: int = 4
    tuck_hold_ticks: int = 30
    tuck_kp: float = 57.327
    # stand: BELLY_POSE -> STAND_POSE
    stand_ramp_ticks: int = 60
    stand_hold_ticks: int = 0
    stand_kp: float = 95.655
    #: joint damping of every phase (explicit Euler is stable here up to KD_MAX = 5)
    kd: float = 2.902
    #: projected gravity z below this counts as belly-down (ready to tuck and stand)
    belly_down_gravity_z: float = -0.6
    #: |projected gravity y| below this counts as flat on the back (no side to roll to)
    back_gravity_y: float = 0.143
    tuck_pose: tuple[float, ...] = field(default=tuple(BELLY_POSE))
    stand_pose: tuple[float, ...] = field(default=tuple(STAND_POSE))


#: The hand-set start point of the tuning (kept for comparison: eval and tuner take it).
GET_UP_HAND_SET = GetUpKeyframes(
    right_hip=0.86, right_thigh=3.5, right_calf=-2.7, right_ramp_ticks=10, right_hold_ticks=25,
    right_kp=80.0, fold_ramp_ticks=15, fold_hold_ticks=10, tuck_ramp_ticks=15,
    tuck_hold_ticks=20, tuck_kp=80.0, stand_ramp_ticks=40, stand_hold_ticks=25, stand_kp=80.0,
    kd=2.0, belly_down_gravity_z=-0.8, back_gravity_y=0.1,
)


#: A cat sit: hind legs folded under the trunk, front legs nearly straight. In the living
#: room it rests at trunk z 0.157 m, 21 degrees nose-up (projected gravity z -0.933: level
#: by ``fall.LEVEL_GRAVITY_Z``), every foot on the floor; measured with the stand -> sit
#: ramp of ``SIT`` below.
SIT_POSE = np.array([0.1, 0.2, -1.3, -0.1, 0.2, -1.3, 0.1, 2.0, -2.7, -0.1, 2.0, -2.7])
#: Head down at the food bowl: front legs bent, hind legs standing (trunk z 0.197 m, 22
#: degrees nose-down, projected gravity z -0.929).
EAT_POSE = np.array([0.1, 1.3, -2.5, -0.1, 1.3, -2.5, 0.1, 0.9, -1.8, -0.1, 0.9, -1.8])


def _with(pose: np.ndarray, **legs: tuple[float, float, float]) -> tuple[float, ...]:
    """``pose`` with the named legs (``FR``, ``FL``, ``RR``, ``RL``) set to (hip, thigh, calf)."""
    out = np.array(pose, dtype=float)
    for leg, joints in legs.items():
        i = robot.LEG_NAMES.index(leg)
        out[3 * i:3 * i + 3] = joints
    return tuple(out)


#: Grooming: a fore paw raised to the chin (foot 0.2 m up), licked in small calf strokes.
_PAW_UP = (-0.1, -0.2, -2.2)
_LICK = (-0.2, -0.2, -1.85)


def _mirror(joints: tuple[float, float, float]) -> tuple[float, float, float]:
    return (-joints[0], joints[1], joints[2])


@dataclass(frozen=True)
class PostureKeyframes:
    """A scripted posture: one ramp from wherever it starts to ``pose``, then the keyframes
    of ``cycle`` (pose, ticks to reach it) in a loop for as long as it runs. ``done`` once
    the ramp and ``settle_ticks`` have passed."""

    pose: tuple[float, ...]
    ramp_ticks: int = 100
    kp: float = 60.0
    kd: float = 2.0
    settle_ticks: int = 25
    cycle: tuple[tuple[tuple[float, ...], int], ...] = ()


_SIT = tuple(SIT_POSE)
_LEFT_UP, _LEFT_LICK = _with(SIT_POSE, FL=_PAW_UP), _with(SIT_POSE, FL=_LICK)
_RIGHT_UP = _with(SIT_POSE, FR=_mirror(_PAW_UP))
_RIGHT_LICK = _with(SIT_POSE, FR=_mirror(_LICK))
_EAT_UP = _with(EAT_POSE, FR=(0.1, 1.3, -2.35), FL=(-0.1, 1.3, -2.35))

STAY = StayGains()
LIE_BELLY = LieBellyKeyframes()
GET_UP = GetUpKeyframes()
SIT = PostureKeyframes(pose=_SIT)
#: sit, then lick the left fore paw (4 strokes), put it down, the same with the right
GROOM = PostureKeyframes(pose=_SIT, cycle=(
    (_LEFT_UP, 40), *((_LEFT_LICK, 15), (_LEFT_UP, 15)) * 4, (_SIT, 40), (_SIT, 50),
    (_RIGHT_UP, 40), *((_RIGHT_LICK, 15), (_RIGHT_UP, 15)) * 4, (_SIT, 40), (_SIT, 50)))
#: head down at the bowl, lapping: the front calves bob 0.15 rad
EAT = PostureKeyframes(pose=tuple(EAT_POSE), ramp_ticks=60,
                       cycle=((_EAT_UP, 25), (tuple(EAT_POSE), 25)))
