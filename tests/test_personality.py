"""Personalities: the bundled files load, paper is the paper's brain exactly, bad files are
refused with the key and the fix, and persistence makes modes last longer."""

from __future__ import annotations

import numpy as np
import pytest

from petcat_brain.attractor import MODES, ModeAttractor
from petcat_brain.brain_core import BrainConfig, BrainCore
from petcat_brain.params import BrainParams
from petcat_brain.personality import (
    Personality,
    PersonalityError,
    bundled,
    load_personality,
    parse_personality,
)
from petcat_msgs_py.types import Mode
from petcat_runtime.params import ConfigError


def test_the_three_personalities_are_bundled_and_paper_is_the_default() -> None:
    assert {"paper", "house_cat", "kitten"} <= set(bundled())
    assert load_personality("paper") == Personality()
    for name in bundled():
        assert load_personality(name).name == name


def _mode_history(personality: Personality, seed: int, seconds: float = 3600.0) -> list:
    core = BrainCore(BrainConfig(seed=seed, personality=personality))
    core.start(0.0)
    for t in np.arange(0.2, seconds, 0.2):  # the node's 5 Hz mood timer
        core.advance(float(t))
    return [(c.time, c.mode) for c in core.attractor.history]


def test_paper_draws_exactly_the_modes_of_the_paper_brain() -> None:
    paper = load_personality("paper")
    for seed in (0, 1):
        core = BrainCore(BrainConfig(seed=seed))  # no personality given
        core.start(0.0)
        for t in np.arange(0.2, 600.0, 0.2):
            core.advance(float(t))
        assert [(c.time, c.mode) for c in core.attractor.history] == \
            _mode_history(paper, seed, 600.0)


def test_house_cat_stays_in_a_mode_longer_than_the_paper_brain_and_the_kitten() -> None:
    # an hour of mood and attractor alone (no physics), three seeds
    def mean_dwell(name: str) -> float:
        dwell = []
        for seed in (3, 4, 5):
            history = _mode_history(load_personality(name), seed)
            dwell += list(np.diff([t for t, _ in history]))
        return float(np.mean(dwell))

    paper, house_cat, kitten = mean_dwell("paper"), mean_dwell("house_cat"), \
        mean_dwell("kitten")
    assert house_cat > 2.0 * paper, (paper, house_cat)
    assert house_cat > 2.0 * kitten, (kitten, house_cat)


@pytest.mark.parametrize(("raw", "match"), [
    ({"name": "x", "grumpiness": 1}, r"unknown key\(s\) \['grumpiness'\]"),
    ({"description": "no name"}, "'name'.*required"),
    ({"name": "x", "mode_persistence": -1}, "mode_persistence = -1 is outside"),
    ({"name": "x", "temperature": 0}, "temperature = 0 is outside"),
    ({"name": "x", "spot_choice_m": 0}, "spot_choice_m = 0 is outside"),
    ({"name": "x", "min_dwell_s": "long"}, "not a finite number"),
    ({"name": "x", "decision_period_s": [4.0, 1.0]}, "low <= high"),
    ({"name": "x", "decision_period_s": 3.0}, r"\[low, high\]"),
    ({"name": "x", "mood": {"mean": [0.1, 0.2]}}, "2 values; give one number or 6"),
    ({"name": "x", "mood": {"mean": 2.0}}, r"mean must lie in \[-1, 1\]"),
    ({"name": "x", "mood": {"spread": 1.0}}, r"unknown mood key\(s\) \['spread'\]"),
    (["a", "list"], "expected a mapping"),
])
def test_a_bad_personality_names_the_key_and_what_is_valid(raw, match) -> None:
    with pytest.raises(PersonalityError, match=match):
        parse_personality(raw, "my.yaml")


def test_a_users_own_file_loads_and_a_missing_one_is_explained(tmp_path) -> None:
    path = tmp_path / "sleepy.yaml"
    path.write_text("name: sleepy\nmode_persistence: 2.5\nmin_dwell_s: 30\n"
                    "mood: {time_constant: 200, mean: [-0.5, 0, 0, 0, 0.5, 0]}\n")
    sleepy = load_personality(str(path))
    assert sleepy.name == "sleepy" and sleepy.min_dwell_s == 30.0
    assert sleepy.mood.mean == (-0.5, 0.0, 0.0, 0.0, 0.5, 0.0)
    with pytest.raises(PersonalityError, match="not one of .* and not a YAML file"):
        load_personality(str(tmp_path / "absent.yaml"))
    (tmp_path / "broken.yaml").write_text("name: [unclosed\n")
    with pytest.raises(PersonalityError, match="not readable YAML"):
        load_personality(str(tmp_path / "broken.yaml"))


def test_the_brain_parameter_is_checked_before_the_node_starts() -> None:
    assert BrainParams.from_values({"personality": "kitten"}).loaded_personality.name == "kitten"
    with pytest.raises(ConfigError, match="personality"):
        BrainParams.from_values({"personality": "grumpy"})


def test_persistence_saturates_so_that_every_visit_can_end() -> None:
    # Unbounded, the bonus made the chance of leaving shrink so fast that some visits never
    # ended; saturated, every check after 4 minimum dwells leaves with the same chance.
    attractor = ModeAttractor(rng=0, temperature=0.7, min_dwell=30.0, persistence=1.5)
    drive = np.zeros(3)  # mood dims 0-2
    attractor.start(0.0, drive, initial_mode=Mode.OBSERVING)
    current = MODES.index(Mode.OBSERVING)
    stay = {t: attractor.probabilities(drive, t)[current] for t in (30.0, 60.0, 120.0, 1e3, 1e5)}
    assert stay[30.0] < stay[60.0] < stay[120.0]
    assert stay[1e3] == pytest.approx(stay[120.0]) and stay[1e5] == pytest.approx(stay[120.0])
    assert 1.0 - stay[1e5] > 0.1, stay
