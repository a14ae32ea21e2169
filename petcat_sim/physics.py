"""Physics core (no rclpy): the Go1 in its room, the motor model, the watchdog, the sensors.

Training envs, evaluation scripts, tests and the sim node all drive the robot through this
class. Each physics step (dt 0.004 s) MuJoCo applies, per motor,

    tau = clip(kp (q* - q) + kd (dq* - dq) + tau_ff, tau_min(dq), tau_max(dq))

as the Go1's motor drivers do: ``apply_command`` writes the command's gains into the
actuators' affine bias and its targets into ``ctrl``, so the PD runs inside ``mj_step`` at
the full physics rate. Before each step the actuators' force range is set from the joint
speeds (``robot.torque_limits``: the motors' torque-speed line), so a joint cannot be
driven faster than its motor turns. If no valid command arrives for
``WATCHDOG_TIMEOUT`` (0.1 s of sim time) the core switches to damping (kp 0, kd > 0), the
real robot's safe mode, and stays there until the next valid command. After a reset the
robot holds its initial pose until the first command arrives (the watchdog arms then).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import mujoco
import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import (
    BaseSample,
    ImuSample,
    JointSample,
    MotorCommand,
    RobotState,
    quat_to_matrix,
)
from petcat_sim import scene as scene_mod


@dataclass
class FallenResetConfig:
    """Random fallen states: orientation, joints, drop height, settling."""

    drop_height: tuple[float, float] = (0.3, 0.5)
    #: fraction of each joint's range the random angles are drawn from (centred)
    joint_range_fraction: float = 0.9
    settle_time: float = 1.5


@dataclass
class WatchdogStats:
    trips: int = 0
    engaged_at: float | None = None
    released_at: float | None = None
    history: list[tuple[float, float]] = field(default_factory=list)  # (engaged, released)


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice when it is a run of consecutive integers, else unchanged."""
    if np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


class PhysicsCore:
    """The Go1 + living room in MuJoCo with the contract's motor model and sensors."""

    def __init__(
        self,
        scene: str = "living_room",
        seed: int = 0,
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.model = model if model is not None else scene_mod.load_model(scene)
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(seed)
        m = self.model
        jnt_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.JOINT_NAMES]
        if min(jnt_ids) < 0:
            raise ValueError("model lacks one of the contract's joints " f"{robot.JOINT_NAMES}")
        self._qadr = np.array([m.jnt_qposadr[j] for j in jnt_ids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jnt_ids])
        act_ids = [m.joint(n).id for n in robot.JOINT_NAMES]
        self._act = np.array(
            [int(np.flatnonzero(m.actuator_trnid[:, 0] == j)[0]) for j in act_ids]
        )
        # Views (basic slices where the model lays joints and motors out in contract order,
        # as ours does) keep the per-physics-step torque-speed update cheap.
        self._vadr = _as_slice(self._vadr)
        self._act = _as_slice(self._act)
        self._trunk = m.body("trunk").id
        base = m.joint("base")
        self._base_q, self._base_v = base.qposadr[0], base.dofadr[0]
        self._sens = {n: (m.sensor(n).adr[0], m.sensor(n).dim[0]) for n in
                      ("gyro", "accelerometer", "orientation")}
        try:
            ball = m.joint("ball")
            self._ball_q, self._ball_v = int(ball.qposadr[0]), int(ball.dofadr[0])
        except KeyError:
            self._ball_q = self._ball_v = None
        self._command = MotorCommand.damping()
        self._last_command_time = 0.0
        self.watchdog = WatchdogStats()
        self._damping_engaged = False
        self._watchdog_armed = False
        self.commands_applied = 0
        #: physics steps between ``apply_command`` and the motors acting on it (0: the next
        #: step, as the lockstep graph has it); the sim-to-sim check sets it to model the
        #: DDS and motor-driver delay of a real robot (petcat_sim.physics_shift)
        self.command_delay_steps = 0
        self._in_flight: deque[tuple[int, MotorCommand]] = deque()
        self.reset()

    # ------------------------------------------------------------------ properties
    @property
    def step_count(self) -> int:
        """Physics steps since the model's time zero."""
        return round(float(self.data.time) / self.model.opt.timestep)

    @property
    def time(self) -> float:
        # MuJoCo adds the timestep to a float each step; after ~400 s of that sum a third of
        # the 20 ms tick stamps came out 1 ns off the grid. Whole steps times dt are exact.
        return self.step_count * self.model.opt.timestep

    @property
    def command_delay(self) -> float:
        """Seconds between ``apply_command`` and the motors acting on it (whole steps)."""
        return self.command_delay_steps * self.model.opt.timestep

    @command_delay.setter
    def command_delay(self, seconds: float) -> None:
        if not np.isfinite(seconds) or seconds < 0:
            raise ValueError(f"command delay must be a finite number of seconds >= 0, "
                             f"got {seconds}")
        self.command_delay_steps = int(round(seconds / self.model.opt.timestep))

    @property
    def has_ball(self) -> bool:
        return self._ball_q is not None

    @property
    def damping_engaged(self) -> bool:
        """True while the watchdog holds the motors in damping mode."""
        return self._damping_engaged

    @property
    def command(self) -> MotorCommand:
        """The command the motors are executing now (damping when the watchdog tripped)."""
        return self._command

    # ------------------------------------------------------------------ resets
    def reset(
        self,
        pose: str = "home",
        xy: tuple[float, float] = (0.0, 0.0),
        yaw: float = 0.0,
    ) -> RobotState:
        """Standing on ``xy`` facing ``yaw`` (pose "home") or lying belly down ("belly")."""
        mujoco.mj_resetData(self.model, self.data)
        self._in_flight.clear()
        d = self.data
        if pose == "home":
            joints, height = robot.HOME_POSE, robot.HOME_TRUNK_HEIGHT
        elif pose == "belly":
            joints, height = robot.BELLY_POSE, 0.06
        else:
            raise ValueError(f"unknown pose {pose!r}; use 'home', 'belly' or reset_fallen()")
        d.qpos[self._base_q:self._base_q + 3] = (xy[0], xy[1], height)
        d.qpos[self._base_q + 3:self._base_q + 7] = (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2))
        d.qpos[self._qadr] = joints
        self._hold(joints)
        mujoco.mj_forward(self.model, d)
        return self.state()

    def reset_fallen(
        self,
        rng: np.random.Generator | None = None,
        config: FallenResetConfig | None = None,
    ) -> RobotState:
        """Drop the robot from 0.3-0.5 m in a uniformly random orientation with random joint
        angles, let it settle limp (damping), and return the settled state. Seeded by ``rng``
        (defaults to the core's own generator)."""
        rng = self.rng if rng is None else rng
        cfg = config or FallenResetConfig()
        mujoco.mj_resetData(self.model, self.data)
        self._in_flight.clear()
        d = self.data
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        mid = (robot.JOINT_LOWER + robot.JOINT_UPPER) / 2
        half = (robot.JOINT_UPPER - robot.JOINT_LOWER) / 2 * cfg.joint_range_fraction
        joints = rng.uniform(mid - half, mid + half)
        d.qpos[self._base_q:self._base_q + 3] = (0.0, 0.0, rng.uniform(*cfg.drop_height))
        d.qpos[self._base_q + 3:self._base_q + 7] = quat
        d.qpos[self._qadr] = joints
        mujoco.mj_forward(self.model, d)
        settle = MotorCommand.damping(q=joints)
        steps = int(round(cfg.settle_time / robot.CONTROL_DT))
        for _ in range(steps):
            self.apply_command(settle)
            self.step(robot.SUBSTEPS)
        return self.state()

    def _hold(self, joints: np.ndarray) -> None:
        """Hold ``joints`` stiffly until the first command: like the robot's own stand mode,
        so a controller that connects late (DDS discovery takes up to ~1 s) finds it standing.
        The watchdog arms with the first command."""
        self._damping_engaged = False
        self._watchdog_armed = False
        self._last_command_time = self.time
        self._write_command(MotorCommand.create(q=joints, kp=robot.TEACHER_KP, kd=0.5))

    # ------------------------------------------------------------------ control
    def apply_command(self, cmd: MotorCommand) -> None:
        """Hand a validated command to the motors; it runs until replaced or timed out."""
        self._last_command_time = self.time
        self._watchdog_armed = True
        if self._damping_engaged:
            self._damping_engaged = False
            self.watchdog.released_at = self.time
            self.watchdog.history.append((self.watchdog.engaged_at or 0.0, self.time))
        if self.command_delay_steps > 0:
            self._in_flight.append((self.step_count + self.command_delay_steps, cmd))
        else:
            self._write_command(cmd)
        self.commands_applied += 1

    def _deliver_due_commands(self) -> None:
        now = self.step_count
        while self._in_flight and self._in_flight[0][0] <= now:
            self._write_command(self._in_flight.popleft()[1])

    def _write_command(self, cmd: MotorCommand) -> None:
        m, d = self.model, self.data
        # A gear g other than 1 (a stronger or weaker motor, petcat_sim.randomization) scales
        # the actuator's length and velocity by g as well as its torque; dividing the gains
        # by g keeps the PD's target at q* and scales only the torque, by g.
        gear = m.actuator_gear[self._act, 0]
        m.actuator_biasprm[self._act, 1] = -cmd.kp / gear
        m.actuator_biasprm[self._act, 2] = -cmd.kd / gear
        d.ctrl[self._act] = cmd.kp * cmd.q + cmd.kd * cmd.dq + cmd.tau
        self._command = cmd

    def _engage_damping(self) -> None:
        self._damping_engaged = True
        self.watchdog.trips += 1
        self.watchdog.engaged_at = self.time
        self._write_command(MotorCommand.damping(q=self.data.qpos[self._qadr]))

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, engaging damping exactly when the watchdog expires."""
        remaining = int(n)
        while remaining > 0:
            if not self._watchdog_armed:
                chunk = remaining
            elif not self._damping_engaged:
                left = robot.WATCHDOG_TIMEOUT - (self.time - self._last_command_time)
                steps_to_trip = int(np.ceil(left / robot.PHYSICS_DT - 1e-6))
                if steps_to_trip <= 0:
                    self._engage_damping()
                    continue
                chunk = min(remaining, steps_to_trip)
            else:
                chunk = remaining
            for _ in range(chunk):
                if self._in_flight:
                    self._deliver_due_commands()
                self._limit_torque_to_speed()
                mujoco.mj_step(self.model, self.data)
            remaining -= chunk

    def _limit_torque_to_speed(self) -> None:
        force_range = self.model.actuator_forcerange
        if isinstance(self._act, slice):  # a view: the limits are written in place
            rows = force_range[self._act]
            robot.torque_limits(self.data.qvel[self._vadr], out=(rows[:, 0], rows[:, 1]))
            return
        lower, upper = robot.torque_limits(self.data.qvel[self._vadr])
        force_range[self._act, 0] = lower
        force_range[self._act, 1] = upper

    def step_control(self, cmd: MotorCommand) -> RobotState:
        """Apply ``cmd`` and advance one control period (5 physics steps)."""
        self.apply_command(cmd)
        self.step(robot.SUBSTEPS)
        return self.state()

    # ------------------------------------------------------------------ sensing
    def _sensor(self, name: str) -> np.ndarray:
        adr, dim = self._sens[name]
        return self.data.sensordata[adr:adr + dim].copy()

    def state(self) -> RobotState:
        d = self.data
        # math.sqrt of the dot product is what np.linalg.norm computes for a vector, minus
        # its dispatch (two per state, every tick)
        quat = d.qpos[self._base_q + 3:self._base_q + 7].copy()
        quat /= math.sqrt(quat.dot(quat))
        rot = quat_to_matrix(quat)
        imu_quat = self._sensor("orientation")
        imu_quat /= math.sqrt(imu_quat.dot(imu_quat))
        return RobotState(
            stamp=self.time,
            joints=JointSample(
                position=d.qpos[self._qadr].copy(),
                velocity=d.qvel[self._vadr].copy(),
                effort=d.actuator_force[self._act].copy(),
            ),
            imu=ImuSample(
                orientation=imu_quat,
                angular_velocity=self._sensor("gyro"),
                linear_acceleration=self._sensor("accelerometer"),
            ),
            base=BaseSample(
                position=d.qpos[self._base_q:self._base_q + 3].copy(),
                orientation=quat,
                linear_velocity=rot.T @ d.qvel[self._base_v:self._base_v + 3],
                angular_velocity=d.qvel[self._base_v + 3:self._base_v + 6].copy(),
            ),
        )

    def ball_position(self) -> np.ndarray | None:
        if self._ball_q is None:
            return None
        return self.data.qpos[self._ball_q:self._ball_q + 3].copy()

    def ball_velocity(self) -> np.ndarray | None:
        if self._ball_v is None:
            return None
        return self.data.qvel[self._ball_v:self._ball_v + 3].copy()

    def place_ball(self, xyz: np.ndarray, velocity: np.ndarray | None = None) -> None:
        if self._ball_q is None:
            raise RuntimeError("this scene has no ball; load scene 'living_room'")
        self.data.qpos[self._ball_q:self._ball_q + 3] = xyz
        self.data.qpos[self._ball_q + 3:self._ball_q + 7] = (1, 0, 0, 0)
        self.data.qvel[self._ball_v:self._ball_v + 6] = 0.0
        if velocity is not None:
            self.data.qvel[self._ball_v:self._ball_v + 3] = velocity
        mujoco.mj_forward(self.model, self.data)

    def push(self, velocity_world: np.ndarray) -> None:
        """Add ``velocity_world`` (m/s, world frame) to the trunk: a shove."""
        self.data.qvel[self._base_v:self._base_v + 3] += np.asarray(velocity_world)

    def foot_heights(self) -> np.ndarray:
        """World z of the four foot sites (FR, FL, RR, RL)."""
        return np.array([self.data.site(leg).xpos[2] for leg in robot.LEG_NAMES])
