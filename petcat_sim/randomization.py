"""Domain randomisation of a PhysicsCore's MjModel: friction, masses, centre of mass, motors.

Generic over scenes and skills (the walk and crouch training envs both use it): every
episode ``ModelRandomizer.sample(rng)`` restores the nominal model and draws a new one.
Motor strength scales the actuators' gear, so it scales the torque the PD law produces and
the effort limit together, like a weaker or stronger motor; the physics core writes kp/kd
into the actuator bias each command divided by the gear, so the PD's target stays where the
command puts it (before 2026-12-18 it did not: a gear g moved the target to q*/g).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np


@dataclass
class RandomizationConfig:
    """Ranges drawn uniformly per episode; a range (1, 1) or 0 disables that term."""

    #: scale on every geom's sliding friction (contacts use the max of the two geoms)
    friction_scale: tuple[float, float] = (0.6, 1.25)
    #: scale on every body's mass and inertia (each body drawn independently)
    mass_scale: tuple[float, float] = (0.9, 1.1)
    #: kg added to ``payload_body`` (a backpack, a heavier battery)
    payload_mass: tuple[float, float] = (-0.3, 1.0)
    #: m, half-width of the box the payload body's centre of mass is shifted within
    com_offset: float = 0.02
    #: scale on every actuator's gear (motor torque constant)
    motor_strength: tuple[float, float] = (0.9, 1.1)
    #: the body that carries the payload and COM shift
    payload_body: str = "trunk"


NOMINAL = RandomizationConfig(
    friction_scale=(1.0, 1.0), mass_scale=(1.0, 1.0), payload_mass=(0.0, 0.0),
    com_offset=0.0, motor_strength=(1.0, 1.0),
)


@dataclass
class RandomizationSample:
    """What one draw did (logged with episodes, handy when a rollout fails)."""

    friction_scale: float
    payload_mass: float
    com_offset: tuple[float, float, float]
    motor_strength: tuple[float, ...]
    mass_scale_mean: float

    def as_dict(self) -> dict:
        return asdict(self)


class ModelRandomizer:
    """Keeps the nominal parameters of ``model`` and writes randomised copies into it."""

    def __init__(self, model: mujoco.MjModel, config: RandomizationConfig | None = None) -> None:
        self.model = model
        self.config = config or RandomizationConfig()
        self._friction = model.geom_friction.copy()
        self._mass = model.body_mass.copy()
        self._inertia = model.body_inertia.copy()
        self._ipos = model.body_ipos.copy()
        self._gear = model.actuator_gear.copy()
        self._payload = model.body(self.config.payload_body).id
        # The world body (id 0) has no mass to scale.
        self._bodies = np.arange(1, model.nbody)

    def restore(self, data: mujoco.MjData | None = None) -> None:
        """Put the nominal parameters back."""
        m = self.model
        m.geom_friction[:] = self._friction
        m.body_mass[:] = self._mass
        m.body_inertia[:] = self._inertia
        m.body_ipos[:] = self._ipos
        m.actuator_gear[:] = self._gear
        if data is not None:
            mujoco.mj_setConst(m, data)

    def sample(self, rng: np.random.Generator, data: mujoco.MjData) -> RandomizationSample:
        """Restore, then draw and apply new parameters; ``data`` is needed to recompute the
        model's derived constants (subtree masses), call it before resetting the core."""
        cfg, m = self.config, self.model
        self.restore()
        friction = float(rng.uniform(*cfg.friction_scale))
        m.geom_friction[:, 0] = self._friction[:, 0] * friction

        scale = np.ones(m.nbody)
        scale[self._bodies] = rng.uniform(*cfg.mass_scale, size=self._bodies.size)
        m.body_mass[:] = self._mass * scale
        m.body_inertia[:] = self._inertia * scale[:, None]

        payload = float(rng.uniform(*cfg.payload_mass))
        base_mass = m.body_mass[self._payload]
        new_mass = max(base_mass + payload, 0.5 * base_mass)
        m.body_inertia[self._payload] *= new_mass / base_mass
        m.body_mass[self._payload] = new_mass
        com = rng.uniform(-cfg.com_offset, cfg.com_offset, size=3)
        m.body_ipos[self._payload] = self._ipos[self._payload] + com

        strength = rng.uniform(*cfg.motor_strength, size=m.nu)
        m.actuator_gear[:, 0] = self._gear[:, 0] * strength
        mujoco.mj_setConst(m, data)
        return RandomizationSample(
            friction_scale=friction,
            payload_mass=new_mass - base_mass,
            com_offset=tuple(float(x) for x in com),
            motor_strength=tuple(float(x) for x in strength),
            mass_scale_mean=float(scale[self._bodies].mean()),
        )
