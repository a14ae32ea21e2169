"""The sim-to-sim check's physics: command delay, motor strength, the shifted solver."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from petcat_msgs_py import MotorCommand, robot
from petcat_sim.physics import PhysicsCore
from petcat_sim.physics_shift import PhysicsShift, ShiftedPhysics, shifted


def _hold(kp: float = 80.0) -> MotorCommand:
    return MotorCommand.create(q=robot.HOME_POSE, kp=kp, kd=2.0)


def test_a_delayed_command_reaches_the_motors_after_exactly_its_delay() -> None:
    core = PhysicsCore("flat")
    core.reset()
    core.step_control(_hold())
    core.command_delay_steps = 3
    new = MotorCommand.create(q=robot.HOME_POSE + 0.1, kp=60.0, kd=1.0)
    core.apply_command(new)
    for step in range(1, 6):
        core.step(1)
        # The command in effect during step k was delivered before it: k > 3 sees it.
        assert (core.command is new) == (step > 3), step
    core.reset()
    assert core.command is not new  # a reset drops what was still in flight


def test_the_command_delay_is_set_in_seconds_and_held_in_whole_steps() -> None:
    core = PhysicsCore("flat")
    core.command_delay = 0.0121
    assert core.command_delay_steps == round(0.0121 / robot.PHYSICS_DT)
    assert core.command_delay == pytest.approx(core.command_delay_steps * robot.PHYSICS_DT)
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="command delay"):
            core.command_delay = bad


def test_the_walk_fine_tune_draws_a_delay_per_episode_and_evaluations_draw_none() -> None:
    from petcat_skills.walk.env import WalkEnv, WalkEnvConfig, eval_config

    env = WalkEnv(WalkEnvConfig(command_delay=(0.0, 0.020)), seed=3)
    delays = set()
    for episode in range(6):
        env.reset(seed=episode)
        delays.add(env.core.command_delay_steps)
        assert 0 <= env.core.command_delay <= 0.020 + 1e-9
    assert len(delays) > 1
    evaluation = WalkEnv(eval_config(), seed=3)
    evaluation.reset(seed=0)
    assert evaluation.core.command_delay_steps == 0


def test_a_stronger_motor_scales_the_torque_not_the_pd_target() -> None:
    torques = {}
    for strength in (0.85, 1.0, 1.15):
        core = PhysicsCore("flat")
        core.model.actuator_gear[:, 0] = strength
        core.reset()
        for _ in range(100):
            core.step_control(_hold())
        state = core.state()
        cmd = _hold()
        core.step(1)
        joint_torque = core.data.qfrc_actuator[core._vadr]
        np.testing.assert_allclose(
            joint_torque, strength * cmd.torque(state.joints.position, state.joints.velocity),
            rtol=1e-6, atol=1e-6)
        torques[strength] = state.joints.position
    # The stand sags more on weaker motors, by a little: a gear that moved the PD target
    # to q*/g would bend the calves by ~0.3 rad.
    calf = slice(2, 12, 3)
    sag = {s: float(np.mean(robot.HOME_POSE[calf] - q[calf])) for s, q in torques.items()}
    assert sag[1.15] < sag[1.0] < sag[0.85] < sag[1.0] + 0.05


def test_draws_are_seeded_within_their_ranges_and_restore_to_nominal() -> None:
    core = PhysicsCore("living_room")
    nominal = (core.model.geom_friction[:, 0].copy(), core.model.dof_damping.copy(),
               core.model.dof_armature.copy(), core.model.actuator_gear[:, 0].copy())
    shift = ShiftedPhysics(core)
    assert core.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert core.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    a = shift.sample(np.random.default_rng(3))
    b = ShiftedPhysics(PhysicsCore("living_room")).sample(np.random.default_rng(3))
    assert a == b
    cfg = PhysicsShift()
    assert cfg.friction[0] <= a.friction <= cfg.friction[1]
    np.testing.assert_allclose(core.model.geom_friction[:, 0], a.friction, atol=1e-4)
    for values, (low, high) in ((a.motor_strength, cfg.motor_strength),
                                (a.joint_damping, cfg.joint_damping),
                                (a.armature, cfg.armature)):
        assert len(values) == robot.NUM_JOINTS
        assert low <= min(values) and max(values) <= high
    assert 0 <= a.latency_s <= cfg.latency[1] + 1e-12
    assert core.command_delay_steps == round(a.latency_s / robot.PHYSICS_DT)
    shift.restore()
    now = (core.model.geom_friction[:, 0], core.model.dof_damping, core.model.dof_armature,
           core.model.actuator_gear[:, 0])
    for before, after in zip(nominal, now, strict=True):
        np.testing.assert_array_equal(before, after)
    assert core.command_delay_steps == 0


@pytest.mark.parametrize("seed", range(4))
def test_the_robot_stands_in_every_shifted_draw(seed: int) -> None:
    core = PhysicsCore("living_room")
    shifted(core, "shifted").sample(np.random.default_rng(seed))
    core.reset()
    for _ in range(150):
        state = core.step_control(_hold())
    assert state.base.position[2] > 0.25
    assert state.projected_gravity[2] < -0.99
    assert np.all(np.isfinite(state.joints.effort))


def test_unknown_settings_are_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="use one of"):
        shifted(PhysicsCore("flat"), "harder")
    with pytest.raises(ValueError, match="implicitfast"):
        ShiftedPhysics(PhysicsCore("flat"), PhysicsShift(integrator="verlet"))
