"""Brain cores without ROS: mood, attractor, masks, observation, rewards, goals, BrainCore."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from petcat_brain import attractor as att
from petcat_brain.attractor import (
    MODE_TABLE,
    MODES,
    ModeAttractor,
    Outcome,
    SkillGate,
    SkillStatus,
    mode_probabilities,
    skill_status,
)
from petcat_brain.brain_core import BrainConfig, BrainCore, RandomPolicy, load_policy
from petcat_brain.decision import (
    PERIOD_HIGH_S,
    PERIOD_LOW_S,
    STALK_STEP,
    DecisionPeriodSampler,
    GoalSelector,
    default_entities,
    footprint_of,
    parse_decision_period,
    soft_footprints,
)
from petcat_brain.geometry import Footprint, distance_to_footprint
from petcat_brain.mood import MoodParams, MoodProcess, reward_weights_of
from petcat_brain.observation import OBS_DIM, ObservationInputs, build_brain_observation
from petcat_brain.rewards import (
    ICM,
    RewardTerms,
    composite_reward,
    r_comfort,
    r_curiosity,
    r_hold,
    r_play,
)
from petcat_msgs_py.types import BRAIN_SKILLS, BaseSample, Mode, SkillId
from petcat_runtime import manifest

torch.set_num_threads(1)


def base_at(x=0.0, y=0.0, z=0.27, yaw=0.0, v_body=(0.0, 0.0, 0.0)) -> BaseSample:
    q = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return BaseSample(np.array([x, y, z]), q, np.array(v_body, dtype=float), np.zeros(3))


# --------------------------------------------------------------------------- mood


def test_mood_is_bounded_and_has_the_stationary_statistics():
    params = MoodParams(time_constant=30.0, stationary_std=0.4)
    mood = MoodProcess(params, rng=1)
    path = np.array([mood.step(1.0) for _ in range(30_000)])
    latent_path = []
    mood.reset(rng=2)
    for _ in range(30_000):
        mood.step(1.0)
        latent_path.append(mood.latent)
    latent = np.array(latent_path)
    assert path.min() >= -1.0 and path.max() <= 1.0
    assert np.all(np.abs(path) <= 1.0)
    # 30k samples with correlation time 30 s ~ 1000 independent ones per dim.
    assert np.all(np.abs(latent.mean(axis=0)) < 0.08)
    assert np.all(np.abs(latent.std(axis=0) - 0.4) < 0.05)
    # One-step regression slope of an OU process is exp(-dt / tau).
    x, y = latent[:-1, 0], latent[1:, 0]
    slope = float(np.dot(x, y) / np.dot(x, x))
    assert slope == pytest.approx(math.exp(-1.0 / 30.0), abs=0.005)


def test_mood_step_is_exact_for_any_dt():
    """One 20 s step and 5000 steps of 4 ms give the same law from the same start."""
    params = MoodParams(time_constant=10.0, stationary_std=0.5, initial=0.8)
    big, small = [], []
    for i in range(600):
        a = MoodProcess(params, rng=i)
        a.step(20.0)
        big.append(a.latent[0])
        b = MoodProcess(params, rng=10_000 + i)
        for _ in range(200):
            b.step(0.1)
        small.append(b.latent[0])
    decay = math.exp(-20.0 / 10.0)
    mean, std = 0.8 * decay, 0.5 * math.sqrt(1 - decay**2)
    for sample in (np.array(big), np.array(small)):
        assert sample.mean() == pytest.approx(mean, abs=4 * std / math.sqrt(600))
        assert sample.std() == pytest.approx(std, rel=0.12)


def test_mood_is_seeded_and_the_ablation_holds_it_at_zero():
    a, b, c = MoodProcess(rng=5), MoodProcess(rng=5), MoodProcess(rng=6)
    pa = [a.step(0.5).copy() for _ in range(50)]
    pb = [b.step(0.5).copy() for _ in range(50)]
    pc = [c.step(0.5).copy() for _ in range(50)]
    assert np.array_equal(pa, pb)
    assert not np.array_equal(pa, pc)
    off = MoodProcess(MoodParams(initial=0.7), rng=5, enabled=False)
    for _ in range(50):
        assert np.array_equal(off.step(3.0), np.zeros(6))
    w = off.reward_weights()
    assert (w.curiosity, w.comfort, w.play) == (0.5, 0.5, 0.5)


def test_reward_weights_are_sigmoid_of_twice_mood_dims_3_to_5():
    m = np.array([0.9, -0.9, 0.3, 0.5, -1.0, 0.0])
    w = reward_weights_of(m)
    assert w.curiosity == pytest.approx(1 / (1 + math.exp(-1.0)))
    assert w.comfort == pytest.approx(1 / (1 + math.exp(2.0)))
    assert w.play == pytest.approx(0.5)


@pytest.mark.parametrize(
    "params", [MoodParams(time_constant=0.0), MoodParams(stationary_std=-1.0),
               MoodParams(mean=1.5), MoodParams(time_constant=(1.0, 2.0))]
)
def test_bad_mood_parameters_are_rejected(params):
    with pytest.raises(ValueError):
        MoodProcess(params)


def test_negative_dt_is_rejected():
    with pytest.raises(ValueError):
        MoodProcess().step(-0.1)


# --------------------------------------------------------------------------- table


def test_mode_table_invariants():
    assert set(MODE_TABLE) == set(Mode)
    for mode, spec in MODE_TABLE.items():
        assert SkillId.HOLD in spec.allowed, mode
        assert not spec.allowed & spec.blocked, mode
        assert SkillId.HOLD not in spec.blocked, mode
        assert len(spec.allowed - {SkillId.HOLD}) >= 2, mode
        assert all(math.isfinite(b) for b in spec.mood_bias)
    for mode in (Mode.RESTING, Mode.GROOMING):
        assert skill_status(mode, SkillId.WALK) is SkillStatus.BLOCKED
    expected = {
        Mode.RESTING: {"lie_belly", "crouch", "stay"},
        Mode.GROOMING: {"stay", "crouch", "lie_belly"},
        Mode.STALKING: {"walk", "crouch", "stay"},
        Mode.PLAYING: {"walk", "crouch", "stay"},
        Mode.EXPLORING: {"walk", "stay"},
        Mode.OBSERVING: {"stay", "crouch", "walk"},
    }
    for mode, names in expected.items():
        assert {s.skill_name for s in MODE_TABLE[mode].allowed} == names | {"hold"}
    table = att.mode_table_markdown()
    assert all(f"| {m.value} |" in table for m in Mode)


# --------------------------------------------------------------------------- masks


def test_out_of_list_actions_become_hold_with_probability_0_70():
    gate = SkillGate(rng=np.random.default_rng(3))
    n = 20_000
    results = [gate.apply(Mode.EXPLORING, SkillId.CROUCH) for _ in range(n)]
    suppressed = sum(r.outcome is Outcome.SUPPRESSED for r in results)
    passed = sum(r.outcome is Outcome.OUT_OF_LIST_PASSED for r in results)
    assert suppressed + passed == n
    # binomial std of the rate is 0.0032; 5 sigma
    assert suppressed / n == pytest.approx(0.70, abs=0.016)
    assert all(r.skill is SkillId.HOLD for r in results if r.outcome is Outcome.SUPPRESSED)
    assert all(r.skill is SkillId.CROUCH for r in results if r.outcome is not Outcome.SUPPRESSED)
    assert gate.counts[("EXPLORING", "crouch", "suppressed")] == suppressed


def test_blocked_and_allowed_actions_are_deterministic_and_recorded():
    gate = SkillGate(rng=np.random.default_rng(0))
    for _ in range(200):
        r = gate.apply(Mode.RESTING, SkillId.WALK)
        assert (r.skill, r.outcome) == (SkillId.HOLD, Outcome.HARD_BLOCKED)
        r = gate.apply(Mode.RESTING, SkillId.LIE_BELLY)
        assert (r.skill, r.outcome) == (SkillId.LIE_BELLY, Outcome.PASSED)
        r = gate.apply(None, SkillId.WALK)
        assert (r.skill, r.outcome) == (SkillId.WALK, Outcome.UNGATED)
    assert gate.outcome_totals() == {"hard_blocked": 200, "passed": 200, "ungated": 200}


# --------------------------------------------------------------------------- attractor


def test_mode_softmax_is_uniform_at_zero_mood_and_follows_the_mood_bias():
    assert np.allclose(mode_probabilities(np.zeros(3)), 1 / 6)
    tired = mode_probabilities(np.array([-1.0, -0.5, 0.0]))
    lively = mode_probabilities(np.array([1.0, 0.0, 1.0]))
    i = {m: k for k, m in enumerate(MODES)}
    assert tired[i[Mode.RESTING]] > 2 * lively[i[Mode.RESTING]]
    assert lively[i[Mode.PLAYING]] > 2 * tired[i[Mode.PLAYING]]
    # temperature 0.8: logits are divided by 0.8
    drive = np.array([0.5, -0.2, 0.1])
    b = att._BIAS_MATRIX @ drive / 0.8
    expected = np.exp(b - b.max()) / np.exp(b - b.max()).sum()
    assert np.allclose(mode_probabilities(drive), expected)


def run_core(step_sizes, seed=0, duration=2_000.0, mood_enabled=True):
    core = BrainCore(BrainConfig(seed=seed, mood_enabled=mood_enabled))
    t, k = 0.0, 0
    core.advance(0.0)
    while t < duration:
        t += step_sizes[k % len(step_sizes)]
        k += 1
        core.advance(t)
    return core.attractor.history


def test_dwell_is_at_least_8_s_and_changes_happen_on_the_4_s_check_grid():
    history = run_core([0.37, 2.9, 1.13])
    assert len(history) > 100
    times = np.array([c.time for c in history])
    dwell = np.diff(times)
    assert dwell.min() >= 8.0 - 1e-9
    # changes happen exactly at multiples of the 4 s check interval from the start
    assert np.allclose(times[1:] / 4.0, np.round(times[1:] / 4.0), atol=1e-9)
    assert {c.mode for c in history} == set(Mode)
    assert 8.0 <= dwell.mean() <= 20.0


def test_dwell_times_do_not_depend_on_how_often_the_caller_looks():
    """No quantisation to step multiples: same seed, mood off, any step -> same history."""
    fine = run_core([0.02], mood_enabled=False, duration=400.0)
    coarse = run_core([3.7, 0.9], mood_enabled=False, duration=400.0)
    assert [(c.time, c.mode) for c in fine] == [(c.time, c.mode) for c in coarse]


def test_checks_resample_once_held_8_s_and_stay_with_the_softmax_probability():
    a = ModeAttractor(rng=np.random.default_rng(1))
    a.start(0.0, np.zeros(3), Mode.RESTING)
    assert a.check(np.zeros(3)) is None  # t = 4: held 4 s < 8 s, no resampling
    stays = changes = 0
    for _ in range(6000):
        held = a.next_check_time() - a.entered_at
        change = a.check(np.zeros(3))
        if held < 8.0:
            assert change is None
        elif change is None:
            stays += 1
        else:
            changes += 1
    assert stays / (stays + changes) == pytest.approx(1 / 6, abs=0.03)


def test_a_mode_forced_from_the_start_is_the_initial_mode():
    core = BrainCore(BrainConfig(seed=2, initial_mode=Mode.RESTING, forced_mode=Mode.PLAYING))
    core.advance(0.0)
    assert [(c.mode, c.reason) for c in core.attractor.history] == [(Mode.PLAYING, "initial")]


def test_forced_mode_pins_the_attractor_and_release_frees_it():
    core = BrainCore(BrainConfig(seed=2, initial_mode=Mode.RESTING))
    core.advance(0.0)
    assert core.mode is Mode.RESTING
    changes = core.set_forced_mode(Mode.PLAYING, 1.0)
    assert changes[-1].mode is Mode.PLAYING and changes[-1].reason == "forced"
    for t in np.arange(1.0, 200.0, 0.5):
        core.advance(t)
        assert core.mode is Mode.PLAYING
    core.set_forced_mode(None, 200.0)
    for t in np.arange(200.0, 600.0, 0.5):
        core.advance(t)
    assert {c.mode for c in core.attractor.history if c.time > 200.0} - {Mode.PLAYING}


# --------------------------------------------------------------------------- observation


def test_observation_layout():
    mood = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    base = base_at(1.0, 2.0, 0.25, yaw=0.5, v_body=(0.3, 0.4, 0.1))
    obs = build_brain_observation(mood, ObservationInputs(base, 5.0, np.array([2.0, 3.5, 0.06])))
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float32
    assert np.allclose(obs[:6], mood)
    assert np.allclose(obs[6:8], [1.0, 2.0])
    assert np.allclose(obs[8:10], [math.cos(0.5), math.sin(0.5)], atol=1e-6)
    assert obs[10] == pytest.approx(0.25)
    assert obs[11] == pytest.approx(0.5, abs=1e-6)  # |(0.3, 0.4)| in any heading
    assert obs[12] == pytest.approx(0.5)  # 5 s / 10 s
    assert np.allclose(obs[13:15], [1.0, 1.5])
    none = build_brain_observation(mood, ObservationInputs(base, 25.0, None))
    assert np.array_equal(none[13:15], [0.0, 0.0]) and none[12] == 1.0


# --------------------------------------------------------------------------- rewards


def test_r_comfort_is_gaussian_proximity_to_the_nearest_soft_spot():
    bed = Footprint((2.0, 2.0), (0.5, 0.5))
    assert r_comfort(np.array([2.1, 1.9]), [bed]) == pytest.approx(1.0)
    assert r_comfort(np.array([2.0, 0.5]), [bed]) == pytest.approx(math.exp(-0.5))
    far, near = r_comfort(np.array([-2.0, -2.0]), [bed]), r_comfort(np.array([1.0, 1.0]), [bed])
    assert 0.0 < far < near < 1.0
    assert r_comfort(np.zeros(2), []) == 0.0
    spots = soft_footprints(default_entities())
    assert len(spots) == 2  # couch and cat bed


def test_r_play_is_ball_speed_only_near_a_paw():
    paws = np.array([[0.2, 0.1, 0.0], [0.2, -0.1, 0.0], [-0.2, 0.1, 0.0], [-0.2, -0.1, 0.0]])
    v = np.array([0.3, 0.4, 0.0])
    assert r_play(np.array([1.5, 0.0, 0.06]), v, paws) == pytest.approx(0.5)
    assert r_play(np.array([1.8, 0.0, 0.06]), v, paws) == 0.0
    assert r_play(np.array([1.0, 0.0, 0.06]), np.array([5.0, 0, 0]), paws) == 2.0
    assert r_play(None, None, paws) == 0.0


def test_r_hold_rewards_stillness_without_a_moving_play_target():
    assert r_hold(0.02, None) == 0.01
    assert r_hold(0.02, np.array([0.0, 0.01, 0.0])) == 0.01
    assert r_hold(0.02, np.array([0.5, 0.0, 0.0])) == 0.0
    assert r_hold(0.5, None) == 0.0


def test_composite_reward_is_the_mood_weighted_sum():
    w = reward_weights_of(np.array([0, 0, 0, 1.0, -1.0, 0.5]))
    terms = RewardTerms(curiosity=0.2, comfort=0.7, play=1.1, hold=0.01)
    expected = w.curiosity * 0.2 + w.comfort * 0.7 + w.play * 1.1 + 0.01
    assert composite_reward(w, terms) == pytest.approx(expected)


def test_icm_loss_and_curiosity_fall_on_a_fixed_batch():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, OBS_DIM)).astype(np.float32)
    actions = rng.integers(5, size=64)
    # next observation: a deterministic function of (obs, action), so it is learnable
    next_obs = obs.copy()
    next_obs[:, 6] += 0.5 * (actions == 1)
    next_obs[:, 10] -= 0.1 * (actions == 3)
    icm = ICM(seed=0)
    first = icm.update(obs, actions, next_obs)
    curiosity_before = icm.intrinsic_reward(obs, actions, next_obs).mean()
    for _ in range(300):
        last = icm.update(obs, actions, next_obs)
    assert last < 0.5 * first
    r = icm.intrinsic_reward(obs, actions, next_obs)
    assert r.shape == (64,) and np.all(r >= 0)
    assert r.mean() < curiosity_before
    assert r_curiosity(icm, obs[0], int(actions[0]), next_obs[0]) == pytest.approx(r[0], rel=1e-5)


def test_icm_is_seeded():
    a, b = ICM(seed=4), ICM(seed=4)
    x = np.ones((2, OBS_DIM), np.float32)
    assert np.allclose(a.intrinsic_reward(x, [1, 2], x), b.intrinsic_reward(x, [1, 2], x))


# --------------------------------------------------------------------------- decisions


def test_decision_period_sampler():
    s = DecisionPeriodSampler(np.random.default_rng(0))
    draws = np.array([s.sample() for _ in range(5000)])
    assert draws.min() >= PERIOD_LOW_S and draws.max() <= PERIOD_HIGH_S
    assert draws.mean() == pytest.approx(2.75, abs=0.05)
    assert DecisionPeriodSampler(np.random.default_rng(0), fixed=2.0).sample() == 2.0
    assert parse_decision_period(" Stochastic ") is None
    assert parse_decision_period("2.0") == 2.0
    for bad in ("soon", "-1", "nan", "1e9"):
        with pytest.raises(ValueError):
            parse_decision_period(bad)


def test_goals_fit_the_mode_and_stay_inside_the_room():
    goals = GoalSelector(np.random.default_rng(0))
    trunk = np.array([0.0, 0.0])
    ball = np.array([1.0, -1.0, 0.06])
    assert np.allclose(goals.select(Mode.PLAYING, trunk, ball)[:2], ball[:2])
    stalk = goals.select(Mode.STALKING, trunk, ball)[:2]
    assert np.linalg.norm(stalk - trunk) == pytest.approx(STALK_STEP)
    assert np.linalg.norm(ball[:2] - stalk) < np.linalg.norm(ball[:2] - trunk)
    # no play target seen: the ball entity's known position
    assert np.allclose(goals.select(Mode.PLAYING, trunk, None)[:2], [1.2, 0.6])
    lim = goals.room_half - 0.45 + 1e-9
    waypoints = []
    for _ in range(200):
        g = goals.select(Mode.EXPLORING, trunk, None)
        assert np.all(np.abs(g[:2]) <= lim) and g[2] == 0.0
        assert np.linalg.norm(g[:2] - trunk) >= 1.0 and goals.is_free(g[:2])
        waypoints.append(g[:2])
    assert np.unique(np.round(waypoints, 3), axis=0).shape[0] > 150  # fresh each time
    couch, bed = (footprint_of(e) for e in default_entities() if e.name in ("couch", "cat_bed"))
    for _ in range(50):
        goals.new_visit()
        g = goals.select(Mode.RESTING, trunk, None)
        assert np.all(np.abs(g[:2]) <= lim)
        # on the bed, or just in front of the (elevated) couch
        assert min(distance_to_footprint(g[:2], f) for f in (couch, bed)) <= 0.45 + 1e-9
    # the comfort spot is kept for the whole mode visit
    first = goals.select(Mode.RESTING, trunk, None)
    assert all(np.array_equal(first, goals.select(Mode.RESTING, trunk, None)) for _ in range(20))


def test_a_small_spot_choice_scale_keeps_the_cat_to_its_nearest_spot():
    """From beside the bed, a scale of 2 m picks the couch now and then; 0.3 m almost never."""
    trunk = np.array([1.6, 2.2])  # just west of the cat bed, 3+ m from the couch
    bed = next(footprint_of(e) for e in default_entities() if e.name == "cat_bed")

    def share_on_bed(scale: float) -> float:
        goals = GoalSelector(np.random.default_rng(1), spot_choice_m=scale)
        on_bed = 0
        for _ in range(400):
            goals.new_visit()
            on_bed += distance_to_footprint(goals.select(Mode.RESTING, trunk, None)[:2],
                                            bed) <= 0.45
        return on_bed / 400

    assert 0.6 < share_on_bed(2.0) < 0.95
    assert share_on_bed(0.3) > 0.99
    with pytest.raises(ValueError, match="spot_choice_m"):
        GoalSelector(np.random.default_rng(0), spot_choice_m=0.0)


def test_a_cat_that_watches_in_place_keeps_its_visit_spot():
    vantage = [footprint_of(e) for e in default_entities() if e.name in ("couch", "sun_patch")]
    trunk, later = np.array([2.2, 2.2]), np.array([1.0, 1.0])
    for in_place in (False, True):
        goals = GoalSelector(np.random.default_rng(3), watch_in_place=in_place)
        for _ in range(20):
            goals.new_visit()
            watch = goals.select(Mode.OBSERVING, trunk, None)[:2]
            if in_place:  # where the visit began, however far the cat has drifted since
                assert np.allclose(watch, trunk)
                assert np.allclose(goals.select(Mode.OBSERVING, later, None)[:2], trunk)
            else:
                assert min(distance_to_footprint(watch, f) for f in vantage) <= 0.45 + 1e-9


# --------------------------------------------------------------------------- BrainCore


def test_brain_core_never_dispatches_walk_in_resting_or_grooming():
    core = BrainCore(BrainConfig(seed=7))
    inputs = ObservationInputs(base_at(), 1.0, None)
    t = 0.0
    outcomes = set()
    for _ in range(800):
        d = core.decide(inputs, t)
        outcomes.add(d.outcome)
        if d.mode in (Mode.RESTING, Mode.GROOMING):
            assert d.skill is not SkillId.WALK
        assert d.observation.shape == (OBS_DIM,)
        t += core.next_period()
    assert {Outcome.PASSED, Outcome.SUPPRESSED, Outcome.HARD_BLOCKED} <= outcomes
    assert core.dispatches[("RESTING", "walk")] == 0
    assert core.dispatches[("GROOMING", "walk")] == 0
    assert sum(core.gate.counts.values()) == 800


def test_hold_never_keeps_a_skill_the_new_mode_blocks():
    """A walk dispatched in PLAYING is not kept by HOLD once the mode is RESTING."""

    class Scripted:
        name = "scripted"

        def __init__(self) -> None:
            self.actions = iter([SkillId.WALK, SkillId.HOLD, SkillId.HOLD])

        def act(self, obs: np.ndarray) -> int:
            return int(next(self.actions))

    core = BrainCore(BrainConfig(seed=0, forced_mode=Mode.PLAYING), policy=Scripted())
    inputs = ObservationInputs(base_at(), 1.0, None)
    assert core.decide(inputs, 0.0).skill is SkillId.WALK
    core.set_forced_mode(Mode.RESTING, 3.0)
    d = core.decide(inputs, 3.0)
    assert d.mode is Mode.RESTING and d.skill is SkillId.STAY
    assert core.blocked_holds_replaced == 1
    assert core.decide(inputs, 6.0).skill is SkillId.HOLD  # stay is allowed: HOLD keeps it


def test_attractor_off_exposes_every_skill_and_publishes_no_mode():
    core = BrainCore(BrainConfig(seed=1, attractor_enabled=False))
    inputs = ObservationInputs(base_at(), 1.0, None)
    ds = [core.decide(inputs, 3.0 * k) for k in range(200)]
    assert all(d.mode is None and d.outcome is Outcome.UNGATED for d in ds)
    assert {d.skill for d in ds} == set(BRAIN_SKILLS)


def test_uninstalled_skills_become_hold_in_the_node_path_too():
    """decide() (the node) masks a skill the executor cannot run, as the env does."""

    class AlwaysWalk:
        name = "always-walk"

        def act(self, obs: np.ndarray) -> int:
            return int(SkillId.WALK)

    scripted = frozenset({SkillId.HOLD, SkillId.STAY, SkillId.LIE_BELLY})
    masked = BrainCore(BrainConfig(seed=3, attractor_enabled=False), policy=AlwaysWalk(),
                       installed=scripted)
    full = BrainCore(BrainConfig(seed=3, attractor_enabled=False), policy=AlwaysWalk())
    inputs = ObservationInputs(base_at(), 1.0, None)
    for k in range(20):
        d, e = masked.decide(inputs, 3.0 * k), full.decide(inputs, 3.0 * k)
        assert d.skill is SkillId.HOLD and d.not_installed
        assert e.skill is SkillId.WALK and not e.not_installed


def test_env_path_and_node_path_share_one_implementation():
    """observe + apply(action) is decide() with the action supplied by the caller."""
    cfg = BrainConfig(seed=11)
    a, b = BrainCore(cfg, policy=RandomPolicy(99)), BrainCore(cfg)
    external = RandomPolicy(99)
    inputs = ObservationInputs(base_at(0.5, -0.5), 2.0, np.array([1.0, 1.0]))
    t = 0.0
    for _ in range(100):
        da = a.decide(inputs, t)
        obs = b.observe(inputs, t)
        db = b.apply(external.act(obs), inputs, t, observation=obs)
        assert (da.mode, da.skill, da.outcome) == (db.mode, db.skill, db.outcome)
        assert np.array_equal(da.goal, db.goal) and np.array_equal(da.observation, obs)
        t += a.next_period()
        b.next_period()


def test_policy_falls_back_to_random_with_a_warning_without_a_verified_model(tmp_path):
    policy, warning = load_policy("auto", models_dir=tmp_path)
    assert isinstance(policy, RandomPolicy)
    assert "UNIFORM-RANDOM" in warning and "brain.zip" in warning
    with pytest.raises(manifest.ModelIntegrityError):
        load_policy("trained", models_dir=tmp_path)
    (tmp_path / "brain.zip").write_bytes(b"not a model")
    manifest.record("brain.zip", {"command": "x"}, models_dir=tmp_path)
    (tmp_path / "brain.zip").write_bytes(b"tampered")
    policy, warning = load_policy("auto", models_dir=tmp_path)
    assert isinstance(policy, RandomPolicy) and "tampered" in warning


def test_a_verified_sb3_model_is_loaded_and_acts_on_the_brain_observation(tmp_path):
    gym = pytest.importorskip("gymnasium")
    from stable_baselines3 import PPO

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        action_space = gym.spaces.Discrete(len(BRAIN_SKILLS))

        def reset(self, *, seed=None, options=None):
            return np.zeros(OBS_DIM, np.float32), {}

        def step(self, action):
            return np.zeros(OBS_DIM, np.float32), 0.0, True, False, {}

    PPO("MlpPolicy", Spaces(), n_steps=64, batch_size=64, device="cpu").save(
        tmp_path / "brain.zip")
    manifest.record("brain.zip", {"command": "test"}, models_dir=tmp_path)
    policy, warning = load_policy("auto", seed=0, models_dir=tmp_path)
    assert warning is None and policy.name == "PPO brain.zip"
    core = BrainCore(BrainConfig(seed=0), policy=policy)
    d = core.decide(ObservationInputs(base_at(), 1.0, None), 0.0)
    assert d.proposed in set(SkillId)
