"""A physics configuration no skill was trained or tuned in: the sim-to-sim check.

Training, tuning and the graph use one MuJoCo setup (explicit Euler, pyramidal friction
cones, one solver iteration: what the walking teacher was trained with). A skill that only
works there has learned that integrator, not the robot. ``PhysicsShift`` changes the solver
(implicitfast integrator, elliptic cones, more solver and line-search iterations) and, per
trial, draws what differs from robot to robot and floor to floor: the contact friction
coefficient, each motor's strength, each joint's damping and armature, and the delay from
command to motor. The evaluations take it as ``--physics shifted``
(``scripts/eval_sim2sim.py`` runs them all both ways).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from petcat_msgs_py import robot
from petcat_sim.physics import PhysicsCore

PHYSICS_CHOICES = ("nominal", "shifted")


@dataclass(frozen=True)
class PhysicsShift:
    """Solver settings (fixed) and per-trial ranges (drawn uniformly)."""

    integrator: str = "implicitfast"  # MuJoCo integrator (nominal: Euler)
    cone: str = "elliptic"  # friction cone (nominal: pyramidal)
    iterations: int = 20  # constraint solver iterations (nominal: 1)
    ls_iterations: int = 20  # line-search iterations (nominal: 5)
    #: sliding friction coefficient of every contact (nominal: floor 1.0, feet 0.8)
    friction: tuple[float, float] = (0.4, 1.2)
    #: scale on each motor's torque constant (drawn per motor)
    motor_strength: tuple[float, float] = (0.85, 1.15)
    #: scale on each leg joint's passive damping (drawn per joint)
    joint_damping: tuple[float, float] = (0.7, 1.3)
    #: scale on each leg joint's rotor armature (drawn per joint)
    armature: tuple[float, float] = (0.7, 1.3)
    #: s from a command being sent to the motors acting on it
    latency: tuple[float, float] = (0.0, 0.040)


@dataclass
class ShiftSample:
    """What one draw set (stored with each trial, so a failure can be replayed)."""

    friction: float
    motor_strength: tuple[float, ...]
    joint_damping: tuple[float, ...]
    armature: tuple[float, ...]
    latency_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def _enum(kind: type, prefix: str, name: str) -> int:
    try:
        return int(getattr(kind, prefix + name.upper()))
    except AttributeError:
        choices = [n[len(prefix):].lower() for n in dir(kind) if n.startswith(prefix)]
        raise ValueError(f"unknown MuJoCo {kind.__name__} {name!r}; use one of {choices}") from None


class ShiftedPhysics:
    """Applies a ``PhysicsShift`` to a ``PhysicsCore``: the solver settings at once, the
    per-trial draws on ``sample``."""

    def __init__(self, core: PhysicsCore, shift: PhysicsShift | None = None) -> None:
        self.core = core
        self.shift = shift or PhysicsShift()
        m = core.model
        m.opt.integrator = _enum(mujoco.mjtIntegrator, "mjINT_", self.shift.integrator)
        m.opt.cone = _enum(mujoco.mjtCone, "mjCONE_", self.shift.cone)
        m.opt.iterations = self.shift.iterations
        m.opt.ls_iterations = self.shift.ls_iterations
        self._dofs = np.array([m.joint(n).dofadr[0] for n in robot.JOINT_NAMES])
        self._friction = m.geom_friction[:, 0].copy()
        self._gear = m.actuator_gear[:, 0].copy()
        self._damping = m.dof_damping.copy()
        self._armature = m.dof_armature.copy()

    def sample(self, rng: np.random.Generator) -> ShiftSample:
        """Draw a new robot and floor into the model. Call it before resetting the core:
        recomputing the model's constants uses the core's data as scratch."""
        m, s = self.core.model, self.shift
        n = robot.NUM_JOINTS
        friction = float(rng.uniform(*s.friction))
        strength = rng.uniform(*s.motor_strength, size=m.nu)
        damping = rng.uniform(*s.joint_damping, size=n)
        armature = rng.uniform(*s.armature, size=n)
        latency = float(rng.uniform(*s.latency))
        m.geom_friction[:, 0] = friction
        m.actuator_gear[:, 0] = self._gear * strength
        m.dof_damping[:] = self._damping
        m.dof_damping[self._dofs] *= damping
        m.dof_armature[:] = self._armature
        m.dof_armature[self._dofs] *= armature
        mujoco.mj_setConst(m, self.core.data)
        self.core.command_delay = latency
        return ShiftSample(
            friction=round(friction, 4),
            motor_strength=tuple(round(float(x), 4) for x in strength),
            joint_damping=tuple(round(float(x), 4) for x in damping),
            armature=tuple(round(float(x), 4) for x in armature),
            latency_s=self.core.command_delay,
        )

    def restore(self) -> None:
        """Back to the nominal friction, motors, joints and delay (the solver stays)."""
        m = self.core.model
        m.geom_friction[:, 0] = self._friction
        m.actuator_gear[:, 0] = self._gear
        m.dof_damping[:] = self._damping
        m.dof_armature[:] = self._armature
        mujoco.mj_setConst(m, self.core.data)
        self.core.command_delay_steps = 0


def shifted(core: PhysicsCore, physics: str) -> ShiftedPhysics | None:
    """``ShiftedPhysics`` on ``core`` for ``physics`` "shifted", None for "nominal"."""
    if physics not in PHYSICS_CHOICES:
        raise ValueError(f"unknown physics {physics!r}; use one of {PHYSICS_CHOICES}")
    return ShiftedPhysics(core) if physics == "shifted" else None
