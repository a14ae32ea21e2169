"""Homeostatic drives: fatigue, hunger and the urge to groom after a meal (no rclpy).

Drives are slow bodily states that the mood alone does not have. Each feeds the mood (an
offset on the latent, ``Drives.mood_offset``): a tired cat's energy sinks and it comes to
rest, a rested one's rises and it gets up (the sleep-wake cycle of the two-process model),
and a hungry cat's energy and alertness rise. Hunger also acts directly: once it
reaches 1 the cat walks to the food bowl and eats there (``BrainCore``), and a meal is
followed by a groom. The paper's brain has no drives (``DriveParams.enabled`` false).

- fatigue in [0, 1]: rises by 1 per ``fatigue_awake_s`` awake (twice as fast walking),
  falls by 1 per ``fatigue_rest_s`` lying; it moves the mood's energy by
  ``fatigue_mood`` x (1 - 2 fatigue): +fatigue_mood rested, -fatigue_mood exhausted;
- hunger in [0, 1]: rises by 1 per ``hungry_after_s``; a meal of ``meal_s`` resets it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from petcat_msgs_py.types import SkillId

#: Mood dims the drives move (energy, alertness, sociability, curiosity, comfort, play).
_ENERGY, _ALERTNESS = 0, 1
#: Walking tires this many times faster than being awake otherwise.
WALK_FATIGUE_FACTOR = 2.0


@dataclass(frozen=True)
class DriveParams:
    """A personality's drives; the defaults are off (the paper's brain)."""

    hungry_after_s: float = 0.0
    """seconds from a meal until hungry (0: never hungry, no meals)"""
    meal_s: float = 120.0
    """how long a meal at the bowl lasts, seconds"""
    groom_after_meal_s: float = 0.0
    """the cat grooms for this long after a meal (0: it does not), seconds"""
    fatigue_awake_s: float = 0.0
    """seconds awake (not lying) from rested to exhausted (0: no fatigue)"""
    fatigue_rest_s: float = 1200.0
    """seconds lying from exhausted to rested"""
    fatigue_mood: float = 0.0
    """mood energy moves by +fatigue_mood rested, -fatigue_mood exhausted"""
    nap_fatigue: float = 0.5
    """with fatigue, a RESTING visit begun at least this tired is a nap: the cat walks to a
    comfort spot (``walk_to_rest``) and lies down there (whether the brain chose stay,
    crouch or lie_belly); otherwise it rests in the personality's postures where it is (a
    loaf)"""
    sleep_fatigue: float = 1.0
    """at this fatigue the cat falls asleep whatever its mode: RESTING begins at the next
    mode check, and it is a nap (a meal under way is finished first)"""
    wake_fatigue: float = 0.05
    """a nap holds RESTING until fatigue is down to this"""
    hunger_mood: float = 0.0
    """mood energy and alertness at full hunger move by +hunger_mood"""
    initial_hunger: tuple[float, float] = (0.0, 1.0)
    """the hunger at the start is drawn uniformly from [low, high)"""

    @property
    def enabled(self) -> bool:
        return self.hungry_after_s > 0.0 or self.fatigue_awake_s > 0.0


class Drives:
    """The drive state, advanced in time with the skill the brain last dispatched."""

    def __init__(self, params: DriveParams, rng: np.random.Generator) -> None:
        self.params = params
        low, high = params.initial_hunger
        self.hunger = float(rng.uniform(low, high)) if params.hungry_after_s > 0 else 0.0
        self.fatigue = float(rng.uniform()) if params.fatigue_awake_s > 0 else 0.0
        self.meals = 0

    def step(self, dt: float, running: SkillId) -> None:
        """``dt`` seconds with ``running`` the skill in use."""
        p = self.params
        if dt <= 0.0:
            return
        if p.hungry_after_s > 0.0 and running is not SkillId.EAT:
            self.hunger = min(1.0, self.hunger + dt / p.hungry_after_s)
        if p.fatigue_awake_s > 0.0:
            if running is SkillId.LIE_BELLY:
                self.fatigue = max(0.0, self.fatigue - dt / p.fatigue_rest_s)
            else:
                rate = WALK_FATIGUE_FACTOR if running is SkillId.WALK else 1.0
                self.fatigue = min(1.0, self.fatigue + rate * dt / p.fatigue_awake_s)

    @property
    def hungry(self) -> bool:
        return self.params.hungry_after_s > 0.0 and self.hunger >= 1.0

    def fed(self) -> None:
        self.hunger = 0.0
        self.meals += 1

    def mood_offset(self) -> np.ndarray:
        """What the drives add to the mood latent now."""
        offset = np.zeros(6)
        if self.params.fatigue_awake_s > 0.0:
            offset[_ENERGY] += self.params.fatigue_mood * (1.0 - 2.0 * self.fatigue)
        offset[[_ENERGY, _ALERTNESS]] += self.params.hunger_mood * self.hunger
        return offset
