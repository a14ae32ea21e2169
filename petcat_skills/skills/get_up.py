"""``get_up``: a closed-loop scripted PD keyframe sequence that stands the Go1 up from any
fallen pose (on its back, on a side, belly down, legs tangled).

One open-loop script cannot do this: a naive tuck-roll-fold-stand sequence stood up from 23
of 100 random falls and from none on the back (an early measurement). So the sequence looks
at the projected gravity between phases and picks the next one:

    RIGHT  swing the upper legs over the body and set the lower ones (keyframes.righting_pose)
           toward the side that is down (the sign of projected gravity y); on the back,
           where no side is down, alternate sides
    FOLD   fold the legs back under the belly and let the trunk come to rest; then look again:
           belly down -> TUCK, otherwise RIGHT again (also belly down after two failed
           stands: legs pinned under the trunk, which a roll frees)
    TUCK   settle into the folded belly pose (a safe, symmetric start for standing)
    STAND  ramp the folded pose to the standing pose; falling over on the way -> look again
    STANDING  hold the stand; ``done`` once upright and at rest for fall.STABLE_TICKS

Every phase is a PoseRamp from the previous phase's targets, so targets never jump inside
the skill. Everything is counted in ticks: the sequence is deterministic for a given start.
From a belly-down start it takes about 130 ticks, from the back or a side one or two
righting swings more (the tuned numbers and their measured success are in keyframes.py and
scripts/eval_skills.py).
"""

from __future__ import annotations

import enum

import numpy as np

from petcat_msgs_py.types import GET_UP_SKILL, MotorCommand, RobotState
from petcat_skills import fall, keyframes
from petcat_skills.skills.base import PoseRamp, Skill, SkillContext

#: Largest joint tracking error (rad) that still counts as "in the standing pose".
STAND_POSE_TOLERANCE = 0.3
#: Failed stands from belly-down before a righting roll is used to free pinned legs.
STAND_FAILURES_BEFORE_ROLL = 2


class Phase(enum.Enum):
    RIGHT = "right"
    FOLD = "fold"
    TUCK = "tuck"
    STAND = "stand"
    STANDING = "standing"


_PROGRESS = {Phase.RIGHT: 0.1, Phase.FOLD: 0.2, Phase.TUCK: 0.4, Phase.STAND: 0.5,
             Phase.STANDING: 0.9}


def roll_side(gravity: np.ndarray, back_gravity_y: float) -> int:
    """+1 when the right side (body -y) is down, -1 for the left, 0 flat on the back."""
    if gravity[1] < -back_gravity_y:
        return 1
    if gravity[1] > back_gravity_y:
        return -1
    return 0


class GetUpSkill(Skill):
    name = GET_UP_SKILL

    def __init__(self, frames: keyframes.GetUpKeyframes = keyframes.GET_UP) -> None:
        super().__init__()
        self.frames = frames
        self.phase = Phase.TUCK
        self.phase_tick = 0
        self.righting_swings = 0
        self.failed_stands = 0
        self.history: list[tuple[int, str]] = []
        self._ramp: PoseRamp | None = None
        self._hold = 0
        self._last_side = 0
        self._stability = fall.StabilityMonitor()

    # ------------------------------------------------------------------ phases
    def _enter(self, phase: Phase, start: np.ndarray, goal: np.ndarray, ramp: int, hold: int,
               kp: float) -> None:
        self.phase = phase
        self.phase_tick = 0
        self._ramp = PoseRamp(start, goal, ramp, kp, self.frames.kd)
        self._hold = hold
        self.history.append((self.ticks, phase.value))
        self._progress = max(self._progress, _PROGRESS[phase]) if phase != Phase.RIGHT \
            else _PROGRESS[phase]

    def _choose(self, state: RobotState, start: np.ndarray) -> None:
        """Look at the trunk and pick the next phase: tuck when belly-down, else right it.

        Belly-down after STAND_FAILURES_BEFORE_ROLL failed stands means legs pinned under the
        trunk (measured: front legs folded backwards under the body, which tucking never
        frees); a roll takes the weight off them, so that case gets a righting swing too.
        """
        f = self.frames
        g = state.projected_gravity
        pinned = self.failed_stands >= STAND_FAILURES_BEFORE_ROLL
        if g[2] < f.belly_down_gravity_z and not pinned:
            self._enter(Phase.TUCK, start, np.asarray(f.tuck_pose), f.tuck_ramp_ticks,
                        f.tuck_hold_ticks, f.tuck_kp)
            return
        self.failed_stands = 0
        side = roll_side(g, f.back_gravity_y)
        if side == 0:
            # Flat on the back: try the other side than last time (first try: right).
            side = -self._last_side if self._last_side else 1
        self._last_side = side
        self.righting_swings += 1
        goal = keyframes.righting_pose(side, (f.right_hip, f.right_thigh, f.right_calf),
                                       (f.push_hip, f.push_thigh, f.push_calf))
        self._enter(Phase.RIGHT, start, goal, f.right_ramp_ticks, f.right_hold_ticks,
                    f.right_kp)

    def _on_activate(self, state: RobotState) -> None:
        self.righting_swings = 0
        self.failed_stands = 0
        self.history = []
        self._last_side = 0
        self._stability.reset()
        self._choose(state, state.joints.position)

    # ------------------------------------------------------------------ stepping
    def _on_step(self, state: RobotState, context: SkillContext) -> MotorCommand:
        assert self._ramp is not None, "activate() before step()"
        f = self.frames
        if self.phase in (Phase.STAND, Phase.STANDING) and fall.is_fallen(state):
            self.failed_stands += 1
            self._done = False
            self._stability.reset()
            self._choose(state, self._ramp.target(self.phase_tick))
        cmd = self._ramp.command(self.phase_tick)
        self.phase_tick += 1
        if self.phase == Phase.STANDING:
            near_pose = np.max(np.abs(state.joints.position - self._ramp.goal)) \
                < STAND_POSE_TOLERANCE
            if self._stability.update(state) and near_pose:
                self._done = True
                self._progress = 1.0
            return cmd
        if self.phase_tick < self._ramp.ticks + self._hold:
            return cmd
        here = self._ramp.goal
        if self.phase == Phase.RIGHT:
            self._enter(Phase.FOLD, here, np.asarray(f.tuck_pose), f.fold_ramp_ticks,
                        f.fold_hold_ticks, f.tuck_kp)
        elif self.phase == Phase.FOLD:
            self._choose(state, here)
        elif self.phase == Phase.TUCK:
            if state.projected_gravity[2] < f.belly_down_gravity_z:
                self._enter(Phase.STAND, here, np.asarray(f.stand_pose), f.stand_ramp_ticks,
                            f.stand_hold_ticks, f.stand_kp)
            else:
                self._choose(state, here)
        elif self.phase == Phase.STAND:
            if fall.is_upright(state):
                self.failed_stands = 0
                self._enter(Phase.STANDING, here, here, 1, 0, f.stand_kp)
            else:
                self.failed_stands += 1
                self._choose(state, here)
        return cmd
