"""The behavioural-mode attractor: six modes, mood-biased transitions and per-mode skill masks.

``MODE_TABLE`` below is THE table of the attractor (README "Behavioural modes" is printed
from it by ``mode_table_markdown()``): for each mode, the skills it allows, the skills it
hard-blocks, how mood dims 0-2 bias the chance of entering it, and what kind of goal the
walk skill is given in it. Every skill that is neither allowed nor blocked is *out of list*
and becomes HOLD with probability 0.70 (a soft mask, as in the paper, so PPO still sees a
gradient through the skills a mode discourages). HOLD is allowed everywhere.

Transitions run on continuous time: checks happen every 4.0 s after the attractor starts,
and a check only resamples the mode once it has been held for >= 8.0 s. Mode changes are
stamped with the check time itself, never with the time a caller happened to look, so
dwell times are exact whatever the caller's step size.
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from petcat_msgs_py.types import BRAIN_SKILLS, Mode, SkillId

MODES: tuple[Mode, ...] = tuple(Mode)
TEMPERATURE = 0.8
MIN_DWELL_S = 8.0
CHECK_INTERVAL_S = 4.0
SUPPRESSION_PROBABILITY = 0.70
# The persistence bonus stops growing after this many minimum dwells. Growing without end it
# made a mode absorbing: the leave probability per check fell as (1 + t / dwell)^-(p / T),
# which for p / T > 1 sums to less than one, so some visits never ended (a house cat held
# OBSERVING for the last 37 minutes of an hour on the graph). Saturated, every check leaves
# with at least a fixed probability, so a visit's length has a geometric tail.
PERSISTENCE_SATURATION_DWELLS = 4.0
# Tolerance for "held >= 8 s" so a dwell of exactly 8 s computed in floating point counts.
_TIME_EPS = 1e-9


class GoalKind(str, enum.Enum):
    """What /petcat/goal points at in a mode (see ``decision.GoalSelector``)."""

    BALL = "ball"  # the play target itself
    STALK = "stalk"  # short, slow approach steps toward the play target, stopping short of it
    WAYPOINT = "waypoint"  # a fresh random free point inside the room
    COMFORT = "comfort"  # the nearest soft spot (couch, cat bed)
    VANTAGE = "vantage"  # the warm spot under the window, or the elevated couch


@dataclass(frozen=True)
class ModeSpec:
    allowed: frozenset[SkillId]
    blocked: frozenset[SkillId]
    mood_bias: tuple[float, float, float]
    """logit bias per unit of (energy, alertness, sociability)"""
    goal: GoalKind
    meaning: str


def _skills(*names: str) -> frozenset[SkillId]:
    return frozenset(SkillId[n.upper()] for n in names) | {SkillId.HOLD}


#: THE per-mode table. Allowed lists include HOLD; blocked skills always become HOLD.
MODE_TABLE: dict[Mode, ModeSpec] = {
    Mode.RESTING: ModeSpec(
        allowed=_skills("lie_belly", "crouch", "stay"),
        blocked=frozenset({SkillId.WALK}),
        mood_bias=(-1.5, -0.5, 0.0),
        goal=GoalKind.COMFORT,
        meaning="low energy: settle down, loaf",
    ),
    Mode.OBSERVING: ModeSpec(
        allowed=_skills("stay", "crouch", "walk"),
        blocked=frozenset(),
        mood_bias=(-0.3, 1.2, 0.3),
        goal=GoalKind.VANTAGE,
        meaning="alert but calm: watch, move to a vantage point",
    ),
    Mode.STALKING: ModeSpec(
        allowed=_skills("walk", "crouch", "stay"),
        blocked=frozenset(),
        mood_bias=(0.5, 1.0, -0.5),
        goal=GoalKind.STALK,
        meaning="alert, energetic, unsocial: creep up on the ball in short steps",
    ),
    Mode.PLAYING: ModeSpec(
        allowed=_skills("walk", "crouch", "stay"),
        blocked=frozenset(),
        mood_bias=(1.2, 0.0, 1.0),
        goal=GoalKind.BALL,
        meaning="energetic and social: go for the ball",
    ),
    Mode.GROOMING: ModeSpec(
        allowed=_skills("stay", "crouch", "lie_belly"),
        blocked=frozenset({SkillId.WALK}),
        mood_bias=(-0.8, -0.8, -0.5),
        goal=GoalKind.COMFORT,
        meaning="calm and self-absorbed: stay put",
    ),
    Mode.EXPLORING: ModeSpec(
        allowed=_skills("walk", "stay"),
        blocked=frozenset(),
        mood_bias=(1.0, 0.3, 0.0),
        goal=GoalKind.WAYPOINT,
        meaning="energetic: wander to fresh places in the room",
    ),
}
_BIAS_MATRIX = np.array([MODE_TABLE[m].mood_bias for m in MODES])  # (6 modes, 3 mood dims)


class SkillStatus(str, enum.Enum):
    ALLOWED = "allowed"
    OUT_OF_LIST = "out_of_list"
    BLOCKED = "blocked"


def skill_status(mode: Mode, skill: SkillId) -> SkillStatus:
    spec = MODE_TABLE[mode]
    if skill in spec.blocked:
        return SkillStatus.BLOCKED
    if skill in spec.allowed:
        return SkillStatus.ALLOWED
    return SkillStatus.OUT_OF_LIST


def mode_table_markdown() -> str:
    """The table as Markdown, for the README."""
    rows = [
        "| mode | allowed | hard-blocked | out of list (HOLD w.p. 0.70) | mood bias "
        "(energy, alertness, sociability) | walk goal |",
        "|---|---|---|---|---|---|",
    ]
    for mode in MODES:
        spec = MODE_TABLE[mode]

        def names(status: SkillStatus, mode: Mode = mode) -> str:
            found = [s.skill_name for s in BRAIN_SKILLS if skill_status(mode, s) is status]
            return ", ".join(found) or "-"

        bias = ", ".join(f"{b:+.1f}" for b in spec.mood_bias)
        rows.append(
            f"| {mode.value} | {names(SkillStatus.ALLOWED)} | {names(SkillStatus.BLOCKED)} | "
            f"{names(SkillStatus.OUT_OF_LIST)} | {bias} | {spec.goal.value} |"
        )
    return "\n".join(rows)


def mode_probabilities(
    mood_drive: np.ndarray, temperature: float = TEMPERATURE
) -> np.ndarray:
    """softmax((B @ m[0:3]) / T) over MODES; uniform when the mood is zero."""
    logits = _BIAS_MATRIX @ np.asarray(mood_drive, dtype=np.float64) / temperature
    logits -= logits.max()
    p = np.exp(logits)
    return p / p.sum()


# --------------------------------------------------------------------------- transitions


@dataclass(frozen=True)
class ModeChange:
    time: float
    previous: Mode | None
    mode: Mode
    reason: str  # "initial", "sampled", "forced", "released", "tired"


class ModeAttractor:
    """The low-frequency mode policy. Times are seconds on any monotonic clock."""

    def __init__(
        self,
        rng: np.random.Generator | int | None = 0,
        temperature: float = TEMPERATURE,
        min_dwell: float = MIN_DWELL_S,
        check_interval: float = CHECK_INTERVAL_S,
        persistence: float = 0.0,
    ) -> None:
        """``persistence``: the current mode's logit at a check grows by persistence x
        log(1 + time in mode / min dwell), the accumulated time-in-mode the paper names as
        an attractor input (0, the paper's release: a check redraws from the mood alone);
        the time counts up to ``PERSISTENCE_SATURATION_DWELLS`` minimum dwells."""
        if temperature <= 0 or min_dwell < 0 or check_interval <= 0 or persistence < 0:
            raise ValueError("temperature and check_interval must be > 0, min_dwell and "
                             "persistence >= 0")
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.temperature = temperature
        self.min_dwell = min_dwell
        self.check_interval = check_interval
        self.persistence = persistence
        self.mode: Mode | None = None
        self.entered_at = 0.0
        self.settled_at = 0.0
        """since when the current mode's persistence accrues (its entry, or a ``restart``)"""
        self.forced: Mode | None = None
        self.history: list[ModeChange] = []
        self._origin = 0.0
        self._checks_done = 0

    def start(
        self, now: float, mood_drive: np.ndarray, initial_mode: Mode | None = None
    ) -> ModeChange:
        """Enter the initial mode (sampled from the mood softmax when not given)."""
        self._origin = float(now)
        self._checks_done = 0
        self.history = []
        mode = initial_mode if initial_mode is not None else self._sample(mood_drive)
        return self._enter(mode, now, "initial")

    def next_check_time(self) -> float:
        return self._origin + (self._checks_done + 1) * self.check_interval

    def check(self, mood_drive: np.ndarray, hold: bool = False) -> ModeChange | None:
        """Run the next scheduled check at ``next_check_time()``; returns the change, if any.
        ``hold``: the mode may not change at this check (a nap that is not over)."""
        if self.mode is None:
            raise RuntimeError("ModeAttractor.start() must be called first")
        t = self.next_check_time()
        self._checks_done += 1
        if hold or self.forced is not None or t - self.entered_at < self.min_dwell - _TIME_EPS:
            return None
        mode = self._sample(mood_drive, time_in_mode=t - self.settled_at)
        if mode == self.mode:
            return None
        return self._enter(mode, t, "sampled")

    def force(self, mode: Mode | None, now: float) -> ModeChange | None:
        """Pin the mode (``None`` releases it; the dwell then counts from its entry)."""
        self.forced = mode
        if mode is None:
            return None
        if mode == self.mode:
            return None
        return self._enter(mode, now, "forced")

    def switch(self, mode: Mode, now: float, reason: str) -> ModeChange | None:
        """Enter ``mode`` now, whatever the dwell (a drive's doing, e.g. an exhausted cat
        falls asleep); unlike ``force`` it pins nothing: later checks sample as usual."""
        if mode == self.mode:
            return None
        return self._enter(mode, now, reason)

    def restart_persistence(self, now: float) -> None:
        """The current mode's persistence accrues afresh from ``now`` (a nap held the mode
        by itself: its length must not make the waking cat's mode stick)."""
        self.settled_at = float(now)

    def time_in_mode(self, now: float) -> float:
        return float(now) - self.entered_at

    def shift_time(self, offset: float) -> None:
        """Move every stored time by ``offset`` (the clock was reset, e.g. a sim restart)."""
        self._origin += offset
        self.entered_at += offset
        self.settled_at += offset

    def probabilities(self, mood_drive: np.ndarray, time_in_mode: float = 0.0) -> np.ndarray:
        """The mode softmax at a check, the current mode favoured by its time so far."""
        p = mode_probabilities(mood_drive, self.temperature)
        if self.persistence > 0 and self.mode is not None and time_in_mode > 0:
            dwells = min(time_in_mode / max(self.min_dwell, 1.0), PERSISTENCE_SATURATION_DWELLS)
            stay = self.persistence * np.log1p(dwells)
            p = p.copy()
            p[MODES.index(self.mode)] *= np.exp(stay / self.temperature)
            p /= p.sum()
        return p

    def _sample(self, mood_drive: np.ndarray, time_in_mode: float = 0.0) -> Mode:
        p = self.probabilities(mood_drive, time_in_mode)
        return MODES[int(self._rng.choice(len(MODES), p=p))]

    def _enter(self, mode: Mode, t: float, reason: str) -> ModeChange:
        change = ModeChange(time=float(t), previous=self.mode, mode=mode, reason=reason)
        self.mode, self.entered_at, self.settled_at = mode, float(t), float(t)
        self.history.append(change)
        return change


# --------------------------------------------------------------------------- masks


class Outcome(str, enum.Enum):
    """What the mask did to the policy's proposal; every decision records one."""

    PASSED = "passed"  # allowed in the mode
    OUT_OF_LIST_PASSED = "out_of_list_passed"  # out of list, survived the 30 % chance
    SUPPRESSED = "suppressed"  # out of list, replaced by HOLD
    HARD_BLOCKED = "hard_blocked"  # blocked in the mode, replaced by HOLD
    UNGATED = "ungated"  # attractor disabled: everything passes
    TO_REST_SPOT = "to_rest_spot"  # RESTING begun away from a comfort spot: walk there first
    TO_PERSON = "to_person"  # RESTING or GROOMING by a person: walk to their side first
    TO_FOOD = "to_food"  # hungry: walking to the food bowl, whatever the mode
    EATING = "eating"  # at the bowl, eating until the meal is over
    AFTER_MEAL = "after_meal"  # grooming after a meal


@dataclass(frozen=True)
class GateResult:
    proposed: SkillId
    skill: SkillId
    outcome: Outcome


@dataclass
class SkillGate:
    """Applies MODE_TABLE to a proposed skill and counts every outcome."""

    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    suppression_probability: float = SUPPRESSION_PROBABILITY
    counts: Counter = field(default_factory=Counter)
    """(mode name or "none", proposed skill name, outcome) -> count"""

    def apply(self, mode: Mode | None, proposed: SkillId) -> GateResult:
        proposed = SkillId(proposed)
        if mode is None:
            result = GateResult(proposed, proposed, Outcome.UNGATED)
        else:
            status = skill_status(mode, proposed)
            if status is SkillStatus.ALLOWED:
                result = GateResult(proposed, proposed, Outcome.PASSED)
            elif status is SkillStatus.BLOCKED:
                result = GateResult(proposed, SkillId.HOLD, Outcome.HARD_BLOCKED)
            elif self.rng.random() < self.suppression_probability:
                result = GateResult(proposed, SkillId.HOLD, Outcome.SUPPRESSED)
            else:
                result = GateResult(proposed, proposed, Outcome.OUT_OF_LIST_PASSED)
        mode_name = mode.value if mode is not None else "none"
        self.counts[(mode_name, proposed.skill_name, result.outcome.value)] += 1
        return result

    def outcome_totals(self) -> dict[str, int]:
        totals: Counter = Counter()
        for (_, _, outcome), n in self.counts.items():
            totals[outcome] += n
        return dict(totals)
