"""People inputs without ROS: touch moves the mood by the personality, a sociable cat goes
to a person, and the messages are checked."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pytest

from petcat_brain.attractor import Outcome
from petcat_brain.brain_core import TOUCH_REFRACTORY_S, BrainConfig, BrainCore
from petcat_brain.decision import PERSON_STANDOFF
from petcat_brain.mood import TOUCH_MOOD, MoodParams
from petcat_brain.observation import ObservationInputs
from petcat_brain.personality import (
    Personality,
    PersonalityError,
    load_personality,
    parse_personality,
)
from petcat_brain.runner import PERSON_TIMEOUT_S, BrainRunner
from petcat_msgs_py.errors import ContractError, RangeError
from petcat_msgs_py.ros import codec
from petcat_msgs_py.types import BaseSample, Mode, SkillId


def core_of(personality: Personality, mood_mean: float = 0.0, **kw) -> BrainCore:
    """A core whose mood sits still at ``mood_mean`` (std tiny), so shifts are visible."""
    quiet = Personality(**{**personality.__dict__,
                           "mood": MoodParams(time_constant=1e6, stationary_std=1e-6,
                                              mean=mood_mean)})
    core = BrainCore(BrainConfig(personality=quiet, seed=1, **kw))
    core.start(0.0)
    return core


def inputs_at(xy, person=None) -> ObservationInputs:
    base = BaseSample(np.array([*xy, 0.27]), np.array([1.0, 0, 0, 0]), np.zeros(3),
                      np.zeros(3))
    return ObservationInputs(base=base, time_in_skill=0.0, person=person)


def test_bundled_personalities_take_to_people_as_documented():
    assert load_personality("paper").touch_response == 0.0
    assert not load_personality("paper").approach_person
    house_cat = load_personality("house_cat")
    assert house_cat.touch_response > 0 and house_cat.approach_person


@pytest.mark.parametrize(("raw", "match"), [
    ({"touch_response": -1.0}, "touch_response = -1 is outside"),
    ({"touch_response": "lots"}, "not a finite number"),
    ({"approach_person": "yes"}, "must be true or false"),
])
def test_bad_people_keys_are_refused_by_name(raw, match):
    with pytest.raises(PersonalityError, match=match):
        parse_personality({"name": "x", **raw}, "mine.yaml")


def test_a_touch_moves_a_house_cats_mood_once_per_refractory_period():
    core = core_of(load_personality("house_cat"))
    before = core.mood.latent
    assert core.touch(1.0, 1.0)
    np.testing.assert_allclose(core.mood.latent - before, TOUCH_MOOD, atol=1e-4)
    assert not core.touch(1.0, 1.0 + TOUCH_REFRACTORY_S / 2)  # a stream, not new touches
    assert core.touch(0.5, 1.0 + TOUCH_REFRACTORY_S)
    np.testing.assert_allclose(core.mood.latent - before, 1.5 * TOUCH_MOOD, atol=1e-4)


def test_the_papers_cat_ignores_touches():
    core = core_of(load_personality("paper"))
    before = core.mood.latent
    assert not core.touch(1.0, 1.0)
    np.testing.assert_allclose(core.mood.latent, before, atol=1e-4)


@pytest.mark.parametrize(("mode", "sociability", "personality", "goes"), [
    (Mode.OBSERVING, 0.5, "house_cat", True),
    (Mode.EXPLORING, 0.5, "house_cat", True),
    (Mode.RESTING, 0.5, "house_cat", True),  # naps by its person, not on its bed
    (Mode.GROOMING, 0.5, "house_cat", True),
    (Mode.OBSERVING, -0.5, "house_cat", False),  # not in the mood for company
    (Mode.RESTING, -0.5, "house_cat", False),
    (Mode.PLAYING, 0.5, "house_cat", True),  # plays with its person, not off after the ball
    (Mode.STALKING, 0.5, "house_cat", False),  # stalks the ball
    (Mode.OBSERVING, 0.5, "paper", False),
])
def test_a_sociable_cat_walks_to_a_person(mode, sociability, personality, goes):
    core = core_of(load_personality(personality), mood_mean=sociability, forced_mode=mode)
    person = np.array([1.5, -1.0, 0.0])
    decision = core.apply(int(SkillId.WALK), inputs_at((0.0, 0.0), person), 2.0)
    distance = np.linalg.norm(decision.goal[:2] - person[:2])
    if goes:
        assert distance == pytest.approx(PERSON_STANDOFF)
        # on the cat's side of the person
        assert np.linalg.norm(decision.goal[:2]) < np.linalg.norm(person[:2])
    else:
        assert distance > PERSON_STANDOFF + 0.05


def test_a_sociable_house_cat_walks_to_its_person_to_nap():
    core = core_of(load_personality("house_cat"), mood_mean=0.5, forced_mode=Mode.EXPLORING)
    core.drives.fatigue = 1.0  # tired: the RESTING visit is a nap, and walk_to_rest applies
    core.set_forced_mode(Mode.RESTING, 1.0)
    person = np.array([1.5, -1.0, 0.0])
    decision = core.apply(int(SkillId.LIE_BELLY), inputs_at((0.0, 0.0), person), 2.0)
    assert decision.skill is SkillId.WALK and decision.outcome is Outcome.TO_REST_SPOT
    assert np.linalg.norm(decision.goal[:2] - person[:2]) == pytest.approx(PERSON_STANDOFF)
    arrived = core.apply(int(SkillId.LIE_BELLY), inputs_at(decision.goal[:2], person), 6.0)
    assert arrived.skill is SkillId.LIE_BELLY


def test_without_a_person_the_goals_draw_as_before():
    """No person: the same goals from the same seed as a core that never heard of people
    (no random draw is added or skipped)."""
    a = core_of(load_personality("house_cat"), mood_mean=0.5, forced_mode=Mode.EXPLORING)
    b = core_of(load_personality("house_cat"), mood_mean=0.5, forced_mode=Mode.EXPLORING)
    for t in (2.0, 4.0, 6.0):
        ga = a.apply(int(SkillId.WALK), inputs_at((0.0, 0.0)), t).goal
        gb = b.apply(int(SkillId.WALK), inputs_at((0.0, 0.0), None), t).goal
        np.testing.assert_array_equal(ga, gb)


def test_the_runner_forgets_a_person_it_no_longer_hears():
    core = core_of(load_personality("house_cat"))
    sink = SimpleNamespace(send_decision=lambda d: None, send_skill=lambda s: None,
                           send_mode=lambda m: None)
    runner = BrainRunner(core, sink, logging.getLogger("test"))
    runner.start(0.0, clock_valid=True)
    runner.on_base(inputs_at((0.0, 0.0)).base, 0.0)
    runner.on_person(np.array([1.0, 2.0, 0.0]), 1.0)
    assert runner.inputs(1.0 + PERSON_TIMEOUT_S).person is not None
    assert runner.inputs(1.1 + PERSON_TIMEOUT_S).person is None
    runner.on_touch(1.0, 2.0)
    assert runner.counts["touches"] == 1 and runner.counts["touches_felt"] == 1


@pytest.mark.parametrize(("data", "error"), [(float("nan"), ContractError),
                                             (1.5, RangeError), (-0.1, RangeError),
                                             ("soft", ContractError)])
def test_touch_messages_are_checked(data, error):
    with pytest.raises(error):
        codec.decode_touch(SimpleNamespace(data=data))
    assert codec.decode_touch(codec.encode_touch(0.25)) == pytest.approx(0.25)


def test_a_tired_house_cat_walks_to_a_comfort_spot_before_it_naps():
    """A nap (RESTING begun tired) away from the comfort spots: walk to one whatever the
    policy proposes, then lie down there, with the paper's RESTING gate (walk blocked)."""
    core = core_of(load_personality("house_cat"))
    core.drives.fatigue = 1.0
    core.set_forced_mode(Mode.RESTING, 1.0)
    assert core.to_rest_spot
    far = core.apply(int(SkillId.LIE_BELLY), inputs_at((0.0, 0.0)), 2.0)
    assert far.skill is SkillId.WALK and far.outcome.value == "to_rest_spot"
    spot = far.goal
    assert core.stop_blocked() is None  # the walk there is not stopped
    there = core.apply(int(SkillId.WALK), inputs_at(spot[:2]), 4.0)
    assert there.skill is not SkillId.WALK and not core.to_rest_spot
    assert core.apply(int(SkillId.LIE_BELLY), inputs_at(spot[:2]), 6.0).skill is \
        SkillId.LIE_BELLY


def test_the_papers_cat_never_walks_in_resting():
    core = core_of(load_personality("paper"))
    core.set_forced_mode(Mode.RESTING, 1.0)
    assert not core.to_rest_spot
    assert core.apply(int(SkillId.WALK), inputs_at((0.0, 0.0)), 2.0).skill is not SkillId.WALK


@pytest.mark.parametrize("mode", [Mode.GROOMING, Mode.RESTING])
def test_a_sociable_house_cat_walks_to_its_person_before_it_settles(mode):
    """Rested (no nap) too: GROOMING and RESTING block walk, but a cat that goes to people
    first walks to the person's side, once per visit, and then settles there."""
    core = core_of(load_personality("house_cat"), mood_mean=0.5, forced_mode=Mode.EXPLORING)
    core.drives.fatigue = 0.0
    core.set_forced_mode(mode, 1.0)
    person = np.array([1.5, -1.0, 0.0])
    first = core.apply(int(SkillId.STAY), inputs_at((0.0, 0.0), person), 2.0)
    assert first.skill is SkillId.WALK and first.outcome is Outcome.TO_PERSON
    assert core.stop_blocked() is None  # not stopped by the mode's walk block
    there = core.apply(int(SkillId.STAY), inputs_at(first.goal[:2], person), 6.0)
    assert there.skill is not SkillId.WALK
    # settled for this visit: no second walk, though the person moves a little
    later = core.apply(int(SkillId.STAY), inputs_at(first.goal[:2], person + 0.5), 10.0)
    assert later.skill is not SkillId.WALK
    # without a person, or unsociable, the paper's block holds
    shy = core_of(load_personality("house_cat"), mood_mean=-0.5, forced_mode=mode)
    assert shy.apply(int(SkillId.STAY), inputs_at((0.0, 0.0), person), 2.0).skill is not \
        SkillId.WALK
