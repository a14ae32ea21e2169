"""A cat's day without ROS: the drives (fatigue naps, hunger meals), the personality's
postures, and their checks; the paper's brain has none of it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from petcat_brain.attractor import Outcome
from petcat_brain.brain_core import (
    AT_BOWL,
    FOOD_WALK_TIMEOUT_S,
    HUNGER_AFTER_GIVING_UP,
    BrainConfig,
    BrainCore,
)
from petcat_brain.decision import EAT_STANDOFF
from petcat_brain.drives import DriveParams, Drives
from petcat_brain.mood import MoodProcess
from petcat_brain.observation import ObservationInputs
from petcat_brain.personality import (
    Personality,
    PersonalityError,
    load_personality,
    parse_personality,
)
from petcat_msgs_py.types import BaseSample, Mode, SkillId

BOWL = np.array([-2.0, -2.0])


def inputs_at(xy) -> ObservationInputs:
    base = BaseSample(np.array([*xy, 0.27]), np.array([1.0, 0, 0, 0]), np.zeros(3),
                      np.zeros(3))
    return ObservationInputs(base=base, time_in_skill=0.0)


def core_of(personality: Personality, forced_mode: Mode | None = None) -> BrainCore:
    core = BrainCore(BrainConfig(personality=personality, seed=3, forced_mode=forced_mode))
    core.start(0.0)
    return core


def napping_core(personality: Personality, fatigue: float = 0.9) -> BrainCore:
    """A core whose cat, this tired, was sent to RESTING and released: it naps."""
    core = core_of(personality, forced_mode=Mode.OBSERVING)
    core.drives.fatigue = fatigue
    core.set_forced_mode(None, 1.0)
    core.set_forced_mode(Mode.RESTING, 1.0)
    assert core.napping
    core.set_forced_mode(None, 1.0)  # released: only the nap keeps it in RESTING
    return core


def test_fatigue_rises_awake_twice_as_fast_walking_and_falls_lying() -> None:
    d = Drives(DriveParams(fatigue_awake_s=100.0, fatigue_rest_s=50.0),
               np.random.default_rng(0))
    d.fatigue = 0.0
    d.step(10.0, SkillId.SIT)
    assert d.fatigue == pytest.approx(0.1)
    d.step(10.0, SkillId.WALK)
    assert d.fatigue == pytest.approx(0.3)
    d.step(10.0, SkillId.LIE_BELLY)
    assert d.fatigue == pytest.approx(0.1)
    d.step(1000.0, SkillId.LIE_BELLY)
    assert d.fatigue == 0.0
    # the pull on the mood: rested +fatigue_mood on energy, exhausted -fatigue_mood
    d2 = Drives(DriveParams(fatigue_awake_s=100.0, fatigue_mood=0.4), np.random.default_rng(0))
    d2.fatigue = 0.0
    assert d2.mood_offset()[0] == pytest.approx(0.4)
    d2.fatigue = 1.0
    assert d2.mood_offset()[0] == pytest.approx(-0.4)


def test_without_drives_nothing_moves_and_the_mood_held_at_zero_stays_zero() -> None:
    d = Drives(DriveParams(), np.random.default_rng(0))
    d.step(1e4, SkillId.WALK)
    assert (d.hunger, d.fatigue) == (0.0, 0.0) and not d.hungry
    assert not DriveParams().enabled
    held = MoodProcess(enabled=False)
    held.offset = np.ones(6)
    assert np.all(held.values == 0.0)


def test_a_hungry_cat_walks_to_the_bowl_eats_there_only_then_grooms() -> None:
    p = load_personality("house_cat")
    core = core_of(p, forced_mode=Mode.PLAYING)
    core.drives.hunger = 1.0
    far = core.apply(int(SkillId.WALK), inputs_at((1.0, 1.0)), 1.0)
    assert far.skill is SkillId.WALK and far.outcome is Outcome.TO_FOOD
    spot = far.goal[:2]
    assert np.linalg.norm(spot - BOWL) == pytest.approx(EAT_STANDOFF)
    # still on the way: whatever the policy proposes, and in whatever mode
    core.set_forced_mode(Mode.RESTING, 5.0)
    assert core.stop_blocked() is None  # the walk to the bowl is not stopped by RESTING
    on_way = core.apply(int(SkillId.LIE_BELLY), inputs_at((0.0, 0.0)), 6.0)
    assert on_way.skill is SkillId.WALK and on_way.outcome is Outcome.TO_FOOD
    eating = core.apply(int(SkillId.LIE_BELLY), inputs_at(spot), 10.0)
    assert eating.skill is SkillId.EAT and eating.outcome is Outcome.EATING
    during = core.apply(int(SkillId.WALK), inputs_at(spot), 10.0 + p.drives.meal_s - 1.0)
    assert during.skill is SkillId.EAT
    after = core.apply(int(SkillId.WALK), inputs_at(spot), 10.0 + p.drives.meal_s + 0.5)
    assert after.skill is SkillId.GROOM and after.outcome is Outcome.AFTER_MEAL
    assert core.drives.hunger == 0.0 and core.drives.meals == 1
    later = 10.0 + p.drives.meal_s + p.drives.groom_after_meal_s + 1.0
    assert core.apply(int(SkillId.STAY), inputs_at(spot), later).outcome is not \
        Outcome.AFTER_MEAL


def test_a_cat_knocked_away_from_the_bowl_goes_back_before_it_eats_on() -> None:
    core = core_of(load_personality("house_cat"), forced_mode=Mode.OBSERVING)
    core.drives.hunger = 1.0
    spot = core.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), 1.0).goal[:2]
    assert core.apply(int(SkillId.STAY), inputs_at(spot), 2.0).skill is SkillId.EAT
    away = BOWL + np.array([AT_BOWL + 0.3, 0.0])
    back = core.apply(int(SkillId.STAY), inputs_at(away), 3.0)
    assert back.skill is SkillId.WALK and back.outcome is Outcome.TO_FOOD


def test_a_bowl_it_cannot_reach_is_given_up_for_later() -> None:
    core = core_of(load_personality("house_cat"), forced_mode=Mode.OBSERVING)
    core.drives.hunger = 1.0
    assert core.apply(int(SkillId.STAY), inputs_at((1.0, 1.0)), 1.0).outcome is \
        Outcome.TO_FOOD
    late = core.apply(int(SkillId.STAY), inputs_at((1.0, 1.0)), 2.0 + FOOD_WALK_TIMEOUT_S)
    assert late.outcome is not Outcome.TO_FOOD and core.meal is None
    assert core.drives.hunger == pytest.approx(HUNGER_AFTER_GIVING_UP, abs=0.01)


def test_a_tired_cat_naps_until_rested_and_a_rested_one_loafs() -> None:
    p = load_personality("house_cat")
    tired = napping_core(p)
    assert tired.nap_holds()
    # lying whatever still skill the brain chooses (here: on its bed, nothing to walk to)
    bed = np.array([2.2, 2.2])
    for k, action in enumerate((SkillId.STAY, SkillId.CROUCH, SkillId.LIE_BELLY)):
        assert tired.apply(int(action), inputs_at(bed), 2.0 + k).skill is SkillId.LIE_BELLY
    # the nap holds the mode until fatigue is down to wake_fatigue, whatever the mood says
    nap_s = (0.9 - p.drives.wake_fatigue) * p.drives.fatigue_rest_s
    tired.advance(0.9 * nap_s)
    assert tired.mode is Mode.RESTING and tired.nap_holds()
    tired.advance(1.1 * nap_s)
    assert not tired.nap_holds()

    rested = core_of(p, forced_mode=Mode.OBSERVING)
    rested.drives.fatigue = 0.1
    rested.set_forced_mode(Mode.RESTING, 1.0)
    assert not rested.napping and not rested.to_rest_spot
    assert rested.apply(int(SkillId.LIE_BELLY), inputs_at((0.0, 0.0)), 2.0).skill is \
        SkillId.SIT
    # loafing on, it grows tired and falls asleep: the same RESTING visit becomes a nap
    awake_s = (p.drives.nap_fatigue - 0.1) * p.drives.fatigue_awake_s
    rested.advance(2.0 + 1.1 * awake_s)
    assert rested.mode is Mode.RESTING and rested.napping and rested.nap_holds()
    nap = rested.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), 3.0 + 1.1 * awake_s)
    assert nap.skill is SkillId.WALK and nap.outcome is Outcome.TO_REST_SPOT


def test_an_exhausted_cat_falls_asleep_whatever_its_mode_but_eats_first() -> None:
    p = replace(load_personality("house_cat"), drives=DriveParams(
        fatigue_awake_s=900.0, fatigue_rest_s=400.0, nap_fatigue=0.7, sleep_fatigue=0.9,
        wake_fatigue=0.0, hungry_after_s=1500.0, initial_hunger=(0.0, 0.0)))
    core = core_of(p, forced_mode=Mode.OBSERVING)
    core.set_forced_mode(None, 0.5)
    core.drives.fatigue = 0.89
    core.advance(6.0)  # a check at 4 s: not yet exhausted, OBSERVING holds its dwell
    assert core.mode is Mode.OBSERVING
    core.drives.fatigue = 0.9
    core.advance(9.0)  # the next check, long before the minimum dwell is over
    assert core.mode is Mode.RESTING and core.napping
    assert core.attractor.history[-1].reason == "tired"
    # hungry and exhausted: the meal under way is finished first
    hungry = core_of(p, forced_mode=Mode.OBSERVING)
    hungry.set_forced_mode(None, 0.5)
    hungry.drives.hunger = 1.0
    assert hungry.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), 1.0).outcome is \
        Outcome.TO_FOOD
    hungry.drives.fatigue = 0.95
    hungry.advance(9.0)
    assert hungry.mode is Mode.OBSERVING


def test_a_napping_cat_that_grows_hungry_sleeps_on_and_eats_when_it_wakes() -> None:
    p = load_personality("house_cat")
    core = napping_core(p)
    bed = np.array([2.2, 2.2])
    assert core.apply(int(SkillId.STAY), inputs_at(bed), 2.0).skill is SkillId.LIE_BELLY
    core.drives.hunger = 1.0
    asleep = core.apply(int(SkillId.STAY), inputs_at(bed), 3.0)
    assert asleep.skill is SkillId.LIE_BELLY and asleep.outcome is not Outcome.TO_FOOD
    nap_s = (0.9 - p.drives.wake_fatigue) * p.drives.fatigue_rest_s
    core.advance(3.0 + 1.1 * nap_s)
    assert not core.nap_holds() and core.drives.hungry
    awake = core.apply(int(SkillId.STAY), inputs_at(bed), 4.0 + 1.1 * nap_s)
    assert awake.skill is SkillId.WALK and awake.outcome is Outcome.TO_FOOD


def test_postures_replace_the_brains_choice_by_mode_and_walk_only_on_arrival() -> None:
    postures = (("OBSERVING", "stay", "sit"), ("OBSERVING", "crouch", "groom"),
                ("OBSERVING", "walk", "sit"), ("GROOMING", "stay", "groom"))
    core = core_of(Personality(name="watcher", postures=postures), forced_mode=Mode.OBSERVING)
    assert core.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), 1.0).skill is SkillId.SIT
    assert core.apply(int(SkillId.CROUCH), inputs_at((0.0, 0.0)), 2.0).skill is SkillId.GROOM
    walk = core.apply(int(SkillId.WALK), inputs_at((0.0, 0.0)), 3.0)
    assert walk.skill is SkillId.WALK  # far from its vantage spot: it walks there
    there = core.apply(int(SkillId.WALK), inputs_at(walk.goal[:2]), 4.0)
    assert there.skill is SkillId.SIT  # arrived: it sits there
    core.set_forced_mode(Mode.GROOMING, 5.0)
    assert core.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), 6.0).skill is SkillId.GROOM
    # watching in place, the walk's goal is where the visit began: it sits there at once
    in_place = core_of(Personality(name="homebody", postures=postures, watch_in_place=True),
                       forced_mode=Mode.OBSERVING)
    assert in_place.apply(int(SkillId.WALK), inputs_at((0.0, 0.0)), 1.0).skill is SkillId.SIT


def test_a_skill_held_into_a_new_mode_takes_that_modes_posture() -> None:
    postures = (("RESTING", "crouch", "sit"),)
    core = core_of(Personality(name="loafer", postures=postures), forced_mode=Mode.PLAYING)
    assert core.apply(int(SkillId.CROUCH), inputs_at((0.0, 0.0)), 1.0).skill is SkillId.CROUCH
    core.set_forced_mode(Mode.RESTING, 2.0)
    # at the mode change (the runner sends it at once) and on a HOLD decision after it
    assert core.stop_blocked() is SkillId.SIT and core.running is SkillId.SIT
    core.running = SkillId.CROUCH
    assert core.apply(int(SkillId.HOLD), inputs_at((0.0, 0.0)), 3.0).skill is SkillId.SIT
    assert core.stop_blocked() is None  # nothing left to replace
    # without postures (the paper's cat) a held crouch stays a crouch
    paper = core_of(Personality(name="plain"), forced_mode=Mode.PLAYING)
    paper.apply(int(SkillId.CROUCH), inputs_at((0.0, 0.0)), 1.0)
    paper.set_forced_mode(Mode.RESTING, 2.0)
    assert paper.stop_blocked() is None
    assert paper.apply(int(SkillId.HOLD), inputs_at((0.0, 0.0)), 3.0).skill is SkillId.HOLD


def test_the_papers_cat_has_no_postures_no_drives_and_never_eats() -> None:
    p = load_personality("paper")
    assert p.postures == () and not p.drives.enabled
    core = core_of(p, forced_mode=Mode.OBSERVING)
    for t in range(1, 200):
        d = core.apply(int(SkillId.STAY), inputs_at((0.0, 0.0)), float(t) * 20.0)
        assert d.skill in (SkillId.STAY, SkillId.HOLD)
    assert core.drives.meals == 0 and core.meal is None


@pytest.mark.parametrize(("raw", "match"), [
    ({"postures": {"SLEEPING": {"stay": "sit"}}}, "unknown mode 'SLEEPING'"),
    ({"postures": {"RESTING": {"get_up": "sit"}}}, "'get_up' cannot be replaced"),
    ({"postures": {"RESTING": {"stay": "eat"}}}, "eat' ; valid|= 'eat'; valid"),
    ({"postures": ["RESTING"]}, "postures must map a mode"),
    ({"drives": {"hungry_after_s": -5}}, "drives.hungry_after_s = -5 is outside"),
    ({"drives": {"appetite": 1}}, "unknown drives key"),
    ({"drives": {"initial_hunger": [0.8, 0.2]}}, "needs 0 <= low <= high <= 1"),
    ({"drives": {"nap_fatigue": 0.8, "sleep_fatigue": 0.6}}, "sleep_fatigue = 0.6 is below"),
])
def test_bad_postures_and_drives_are_refused_by_name(raw, match) -> None:
    with pytest.raises(PersonalityError, match=match):
        parse_personality({"name": "x", **raw}, "mine.yaml")


def test_a_users_postures_and_drives_load() -> None:
    p = parse_personality({"name": "loafer", "postures": {"OBSERVING": {"stay": "sit"}},
                           "drives": {"hungry_after_s": 600, "meal_s": 30}}, "mine.yaml")
    assert p.posture_map == {(Mode.OBSERVING, SkillId.STAY): SkillId.SIT}
    assert p.drives.hungry_after_s == 600.0 and p.drives.meal_s == 30.0


def test_the_house_cats_sleep_wake_cycle_is_regular_three_naps_an_hour() -> None:
    # Hunger off, so only the sleep-wake cycle decides; the cat stays on its bed.
    p = load_personality("house_cat")
    p = replace(p, drives=replace(p.drives, hungry_after_s=0.0))
    core = core_of(p)
    core.drives.fatigue = 0.0
    bed = np.array([2.2, 2.2])
    naps: list[list[float]] = []
    for k in range(1, 2 * 3600 // 2):
        t = 2.0 * k
        lying = core.apply(int(SkillId.STAY), inputs_at(bed), t).skill is SkillId.LIE_BELLY
        if lying and core.napping and (not naps or naps[-1][1] < t - 2.0):
            assert core.drives.fatigue >= p.drives.sleep_fatigue - 0.01
            naps.append([t, t])
        elif lying and naps and naps[-1][1] == t - 2.0:
            naps[-1][1] = t
    starts = np.array([a for a, _ in naps])
    lengths = np.array([b - a for a, b in naps[:-1]])
    depth = p.drives.sleep_fatigue - p.drives.wake_fatigue
    assert lengths == pytest.approx(depth * p.drives.fatigue_rest_s, abs=10.0)
    assert lengths.min() >= 300.0  # every nap is a lying bout of 5 min or more
    # asleep at the same fatigue each time: the cycle is regular and fits an hour 3 times
    assert np.diff(starts) == pytest.approx(3600.0 / 3, rel=0.03)
