"""BrainCore: mood + attractor + policy + masks + goals, as one object (no rclpy).

The node and the gym env both drive a BrainCore, so they run one implementation:

- the node calls ``decide(inputs, now)`` (observe -> policy -> mask -> goal);
- the env calls ``observe(inputs, now)``, lets PPO choose the action, then
  ``apply(action, inputs, now)`` — the same masks and goals as the node.

Time is continuous seconds on any clock; ``advance(now)`` moves the mood to every attractor
check time in turn (exact OU steps), runs the check there, and then on to ``now``.
"""

from __future__ import annotations

import io
import logging
import math
import pathlib
import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from petcat_brain.attractor import (
    GateResult,
    ModeAttractor,
    ModeChange,
    Outcome,
    SkillGate,
    SkillStatus,
    skill_status,
)
from petcat_brain.decision import NAP_SPOT_DISTANCE, DecisionPeriodSampler, GoalSelector
from petcat_brain.drives import Drives
from petcat_brain.geometry import distance_to_footprint
from petcat_brain.installed import mask_uninstalled
from petcat_brain.mood import TOUCH_MOOD, MoodProcess, RewardWeights
from petcat_brain.observation import ObservationInputs, build_brain_observation
from petcat_brain.personality import Personality
from petcat_msgs_py.entities import Entity
from petcat_msgs_py.types import BRAIN_SKILLS, Mode, SkillId
from petcat_runtime import manifest

log = logging.getLogger(__name__)

BRAIN_MODEL = "brain.zip"
TRAIN_COMMAND = "python scripts/train_brain.py"
POLICY_KINDS = ("auto", "trained", "random")

#: Touches closer together than this (s) move the mood once.
TOUCH_REFRACTORY_S = 1.0
#: The mood dimension that decides whether a cat goes to a person.
SOCIABILITY = 2
#: A walk to the rest spot (``Personality.walk_to_rest``) has arrived this close (m).
REST_SPOT_REACHED = 0.35
#: A nap (``DriveParams.nap_fatigue``) lies down whichever of these the brain chose.
NAP_LIES_DOWN = frozenset({SkillId.STAY, SkillId.CROUCH, SkillId.LIE_BELLY})
#: A walk decided this close (m) to its goal has arrived: a posture may replace it.
ARRIVED = 0.35
#: A walk to the rest spot gives up after this long (s) and rests where it is.
REST_WALK_TIMEOUT_S = 60.0
#: The trunk within this of the food bowl (m) is at the bowl: it may eat there, and only there.
AT_BOWL = 0.45
#: A hungry cat that has not reached its bowl after this long (s) gives up for now ...
FOOD_WALK_TIMEOUT_S = 120.0
#: ... and is this hungry afterwards (it tries again later).
HUNGER_AFTER_GIVING_UP = 0.5


# --------------------------------------------------------------------------- policies


class BrainPolicy(Protocol):
    """Maps the 15-dim observation to a skill index in Discrete(5)."""

    name: str

    def act(self, obs: np.ndarray) -> int: ...


class RandomPolicy:
    """Uniform over the five skills: the baseline, and the fallback without a trained model."""

    name = "uniform-random"

    def __init__(self, rng: np.random.Generator | int | None = 0) -> None:
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    def act(self, obs: np.ndarray) -> int:
        return int(self._rng.integers(len(BRAIN_SKILLS)))


class SB3Policy:
    """A trained Stable-Baselines3 PPO brain, loaded only after its sha256 is verified."""

    def __init__(self, path: pathlib.Path, seed: int = 0, deterministic: bool = False,
                 background: bool = False, data: bytes | None = None) -> None:
        """``data``: the file's verified bytes (``manifest.verified_bytes``), loaded instead
        of reading ``path`` again."""
        self.deterministic = deterministic
        self._data = data
        self.name = f"PPO {path.name}"
        self.model = None
        self._error: BaseException | None = None
        # Importing stable-baselines3 takes seconds on a small machine; the node loads in the
        # background so /petcat/mode is latched at once, and the first act() waits for it.
        self._loader = threading.Thread(target=self._load, args=(path, seed), daemon=True)
        self._loader.start()
        if not background:
            self._loader.join()

    def _load(self, path: pathlib.Path, seed: int) -> None:
        try:
            import torch
            from stable_baselines3 import PPO

            torch.manual_seed(seed)
            source = str(path) if self._data is None else io.BytesIO(self._data)
            self.model = PPO.load(source, device="cpu")
        except BaseException as exc:  # surfaced by act(), in the caller's thread
            self._error = exc

    @property
    def loaded(self) -> bool:
        """The background load has finished (or failed: act() then says why)."""
        return not self._loader.is_alive()

    def wait_loaded(self) -> None:
        """Until the background load has finished (or failed: act() then says why)."""
        self._loader.join()

    def act(self, obs: np.ndarray) -> int:
        self._loader.join()
        if self._error is not None:
            raise RuntimeError(f"{self.name} failed to load: {self._error!r}") from self._error
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return int(action)


def load_policy(kind: str = "auto", seed: int = 0,
                models_dir: pathlib.Path = manifest.MODELS_DIR,
                background: bool = False) -> tuple[BrainPolicy, str | None]:
    """The brain policy and a warning (None when the trained model was loaded).

    ``auto``: the trained model when ``models/brain.zip`` verifies, else uniform-random with
    a warning that says why; ``trained``: the model or ModelIntegrityError; ``random``.
    """
    if kind not in POLICY_KINDS:
        raise ValueError(f"policy {kind!r} is not one of {POLICY_KINDS}")
    if kind == "random":
        return RandomPolicy(seed), None
    try:
        data = manifest.verified_bytes(BRAIN_MODEL, models_dir)
    except manifest.ModelIntegrityError as exc:
        if kind == "trained":
            raise
        return RandomPolicy(seed), (
            f"no verified trained brain ({exc}); deciding with a UNIFORM-RANDOM policy "
            f"through the same masks. Train one with `{TRAIN_COMMAND}`."
        )
    return SB3Policy(models_dir / BRAIN_MODEL, seed=seed, background=background, data=data), None


# --------------------------------------------------------------------------- core


@dataclass(frozen=True)
class BrainConfig:
    seed: int = 0
    attractor_enabled: bool = True
    """False: no modes, no masks (the 'attractors off' ablation)"""
    mood_enabled: bool = True
    """False: mood held at zero (the 'no mood' ablation)"""
    decision_period: float | None = None
    """None: T ~ U(1.5, 4.0) s; a number: fixed T (the 'fixed period' ablation)"""
    initial_mode: Mode | None = None
    """None: sampled from the mood softmax at start"""
    forced_mode: Mode | None = None
    personality: Personality = field(default_factory=Personality)
    """attractor persistence, dwell, temperature, decision periods and mood (paper's)"""


@dataclass(frozen=True)
class Decision:
    time: float
    mode: Mode | None
    proposed: SkillId
    """what the policy chose"""
    skill: SkillId
    """what is dispatched after the mask (HOLD when suppressed or blocked)"""
    outcome: Outcome
    goal: np.ndarray
    """odom xyz for walk, fitting the mode"""
    observation: np.ndarray
    not_installed: bool = False
    """the policy chose a skill the executor cannot run (no verified policy): HOLD instead"""


class BrainCore:
    def __init__(self, config: BrainConfig | None = None, policy: BrainPolicy | None = None,
                 entities: tuple[Entity, ...] | None = None,
                 installed: frozenset[SkillId] | None = None) -> None:
        self.config = config or BrainConfig()
        self.installed = frozenset(SkillId) if installed is None else frozenset(installed)
        """skills a decision may dispatch (``installed_skills``); others become HOLD"""
        self._policy_given = policy
        self._entities = entities
        self.reset(self.config.seed)

    def reset(self, seed: int | None = None) -> None:
        """Fresh random streams (one per component, so ablations keep the others' draws)."""
        seed = self.config.seed if seed is None else seed
        # (spawned child i is the same whatever the count: the drives' stream, added last,
        # leaves the paper's five draws as they were)
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(7)]
        cfg = self.config
        p = cfg.personality
        self.mood = MoodProcess(p.mood, rng=streams[0], enabled=cfg.mood_enabled)
        self.attractor = ModeAttractor(
            rng=streams[1], temperature=p.temperature, min_dwell=p.min_dwell_s,
            persistence=p.mode_persistence) if cfg.attractor_enabled else None
        self.gate = SkillGate(rng=streams[2])
        self.goals = GoalSelector(streams[3], self._entities,
                                  spot_choice_m=p.spot_choice_m,
                                  watch_in_place=p.watch_in_place)
        self.periods = DecisionPeriodSampler(streams[4], fixed=cfg.decision_period,
                                             low=p.decision_period_s[0],
                                             high=p.decision_period_s[1])
        self.policy: BrainPolicy = self._policy_given or RandomPolicy(streams[5])
        self.dispatches: Counter = Counter()
        """(mode name or "none", skill name) -> decisions that dispatched that skill"""
        self.running = SkillId.STAY
        """the skill the executor was last asked to run (HOLD keeps it)"""
        self.blocked_holds_replaced = 0
        """times stay was sent because the running skill is blocked in the mode"""
        self._time: float | None = None
        self._forced = cfg.forced_mode
        self._last_touch = -math.inf
        self.to_rest_spot = False
        """RESTING has begun and the cat is still on its way to a comfort spot"""
        self._rest_walk_since: float | None = None
        self._settled_by_person = False
        self._person_walk_since: float | None = None
        self.napping = False
        """this RESTING visit is a nap (``DriveParams.nap_fatigue``): lying, no postures"""
        self.drives = Drives(p.drives, streams[6])
        self.meal: str | None = None
        """None, "to_food" (walking to the bowl) or "eating" (at it)"""
        self._meal_since = 0.0
        self._meal_goal: np.ndarray | None = None
        self._groom_until = -math.inf
        self._drives_time: float | None = None

    # ------------------------------------------------------------------ time
    @property
    def started(self) -> bool:
        return self._time is not None

    @property
    def time(self) -> float | None:
        return self._time

    @property
    def mode(self) -> Mode | None:
        return None if self.attractor is None else self.attractor.mode

    @property
    def forced_mode(self) -> Mode | None:
        return self._forced

    def start(self, now: float) -> list[ModeChange]:
        self._time = float(now)
        if self.attractor is None:
            return []
        # A mode forced from the start is also the initial mode (no spurious first change).
        initial = self._forced or self.config.initial_mode
        changes = [self.attractor.start(now, self.mood.mode_drive(), initial)]
        if self._forced is not None:
            self.attractor.force(self._forced, now)
        self._new_visit(self.attractor.mode)
        return changes

    def advance(self, now: float) -> list[ModeChange]:
        """Move mood and attractor to ``now``; returns the mode changes on the way."""
        now = float(now)
        if self._time is None:
            return self.start(now)
        if now < self._time:
            # The clock went backwards (a sim restart): keep state, re-anchor the schedule.
            log.warning("brain clock went back %.3f s; re-anchoring", self._time - now)
            self.rebase(now)
            return []
        changes: list[ModeChange] = []
        if self.attractor is not None:
            while self.attractor.next_check_time() <= now:
                t = self.attractor.next_check_time()
                self.mood.step(t - self._time)
                self._step_drives(t)
                self._time = t
                self._wake_if_rested(t)
                self._doze_if_tired()
                change = self._fall_asleep_if_exhausted(t) or self.attractor.check(
                    self.mood.mode_drive(), hold=self.nap_holds())
                if change is not None:
                    changes.append(change)
                    self._new_visit(change.mode)
        self.mood.step(now - self._time)
        self._step_drives(now)
        self._time = now
        return changes

    def _wake_if_rested(self, t: float) -> None:
        """A nap is over once the cat is rested: RESTING goes on as a loaf, and its mode's
        persistence starts from the waking, not from the nap's start."""
        if self.napping and self.drives.params.fatigue_awake_s > 0.0 \
                and self.drives.fatigue <= self.drives.params.wake_fatigue:
            self.napping = False
            self.to_rest_spot = False
            self.attractor.restart_persistence(t)

    def _doze_if_tired(self) -> None:
        """A cat loafing in RESTING that grows tired falls asleep: the visit becomes a nap
        (without this, a long loaf begun rested would keep a tired cat from ever napping)."""
        p = self.drives.params
        if (not self.napping and self.mode is Mode.RESTING and p.fatigue_awake_s > 0.0
                and self.drives.fatigue >= p.nap_fatigue):
            self._begin_nap()

    def _fall_asleep_if_exhausted(self, t: float) -> ModeChange | None:
        """At ``DriveParams.sleep_fatigue`` the cat goes to sleep whatever its mode (after
        a meal under way): RESTING, and a nap. Without it a long awake visit held fatigue
        at its cap, and an hour's sleep depended on when RESTING happened to be drawn."""
        p = self.drives.params
        if (p.fatigue_awake_s <= 0.0 or self.drives.fatigue < p.sleep_fatigue
                or self.mode is Mode.RESTING or self._forced is not None
                or self.meal is not None):
            return None
        return self.attractor.switch(Mode.RESTING, t, "tired")

    def _begin_nap(self) -> None:
        """Nap from here on: first walk to a comfort spot if the personality does."""
        self.napping = True
        self.to_rest_spot = self.config.personality.walk_to_rest
        self._rest_walk_since = None

    def nap_holds(self) -> bool:
        """A nap keeps RESTING until the cat is rested (``DriveParams.wake_fatigue``)."""
        return (self.napping and self.mode is Mode.RESTING
                and self.drives.fatigue > self.drives.params.wake_fatigue)

    def _step_drives(self, t: float) -> None:
        """Drives to ``t`` with the skill last dispatched, then their pull on the mood."""
        if not self.drives.params.enabled:
            return
        if self._drives_time is not None:
            self.drives.step(t - self._drives_time, self.running)
        self._drives_time = t
        self.mood.offset = self.drives.mood_offset()

    def rebase(self, now: float) -> None:
        """Declare that ``now`` is the instant last advanced to: no time passes for the mood
        or the attractor (after a clock reset, or when sim time first becomes valid)."""
        if self._time is None:
            self.start(now)
            return
        if self.attractor is not None:
            self.attractor.shift_time(float(now) - self._time)
        self._time = float(now)

    def set_forced_mode(self, mode: Mode | None, now: float) -> list[ModeChange]:
        """Pin the mode (None frees it). Applies at once."""
        changes = self.advance(now)
        self._forced = mode
        if self.attractor is None:
            return changes
        change = self.attractor.force(mode, now)
        if change is not None:
            changes.append(change)
            self._new_visit(change.mode)
        return changes

    def set_decision_period(self, fixed: float | None) -> None:
        self.periods.fixed = fixed

    def set_entities(self, entities: tuple[Entity, ...]) -> None:
        self._entities = entities
        self.goals.set_entities(entities)

    def next_period(self) -> float:
        return self.periods.sample()

    def reward_weights(self) -> RewardWeights:
        return self.mood.reward_weights()

    # ------------------------------------------------------------------ decisions
    def observe(self, inputs: ObservationInputs, now: float) -> np.ndarray:
        self.advance(now)
        return build_brain_observation(self.mood.values, inputs)

    def apply(self, action: int, inputs: ObservationInputs, now: float,
              observation: np.ndarray | None = None) -> Decision:
        """Mask ``action`` (uninstalled skills, then the mode's gate) and pick the goal."""
        if observation is None:
            observation = self.observe(inputs, now)
        else:
            self.advance(now)
        chosen = SkillId.parse(action)
        usable = mask_uninstalled(chosen, self.installed)
        gated: GateResult = self.gate.apply(self.mode, usable)
        person = self.person_to_approach(inputs.person)
        goal = self.goals.select(self.mode, inputs.base.position[:2], inputs.play_target,
                                 person=person, nap=self.napping)
        skill, outcome = gated.skill, gated.outcome
        trunk_xy = inputs.base.position[:2]
        drive = self._drive_decision(trunk_xy, float(now))
        if drive is not None:
            skill, outcome, goal = drive
        elif self._walking_to_rest(trunk_xy, goal, float(now)):
            skill, outcome = SkillId.WALK, Outcome.TO_REST_SPOT
        elif self._walking_to_person(trunk_xy, goal, person, float(now)):
            skill, outcome = SkillId.WALK, Outcome.TO_PERSON
        else:
            if skill is SkillId.HOLD:
                # HOLD would keep e.g. a walk begun in PLAYING running on into RESTING, or a
                # crouch into a mode whose posture for it is a sit.
                skill = self.stop_blocked() or SkillId.HOLD
            skill = self.posture_of(skill, arrived=bool(
                np.hypot(*(np.asarray(trunk_xy, dtype=float)[:2] - goal[:2])) <= ARRIVED))
        if skill is not SkillId.HOLD:
            self.running = skill
        mode_name = self.mode.value if self.mode is not None else "none"
        self.dispatches[(mode_name, skill.skill_name)] += 1
        return Decision(time=float(now), mode=self.mode, proposed=gated.proposed,
                        skill=skill, outcome=outcome, goal=goal,
                        observation=observation, not_installed=usable != chosen)

    def posture_of(self, skill: SkillId, arrived: bool = False) -> SkillId:
        """The personality's cat posture for ``skill`` in the current mode (sit for stay,
        say: ``Personality.postures``), else ``skill``. A walk is replaced only when the
        cat has ``arrived`` at its goal (it settles there instead of standing about)."""
        if self.mode is None or (skill is SkillId.WALK and not arrived):
            return skill
        if self.napping and self.drives.params.fatigue_awake_s > 0.0:
            return SkillId.LIE_BELLY if skill in NAP_LIES_DOWN else skill
        return self.config.personality.posture_map.get((self.mode, skill), skill)

    def _drive_decision(self, trunk_xy: np.ndarray, now: float
                        ) -> tuple[SkillId, Outcome, np.ndarray] | None:
        """What hunger and a meal make the cat do now, whatever its mode: walk to the food
        bowl, eat there (only there), groom afterwards. None: the brain decides."""
        drives, goals = self.drives, self.goals
        bowl = goals.food_bowl()
        if bowl is None or SkillId.WALK not in self.installed:
            return None
        at_bowl = bool(np.hypot(*(np.asarray(trunk_xy, dtype=float)[:2] - bowl)) <= AT_BOWL)
        # A napping cat sleeps on when it grows hungry and eats once it wakes: a meal in the
        # middle of a nap split it in two, the second part often short and by the bowl.
        if self.meal is None and drives.hungry and not self.nap_holds():
            self.meal, self._meal_since = "to_food", now
            self._meal_goal = goals.bowl_spot(trunk_xy)
        if self.meal == "to_food":
            if at_bowl:
                self.meal, self._meal_since = "eating", now
            elif now - self._meal_since > FOOD_WALK_TIMEOUT_S:
                log.info("the food bowl was not reached in %.0f s; trying again later",
                         FOOD_WALK_TIMEOUT_S)
                self.meal, drives.hunger = None, HUNGER_AFTER_GIVING_UP
            else:
                return SkillId.WALK, Outcome.TO_FOOD, self._meal_goal
        here = np.array([*np.asarray(trunk_xy, dtype=float)[:2], 0.0])
        if self.meal == "eating":
            if not at_bowl:  # knocked away (a fall): back to the bowl
                self.meal, self._meal_since = "to_food", now
                return SkillId.WALK, Outcome.TO_FOOD, self._meal_goal
            if now - self._meal_since < drives.params.meal_s:
                return SkillId.EAT, Outcome.EATING, here
            drives.fed()
            self.meal = None
            self._groom_until = now + drives.params.groom_after_meal_s
            if self.napping:  # a meal in the middle of a nap: back to the nap spot after
                self._begin_nap()
        if now < self._groom_until:
            return SkillId.GROOM, Outcome.AFTER_MEAL, here
        return None

    def _new_visit(self, mode: Mode) -> None:
        self.goals.new_visit()
        drives = self.drives
        # With fatigue, only a tired cat naps: a RESTING visit begun at nap_fatigue or more
        # walks to a comfort spot and lies down; a rested cat loafs where it is, in the
        # personality's postures.
        self.napping = self.to_rest_spot = False
        self._rest_walk_since = None
        if mode is Mode.RESTING and (drives.params.fatigue_awake_s <= 0.0
                                     or drives.fatigue >= drives.params.nap_fatigue):
            self._begin_nap()
        self._settled_by_person = False
        self._person_walk_since: float | None = None

    def touch(self, intensity: float, now: float) -> bool:
        """A touch of ``intensity`` in [0, 1] at ``now``: the mood moves by the
        personality's touch_response x intensity x TOUCH_MOOD, at most once per
        TOUCH_REFRACTORY_S (a sensor streaming at 10 Hz is one touch a second). Whether it
        moved the mood."""
        self.advance(now)
        gain = self.config.personality.touch_response * float(intensity)
        if gain <= 0.0 or now - self._last_touch < TOUCH_REFRACTORY_S:
            return False
        self._last_touch = float(now)
        self.mood.nudge(gain * TOUCH_MOOD)
        return True

    def person_to_approach(self, person: np.ndarray | None) -> np.ndarray | None:
        """``person`` when this personality goes to people and is sociable now, else None."""
        if person is None or not self.config.personality.approach_person:
            return None
        return person if self.mood.values[SOCIABILITY] > 0.0 else None

    def _walking_to_rest(self, trunk_xy: np.ndarray, goal: np.ndarray, now: float) -> bool:
        """Whether this RESTING decision still walks to the comfort spot ``goal``: not once
        it has arrived, the mode moved on, or REST_WALK_TIMEOUT_S passed (a spot it cannot
        reach: it rests where it is)."""
        if not self.to_rest_spot:
            return False
        if self._rest_walk_since is None:
            self._rest_walk_since = now
        if (self.mode is not Mode.RESTING or SkillId.WALK not in self.installed
                or self._arrived_to_rest(np.asarray(trunk_xy, dtype=float)[:2], goal[:2])
                or now - self._rest_walk_since > REST_WALK_TIMEOUT_S):
            self.to_rest_spot = False  # rest as usual
        return self.to_rest_spot

    def _walking_to_person(self, trunk_xy: np.ndarray, goal: np.ndarray,
                           person: np.ndarray | None, now: float) -> bool:
        """Whether this RESTING or GROOMING decision first walks to the side of a person the
        cat goes to (``person_to_approach``): once per visit, until it is there (or
        REST_WALK_TIMEOUT_S passed); then it settles there as the mode has it."""
        if (person is None or self._settled_by_person or SkillId.WALK not in self.installed
                or self.mode not in (Mode.RESTING, Mode.GROOMING)):
            return False
        if self._person_walk_since is None:
            self._person_walk_since = now
        if np.hypot(*(np.asarray(trunk_xy, dtype=float)[:2] - goal[:2])) <= REST_SPOT_REACHED \
                or now - self._person_walk_since > REST_WALK_TIMEOUT_S:
            self._settled_by_person = True
            return False
        return True

    def _arrived_to_rest(self, trunk_xy: np.ndarray, goal_xy: np.ndarray) -> bool:
        """In the comfort spot (bed, couch, sunny patch) the goal is in (the edge of the cat
        bed is as good as its middle); near the goal when it is in none (a person's side)."""
        spots = [f for f in self.goals.nap_spots
                 if distance_to_footprint(goal_xy, f) <= NAP_SPOT_DISTANCE]
        if spots:
            return any(distance_to_footprint(trunk_xy, f) <= NAP_SPOT_DISTANCE for f in spots)
        return bool(np.hypot(*(trunk_xy - goal_xy)) <= REST_SPOT_REACHED)

    def stop_blocked(self) -> SkillId | None:
        """What replaces the running skill now that the mode changed, else None: STAY (or
        its posture) when the new mode hard-blocks it, or the personality's posture for it
        in the new mode (``posture_of``; a crouch begun in PLAYING, held into RESTING where
        the house cat sits, was the low resting crouch: seconds of lying between two sits).
        Callers send it at once at a mode change, not at the next decision: a get_up in
        between would otherwise return to the blocked walk. A walk to the rest spot, the
        bowl or a person is not stopped."""
        if self.mode is None:
            return None
        if skill_status(self.mode, self.running) is not SkillStatus.BLOCKED:
            posture = self.posture_of(self.running)
            if posture is self.running:
                return None
            self.running = posture
            return posture
        if (self.to_rest_spot or self.meal == "to_food"
                or (self._person_walk_since is not None and not self._settled_by_person)) \
                and self.running is SkillId.WALK:
            return None
        self.running = self.posture_of(SkillId.STAY)
        self.blocked_holds_replaced += 1
        return self.running

    def decide(self, inputs: ObservationInputs, now: float) -> Decision:
        obs = self.observe(inputs, now)
        return self.apply(self.policy.act(obs), inputs, now, observation=obs)
