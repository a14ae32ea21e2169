"""Walk training env (no rclpy): the project's PhysicsCore on flat ground, the shared
observation function, domain randomisation, sensor noise and 0-1 control steps of latency.

What the policy sees is ``build_observation(state, last_action, command)`` of a
``RobotState`` — the same function, on the same state type, the skill executor uses on the
decoded /joint_states, /imu/data and /odom (tests/test_walk_env.py proves the bytes match).
Sensor noise perturbs that ``RobotState`` before the observation is built, so noise never
needs a second observation function.

Latency: each control period the previous action keeps running for ``latency`` physics
steps (0-5, i.e. 0-20 ms) before the new one takes over, as when a command reaches the
motors late. ``info["label_state"]`` is the clean state at the moment the new action took
effect, which is what a latency-aware expert labels (distill.py).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_sim.env_render import RENDER_MODES, EnvRenderer
from petcat_sim.physics import PhysicsCore
from petcat_sim.physics_shift import PhysicsShift, ShiftedPhysics
from petcat_sim.randomization import NOMINAL, ModelRandomizer, RandomizationConfig
from petcat_skills import fall
from petcat_skills.observation import ActionDecoder, build_observation
from petcat_skills.sensor_noise import NO_NOISE, SensorNoise, noisy_state

if TYPE_CHECKING:
    from petcat_skills.velocity_estimator import VelocityEstimator

COMMAND_NAMES = ("vx", "vy", "wz")
#: Command box the walk policy is trained and exported for (m/s, m/s, rad/s).
COMMAND_LOW = np.array([-1.0, -0.5, -1.0])
COMMAND_HIGH = np.array([1.5, 0.5, 1.0])
ACTION_SCALE = 0.5
KP = robot.TEACHER_KP
#: The teacher's 0.5 joint damping is part of the model, so commands carry kd 0.
KD = 0.0
#: An expert labels a clean state: (state, last_action, command) -> action in [-1, 1].
Expert = Callable[[RobotState, np.ndarray, np.ndarray], np.ndarray]
MIN_TRUNK_HEIGHT = 0.12


@dataclass
class CommandConfig:
    """How training commands are drawn: standing, single axis or combined, slow-weighted."""

    low: tuple[float, float, float] = tuple(COMMAND_LOW)
    high: tuple[float, float, float] = tuple(COMMAND_HIGH)
    #: seconds between command changes (uniform)
    interval: tuple[float, float] = (1.0, 4.0)
    p_zero: float = 0.08
    p_single_axis: float = 0.5
    #: probability that a drawn axis value comes from the slow band instead of the full range
    p_slow: float = 0.5
    slow_band: tuple[float, float] = (0.08, 0.35)


def sample_command(rng: np.random.Generator, cfg: CommandConfig) -> np.ndarray:
    """One (vx, vy, wz) command from the training distribution of ``cfg``."""
    low, high = np.asarray(cfg.low), np.asarray(cfg.high)
    u = rng.uniform()
    if u < cfg.p_zero:
        return np.zeros(3)

    def axis_value(i: int) -> float:
        if rng.uniform() < cfg.p_slow:
            mag = rng.uniform(*cfg.slow_band)
            sign = 1.0 if rng.uniform() < high[i] / (high[i] - low[i]) else -1.0
            return float(np.clip(sign * mag, low[i], high[i]))
        return float(rng.uniform(low[i], high[i]))

    cmd = np.zeros(3)
    if u < cfg.p_zero + cfg.p_single_axis:
        i = int(rng.integers(3))
        cmd[i] = axis_value(i)
    else:
        for i in range(3):
            if rng.uniform() < 0.7:
                cmd[i] = axis_value(i)
    return cmd


@dataclass
class RewardWeights:
    """Weights of the named reward terms (see the functions below)."""

    tracking_linear: float = 1.5
    tracking_yaw: float = 0.8
    vertical_velocity: float = -1.0
    roll_pitch_rate: float = -0.05
    tilt: float = -2.0
    torque: float = -2e-4
    action_rate: float = -0.05
    #: sharpness of the tracking kernels (m/s, rad/s): small so slow commands matter
    linear_sigma: float = 0.1
    yaw_sigma: float = 0.2


def tracking_linear(v_xy: np.ndarray, c_xy: np.ndarray, sigma: float) -> float:
    return float(np.exp(-np.sum((v_xy - c_xy) ** 2) / sigma**2))


def tracking_yaw(wz: float, c_wz: float, sigma: float) -> float:
    return float(np.exp(-((wz - c_wz) ** 2) / sigma**2))


def vertical_velocity(state: RobotState) -> float:
    return float(state.base.linear_velocity[2] ** 2)


def roll_pitch_rate(state: RobotState) -> float:
    return float(np.sum(state.base.angular_velocity[:2] ** 2))


def tilt(state: RobotState) -> float:
    return float(np.sum(state.projected_gravity[:2] ** 2))


def torque(state: RobotState) -> float:
    return float(np.sum(state.joints.effort**2))


def action_rate(action: np.ndarray, last_action: np.ndarray) -> float:
    return float(np.sum((action - last_action) ** 2))


def measured_velocity(state: RobotState) -> np.ndarray:
    """(vx, vy, wz) of the trunk in base_link: what a command is tracked against."""
    return np.array([*state.base.linear_velocity[:2], state.base.angular_velocity[2]])


def is_fallen(state: RobotState) -> bool:
    """Tilted past the executor's fall test, or the trunk too low to be walking."""
    return fall.is_fallen(state) or bool(state.base.position[2] < MIN_TRUNK_HEIGHT)


#: q* = HOME + 0.5 a with kp 35, kd 0 (what the exported walk.pt's metadata says too)
ACTIONS = ActionDecoder(robot.HOME_POSE, ACTION_SCALE, KP, KD)


def joint_command(action: np.ndarray) -> MotorCommand:
    """The motor command of a policy action."""
    return ACTIONS.command(action)


@dataclass
class PushConfig:
    """Random shoves of the trunk (m/s added to its velocity, horizontal, random direction)."""

    speed: float = 0.0
    interval: tuple[float, float] = (5.0, 5.0)
    #: push sideways only (the eval's lateral push test) instead of any direction
    lateral: bool = False


@dataclass
class WalkEnvConfig:
    episode_seconds: float = 20.0
    commands: CommandConfig = field(default_factory=CommandConfig)
    #: physics steps (of 5 per control period) the previous action keeps running
    latency_steps: tuple[int, int] = (0, robot.SUBSTEPS)
    #: seconds of command-to-motor delay in the physics core on top of the latency, drawn
    #: per episode (DDS and motor driver; the expert's labels do not see it, so distillation
    #: keeps it at 0 and the fine-tune draws it)
    command_delay: tuple[float, float] = (0.0, 0.0)
    noise: SensorNoise = field(default_factory=SensorNoise)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    push: PushConfig = field(default_factory=PushConfig)
    rewards: RewardWeights = field(default_factory=RewardWeights)
    #: a fixed command for the whole episode (evaluation), or None to sample
    fixed_command: tuple[float, float, float] | None = None
    #: the sim-to-sim check's physics (solver, friction, motors, joints, delay), or None
    physics_shift: PhysicsShift | None = None


def eval_config(latency_steps: int = 0, **overrides: object) -> WalkEnvConfig:
    """Nominal model, no noise, fixed latency: the evaluation setting."""
    cfg = WalkEnvConfig(
        latency_steps=(latency_steps, latency_steps), noise=NO_NOISE, randomization=NOMINAL,
    )
    return dataclasses.replace(cfg, **overrides)


class WalkEnv(gym.Env):
    """Velocity tracking on flat ground. Observation: the shared 48-dim observation.
    Action: 12 joint offsets in [-1, 1] (q* = HOME_POSE + 0.5 a)."""

    # one frame per control period
    metadata = {"render_modes": RENDER_MODES, "render_fps": int(round(1 / robot.CONTROL_DT))}

    def __init__(self, config: WalkEnvConfig | None = None, seed: int = 0,
                 velocity_estimator: VelocityEstimator | None = None,
                 render_mode: str | None = None) -> None:
        self.config = config or WalkEnvConfig()
        self._renderer = EnvRenderer(render_mode)
        self.render_mode = render_mode
        #: where the observation's velocity block comes from: this estimator (updated on
        #: every observation, as the executor does), or the odometry twist when None
        self.velocity_estimator = velocity_estimator
        self.reported: RobotState | None = None
        self.core = PhysicsCore("flat", seed=seed)
        self.randomizer = ModelRandomizer(self.core.model, self.config.randomization)
        self.shift = (ShiftedPhysics(self.core, self.config.physics_shift)
                      if self.config.physics_shift else None)
        self.rng = np.random.default_rng(seed)
        n = robot.NUM_JOINTS
        obs_size = len(build_observation(self.core.state(), np.zeros(n), np.zeros(3)))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.max_steps = int(round(self.config.episode_seconds / robot.CONTROL_DT))
        self._reset_state()

    def _reset_state(self) -> None:
        n = robot.NUM_JOINTS
        self.last_action = np.zeros(n)
        self.command = np.zeros(3)
        self.steps = 0
        self.latency = 0
        self.state = self.core.state()
        self._next_command_time = 0.0
        self._next_push_time = np.inf
        self._pending: MotorCommand | None = None
        self.randomization = None
        self.shift_sample = None

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # gymnasium's np_random (the env draws from its own self.rng, seeded the same way)
        super().reset(seed=seed)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._reset_state()
        if self.velocity_estimator is not None:
            self.velocity_estimator.reset()
        cfg = self.config
        self.randomization = self.randomizer.sample(self.rng, self.core.data)
        low, high = cfg.command_delay
        self.core.command_delay = self.rng.uniform(low, high) if high > low else low
        self.shift_sample = self.shift.sample(self.rng) if self.shift else None
        self.latency = int(self.rng.integers(cfg.latency_steps[0], cfg.latency_steps[1] + 1))
        self.state = self.core.reset(yaw=float(self.rng.uniform(-np.pi, np.pi)))
        self._active = joint_command(self.last_action)
        self._new_command()
        if cfg.push.speed > 0:
            self._next_push_time = self.core.time + self.rng.uniform(*cfg.push.interval)
        return self.observe(), {}

    def render(self) -> np.ndarray | None:
        """The current frame (render_mode "rgb_array", the "follow" camera), else None."""
        return self._renderer.render(self.core.model, self.core.data)

    def close(self) -> None:
        self._renderer.close()

    def observe(self) -> np.ndarray:
        """The policy's observation of the current state (noisy as configured)."""
        reported = noisy_state(self.state, self.rng, self.config.noise)
        self.reported = reported
        estimate = None
        if self.velocity_estimator is not None:
            self.velocity_estimator.update(reported)
            if self.velocity_estimator.module is not None:  # else only collecting its
                estimate = self.velocity_estimator.velocity  # history: observe the odometry
        return build_observation(reported, self.last_action, self.command,
                                 imu_velocity=estimate)

    def set_command(self, command: np.ndarray) -> None:
        self.command = np.asarray(command, dtype=np.float64).copy()

    def _new_command(self) -> None:
        cfg = self.config
        if cfg.fixed_command is not None:
            self.command = np.asarray(cfg.fixed_command, dtype=np.float64)
            self._next_command_time = np.inf
            return
        self.command = sample_command(self.rng, cfg.commands)
        self._next_command_time = self.core.time + self.rng.uniform(*cfg.commands.interval)

    def step(
        self,
        action: np.ndarray,
        expert: Expert | None = None,
        follow_expert: bool = False,
    ):
        """One control period. With ``expert``, ``info["expert_action"]`` is its action for
        the clean state at the moment this step's action takes effect (after the latency),
        and ``follow_expert`` executes that action instead of ``action``."""
        prev_action = self.last_action
        core = self.core
        if self.latency:
            core.apply_command(self._active)
            core.step(self.latency)
        label_state = core.state() if self.latency else self.state
        expert_action = None
        if expert is not None:
            expert_action = np.clip(expert(label_state, prev_action, self.command), -1.0, 1.0)
            if follow_expert:
                action = expert_action
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        new = joint_command(action)
        if self.latency < robot.SUBSTEPS:
            core.apply_command(new)
            core.step(robot.SUBSTEPS - self.latency)
        self._active = new
        self.state = core.state()
        self.steps += 1

        command = self.command
        reward, terms = self.reward(self.state, action, prev_action, command)
        self.last_action = action
        fell = is_fallen(self.state)
        info = {
            "label_state": label_state,
            "prev_action": prev_action,
            "action": action,
            "expert_action": expert_action,
            "command": command.copy(),
            "velocity": measured_velocity(self.state),
            "fell": fell,
            "reward_terms": terms,
        }
        if core.time >= self._next_command_time:
            self._new_command()
        if core.time >= self._next_push_time:
            self._push()
        truncated = self.steps >= self.max_steps
        return self.observe(), reward, fell, truncated, info

    def _push(self) -> None:
        cfg = self.config.push
        if cfg.lateral:
            yaw_dir = np.arctan2(*self._heading()[::-1]) + np.pi / 2 * self.rng.choice([-1, 1])
        else:
            yaw_dir = self.rng.uniform(-np.pi, np.pi)
        self.core.push(cfg.speed * np.array([np.cos(yaw_dir), np.sin(yaw_dir), 0.0]))
        self._next_push_time = self.core.time + self.rng.uniform(*cfg.interval)

    def _heading(self) -> np.ndarray:
        """Unit vector (x, y) of the trunk's forward axis in the world."""
        w, x, y, z = self.state.base.orientation
        return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w)])

    def reward(
        self, state: RobotState, action: np.ndarray, last_action: np.ndarray, command: np.ndarray
    ) -> tuple[float, dict[str, float]]:
        w = self.config.rewards
        v = measured_velocity(state)
        terms = {
            "tracking_linear": tracking_linear(v[:2], command[:2], w.linear_sigma),
            "tracking_yaw": tracking_yaw(v[2], command[2], w.yaw_sigma),
            "vertical_velocity": vertical_velocity(state),
            "roll_pitch_rate": roll_pitch_rate(state),
            "tilt": tilt(state),
            "torque": torque(state),
            "action_rate": action_rate(action, last_action),
        }
        total = sum(getattr(w, k) * v for k, v in terms.items()) * robot.CONTROL_DT
        return float(total), terms
