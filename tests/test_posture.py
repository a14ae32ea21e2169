"""The posture classifier and its bouts on synthetic trunk traces with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from petcat_brain import posture


def test_each_category_comes_from_the_trunk_alone() -> None:
    cats = posture.classify(height=[0.28, 0.10, 0.18, 0.27, 0.27],
                            planar_speed=[0.0, 0.0, 0.0, 0.3, 0.0],
                            gravity_z=[-1.0, -1.0, -1.0, -1.0, 0.2])
    assert list(cats) == ["standing", "lying", "crouched", "active", "fallen"]


def test_bouts_merge_blips_and_the_budget_adds_up() -> None:
    t = np.arange(0.0, 100.0, 0.1)  # 10 Hz for 100 s
    height = np.where(t < 60.0, 0.10, 0.28)  # lying 60 s, then standing
    speed = np.where((t >= 30.0) & (t < 30.3), 0.5, 0.0)  # a 0.3 s twitch while lying
    speed[t >= 90.0] = 0.4  # walking the last 10 s
    found = posture.bouts(t, posture.classify(height, speed, np.full(t.size, -1.0)),
                          end=100.0)
    assert [b.category for b in found] == ["lying", "standing", "active"]
    assert found[0].seconds == pytest.approx(60.0) and found[2].seconds == pytest.approx(10.0)
    share = posture.budget(found)
    assert share["lying"] == pytest.approx(60.0) and share["standing"] == pytest.approx(30.0)
    assert sum(share.values()) == pytest.approx(100.0)
    assert posture.bout_stats(found, "lying") == {"n": 1, "median_s": pytest.approx(60.0),
                                                  "longest_s": pytest.approx(60.0),
                                                  "mean_s": pytest.approx(60.0)}


def test_the_table_sets_ours_next_to_smit_and_says_what_is_not_measured() -> None:
    table = posture.budget_table({"lying": 50.0, "crouched": 10.0, "standing": 30.0,
                                  "active": 9.0, "fallen": 1.0})
    assert "| lying | 50.0 % | 36.7 % |" in table
    assert "| sitting | not measured | 36.6 % |" in table
    assert "| crouched | 10.0 % | - |" in table
