"""petcat_brain.metrics: the Table 1 rules on timelines with known answers."""

from __future__ import annotations

import pytest

from petcat_brain.metrics import mode_visits, run_lengths, timeline_metrics

MODES = [(0.0, "RESTING"), (8.0, "PLAYING"), (20.0, "RESTING"), (26.0, "OBSERVING")]
SKILLS = [(0.0, "stay"), (3.0, "crouch"), (9.0, "walk"), (15.0, "stay"), (21.0, "lie_belly")]


def test_only_visits_inside_the_window_count_in_the_dwell() -> None:
    m = timeline_metrics(MODES, SKILLS, 0.0, 30.0, ["RESTING", "PLAYING", "OBSERVING"])
    resting = m["modes"]["RESTING"]
    assert resting["visits"] == 2 and resting["completed"] == 2
    assert resting["mean_dwell_s"] == pytest.approx(7.0)  # 8 and 6
    assert resting["time_s"] == pytest.approx(14.0)
    observing = m["modes"]["OBSERVING"]  # cut by the end: time, no dwell
    assert observing["visits"] == 1 and observing["completed"] == 0
    assert observing["mean_dwell_s"] is None and observing["time_s"] == pytest.approx(4.0)
    assert m["mode_changes"] == 3 and m["modes_visited"] == 3


def test_a_window_that_starts_mid_visit_keeps_its_time_but_not_its_dwell() -> None:
    visits = mode_visits(MODES, 10.0, 30.0)
    assert visits[0] == ("PLAYING", 10.0, 20.0, False)
    m = timeline_metrics(MODES, SKILLS, 10.0, 30.0, ["RESTING", "PLAYING", "OBSERVING"])
    assert m["modes"]["PLAYING"]["time_s"] == pytest.approx(10.0)
    assert m["modes"]["PLAYING"]["mean_dwell_s"] is None
    # a switch in the window has a skill before it even when that one came earlier
    assert m["skill_switches"] == 2  # stay at 15, lie_belly at 21
    assert m["skill_dispatches"] == {"PLAYING": {"stay": 1}, "RESTING": {"lie_belly": 1}}


def test_switches_exclude_the_first_activation_and_runs_exclude_the_cut_ones() -> None:
    m = timeline_metrics(MODES, SKILLS, 0.0, 30.0, ["RESTING", "PLAYING", "OBSERVING"])
    assert m["skill_switches"] == 4
    assert m["switches_per_min"] == pytest.approx(4 / 0.5)
    assert run_lengths(SKILLS, 0.0, 30.0).tolist() == [3.0, 6.0, 6.0, 6.0]
    assert m["median_run_length_s"] == pytest.approx(6.0)
    assert m["switch_interval_cv"] == pytest.approx(1.299038 / 5.25, rel=1e-5)
    assert m["skill_dispatches"]["RESTING"] == {"crouch": 1, "lie_belly": 1}
    assert m["skill_dispatches"]["PLAYING"] == {"walk": 1, "stay": 1}


def test_without_modes_every_switch_is_counted_under_none() -> None:
    m = timeline_metrics([], SKILLS, 0.0, 30.0, ["RESTING"])
    assert m["modes"]["RESTING"]["visits"] == 0 and m["mode_changes"] == 0
    assert sum(m["skill_dispatches"]["none"].values()) == 4
