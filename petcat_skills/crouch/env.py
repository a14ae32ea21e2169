"""Crouch training env (no rclpy): lower the trunk to a commanded height and hold it, on four
feet, on the project's PhysicsCore, through the shared observation function.

Observation: ``build_observation(state, last_action, [h], DEFAULT_POSE)`` (45 proprio dims +
the commanded trunk height h in [0.12, 0.26] m). Sensor noise perturbs the ``RobotState``
before the observation is built (``petcat_skills.sensor_noise``), never the observation itself.

Action: the policy's output is a *residual* r in [-1, 1]^12 around a height-dependent nominal
stance, a straight-line interpolation between a calibrated low stance (h 0.12 m) and a high
stance (h 0.26 m)::

    q* = nominal_pose(h) + ACTION_SCALE * r

so a zero residual already stands at about the commanded height on the nominal model and
PPO only has to learn balance, load compensation (payload, weaker motors) and smooth
transitions: a step of the nominal target from 0.12 to 0.26 m makes the robot jump (its
feet leave the ground for 0.3 s), a policy that eases into it does not. The *total* action
``a = nominal_action(h) + r`` (``q* = DEFAULT_POSE + ACTION_SCALE * a``) is what the exported
TorchScript module returns and what the observation's last-action block holds, so the
skill executor's ``PolicySkill`` (``q* = default_pose + action_scale * action``) runs it
unchanged (export.py).

Episodes: a random start (the standing home pose, as the executor hands over from stay or
get_up, or a perturbed stance at a random height), height commands that change every
1.5-3.5 s, random shoves, domain randomisation (petcat_sim.randomization), 0-2 physics steps
of command latency, and, like the executor on a switch, a torque cross-fade from the
previous hold (skills.blend.Blender) on half of the episodes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_sim import go1_model
from petcat_sim.env_render import RENDER_MODES, EnvRenderer
from petcat_sim.physics import PhysicsCore
from petcat_sim.physics_shift import PhysicsShift, ShiftedPhysics
from petcat_sim.randomization import NOMINAL, ModelRandomizer, RandomizationConfig
from petcat_skills import fall
from petcat_skills.observation import PROPRIO_SIZE, ActionDecoder, build_observation
from petcat_skills.sensor_noise import NO_NOISE, SensorNoise, noisy_state
from petcat_skills.skills.blend import Blender

COMMAND_NAMES = ("height",)
#: Commanded trunk heights (m): the policy's command box.
HEIGHT_LOW = 0.12
HEIGHT_HIGH = 0.26
#: Motor gains of every crouch command (kd well under the contract's KD_MAX of 5).
KP = 60.0
KD = 2.0
#: Radians of joint target per unit of residual (and per unit of exported action).
ACTION_SCALE = 0.5

#: Thigh angle (rad) of the low and high stances: each foot straight under its hip
#: (calf = -2 thigh, hips as in HOME_POSE). Calibrated on the nominal model with KP/KD by
#: bisection on the settled trunk height (``settled_height``): 0.1200 m and 0.2600 m.
LOW_STANCE_THIGH = 1.29438
HIGH_STANCE_THIGH = 0.94010


def stance(thigh: float) -> np.ndarray:
    """The four-footed stance with every thigh at ``thigh`` and each foot under its hip."""
    q = robot.HOME_POSE.copy()
    q[1::3] = thigh
    q[2::3] = -2.0 * thigh
    return q


LOW_STANCE = stance(LOW_STANCE_THIGH)
HIGH_STANCE = stance(HIGH_STANCE_THIGH)
#: The exported policy's default pose (observation offsets and action origin): mid-height.
DEFAULT_POSE = 0.5 * (LOW_STANCE + HIGH_STANCE)
#: Change of the nominal pose per metre of commanded height.
STANCE_SLOPE = (HIGH_STANCE - LOW_STANCE) / (HEIGHT_HIGH - HEIGHT_LOW)
HEIGHT_MID = 0.5 * (HEIGHT_LOW + HEIGHT_HIGH)

#: A foot whose centre is higher than this (m) is off the ground (it rests at about 0.020).
FOOT_OFF_HEIGHT = go1_model.FOOT_RADIUS + 0.01
#: Fallen: tilted past 60 degrees (the executor's fall test) or the belly on the floor.
MIN_TRUNK_HEIGHT = 0.08


def clip_height(h: float) -> float:
    return float(np.clip(h, HEIGHT_LOW, HEIGHT_HIGH))


def nominal_pose(h: float) -> np.ndarray:
    """The stance interpolated for trunk height ``h`` (clipped to the command box)."""
    return DEFAULT_POSE + (clip_height(h) - HEIGHT_MID) * STANCE_SLOPE


def nominal_action(h: float) -> np.ndarray:
    """The total action that commands ``nominal_pose(h)``."""
    return (nominal_pose(h) - DEFAULT_POSE) / ACTION_SCALE


def total_action(residual: np.ndarray, h: float) -> np.ndarray:
    """What the exported policy returns for a residual in [-1, 1] at command ``h``."""
    return nominal_action(h) + np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)


#: q* = DEFAULT_POSE + 0.5 a with KP / KD (what the exported crouch.pt's metadata says too)
ACTIONS = ActionDecoder(DEFAULT_POSE, ACTION_SCALE, KP, KD)


def joint_command(action: np.ndarray) -> MotorCommand:
    """The motor command of a total action, exactly as PolicySkill builds it."""
    return ACTIONS.command(action)


def settled_height(core: PhysicsCore, pose: np.ndarray, seconds: float = 3.0) -> float:
    """Trunk z after holding ``pose`` with KP/KD from the home stand (stance calibration)."""
    core.reset()
    cmd = MotorCommand.create(q=pose, kp=KP, kd=KD)
    for _ in range(int(round(seconds / robot.CONTROL_DT))):
        state = core.step_control(cmd)
    return float(state.base.position[2])


# ---------------------------------------------------------------------- reward terms
def height_tracking(z: float, h: float, sigma: float) -> float:
    """1 at the commanded height, a Gaussian kernel of width ``sigma`` (m) around it."""
    return float(np.exp(-((z - h) / sigma) ** 2))


def upright(state: RobotState) -> float:
    """Squared horizontal part of projected gravity (0 when level)."""
    return float(np.sum(state.projected_gravity[:2] ** 2))


def four_foot_contact(foot_z: np.ndarray) -> float:
    """Number of feet off the ground (0 when all four stand)."""
    return float(np.sum(np.asarray(foot_z) > FOOT_OFF_HEIGHT))


def foot_sliding(foot_xy_speed: np.ndarray, foot_z: np.ndarray) -> float:
    """Horizontal speed (m/s) summed over the feet that are on the ground."""
    grounded = np.asarray(foot_z) <= FOOT_OFF_HEIGHT
    return float(np.sum(np.asarray(foot_xy_speed)[grounded]))


def trunk_drift(state: RobotState) -> float:
    """Squared horizontal trunk speed and roll/pitch rate: a crouch stays where it is."""
    return float(np.sum(state.base.linear_velocity[:2] ** 2)
                 + 0.1 * np.sum(state.base.angular_velocity[:2] ** 2))


def smooth_actions(action: np.ndarray, last_action: np.ndarray) -> float:
    """Squared change of the total action between two control steps."""
    return float(np.sum((np.asarray(action) - np.asarray(last_action)) ** 2))


def energy(state: RobotState) -> float:
    """Mechanical power |tau . dq| summed over the motors (W)."""
    return float(np.sum(np.abs(state.joints.effort * state.joints.velocity)))


@dataclass
class RewardWeights:
    """Weights of the named reward terms; the total is their weighted sum per step."""

    height_fine: float = 1.0
    height_coarse: float = 0.5
    upright: float = -2.0
    four_foot_contact: float = -1.0
    foot_sliding: float = -1.0
    trunk_drift: float = -1.0
    smooth_actions: float = -0.01
    energy: float = -5e-4
    #: once, on the step that falls (the episode ends there)
    fall: float = -10.0
    fine_sigma: float = 0.015
    coarse_sigma: float = 0.06


# ---------------------------------------------------------------------- config
@dataclass
class HeightCommands:
    """How the commanded height changes within an episode."""

    #: seconds between changes (uniform)
    interval: tuple[float, float] = (1.5, 3.5)
    #: probability that a change is a small nudge (+-``nudge``) instead of a fresh draw
    p_nudge: float = 0.2
    nudge: float = 0.03
    #: probability that a fresh draw is one end of the box
    p_extreme: float = 0.2


@dataclass
class StartConfig:
    """Random initial stances."""

    #: probability of starting in the standing home pose (as after stay / get_up)
    p_home: float = 0.3
    #: stance heights (m) a perturbed start is drawn from
    height: tuple[float, float] = (HEIGHT_LOW, robot.HOME_TRUNK_HEIGHT)
    #: std (rad) of independent per-joint perturbations of the start stance
    joint_noise: float = 0.08
    #: std (rad) of the trunk's initial roll and pitch
    tilt: float = 0.05
    #: drop (m) of the lowest foot above the floor at the start
    drop: tuple[float, float] = (0.0, 0.02)
    #: probability of the executor's 10-tick torque cross-fade from a hold of the start pose
    p_blend: float = 0.5


@dataclass
class PushConfig:
    """Random horizontal shoves of the trunk."""

    speed: tuple[float, float] = (0.1, 0.4)
    interval: tuple[float, float] = (2.0, 5.0)
    enabled: bool = True


@dataclass
class CrouchEnvConfig:
    episode_seconds: float = 10.0
    commands: HeightCommands = field(default_factory=HeightCommands)
    start: StartConfig = field(default_factory=StartConfig)
    push: PushConfig = field(default_factory=PushConfig)
    #: physics steps (of 5 per control period) the previous command keeps running
    latency_steps: tuple[int, int] = (0, 2)
    #: s from a command being sent to the motors acting on it, drawn per episode (the
    #: physics core's command delay: DDS and motor-driver latency, up to two control periods)
    command_delay: tuple[float, float] = (0.0, 0.040)
    noise: SensorNoise = field(default_factory=SensorNoise)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    rewards: RewardWeights = field(default_factory=RewardWeights)
    #: the sim-to-sim check's physics (solver, friction, motors, joints, delay), or None
    physics_shift: PhysicsShift | None = None


def eval_config(**overrides: object) -> CrouchEnvConfig:
    """Nominal model, no noise, no latency, no pushes: the evaluation setting."""
    cfg = CrouchEnvConfig(latency_steps=(0, 0), command_delay=(0.0, 0.0), noise=NO_NOISE,
                          randomization=NOMINAL,
                          push=PushConfig(enabled=False))
    return dataclasses.replace(cfg, **overrides)


def is_fallen(state: RobotState) -> bool:
    return fall.is_fallen(state) or bool(state.base.position[2] < MIN_TRUNK_HEIGHT)


def _tilt_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


class CrouchEnv(gym.Env):
    """Trunk-height tracking on flat ground. Observation: the shared 46-dim observation.
    Action: 12 residuals in [-1, 1] around ``nominal_pose(h)``."""

    # one frame per control period
    metadata = {"render_modes": RENDER_MODES, "render_fps": int(round(1 / robot.CONTROL_DT))}

    def __init__(self, config: CrouchEnvConfig | None = None, seed: int = 0,
                 render_mode: str | None = None) -> None:
        self.config = config or CrouchEnvConfig()
        self._renderer = EnvRenderer(render_mode)
        self.render_mode = render_mode
        self.core = PhysicsCore("flat", seed=seed)
        self.randomizer = ModelRandomizer(self.core.model, self.config.randomization)
        self.shift = (ShiftedPhysics(self.core, self.config.physics_shift)
                      if self.config.physics_shift else None)
        self.rng = np.random.default_rng(seed)
        n = robot.NUM_JOINTS
        obs_size = PROPRIO_SIZE + len(COMMAND_NAMES)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.max_steps = int(round(self.config.episode_seconds / robot.CONTROL_DT))
        self.blender = Blender()
        self._feet = [self.core.data.site(leg) for leg in robot.LEG_NAMES]
        self._base = self.core.data.joint("base")
        self._joints = [self.core.data.joint(name) for name in robot.JOINT_NAMES]
        self.height = HEIGHT_MID
        self._reset_state()

    def _reset_state(self) -> None:
        self.last_action = np.zeros(robot.NUM_JOINTS)
        self.steps = 0
        self.latency = 0
        self.state = self.core.state()
        self._next_command_time = np.inf
        self._next_push_time = np.inf
        self._blending = False
        self.randomization = None
        self.shift_sample = None
        self.command_changed_at = 0.0
        self._height_error_sum = 0.0

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """``options``: ``height`` (first command), ``start_height`` (stance; None = home)
        and ``fixed_commands`` (True: no command changes, for scripted evaluations)."""
        super().reset(seed=seed)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        options = options or {}
        self._reset_state()
        cfg, rng = self.config, self.rng
        self.randomization = self.randomizer.sample(rng, self.core.data)
        low, high = cfg.command_delay
        delay = rng.uniform(low, high) if high > low else low  # no draw: evaluations keep seeds
        self.core.command_delay = delay
        self.shift_sample = self.shift.sample(rng) if self.shift else None
        self.latency = int(rng.integers(cfg.latency_steps[0], cfg.latency_steps[1] + 1))
        self._start(options)
        self.height = clip_height(options.get("height", rng.uniform(HEIGHT_LOW, HEIGHT_HIGH)))
        self.command_changed_at = self.core.time
        if not options.get("fixed_commands", False):
            self._next_command_time = self.core.time + rng.uniform(*cfg.commands.interval)
        if cfg.push.enabled:
            self._next_push_time = self.core.time + rng.uniform(*cfg.push.interval)
        return self.observe(), {}

    def _start(self, options: dict) -> None:
        """Put the robot in a random (or the requested) start stance and hold it."""
        s, rng = self.config.start, self.rng
        yaw = float(rng.uniform(-np.pi, np.pi))
        self.core.reset(yaw=yaw)
        if "start_height" in options:
            start_height = options["start_height"]
        else:
            start_height = None if rng.uniform() < s.p_home else rng.uniform(*s.height)
        if start_height is None:
            pose = robot.HOME_POSE.copy()
        else:
            pose = nominal_pose(start_height) if start_height <= HEIGHT_HIGH else \
                robot.HOME_POSE + (start_height - robot.HOME_TRUNK_HEIGHT) / (
                    robot.HOME_TRUNK_HEIGHT - HEIGHT_HIGH) * (robot.HOME_POSE - HIGH_STANCE)
            pose = np.clip(pose + rng.normal(0.0, s.joint_noise, pose.shape),
                           robot.JOINT_LOWER, robot.JOINT_UPPER)
            roll, pitch = rng.normal(0.0, s.tilt, size=2)
            self._base.qpos[3:7] = _tilt_quaternion(roll, pitch, yaw)
            for joint, q in zip(self._joints, pose, strict=True):
                joint.qpos[0] = q
            self._place_on_floor(float(rng.uniform(*s.drop)))
        hold = MotorCommand.create(q=pose, kp=KP, kd=KD)
        self.core.apply_command(hold)
        self.blender = Blender()
        self.blender.record(hold)
        self._blending = bool(rng.uniform() < s.p_blend)
        if self._blending:
            self.blender.start(pose, np.zeros(robot.NUM_JOINTS))
        self._active = hold
        self.state = self.core.state()

    def _place_on_floor(self, drop: float) -> None:
        import mujoco

        mujoco.mj_forward(self.core.model, self.core.data)
        lowest = min(site.xpos[2] for site in self._feet) - go1_model.FOOT_RADIUS
        self._base.qpos[2] += drop - lowest
        mujoco.mj_forward(self.core.model, self.core.data)

    def render(self) -> np.ndarray | None:
        """The current frame (render_mode "rgb_array", the "follow" camera), else None."""
        return self._renderer.render(self.core.model, self.core.data)

    def close(self) -> None:
        self._renderer.close()

    def observe(self) -> np.ndarray:
        """The policy's observation of the current state (noisy as configured)."""
        reported = noisy_state(self.state, self.rng, self.config.noise)
        return build_observation(reported, self.last_action, [self.height], DEFAULT_POSE)

    def set_height(self, h: float) -> None:
        """Command a new trunk height now (evaluations, the executor check)."""
        self.height = clip_height(h)
        self.command_changed_at = self.core.time

    def _new_command(self) -> None:
        c, rng = self.config.commands, self.rng
        if rng.uniform() < c.p_nudge:
            h = self.height + rng.uniform(-c.nudge, c.nudge)
        elif rng.uniform() < c.p_extreme:
            h = HEIGHT_LOW if rng.uniform() < 0.5 else HEIGHT_HIGH
        else:
            h = rng.uniform(HEIGHT_LOW, HEIGHT_HIGH)
        self.set_height(h)
        self._next_command_time = self.core.time + rng.uniform(*c.interval)

    def foot_positions(self) -> np.ndarray:
        """World (x, y, z) of the four foot centres, FR FL RR RL."""
        return np.array([site.xpos for site in self._feet])

    def step(self, residual: np.ndarray):
        """One control period with the policy's residual in [-1, 1]^12 (the training API)."""
        return self.step_action(total_action(residual, self.height))

    def step_action(self, action: np.ndarray):
        """One control period with a *total* action, as an exported policy returns it."""
        core = self.core
        prev_action = self.last_action
        action = np.asarray(action, dtype=np.float64)
        cmd = joint_command(action)
        if self._blending:
            cmd = self.blender.apply(cmd)
            self._blending = self.blender.blending
        feet_before = self.foot_positions()
        if self.latency:
            core.apply_command(self._active)
            core.step(self.latency)
        core.apply_command(cmd)
        core.step(robot.SUBSTEPS - self.latency)
        self._active = cmd
        self.state = core.state()
        self.steps += 1
        feet = self.foot_positions()
        foot_speed = np.linalg.norm(feet[:, :2] - feet_before[:, :2], axis=1) / robot.CONTROL_DT
        fell = is_fallen(self.state)
        z = float(self.state.base.position[2])
        self._height_error_sum += abs(z - self.height)
        reward, terms = self.reward(self.state, action, prev_action, feet[:, 2], foot_speed, fell)
        self.last_action = action
        info = {
            "height_command": self.height,
            "trunk_z": z,
            "mean_height_error": self._height_error_sum / self.steps,
            "foot_z": feet[:, 2].copy(),
            "fell": fell,
            "reward_terms": terms,
        }
        if core.time >= self._next_command_time - 1e-9:
            self._new_command()
        if core.time >= self._next_push_time - 1e-9:
            self._push()
        truncated = self.steps >= self.max_steps
        return self.observe(), reward, fell, truncated, info

    def _push(self) -> None:
        cfg, rng = self.config.push, self.rng
        direction = rng.uniform(-np.pi, np.pi)
        speed = rng.uniform(*cfg.speed)
        self.core.push(speed * np.array([np.cos(direction), np.sin(direction), 0.0]))
        self._next_push_time = self.core.time + rng.uniform(*cfg.interval)

    def reward(
        self,
        state: RobotState,
        action: np.ndarray,
        last_action: np.ndarray,
        foot_z: np.ndarray,
        foot_speed: np.ndarray,
        fell: bool,
    ) -> tuple[float, dict[str, float]]:
        w = self.config.rewards
        z = float(state.base.position[2])
        terms = {
            "height_fine": height_tracking(z, self.height, w.fine_sigma),
            "height_coarse": height_tracking(z, self.height, w.coarse_sigma),
            "upright": upright(state),
            "four_foot_contact": four_foot_contact(foot_z),
            "foot_sliding": foot_sliding(foot_speed, foot_z),
            "trunk_drift": trunk_drift(state),
            "smooth_actions": smooth_actions(action, last_action),
            "energy": energy(state),
            "fall": float(fell),
        }
        total = sum(getattr(w, k) * v for k, v in terms.items())
        return float(total), terms
