"""When the brain decides (the decision period) and where walk should go (the goal).

The decision period is T ~ U(1.5, 4.0) s (paper 3.3), or a fixed T for the ablation of
section 4.3. Goals follow the mode's ``GoalKind`` from ``attractor.MODE_TABLE`` and the
tagged room entities, which the node takes from /petcat/entities (``petcat_sim.scene``
supplies only the defaults, for the env and for a node that has not heard the sim yet).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from petcat_brain.attractor import MODE_TABLE, GoalKind
from petcat_brain.geometry import Footprint, distance_to_footprint
from petcat_msgs_py.entities import Entity, entity_of
from petcat_msgs_py.types import Mode

PERIOD_LOW_S = 1.5
PERIOD_HIGH_S = 4.0
#: Fixed decision periods must lie in this range, seconds.
FIXED_PERIOD_RANGE = (0.05, 60.0)
STOCHASTIC = "stochastic"

# Room geometry used when no entities say otherwise (walls at +-3 m in the living room).
DEFAULT_ROOM_HALF = 3.0
#: Goals keep this clearance from walls and obstacle footprints (Go1 half-length + margin).
GOAL_CLEARANCE = 0.45
#: A fresh exploration waypoint is at least this far from the trunk.
MIN_WAYPOINT_DISTANCE = 1.0
#: Stalking advances at most this far per decision and stops this far short of the target.
STALK_STEP = 0.5
STALK_STANDOFF = 0.6
#: A cat that goes to a person settles this far from them (m).
PERSON_STANDOFF = 0.5
#: A cat eating stands with its trunk centre this far from the bowl (m): the lowered head
#: is then over it.
EAT_STANDOFF = 0.3
#: A comfort or vantage spot d metres farther than the nearest is chosen with relative weight
#: exp(-d / this): nearer spots are likelier, a far one is chosen sometimes (cats do).
SPOT_CHOICE_M = 2.0
_WAYPOINT_TRIES = 64


# --------------------------------------------------------------------------- period


def parse_decision_period(text: str) -> float | None:
    """``"stochastic"`` -> None, ``"2.0"`` -> 2.0; raise ValueError with a reason otherwise."""
    value = str(text).strip().lower()
    if value == STOCHASTIC:
        return None
    try:
        period = float(value)
    except ValueError:
        raise ValueError(
            f"decision_period {text!r} is neither 'stochastic' nor a number of seconds"
        ) from None
    low, high = FIXED_PERIOD_RANGE
    if not (math.isfinite(period) and low <= period <= high):
        raise ValueError(f"decision_period {period} s is outside [{low}, {high}] s")
    return period


class DecisionPeriodSampler:
    """Draws the time to the next decision: U(low, high) s, or ``fixed`` seconds."""

    def __init__(self, rng: np.random.Generator, fixed: float | None = None,
                 low: float = PERIOD_LOW_S, high: float = PERIOD_HIGH_S) -> None:
        if not 0 < low <= high:
            raise ValueError(f"need 0 < low <= high, got {low}, {high}")
        self._rng = rng
        self.fixed = fixed
        self.low, self.high = low, high

    def sample(self) -> float:
        if self.fixed is not None:
            return float(self.fixed)
        return float(self._rng.uniform(self.low, self.high))


# --------------------------------------------------------------------------- entities


def footprint_of(entity: Entity) -> Footprint:
    return Footprint(tuple(entity.center[:2]), tuple(entity.half_size[:2]))


def default_entities() -> tuple[Entity, ...]:
    """The living room's entities from ``petcat_sim.scene`` (defaults only), through the
    checks their /petcat/entities markers pass, so they equal what the node hears (a test
    compares them with the decoded markers)."""
    from petcat_sim.scene import ENTITIES

    return tuple(entity_of(e) for e in ENTITIES)


def soft_footprints(entities: Iterable[Entity]) -> list[Footprint]:
    """Footprints of the soft-tagged entities (what r_comfort rewards being near)."""
    return [footprint_of(e) for e in entities if e.has_tag("soft")]


#: Where a cat naps: the soft things (bed, couch) and the warm one (the sunny patch).
NAP_TAGS = ("soft", "warm")
#: The trunk within this (m) of a nap spot's footprint is in it: on the bed or the sunny
#: patch, or lying by the couch, whose approach point is GOAL_CLEARANCE (0.45 m) out (and
#: walk stops within its 0.08 m goal tolerance of that).
NAP_SPOT_DISTANCE = 0.6


def nap_footprints(entities: Iterable[Entity]) -> list[Footprint]:
    """Footprints of the comfort spots a cat naps in (``NAP_TAGS``)."""
    return [footprint_of(e) for e in entities if any(e.has_tag(t) for t in NAP_TAGS)]


def in_nap_spot(xy: np.ndarray, spots: list[Footprint]) -> bool:
    return any(distance_to_footprint(xy, f) <= NAP_SPOT_DISTANCE for f in spots)


def room_half_extent(entities: Iterable[Entity]) -> float:
    """Half-size of the square room, from the wall entities (inner faces)."""
    walls = [e for e in entities if e.has_tag("obstacle") and e.name.startswith("wall")]
    if not walls:
        return DEFAULT_ROOM_HALF
    inner = [min(abs(e.center[0]) - e.half_size[0], abs(e.center[1]) - e.half_size[1])
             for e in walls]
    inner = [v for v in inner if v > 0]
    return min(inner) if inner else DEFAULT_ROOM_HALF


# --------------------------------------------------------------------------- goals


class GoalSelector:
    """Picks /petcat/goal for a mode (``MODE_TABLE[mode].goal``). Goals are odom xyz, z = 0.

    The comfort and vantage spots are chosen once per mode visit (``new_visit``) so the goal
    does not flip between the couch and the bed from one decision to the next.
    """

    def __init__(self, rng: np.random.Generator,
                 entities: Iterable[Entity] | None = None,
                 spot_choice_m: float = SPOT_CHOICE_M, watch_in_place: bool = False) -> None:
        """``spot_choice_m``: a spot d metres away is chosen with weight exp(-d / this);
        ``watch_in_place``: the vantage spot of a visit is where the cat is when it begins."""
        if spot_choice_m <= 0:
            raise ValueError(f"spot_choice_m must be > 0, got {spot_choice_m}")
        self._rng = rng
        self.spot_choice_m = spot_choice_m
        self.watch_in_place = watch_in_place
        self._visit_spot: np.ndarray | None = None
        self.set_entities(default_entities() if entities is None else entities)

    def set_entities(self, entities: Iterable[Entity]) -> None:
        self.entities = tuple(entities)
        self.room_half = room_half_extent(self.entities)
        self.nap_spots = nap_footprints(self.entities)
        """footprints of the comfort spots a cat naps in (bed, couch, sunny patch)"""
        self._obstacles = [footprint_of(e) for e in self.entities
                           if (e.has_tag("obstacle") or e.has_tag("elevated"))
                           and not e.name.startswith("wall")]
        self._visit_spot = None

    def new_visit(self) -> None:
        """Call on every mode change."""
        self._visit_spot = None

    def ball_position(self, play_target: np.ndarray | None) -> np.ndarray | None:
        """The seen play target, else the play-tagged entity's last known position."""
        if play_target is not None:
            return np.asarray(play_target, dtype=float)[:2]
        for e in self.entities:
            if e.has_tag("play"):
                return np.asarray(e.center[:2], dtype=float)
        return None

    def select(self, mode: Mode | None, trunk_xy: np.ndarray,
               play_target: np.ndarray | None, person: np.ndarray | None = None,
               nap: bool = False) -> np.ndarray:
        """Goal for ``mode``; with the attractor off (mode None) any goal kind, at random.
        With a ``person`` to go to, the vantage, waypoint, comfort and ball goals
        (OBSERVING, EXPLORING, RESTING, GROOMING, PLAYING) become a spot beside the person:
        a sociable cat settles by its person rather than on its bed, and plays with them.
        A ``nap`` picks its comfort spot among the sunny patch too (``NAP_TAGS``)."""
        trunk_xy = np.asarray(trunk_xy, dtype=float)[:2]
        if mode is None:
            kind = list(GoalKind)[int(self._rng.integers(len(GoalKind)))]
        else:
            kind = MODE_TABLE[mode].goal
        ball = self.ball_position(play_target)
        if person is not None and kind in _GOALS_BY_A_PERSON:
            goal = beside(trunk_xy, np.asarray(person, dtype=float)[:2])
        elif kind is GoalKind.BALL and ball is not None:
            goal = ball
        elif kind is GoalKind.STALK and ball is not None:
            goal = stalk_step(trunk_xy, ball)
        elif kind is GoalKind.COMFORT:
            tags = NAP_TAGS if nap else ("soft",)
            goal = self._spot(trunk_xy, [e for e in self.entities
                                         if any(e.has_tag(t) for t in tags)])
        elif kind is GoalKind.VANTAGE:
            spots = [] if self.watch_in_place else [
                e for e in self.entities if e.has_tag("warm") or e.has_tag("elevated")]
            goal = self._spot(trunk_xy, spots)
        else:
            goal = self.waypoint(trunk_xy)
        return np.array([*self.clamp_to_room(goal), 0.0])

    def waypoint(self, trunk_xy: np.ndarray) -> np.ndarray:
        """A random free point in the room at least MIN_WAYPOINT_DISTANCE from the trunk."""
        lim = self.room_half - GOAL_CLEARANCE
        candidate = np.zeros(2)
        for _ in range(_WAYPOINT_TRIES):
            candidate = self._rng.uniform(-lim, lim, size=2)
            if np.linalg.norm(candidate - trunk_xy) >= MIN_WAYPOINT_DISTANCE and self.is_free(
                candidate
            ):
                return candidate
        return candidate

    def is_free(self, xy: np.ndarray) -> bool:
        return all(distance_to_footprint(xy, o) >= GOAL_CLEARANCE for o in self._obstacles)

    def clamp_to_room(self, xy: np.ndarray) -> np.ndarray:
        lim = self.room_half - GOAL_CLEARANCE
        return np.clip(np.asarray(xy, dtype=float)[:2], -lim, lim)

    def _spot(self, trunk_xy: np.ndarray, spots: list[Entity]) -> np.ndarray:
        if self._visit_spot is None:
            if not spots:
                self._visit_spot = trunk_xy.copy()
            else:
                d = np.array([distance_to_footprint(trunk_xy, footprint_of(s)) for s in spots])
                p = np.exp(-(d - d.min()) / self.spot_choice_m)
                pick = spots[int(self._rng.choice(len(spots), p=p / p.sum()))]
                self._visit_spot = self.approach_point(trunk_xy, pick)
        return self._visit_spot

    def food_bowl(self) -> np.ndarray | None:
        """The food bowl's xy (the first ``food``-tagged entity), None when there is none."""
        for e in self.entities:
            if e.has_tag("food"):
                return np.asarray(e.center[:2], dtype=float)
        return None

    def bowl_spot(self, trunk_xy: np.ndarray) -> np.ndarray | None:
        """Where the trunk stands to eat: ``EAT_STANDOFF`` from the bowl on the cat's side,
        so the lowered head is over it. None without a bowl."""
        bowl = self.food_bowl()
        if bowl is None:
            return None
        return np.array([*self.clamp_to_room(beside(trunk_xy, bowl, EAT_STANDOFF)), 0.0])

    def approach_point(self, trunk_xy: np.ndarray, entity: Entity) -> np.ndarray:
        """Where to stand to use ``entity``: on it if it is low and walkable (bed, sunny
        patch), else just in front of its nearest side (the couch is too high to walk onto)."""
        center = np.asarray(entity.center[:2], dtype=float)
        if not (entity.has_tag("elevated") or entity.has_tag("obstacle")):
            return center
        half = np.asarray(entity.half_size[:2], dtype=float)
        rel = trunk_xy - center
        nearest = center + np.clip(rel, -half, half)
        outward = trunk_xy - nearest
        n = float(np.linalg.norm(outward))
        if n < 1e-6:  # trunk inside the footprint: step out along the short axis
            axis = int(np.argmin(half))
            outward = np.zeros(2)
            outward[axis] = 1.0 if rel[axis] >= 0 else -1.0
            n = 1.0
        return nearest + outward / n * GOAL_CLEARANCE


#: The goal kinds a sociable cat replaces with a spot beside a person: it plays with its
#: person (a hand, a wand) rather than chasing the ball away from them.
_GOALS_BY_A_PERSON = (GoalKind.VANTAGE, GoalKind.WAYPOINT, GoalKind.COMFORT, GoalKind.BALL)


def beside(trunk_xy: np.ndarray, person_xy: np.ndarray,
           distance: float = PERSON_STANDOFF) -> np.ndarray:
    """Where to settle by a person: ``distance`` from them on the cat's side."""
    delta = np.asarray(trunk_xy, dtype=float) - person_xy
    n = float(np.linalg.norm(delta))
    if n < 1e-6:
        return person_xy + np.array([distance, 0.0])
    return person_xy + delta / n * distance


def stalk_step(trunk_xy: np.ndarray, target_xy: np.ndarray,
               step: float = STALK_STEP, standoff: float = STALK_STANDOFF) -> np.ndarray:
    """A goal at most ``step`` along the line to the target, never closer than ``standoff``."""
    delta = np.asarray(target_xy, dtype=float) - trunk_xy
    dist = float(np.linalg.norm(delta))
    if dist <= standoff:
        return trunk_xy.copy()
    advance = min(step, dist - standoff)
    return trunk_xy + delta / dist * advance
