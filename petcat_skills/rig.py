"""The physics core and a skill executor core, ticked together like the lockstep graph.

The evaluation scripts drive the skills through this one rig, so what they measure is what
the executor node does with the sim in lockstep mode: state in, one 20 ms tick, the command
applied for five physics steps.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_sim.physics import PhysicsCore
from petcat_sim.physics_shift import PhysicsShift, ShiftedPhysics
from petcat_skills.executor import ExecutorOutput, SkillExecutorCore
from petcat_skills.skills.base import PoseRamp

#: Gains of the stiff hold the rig stands the robot up with (the ``stay`` skill's).
STAND_KP, STAND_KD = 80.0, 2.0


class SkillRig:
    """``PhysicsCore`` + ``SkillExecutorCore``; ``tick()`` is one lockstep control period."""

    def __init__(
        self,
        scene: str = "living_room",
        make_executor: Callable[[], SkillExecutorCore] = SkillExecutorCore,
        physics: PhysicsCore | None = None,
        record_feet: bool = False,
        physics_shift: PhysicsShift | None = None,
    ) -> None:
        self.physics = physics if physics is not None else PhysicsCore(scene=scene)
        self.shift = ShiftedPhysics(self.physics, physics_shift) if physics_shift else None
        self.make_executor = make_executor
        self.executor = make_executor()
        self.state: RobotState = self.physics.state()
        self.last_output: ExecutorOutput | None = None
        """what the executor's last tick produced (command, active skill, warnings)"""
        self.record_feet = record_feet
        self.foot_z: list[np.ndarray] = []

    def draw_physics(self, rng: np.random.Generator) -> dict | None:
        """A new draw of the shifted physics, if the rig has one (else nothing is drawn and
        None returned). Call it before resetting the robot."""
        return self.shift.sample(rng).as_dict() if self.shift else None

    def fresh_executor(self) -> SkillExecutorCore:
        """A new executor (as after a restart of the node), keeping the robot as it is."""
        self.executor = self.make_executor()
        return self.executor

    def tick(self) -> tuple[RobotState, str]:
        """Robot state to the executor, one tick, its command to the physics."""
        ex, ph = self.executor, self.physics
        ex.update_state(self.state, ph.time)
        out = self.last_output = ex.tick(ph.time)
        self.state = ph.step_control(out.command)
        if self.record_feet:
            self.foot_z.append(ph.foot_heights())
        return self.state, out.active_skill

    def drive(self, cmd: MotorCommand, ticks: int) -> None:
        """Send one fixed command for ``ticks`` control periods, bypassing the executor."""
        for _ in range(ticks):
            self.state = self.physics.step_control(cmd)

    def ramp_to(self, pose: np.ndarray, ticks: int, hold: int, kp: float = STAND_KP) -> None:
        """Ramp the joint targets to ``pose`` over ``ticks``, then hold for ``hold``."""
        ramp = PoseRamp(self.state.joints.position, pose, ticks, kp, STAND_KD)
        for t in range(ticks + hold):
            self.state = self.physics.step_control(ramp.command(t))

    def stand(self, xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> RobotState:
        """Standing in the home pose at ``xy`` facing ``yaw``, settled under a stiff hold
        (1 s)."""
        self.state = self.physics.reset("home", xy=xy, yaw=yaw)
        self.drive(MotorCommand.create(robot.HOME_POSE, kp=STAND_KP, kd=STAND_KD), 50)
        return self.state
