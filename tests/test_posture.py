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


def test_the_table_sets_ours_next_to_smit_with_crouched_counted_as_standing() -> None:
    ours = {"lying": 40.0, "sitting": 30.0, "crouched": 5.0, "standing": 10.0,
            "grooming": 6.0, "eating": 5.0, "active": 3.0, "fallen": 1.0}
    six = posture.smit_budget(ours)
    assert six["standing"] == pytest.approx(15.0) and "crouched" not in six
    assert sum(six.values()) == pytest.approx(100.0 - ours["fallen"])
    table = posture.budget_table(ours)
    assert "| lying | 40.0 % | 36.7 % | +3.3 |" in table
    assert "| standing (incl. crouched) | 15.0 % | 12.7 % | +2.3 |" in table
    assert "| crouched | 5.0 % | - | |" in table


def _pose_samples(pose: np.ndarray, at: tuple[float, float] = (0.0, 0.0)):
    """The recorded-state inputs of the robot settled in ``pose`` (stood up at ``at``)."""
    from petcat_skills.rig import SkillRig

    rig = SkillRig(scene="living_room")
    rig.stand(xy=at)
    rig.ramp_to(pose, 100, 150, kp=60.0)
    st = rig.state
    g = st.projected_gravity
    return dict(height=[st.base.position[2]], planar_speed=[0.0], gravity_z=[g[2]],
                gravity_x=[g[0]], joints=st.joints.position[None, :],
                xy=st.base.position[None, :2])


def test_the_skills_own_poses_are_told_apart_from_the_robots_state() -> None:
    """Each cat posture, held in the physics, classifies as itself; eating only at the bowl."""
    from petcat_skills import keyframes

    bowl = np.array([-2.0, -2.0])
    cases = [(keyframes.SIT_POSE, "sitting"),
             (np.asarray(keyframes.GROOM.cycle[0][0]), "grooming"),
             (keyframes.BELLY_POSE, "lying"),
             (keyframes.STAND_POSE, "standing")]
    for pose, expected in cases:
        assert posture.classify(**_pose_samples(pose), bowl_xy=bowl)[0] == expected, expected
    at_bowl = _pose_samples(keyframes.EAT_POSE, at=(-2.3, -2.0))
    assert posture.classify(**at_bowl, bowl_xy=bowl)[0] == "eating"
    away = _pose_samples(keyframes.EAT_POSE, at=(0.5, 0.0))
    assert posture.classify(**away, bowl_xy=bowl)[0] != "eating"
    assert posture.head_down_away_from_bowl(away["gravity_x"], away["joints"], away["xy"],
                                            bowl).all()
    # without the legs, only the trunk categories
    sit = _pose_samples(keyframes.SIT_POSE)
    assert posture.classify(sit["height"], sit["planar_speed"], sit["gravity_z"])[0] in (
        "crouched", "lying")


def test_only_the_ball_a_moving_cat_is_at_counts_as_pushed() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    trunk = np.zeros((t.size, 2))
    walking = np.full(t.size, 0.3)
    ball = np.stack([0.3 + 0.1 * t, np.zeros(t.size)], axis=1)  # rolls off at 0.1 m/s
    pushed = posture.ball_pushed_m(ball, trunk, walking)
    # within 0.5 m of the trunk only while x <= 0.5: 0.2 m of its 1 m roll (+ one 1 cm step
    # that leaves the circle)
    assert pushed == pytest.approx(0.2, abs=0.011)
    assert posture.ball_pushed_m(ball + 5.0, trunk, walking) == 0.0
    # the person's ball bouncing off a cat that sits still is not the cat's doing
    assert posture.ball_pushed_m(ball, trunk, np.zeros(t.size)) == 0.0


def test_naps_count_where_the_long_lying_bouts_were() -> None:
    t = np.arange(0.0, 300.0, 0.5)
    cats = np.where(t < 100, "lying", np.where(t < 150, "sitting", "lying")).astype(object)
    cats[(t >= 280)] = "sitting"  # a 30 s nap-too-short and a 130 s nap
    found = posture.bouts(t, cats, end=300.0)
    in_spot = t < 100
    naps = posture.naps_in_spot(found, t, in_spot)
    assert naps == {"naps": 2, "in_comfort_spot": 1, "in_comfort_spot_pct": 50.0}
