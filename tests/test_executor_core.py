"""SkillExecutorCore: skill switching, HOLD, fall recovery and hand-back, blending bound,
stale-state damping, missing policies, and bad input, driven tick by tick on the physics core
the way the executor node drives it."""

from __future__ import annotations

import helpers
import numpy as np
import pytest

from petcat_msgs_py import robot
from petcat_msgs_py.errors import NonFiniteError, SizeError, UnknownIdError
from petcat_msgs_py.types import ACTIVE_SKILLS, MotorCommand, RobotState, SkillId
from petcat_sim.physics import PhysicsCore
from petcat_skills.executor import STALE_STATE_TIMEOUT, SkillExecutorCore, is_folded
from petcat_skills.skills import MAX_BLEND_STEP


class FakePolicy(helpers.FakePolicy):
    """helpers.FakePolicy with the [-1, 1]^3 command box these tests were written for."""

    def __init__(self, action: float) -> None:
        super().__init__(action, command_low=(-1.0, -1.0, -1.0), command_high=(1.0, 1.0, 1.0))


class Loop:
    """Physics core + executor core, ticked together (lockstep, 20 ms per tick)."""

    def __init__(self, physics: PhysicsCore, ex: SkillExecutorCore, state: RobotState):
        self.physics, self.ex, self.state = physics, ex, state
        self.outputs = []

    def tick(self, send_state: bool = True):
        if send_state:
            self.ex.update_state(self.state, self.physics.time)
        out = self.ex.tick(self.physics.time)
        self.state = self.physics.step_control(out.command)
        self.outputs.append(out)
        return out

    def run(self, ticks: int, until=None):
        for _ in range(ticks):
            out = self.tick()
            if until is not None and until(out, self.state):
                return out
        return None


@pytest.fixture(scope="module")
def physics() -> PhysicsCore:
    return PhysicsCore(scene="flat")


@pytest.fixture
def empty_models(tmp_path):
    """A models/ folder with no walk.pt or crouch.pt."""
    (tmp_path / "MANIFEST.json").write_text('{"models": {}}\n')
    return tmp_path


def standing_loop(physics: PhysicsCore, **kwargs) -> Loop:
    physics.reset("home")
    cmd = MotorCommand.create(robot.HOME_POSE, kp=80.0, kd=2.0)
    for _ in range(50):
        state = physics.step_control(cmd)
    return Loop(physics, SkillExecutorCore(**kwargs), state)


def test_starts_in_stay_and_hold_keeps_the_active_skill(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models)
    assert loop.tick().active_skill == "stay"
    loop.ex.request_skill(SkillId.LIE_BELLY)
    out = loop.tick()
    assert out.active_skill == "lie_belly" and out.switched
    loop.run(20)
    assert loop.ex.request_skill(0) == SkillId.HOLD
    loop.run(10)
    assert loop.outputs[-1].active_skill == "lie_belly"
    assert loop.ex.requested == SkillId.LIE_BELLY
    # Requesting the active skill again does not restart it.
    ticks_before = loop.ex.active.ticks
    loop.ex.request_skill(SkillId.LIE_BELLY)
    loop.tick()
    assert loop.ex.active.ticks == ticks_before + 1
    assert all(o.active_skill in ACTIVE_SKILLS for o in loop.outputs)


def test_every_switch_blends_within_the_target_step_bound(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models)
    rng = np.random.default_rng(3)
    prev = None
    checked = 0
    for _ in range(12):
        loop.ex.request_skill(int(rng.choice([SkillId.STAY, SkillId.LIE_BELLY])))
        for _ in range(int(rng.integers(3, 40))):
            out = loop.tick()
            if out.switched or loop.ex.blender.blending:
                if prev is not None and np.any(prev.kp > 0):
                    assert np.max(np.abs(out.command.q - prev.q)) <= MAX_BLEND_STEP + 1e-12
                    checked += 1
            prev = out.command
    assert checked > 5


def test_walk_without_a_model_warns_once_and_holds_stay(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models)
    loop.ex.request_skill(SkillId.LIE_BELLY)
    loop.run(30)
    loop.ex.request_skill(SkillId.WALK)
    out = loop.tick()
    assert out.active_skill == "stay"
    assert len(out.warnings) == 1
    assert "policy not installed" in out.warnings[0] and "walk.pt" in out.warnings[0]
    loop.ex.request_skill(SkillId.CROUCH)
    out = loop.tick()
    assert out.active_skill == "stay" and "crouch.pt" in out.warnings[0]
    loop.ex.request_skill(SkillId.WALK)
    loop.run(5)
    assert not any(o.warnings for o in loop.outputs[-5:])  # once only
    assert set(loop.ex.stats.policy_missing) == {"walk", "crouch"}


def test_walk_runs_when_a_policy_is_installed(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models,
                         policy_loader=lambda name: FakePolicy(action=0.0))
    loop.ex.request_skill(SkillId.WALK)
    loop.ex.set_cmd_vel([0.5, 0.0, 0.0], physics.time)
    loop.run(15)
    assert loop.outputs[-1].active_skill == "walk"
    np.testing.assert_allclose(loop.outputs[-1].command.q, robot.HOME_POSE)


class ConstantEstimator:
    """A VelocityEstimator stand-in: counts its updates, always estimates ``velocity``."""

    def __init__(self, velocity=(0.3, -0.1, 0.0)) -> None:
        self.velocity = np.asarray(velocity, dtype=float)
        self.updates, self.resets = 0, 0

    def update(self, state):
        self.updates += 1
        return self.velocity

    def reset(self) -> None:
        self.resets += 1


def test_walk_observes_the_velocity_estimate_updated_once_per_tick(physics, empty_models):
    walk, estimator = FakePolicy(action=0.0), ConstantEstimator()
    loop = standing_loop(physics, models_dir=empty_models, policy_loader=lambda name: walk,
                         estimator_loader=lambda: estimator)
    loop.ex.request_skill(SkillId.WALK)
    loop.ex.set_cmd_vel([0.5, 0.0, 0.0], physics.time)
    loop.run(10)
    assert loop.outputs[-1].active_skill == "walk"
    assert walk.seen and all(np.allclose(obs[:3], estimator.velocity) for obs in walk.seen)
    ticks_since_loaded = estimator.updates
    loop.ex.tick(physics.time)  # a second tick on the same state: no second update
    assert estimator.updates == ticks_since_loaded
    assert loop.ex.diagnostics().get("policy_missing.velocity_estimator") is None


def test_walk_on_odometry_observes_the_twist(physics, empty_models):
    walk, estimator = FakePolicy(action=0.0), ConstantEstimator()
    loop = standing_loop(physics, models_dir=empty_models, policy_loader=lambda name: walk,
                         estimator_loader=lambda: estimator, walk_velocity="odometry")
    loop.ex.request_skill(SkillId.WALK)
    loop.run(5)
    assert estimator.updates == 0
    assert not np.allclose(walk.seen[-1][:3], estimator.velocity)


def test_without_an_estimator_walk_warns_once_and_uses_the_twist(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models,
                         policy_loader=lambda name: FakePolicy(action=0.0))
    loop.ex.request_skill(SkillId.WALK)
    warnings = [w for _ in range(5) for w in loop.tick().warnings]
    missing = [w for w in warnings if "velocity estimator not installed" in w]
    assert len(missing) == 1 and "train_velocity_estimator.py" in missing[0]
    assert loop.outputs[-1].active_skill == "walk"
    assert "is missing" in loop.ex.diagnostics()["policy_missing.velocity_estimator"]


def test_a_bad_walk_velocity_source_is_refused():
    with pytest.raises(ValueError, match="walk_velocity"):
        SkillExecutorCore(walk_velocity="gps")


def test_a_policy_that_emits_nan_is_replaced_by_stay(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models,
                         policy_loader=lambda name: FakePolicy(action=float("nan")))
    loop.ex.request_skill(SkillId.WALK)
    out = loop.tick()
    assert out.active_skill == "stay" and any("non-finite" in w for w in out.warnings)
    assert np.all(np.isfinite(out.command.as_matrix()))
    loop.run(5)  # the broken policy is disabled: no failing and re-trying every tick
    assert all(o.active_skill == "stay" and not o.warnings for o in loop.outputs[-5:])
    assert loop.ex.stats.skill_failures == 1 and "walk" in loop.ex.stats.policy_missing


def test_fall_dispatches_get_up_and_control_returns_to_the_requested_skill(physics,
                                                                            empty_models):
    loop = standing_loop(physics, models_dir=empty_models)
    loop.run(10)
    loop.physics.push(np.array([0.0, 4.0, 0.0]))  # a hard shove sideways
    out = loop.run(100, until=lambda o, s: o.active_skill == "get_up")
    assert out is not None, "the push did not trip fall detection"
    assert loop.ex.stats.falls_detected == 1
    # A request during recovery is remembered, not obeyed.
    loop.ex.request_skill(SkillId.LIE_BELLY)
    out = loop.run(400, until=lambda o, s: o.active_skill != "get_up")
    assert out is not None, "get_up never handed back"
    assert out.active_skill == "lie_belly" and loop.ex.stats.recoveries == 1
    assert loop.state.projected_gravity[2] < -0.95


def test_get_up_from_the_back_then_stay_keeps_standing(physics, empty_models):
    # default_rng([7, 2]) lands the robot on its back (checked below).
    state = physics.reset_fallen(np.random.default_rng([7, 2]))
    assert state.projected_gravity[2] > 0.8
    loop = Loop(physics, SkillExecutorCore(models_dir=empty_models), state)
    assert loop.tick().active_skill == "get_up"
    out = loop.run(450, until=lambda o, s: o.active_skill == "stay")
    assert out is not None
    loop.run(100)
    assert loop.state.base.position[2] > 0.25 and loop.state.projected_gravity[2] < -0.95


def test_stale_state_sends_damping_and_recovers(physics, empty_models):
    loop = standing_loop(physics, models_dir=empty_models)
    loop.run(20)
    stale_ticks = int(np.ceil(STALE_STATE_TIMEOUT / robot.CONTROL_DT)) + 2
    outs = [loop.tick(send_state=False) for _ in range(stale_ticks)]
    # The state of tick 0 is 20 ms old at tick 1 ... 100 ms old (stale) at tick 5.
    fresh, stale = outs[:4], outs[4:]
    assert all(o.active_skill == "stay" and o.error is None for o in fresh)
    assert stale and all(o.active_skill == "damping" for o in stale)
    assert all(np.all(o.command.kp == 0) and np.all(o.command.kd > 0) for o in stale)
    assert "no fresh robot state" in stale[0].error
    assert loop.ex.stats.stale_episodes == 1
    out = loop.tick()
    assert out.active_skill == "stay" and out.error is None and out.switched
    assert np.all(out.command.kp < 80.0)  # stiffness blends up from limp


def test_a_recovery_cut_off_by_stale_state_resumes(physics, empty_models):
    state = physics.reset_fallen(np.random.default_rng([7, 0]))  # belly-down, legs tangled
    loop = Loop(physics, SkillExecutorCore(models_dir=empty_models), state)
    loop.ex.recover()
    loop.run(10)
    assert loop.outputs[-1].active_skill == "get_up"
    for _ in range(8):
        loop.tick(send_state=False)
    assert loop.outputs[-1].active_skill == "damping"
    assert loop.tick().active_skill == "get_up"


def test_no_state_yet_means_damping():
    ex = SkillExecutorCore()
    out = ex.tick(0.0)
    assert out.active_skill == "damping" and "no robot state" in out.error
    assert np.all(out.command.kp == 0)


def test_bad_requests_raise_contract_errors_and_are_counted(empty_models):
    ex = SkillExecutorCore(models_dir=empty_models)
    with pytest.raises(UnknownIdError, match="valid ids"):
        ex.request_skill(9)
    with pytest.raises(NonFiniteError):
        ex.set_goal([float("nan"), 0.0])
    with pytest.raises(SizeError):
        ex.set_cmd_vel([1.0, 2.0], 0.0)
    with pytest.raises(UnknownIdError):
        ex.set_mode("SLEEPING")
    assert ex.stats.rejected_requests == 4
    assert ex.requested == SkillId.STAY and ex.goal_xy is None and ex.cmd_vel is None


def test_non_finite_state_is_rejected(physics):
    ex = SkillExecutorCore()
    state = physics.reset("home")
    bad = RobotState(stamp=state.stamp,
                     joints=type(state.joints)(state.joints.position * np.nan,
                                               state.joints.velocity, state.joints.effort),
                     imu=state.imu, base=state.base)
    with pytest.raises(NonFiniteError, match="joint position"):
        ex.update_state(bad, 0.0)
    assert ex.state is None and ex.stats.rejected_states == 1


def test_preloaded_policies_are_used_without_loading_on_request(tmp_path) -> None:
    from petcat_skills.executor import SkillExecutorCore

    calls: list[str] = []

    def loader(name: str):
        calls.append(name)
        raise FileNotFoundError(name)

    core = SkillExecutorCore(models_dir=tmp_path, policy_loader=loader)
    assert core.preload_policies() == []
    assert sorted(calls) == ["crouch.pt", "walk.pt"]


def _walk_then(loop: Loop, ticks: int, speed: float = 1.0) -> None:
    loop.ex.request_skill(SkillId.WALK)
    for _ in range(ticks):
        loop.ex.set_cmd_vel([speed, 0.0, 0.0], loop.physics.time)
        loop.tick()
    assert loop.outputs[-1].active_skill == "walk"


@pytest.mark.parametrize("walk_ticks", [61, 74, 88, 103])  # instants across the gait cycle
def test_leaving_walk_first_stops_on_four_feet_then_stays_standing(physics, walk_ticks):
    """Regression: stay froze the pose it found, mid-stride a two-legged stance, and the
    robot fell (13 of 16 falls in two 600 s lives came right after walk -> stay)."""
    loop = standing_loop(physics)  # the installed models/walk.pt
    _walk_then(loop, walk_ticks)
    loop.ex.request_skill(SkillId.STAY)
    handed = loop.run(60, until=lambda o, s: o.active_skill == "stay")
    assert handed is not None, "walk never handed over to stay"
    wind_down = [o.active_skill for o in loop.outputs[-60:]].count("walk")
    assert wind_down >= 3 and loop.ex.stats.wind_downs == 1
    assert np.max(np.abs(loop.state.joints.velocity)) < 1.0
    assert np.all(physics.foot_heights() < 0.03), physics.foot_heights()
    loop.run(150)
    assert loop.ex.stats.falls_detected == 0
    assert loop.outputs[-1].active_skill == "stay"
    assert loop.state.base.position[2] > 0.25 and loop.state.projected_gravity[2] < -0.95
    assert np.linalg.norm(loop.state.base.linear_velocity) < 0.05


def test_a_walk_request_during_the_wind_down_walks_on(physics):
    loop = standing_loop(physics)
    _walk_then(loop, 70, speed=0.5)
    loop.ex.request_skill(SkillId.STAY)
    loop.tick()
    assert loop.outputs[-1].active_skill == "walk"  # winding down
    x0 = loop.state.base.position[0]
    _walk_then(loop, 50, speed=0.5)
    assert all(o.active_skill == "walk" for o in loop.outputs[-51:])
    assert loop.state.base.position[0] - x0 > 0.3  # walking on, not stopped


def test_targets_outside_the_go1_range_are_clipped_and_counted(physics, empty_models):
    # action -2 puts the calves at -2.8: inside the contract's range, past a Go1's -2.721
    loop = standing_loop(physics, models_dir=empty_models,
                         policy_loader=lambda name: FakePolicy(action=-2.0))
    loop.ex.request_skill(SkillId.WALK)
    loop.run(30)
    for out in loop.outputs:
        assert not robot.outside_enforce_range(out.command.q).any()
    stats = loop.ex.stats
    assert stats.commands_clipped > 10
    calves = {n for n in robot.JOINT_NAMES if n.endswith("calf_joint")}
    assert set(stats.clipped_joints) == calves
    values = loop.ex.diagnostics()
    assert int(values["commands_clipped"]) == stats.commands_clipped
    assert int(values["clipped.FR_calf_joint"]) > 10


def test_walk_from_lying_stands_up_itself_and_repeated_requests_are_no_collapse(physics):
    """Regression (a 600 s life): lie_belly, then walk requested again after the switch. The
    legs were still folded, the executor took it for a collapse under damping and ran a
    get_up, which the rollout report counts as a fall. The walk policy stands up from lying
    on its own."""
    loop = standing_loop(physics)
    loop.ex.request_skill(SkillId.LIE_BELLY)
    loop.run(300)
    assert is_folded(loop.state)
    for _ in range(3):  # the brain repeats its request at its next decisions
        loop.ex.request_skill(SkillId.WALK)
        for _ in range(5):
            loop.ex.set_cmd_vel([0.3, 0.0, 0.0], loop.physics.time)
            loop.tick()
    assert loop.ex.stats.collapse_get_ups == 0
    assert all(o.active_skill == "walk" for o in loop.outputs[-15:])
    _walk_then(loop, 60, speed=0.3)
    assert loop.state.base.position[2] > 0.25 and loop.ex.stats.falls_detected == 0
    # Standing again, a real collapse (the robot's watchdog damping it) still gets get_up.
    loop.ex.request_skill(SkillId.STAY)
    loop.run(60)
    physics.step_control(MotorCommand.damping(loop.state.joints.position))
    physics.step(150 * robot.SUBSTEPS)
    loop.state = physics.state()
    assert is_folded(loop.state)
    loop.ex.update_state(loop.state, physics.time)
    loop.ex.request_skill(SkillId.STAY)
    assert loop.ex.stats.collapse_get_ups == 1
