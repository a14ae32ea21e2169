"""Skill library: the Skill interface, stay, lie_belly, get_up, blending, fall detection,
and the policy skill wrapper, on the real physics core."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from helpers import FakePolicy

from petcat_msgs_py import robot
from petcat_msgs_py.errors import NonFiniteError
from petcat_msgs_py.types import (
    BaseSample,
    ImuSample,
    JointSample,
    Mode,
    MotorCommand,
    RobotState,
    SkillId,
)
from petcat_sim.physics import PhysicsCore
from petcat_skills import fall, keyframes
from petcat_skills.executor import SkillExecutorCore
from petcat_skills.skills import (
    MAX_BLEND_STEP,
    Blender,
    GetUpSkill,
    LieBellySkill,
    PoseRamp,
    SkillContext,
    StaySkill,
)
from petcat_skills.skills.get_up import roll_side
from petcat_skills.skills.policy_skill import (
    CMD_VEL_TIMEOUT,
    GOAL_TOLERANCE,
    PolicySkill,
    walk_command,
)


def tilted_state(gravity_z_angle: float = 0.0, q: np.ndarray | None = None,
                 effort: np.ndarray | None = None, position=(0.0, 0.0, 0.28),
                 yaw: float = 0.0) -> RobotState:
    """A synthetic state rolled by ``gravity_z_angle`` about x, facing ``yaw``."""
    roll = np.array([math.cos(gravity_z_angle / 2), math.sin(gravity_z_angle / 2), 0, 0])
    heading = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    w1, x1, y1, z1 = heading
    w2, x2, y2, z2 = roll
    quat = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    z3 = np.zeros(3)
    q = robot.HOME_POSE.copy() if q is None else q
    return RobotState(
        stamp=0.0,
        joints=JointSample(q, np.zeros(12), np.zeros(12) if effort is None else effort),
        imu=ImuSample(quat, z3, np.array([0, 0, 9.81])),
        base=BaseSample(np.asarray(position, float), quat, z3, z3),
    )


@pytest.fixture(scope="module")
def physics() -> PhysicsCore:
    return PhysicsCore(scene="flat")


def stand(physics: PhysicsCore) -> RobotState:
    physics.reset("home")
    cmd = MotorCommand.create(robot.HOME_POSE, kp=80.0, kd=2.0)
    for _ in range(50):
        state = physics.step_control(cmd)
    return state


def run_executor(physics: PhysicsCore, ex: SkillExecutorCore, state: RobotState, ticks: int,
                 on_tick=None) -> RobotState:
    for t in range(ticks):
        ex.update_state(state, physics.time)
        out = ex.tick(physics.time)
        state = physics.step_control(out.command)
        if on_tick is not None and on_tick(t, state, out):
            break
    return state


# ---------------------------------------------------------------------- building blocks
def test_pose_ramp_goes_from_start_to_goal_smoothly():
    start, goal = robot.HOME_POSE, robot.BELLY_POSE
    ramp = PoseRamp(start, goal, 20, kp=60.0, kd=2.0)
    targets = np.array([ramp.target(t) for t in range(25)])
    np.testing.assert_allclose(targets[19], goal)
    np.testing.assert_allclose(targets[24], goal)  # holds after the ramp
    steps = np.abs(np.diff(np.vstack([start, targets]), axis=0)).max(axis=1)
    assert steps[0] < steps[9]  # smoothstep: slow start, fastest mid-way
    assert np.all(steps <= 1.5 * np.abs(goal - start).max() / 20 + 1e-9)
    cmd = ramp.command(3)
    assert np.all(cmd.kp == 60.0) and np.all(cmd.kd == 2.0)


def test_fall_thresholds_and_stability_monitor():
    assert not fall.is_fallen(tilted_state(math.radians(55)))
    assert fall.is_fallen(tilted_state(math.radians(65)))
    assert fall.is_fallen(tilted_state(math.pi))  # on its back
    assert fall.is_upright(tilted_state(math.radians(10)))
    assert not fall.is_upright(tilted_state(math.radians(25)))
    mon = fall.StabilityMonitor(ticks=3)
    assert not mon.update(tilted_state()) and not mon.update(tilted_state())
    assert mon.update(tilted_state())
    assert not mon.update(tilted_state(math.radians(30)))  # a tilt resets the count


def test_roll_side_follows_the_gravity_vector():
    right_down = tilted_state(math.radians(80)).projected_gravity  # rolled +x: right side down
    assert right_down[1] < -0.5
    assert roll_side(right_down, 0.1) == 1
    assert roll_side(-right_down * np.array([1, 1, -1]), 0.1) == -1
    assert roll_side(np.array([0.0, 0.05, 1.0]), 0.1) == 0


def test_blender_bounds_target_jumps_and_keeps_torque_continuous():
    blender = Blender()
    old = MotorCommand.create(robot.HOME_POSE, kp=35.0, kd=0.5)
    blender.apply(old)
    q_now = robot.HOME_POSE - 0.05
    blender.start(q_now, old.torque(q_now, np.zeros(12)))
    new = MotorCommand.create(robot.BELLY_POSE, kp=80.0, kd=2.0, tau=1.0)
    prev, outs = old, []
    for _ in range(40):
        out = blender.apply(new)
        assert np.max(np.abs(out.q - prev.q)) <= MAX_BLEND_STEP + 1e-12
        outs.append(out)
        prev = out
    assert outs[-1] is new and not blender.blending  # caught up: passes through
    # The first blended command's torque is close to the old one's (no torque step).
    t_old = old.torque(q_now, np.zeros(12))
    t_first = outs[0].torque(q_now, np.zeros(12))
    t_new = new.torque(q_now, np.zeros(12))
    assert np.max(np.abs(t_first - t_old)) < 0.25 * np.max(np.abs(t_new - t_old))


def test_blender_without_a_previous_command_continues_the_measured_torque():
    blender = Blender()
    effort = np.linspace(-3, 3, 12)
    blender.start(robot.HOME_POSE, effort)
    out = blender.apply(MotorCommand.create(robot.HOME_POSE, kp=80.0, kd=2.0))
    np.testing.assert_allclose(out.torque(robot.HOME_POSE, np.zeros(12)), 0.9 * effort)


# ---------------------------------------------------------------------- stay
def test_stay_freezes_the_pose_and_feeds_forward_the_hold_torque():
    effort = np.full(12, 2.0)
    q = robot.HOME_POSE + 0.1
    skill = StaySkill()
    skill.activate(tilted_state(q=q, effort=effort))
    cmd = skill.step(tilted_state(q=robot.HOME_POSE))  # pose moved; targets do not
    np.testing.assert_allclose(cmd.q, q)
    np.testing.assert_allclose(cmd.tau, effort)
    assert skill.done and skill.progress == 1.0


@pytest.mark.parametrize("start", ["standing", "crouched", "lying"])
def test_stay_drifts_less_than_2_centiradians_in_600_steps(physics, start):
    state = stand(physics)
    if start == "crouched":
        ramp = PoseRamp(state.joints.position, keyframes.CROUCH_POSE, 50, 80.0, 2.0)
        for t in range(100):
            state = physics.step_control(ramp.command(t))
    ex = SkillExecutorCore()
    if start == "lying":
        ex.request_skill(SkillId.LIE_BELLY)
        state = run_executor(physics, ex, state, 405)
        assert state.base.position[2] < 0.1
    ex.request_skill(SkillId.STAY)
    # Lying, the calves rest past the Go1's -2.721 rad; stay holds them at that limit, so
    # they first move back (~0.06 rad, 0.5 s). Drift counts from then on.
    state = run_executor(physics, ex, state, 25)
    assert np.all(physics.command.q >= robot.ENFORCE_LOWER)
    q0 = state.joints.position.copy()
    drift = np.zeros(12)

    def track(t, s, out):
        assert out.active_skill == "stay"
        np.maximum(drift, np.abs(s.joints.position - q0), out=drift)

    run_executor(physics, ex, state, 600, track)
    assert drift.max() <= 0.02, f"{start}: drift {drift.max():.4f} rad"


def test_every_scripted_pose_is_inside_the_go1_range():
    """The skills are designed inside the range a real Go1 may be sent (the executor's clip
    is a guard, not the design)."""
    f = keyframes.GET_UP
    poses = {
        "HOME_POSE": robot.HOME_POSE, "BELLY_POSE": robot.BELLY_POSE,
        "CROUCH_POSE": keyframes.CROUCH_POSE, "lie_belly": np.array(keyframes.LIE_BELLY.pose),
        "get_up tuck": np.array(f.tuck_pose), "get_up stand": np.array(f.stand_pose),
        **{f"get_up right ({side:+d})": keyframes.righting_pose(
            side, (f.right_hip, f.right_thigh, f.right_calf),
            (f.push_hip, f.push_thigh, f.push_calf)) for side in (-1, 1)},
        **{f"{name} {i}": np.array(pose) for name, frames in (
            ("sit", keyframes.SIT), ("groom", keyframes.GROOM), ("eat", keyframes.EAT))
           for i, pose in enumerate((frames.pose, *(p for p, _ in frames.cycle)))},
    }
    for name, q in poses.items():
        outside = robot.outside_enforce_range(q)
        assert not outside.any(), (
            f"{name} sends {[robot.JOINT_NAMES[i] for i in np.flatnonzero(outside)]} outside "
            f"the Go1 range: {q[outside]}")


# ---------------------------------------------------------------------- cat postures
@pytest.mark.parametrize(("skill", "nose_up"), [(SkillId.SIT, True), (SkillId.GROOM, True),
                                                (SkillId.EAT, False)])
def test_the_cat_postures_settle_level_and_pitched_through_the_executor(physics, skill,
                                                                         nose_up):
    """From standing, each posture settles inside the level bar (so soaks count it upright),
    pitched as designed, all four feet down except a licked paw, never clipped."""
    state = stand(physics)
    ex = SkillExecutorCore()
    ex.request_skill(skill)
    gx, gz, paw = [], [], []

    def record(t, s, out):
        assert out.active_skill == skill.skill_name
        gx.append(s.projected_gravity[0])
        gz.append(s.projected_gravity[2])
        paw.append(physics.foot_heights()[:2].max())

    run_executor(physics, ex, state, 600, record)  # 12 s: the whole groom cycle and more
    settled = slice(150, None)
    assert max(gz[settled]) < fall.LEVEL_GRAVITY_Z
    pitch = np.array(gx[settled])
    assert np.all(pitch < -0.2) if nose_up else np.all(pitch > 0.2)
    assert ex.stats.commands_clipped == 0 and ex.stats.falls_detected == 0
    raised = max(paw[settled])
    assert (raised > 0.1) if skill is SkillId.GROOM else (raised < 0.05), raised


# ---------------------------------------------------------------------- lie_belly
def test_lie_belly_from_standing_lies_down_and_stays_down_within_405_steps(physics):
    state = stand(physics)
    ex = SkillExecutorCore()
    ex.request_skill(SkillId.LIE_BELLY)
    good = []

    def record(t, s, out):
        assert out.active_skill == "lie_belly"
        good.append(s.base.position[2] <= 0.10 and s.projected_gravity[2] < -0.9
                    and np.linalg.norm(s.base.linear_velocity) < 0.05)

    run_executor(physics, ex, state, 405, record)
    good = np.array(good)
    window = np.convolve(good.astype(int), np.ones(100, int), "valid")
    assert np.any(window == 100), "never lay still, low and belly-down for 2 s"
    assert ex.active.done


def test_lie_belly_reports_progress_and_ends_in_the_belly_pose():
    skill = LieBellySkill()
    skill.activate(tilted_state())
    progress = []
    for _ in range(keyframes.LIE_BELLY.ramp_ticks + keyframes.LIE_BELLY.settle_ticks):
        cmd = skill.step(tilted_state())
        progress.append(skill.progress)
    assert np.all(np.diff(progress) >= 0) and progress[-1] == 1.0 and skill.done
    np.testing.assert_allclose(cmd.q, keyframes.BELLY_POSE)


# ---------------------------------------------------------------------- get_up
def standing(state: RobotState) -> bool:
    return state.base.position[2] >= 0.25 and state.projected_gravity[2] < -0.95


def get_up_from(physics: PhysicsCore, rng: np.random.Generator) -> tuple[int | None, str]:
    """Ticks from dispatch until standing held 0.5 s (None if not within 8 s)."""
    state = physics.reset_fallen(rng)
    g = state.projected_gravity
    posture = "belly" if g[2] < -0.8 else "back" if g[2] > 0.8 else "side"
    ex = SkillExecutorCore()
    ex.recover()
    run = {"n": 0, "at": None}

    def watch(t, s, out):
        run["n"] = run["n"] + 1 if standing(s) else 0
        if run["n"] == 25:
            run["at"] = t - 23
            return True
        return False

    run_executor(physics, ex, state, 425, watch)
    at = run["at"]
    return (at if at is not None and at <= 400 else None), posture


def test_get_up_stands_from_random_falls_on_back_side_and_belly(physics):
    # Seeds disjoint from eval_skills.py (seed 0) and tune_get_up.py (seed 1000).
    results = [get_up_from(physics, np.random.default_rng([7, i])) for i in range(24)]
    postures = {p for _, p in results}
    assert postures == {"back", "side", "belly"}, postures
    ok = [t for t, _ in results if t is not None]
    assert len(ok) >= 23, f"stood up from {len(ok)}/24 falls: {results}"
    assert np.median(ok) * robot.CONTROL_DT < 4.0


def test_get_up_frees_legs_pinned_under_the_trunk():
    # Found by eval_skills.py --n 1000 --seed 5 (fall 189): belly-down with the front legs
    # folded backwards under the body. The keyframes tuned inside the Go1 range free them
    # with the tuck (the earlier ones needed the roll after two failed stands, below).
    room = PhysicsCore(scene="living_room")
    state = room.reset_fallen(np.random.default_rng([5, 189]))
    assert state.projected_gravity[2] < -0.9
    ex = SkillExecutorCore()
    ex.recover()
    stood = []
    run_executor(room, ex, state, 400,
                 lambda t, s, out: stood.append(standing(s)) or len(stood) > 30
                 and all(stood[-25:]))
    assert len(stood) < 400 and all(stood[-25:])


def test_two_failed_stands_from_belly_down_roll_the_robot_over():
    """Legs pinned under the trunk: tucking and standing again cannot free them, so after
    two failed stands (belly-down but never upright) the next phase is a righting swing."""
    f = keyframes.GET_UP
    tipped = tilted_state(math.acos(0.8), q=robot.BELLY_POSE)  # gravity z -0.8: belly-down
    assert f.belly_down_gravity_z > -0.8 > fall.UPRIGHT_GRAVITY_Z
    skill = GetUpSkill()
    skill.activate(tipped)
    phases = []
    for _ in range(2 * (f.tuck_ramp_ticks + f.tuck_hold_ticks + f.stand_ramp_ticks
                        + f.stand_hold_ticks) + 10):
        skill.step(tipped)
        phases.append(skill.phase.value)
        if skill.phase.value == "right":
            break
    assert [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]] == [
        "tuck", "stand", "tuck", "stand", "right"], phases
    assert skill.righting_swings == 1


def test_get_up_is_deterministic(physics):
    runs = []
    for _ in range(2):
        state = physics.reset_fallen(np.random.default_rng([7, 3]))
        skill = GetUpSkill()
        skill.activate(state)
        qs = []
        for _ in range(150):
            cmd = skill.step(state)
            qs.append(cmd.q)
            state = physics.step_control(cmd)
        runs.append((np.array(qs), list(skill.history)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


def test_get_up_rights_a_robot_on_its_back_first():
    skill = GetUpSkill()
    skill.activate(tilted_state(math.pi))
    assert skill.phase.value == "right" and skill.righting_swings == 1
    skill = GetUpSkill()
    skill.activate(tilted_state(0.0, q=robot.BELLY_POSE))
    assert skill.phase.value == "tuck" and skill.righting_swings == 0


# ---------------------------------------------------------------------- policy skill
def test_policy_skill_maps_actions_to_targets_and_clips_commands():
    policy = FakePolicy()
    skill = PolicySkill("walk", policy)
    skill.activate(tilted_state())
    ctx = SkillContext(now=1.0, cmd_vel=np.array([3.0, 0.0, -0.2]), cmd_vel_age=0.1)
    cmd = skill.step(tilted_state(), ctx)
    np.testing.assert_allclose(cmd.q, robot.HOME_POSE + 0.05)
    np.testing.assert_allclose(cmd.kp, 35.0)
    np.testing.assert_allclose(policy.seen[-1][-3:], [1.0, 0.0, -0.2])  # vx clipped to 1.0
    skill.step(tilted_state(), ctx)
    np.testing.assert_allclose(policy.seen[-1][33:45], 0.1)  # last action fed back


def test_policy_skill_refuses_a_non_finite_action():
    skill = PolicySkill("walk", FakePolicy(action=float("nan")))
    skill.activate(tilted_state())
    with pytest.raises(NonFiniteError, match="non-finite action"):
        skill.step(tilted_state())


def test_walk_command_cmd_vel_overrides_goal_only_while_fresh():
    s = tilted_state(position=(0.0, 0.0, 0.28))
    goal = np.array([2.0, 0.0])
    fresh = SkillContext(goal_xy=goal, cmd_vel=np.array([0.0, 0.3, 0.0]), cmd_vel_age=0.1)
    assert walk_command(s, fresh) == {"vx": 0.0, "vy": 0.3, "wz": 0.0}
    stale = SkillContext(goal_xy=goal, cmd_vel=np.array([0.0, 0.3, 0.0]),
                         cmd_vel_age=CMD_VEL_TIMEOUT + 0.1, mode=Mode.STALKING)
    c = walk_command(s, stale)
    assert 0.15 <= c["vx"] <= 0.25 and abs(c["wz"]) < 1e-9
    behind = walk_command(tilted_state(yaw=math.pi), stale)  # goal behind: turn first
    assert behind["vx"] == 0.0 and abs(behind["wz"]) == 1.0
    there = SkillContext(goal_xy=np.array([GOAL_TOLERANCE / 2, 0.0]))
    assert walk_command(s, there) == {"vx": 0.0, "vy": 0.0, "wz": 0.0}


def test_policy_skill_runs_a_real_exported_torchscript_policy(tmp_path):
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from petcat_skills.policy import PolicyMetadata, export_policy, load_policy_file

    class Tiny(torch.nn.Module):
        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return torch.tanh(obs[:, :12] * 0.0 + 0.2)

    meta = PolicyMetadata(skill="walk", command_names=["vx", "vy", "wz"],
                          command_low=[-1, -1, -1], command_high=[1, 1, 1])
    path = tmp_path / "walk.pt"
    export_policy(Tiny(), meta, path)
    skill = PolicySkill("walk", load_policy_file(path))
    skill.activate(tilted_state())
    cmd = skill.step(tilted_state())
    np.testing.assert_allclose(cmd.q, robot.HOME_POSE + 0.5 * math.tanh(0.2), atol=1e-6)


def test_the_posture_words_hold_where_their_names_say():
    core = PhysicsCore("flat")
    home = core.reset("home")
    assert fall.is_standing(home) and fall.is_upright(home) and fall.is_level(home)
    belly = core.reset("belly")
    assert fall.is_level(belly) and not fall.is_standing(belly) and not fall.is_fallen(belly)
    core.reset("home")
    core.data.qpos[3:7] = (0.0, 1.0, 0.0, 0.0)  # rolled over: gravity along the body's +z
    mujoco.mj_forward(core.model, core.data)
    on_back = core.state()
    assert fall.is_fallen(on_back) and not fall.is_level(on_back)
    # Strictest to loosest: every upright trunk is level, every level one is not fallen.
    assert fall.UPRIGHT_GRAVITY_Z < fall.LEVEL_GRAVITY_Z < fall.FALLEN_GRAVITY_Z
