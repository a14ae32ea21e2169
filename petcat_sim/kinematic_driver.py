"""A second robot driver: first-order joints, no MuJoCo, wall-clock stamps, no /clock.

Deliberately different from the sim node, and written against the contract package
(``petcat_msgs_py``) only, so that passing ``tests/contract/`` with both drivers shows the
other nodes depend on the contract, not on the sim. It behaves like a hardware driver:
its stamps are ROS (system) time, it publishes no /clock, and its watchdog counts wall time.

The joint model (``KinematicRobot``, no rclpy) executes the contract's motor law

    tau = clip(kp (q* - q) + kd (dq* - dq) + tau_ff, -effort_limit, effort_limit)

on a massless, viscous joint that carries part of the body weight until the leg is folded to
the lying pose:  ``b dq = tau + load``.  With constant command over a tick the linear ODE is
solved exactly (stable for any gain and tick), so a stiff hold settles where the motor torque
balances the load, and the motors' damping mode lets the legs fold until the body lies down.
The trunk stays level above the odom origin; its height comes from planar thigh + calf
kinematics averaged over the legs. It cannot walk and senses no ball: it is a contract
probe, not a simulator.

    python -m petcat_sim.kinematic_driver
    python -m petcat_sim.kinematic_driver --ros-args -p state_rate_hz:=200.0
    python bringup/run_all.py --no-sim --driver "python -m petcat_sim.kinematic_driver"
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from petcat_msgs_py import robot, topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import codec, qos
from petcat_msgs_py.ros.diagnostics import build_diagnostic_array
from petcat_msgs_py.types import (
    BaseSample,
    ImuSample,
    JointSample,
    MotorCommand,
    RobotState,
)

NODE_NAME = "petcat_kinematic_driver"
STATUS_NAME = f"{NODE_NAME}: driver"
HARDWARE_ID = "go1_kinematic"

#: Viscous joint friction (N m s/rad) of the first-order joint model.
JOINT_VISCOSITY = 1.0
#: Joint torques (N m) the body weight puts on hip, thigh, calf while standing; a stiff hold
#: pushes back with the opposite torque. Of the order the project's sim reports standing in
#: its home pose (the calves carry most of the weight); the signs fold the legs.
STANDING_LOAD = np.array([0.0, 1.0, -5.5] * 4)
#: Go1 thigh and calf lengths (m) and foot radius: the trunk height of a level stand.
THIGH_LENGTH = 0.213
CALF_LENGTH = 0.213
FOOT_RADIUS = 0.02
GRAVITY = 9.81
STATE_RATE_RANGE = (50.0, 500.0)
INITIAL_POSES = {"home": robot.HOME_POSE, "belly": robot.BELLY_POSE}
#: Where the weight folds limp legs: body on the floor, calves near their stop (the MuJoCo
#: sim lies with its calves at -2.79 rad; BELLY_POSE, a command, stops at the Go1's -2.72).
LYING_POSE = np.array(
    [-0.35, 1.18, -2.80, 0.35, 1.18, -2.80, -0.38, 1.17, -2.79, 0.38, 1.17, -2.79]
)


def trunk_height(q: np.ndarray) -> float:
    """Mean height of the hips above the feet for a level trunk (planar thigh + calf)."""
    thigh = q[1::3]
    calf = q[2::3]
    legs = THIGH_LENGTH * np.cos(thigh) + CALF_LENGTH * np.cos(thigh + calf)
    return float(np.mean(legs) + FOOT_RADIUS)


class KinematicRobot:
    """The joint model, the command watchdog and the driver's counters (no rclpy).

    Time is whatever monotonic clock the caller passes (the node: steady wall time).
    """

    def __init__(self, initial_pose: str = "home", start: float = 0.0) -> None:
        if initial_pose not in INITIAL_POSES:
            raise ValueError(f"initial_pose {initial_pose!r} is not one of "
                             f"{sorted(INITIAL_POSES)}")
        self.q = INITIAL_POSES[initial_pose].astype(np.float64).copy()
        self.dq = np.zeros(robot.NUM_JOINTS)
        self.effort = np.zeros(robot.NUM_JOINTS)
        self.height = trunk_height(self.q)
        self.height_rate = 0.0
        self.time = float(start)
        # No command yet: the motors start limp (damping), as a real robot's safe start.
        self.command = MotorCommand.damping(self.q)
        self.damping_engaged = True
        self.last_command_at: float | None = None
        self.watchdog_trips = 0
        self.watchdog_engaged_at: float | None = float(start)
        self.watchdog_released_at: float | None = None
        self.commands_accepted = 0
        self.rejections = RejectionCounter()
        self._update_effort()

    # ------------------------------------------------------------------ commands
    def on_command(self, cmd: MotorCommand, now: float) -> bool:
        """A validated command runs from ``now`` until replaced or timed out. Returns True
        when it released the watchdog's damping."""
        self.advance(now)
        released = self.damping_engaged
        self.command = cmd
        self.damping_engaged = False
        self.last_command_at = now
        self.commands_accepted += 1
        if released:
            self.watchdog_released_at = now
        return released

    def on_rejected(self, topic: str, err: ContractError, now: float) -> str | None:
        """Count a rejected message; the warning to log now, or None while throttled."""
        if self.rejections.record_error(topic, err, now):
            return self.rejections.log_line(topic, err.reason)
        return None

    # ------------------------------------------------------------------ dynamics
    def advance(self, now: float) -> bool:
        """Integrate up to ``now``; the watchdog switches to damping exactly
        ``WATCHDOG_TIMEOUT`` after the last command. Returns True when it tripped."""
        tripped = False
        if not self.damping_engaged and self.last_command_at is not None:
            deadline = self.last_command_at + robot.WATCHDOG_TIMEOUT
            if deadline <= now:
                self._integrate(deadline)
                self.command = MotorCommand.damping(self.q)
                self.damping_engaged = True
                self.watchdog_trips += 1
                self.watchdog_engaged_at = deadline
                tripped = True
        self._integrate(now)
        return tripped

    def _integrate(self, until: float) -> None:
        dt = until - self.time
        if dt <= 0.0:
            return
        c = self.command
        # The weight folds each joint until it reaches the lying pose (body on the floor).
        load = np.where((self.q - LYING_POSE) * STANDING_LOAD < 0.0, STANDING_LOAD, 0.0)
        viscosity = JOINT_VISCOSITY + c.kd
        # b dq = kp (q* - q) + kd (dq* - dq) + tau + load  ->  dq = a (q_eq - q) + v0
        drive = c.kd * c.dq + c.tau + load
        rate = c.kp / viscosity
        stiff = c.kp > 0.0
        q_eq = np.where(stiff, c.q + drive / np.where(stiff, c.kp, 1.0), 0.0)
        decay = np.exp(-rate * dt)
        q_new = np.where(stiff, q_eq + (self.q - q_eq) * decay, self.q + drive / viscosity * dt)
        dq_new = np.where(stiff, rate * (q_eq - q_new), drive / viscosity)
        # Where the unclipped motor law exceeds what the motor gives at that speed it
        # saturates: the joint then moves at the speed where the torque-speed line
        # (robot.torque_limits) balances the load and the viscosity.
        raw = c.kp * (c.q - q_new) + c.kd * (c.dq - dq_new) + c.tau
        lower, upper = robot.torque_limits(dq_new)
        saturated = (raw > upper) | (raw < lower)
        if saturated.any():
            peak = np.sign(raw) * robot.EFFORT_LIMIT
            # Driving: tau = peak (1 - |dq| / V); braking against the motion: tau = peak.
            driving = (peak + load) / (JOINT_VISCOSITY
                                       + robot.EFFORT_LIMIT / robot.VELOCITY_LIMIT)
            braking = (peak + load) / JOINT_VISCOSITY
            dq_sat = np.where(np.sign(driving) == np.sign(peak), driving, braking)
            dq_sat = np.broadcast_to(dq_sat, q_new.shape)
            q_new = np.where(saturated, self.q + dq_sat * dt, q_new)
            dq_new = np.where(saturated, dq_sat, dq_new)
        dq_new = np.clip(dq_new, -robot.VELOCITY_LIMIT, robot.VELOCITY_LIMIT)
        # Joint stops: clamp, and a joint pressed into its stop does not move.
        clamped = np.clip(q_new, robot.JOINT_LOWER, robot.JOINT_UPPER)
        dq_new = np.where(clamped != q_new, 0.0, dq_new)
        height = trunk_height(clamped)
        self.height_rate = (height - self.height) / dt
        self.height = height
        self.q, self.dq, self.time = clamped, dq_new, float(until)
        self._update_effort()

    def _update_effort(self) -> None:
        self.effort = self.command.torque(self.q, self.dq)

    # ------------------------------------------------------------------ outputs
    def state(self, stamp: float) -> RobotState:
        """The current state stamped ``stamp`` (the node's wall-clock ROS time)."""
        level = np.array([1.0, 0.0, 0.0, 0.0])
        return RobotState(
            stamp=stamp,
            joints=JointSample(self.q.copy(), self.dq.copy(), self.effort.copy()),
            imu=ImuSample(orientation=level, angular_velocity=np.zeros(3),
                          linear_acceleration=np.array([0.0, 0.0, GRAVITY])),
            base=BaseSample(position=np.array([0.0, 0.0, self.height]), orientation=level,
                            linear_velocity=np.array([0.0, 0.0, self.height_rate]),
                            angular_velocity=np.zeros(3)),
        )

    def status(self) -> tuple[Level, str, dict[str, object]]:
        """(level, message, values) for /diagnostics."""
        values: dict[str, object] = {
            "driver": "kinematic",
            "commands_accepted": self.commands_accepted,
            "last_command_at": -1.0 if self.last_command_at is None else self.last_command_at,
            "watchdog_engaged": self.damping_engaged,
            "watchdog_trips": self.watchdog_trips,
            "watchdog_engaged_at": (-1.0 if self.watchdog_engaged_at is None
                                    else self.watchdog_engaged_at),
            "watchdog_released_at": (-1.0 if self.watchdog_released_at is None
                                     else self.watchdog_released_at),
            "trunk_height": self.height,
        }
        level, problems = Level.OK, []
        if self.damping_engaged:
            level = Level.WARN
            problems.append(f"watchdog: damping (kp 0, kd {robot.DAMPING_KD:g}), no valid "
                            f"{topics.MOTOR_COMMAND} for {robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms")
        if self.rejections.total:
            problems.append(f"{self.rejections.total} commands rejected")
        return level, "; ".join(problems) or "running", values


@dataclass(frozen=True)
class DriverConfig:
    """Parameters of the kinematic driver node."""

    state_rate_hz: float = 100.0
    diagnostics_rate_hz: float = 1.0
    initial_pose: str = "home"
    duration: float = 0.0

    DOCS = {
        "state_rate_hz": ("rate (wall time) of /joint_states, /imu/data and /odom",
                          STATE_RATE_RANGE),
        "diagnostics_rate_hz": ("rate (wall time) of /diagnostics", (0.1, 10.0)),
        "initial_pose": ("home (standing) or belly (lying); the motors start in damping "
                         "until the first command", None),
        "duration": ("stop after this many wall seconds; 0 runs until interrupted",
                     (0.0, 1e7)),
    }

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> DriverConfig:
        """Validate; raise ValueError naming the parameter and what is valid."""
        out: dict[str, object] = {}
        for name, (_doc, bounds) in cls.DOCS.items():
            value = values.get(name, getattr(cls, name))
            if bounds is not None:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"{name} = {value!r} must be a number")
                value = float(value)
                if not (math.isfinite(value) and bounds[0] <= value <= bounds[1]):
                    raise ValueError(f"{name} = {value!r} is outside [{bounds[0]:g}, "
                                     f"{bounds[1]:g}]")
            elif value not in INITIAL_POSES:
                raise ValueError(f"{name} = {value!r} is not one of {sorted(INITIAL_POSES)}")
            out[name] = value
        return cls(**out)


class KinematicDriverNode(Node):
    """Thin ROS wrapper of ``KinematicRobot``: parameters, publishers, subscription, timers."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter("use_sim_time").value:
            # A hardware-like driver is the source of time (wall clock): never wait for /clock.
            self.get_logger().warning("use_sim_time:=true ignored: this driver stamps with "
                                      "wall-clock time and publishes no /clock")
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.config = self._declare_parameters()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.robot = KinematicRobot(self.config.initial_pose, start=self._now())
        self._started = self.robot.time
        self.states_published = 0
        self._pub_joint = self.create_publisher(JointState, topics.JOINT_STATES, qos.SENSOR)
        self._pub_imu = self.create_publisher(Imu, topics.IMU, qos.SENSOR)
        self._pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.SENSOR)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DEFAULT)
        self.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, self._on_command,
                                 qos.COMMAND)
        # Each tick integrates the real elapsed time, so a late or dropped timer tick only
        # lowers the publish rate; it never changes the motion or the watchdog deadline.
        self.create_timer(1.0 / self.config.state_rate_hz, self._on_tick, clock=self._steady)
        self.create_timer(1.0 / self.config.diagnostics_rate_hz, self.publish_diagnostics,
                          clock=self._steady)
        self.get_logger().info(
            f"kinematic Go1 driver up: state {self.config.state_rate_hz:g} Hz (wall-clock "
            f"stamps, no /clock), initial pose {self.config.initial_pose}, motors in damping "
            f"until the first {topics.MOTOR_COMMAND}")

    def _declare_parameters(self) -> DriverConfig:
        values: dict[str, object] = {}
        for name, (doc, bounds) in DriverConfig.DOCS.items():
            default = getattr(DriverConfig, name)
            d = ParameterDescriptor(name=name, description=doc, read_only=True)
            if bounds is None:
                d.type = ParameterType.PARAMETER_STRING
                d.additional_constraints = "one of: " + ", ".join(sorted(INITIAL_POSES))
            else:
                d.type = ParameterType.PARAMETER_DOUBLE
                d.floating_point_range = [FloatingPointRange(
                    from_value=bounds[0], to_value=bounds[1], step=0.0)]
            try:
                values[name] = self.declare_parameter(name, default, d).value
            except Exception as exc:  # type or range rejected by rclpy
                raise ValueError(f"parameter {name}: {exc} ({doc})") from None
        return DriverConfig.from_values(values)

    def _now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ callbacks
    def _on_command(self, msg: Float64MultiArray) -> None:
        now = self._now()
        try:
            cmd = codec.decode_motor_command(msg)
        except ContractError as err:
            line = self.robot.on_rejected(topics.MOTOR_COMMAND, err, now)
            if line:
                self.get_logger().warning(
                    f"{line}. Build commands with petcat_msgs_py.ros.codec.encode_motor_command.")
            return
        except Exception as exc:  # a malformed message never takes the driver down
            line = self.robot.on_rejected(topics.MOTOR_COMMAND,
                                          ContractError(f"could not decode: {exc!r}"), now)
            if line:
                self.get_logger().error(line)
            return
        if self.robot.on_command(cmd, now):
            self.get_logger().info("watchdog: released by a valid command")

    def _on_tick(self) -> None:
        if self.robot.advance(self._now()):
            self.get_logger().warning(
                f"watchdog: no valid {topics.MOTOR_COMMAND} for "
                f"{robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms; damping (kp 0, kd {robot.DAMPING_KD:g})")
        stamp = self.get_clock().now().nanoseconds * 1e-9
        joint, imu, odom = codec.encode_robot_state(self.robot.state(stamp))
        self._pub_joint.publish(joint)
        self._pub_imu.publish(imu)
        self._pub_odom.publish(odom)
        self.states_published += 1

    def publish_diagnostics(self) -> None:
        level, message, values = self.robot.status()
        elapsed = self.robot.time - self._started
        values["state_rate_hz"] = self.config.state_rate_hz
        values["states_published"] = self.states_published
        values["measured_state_rate_hz"] = self.states_published / elapsed if elapsed else 0.0
        stamp = self.get_clock().now().nanoseconds * 1e-9
        self._pub_diag.publish(build_diagnostic_array(
            STATUS_NAME, stamp, level, message, values, self.robot.rejections,
            hardware_id=HARDWARE_ID))

    @property
    def finished(self) -> bool:
        d = self.config.duration
        return d > 0.0 and self._now() - self._started >= d


def main(args: list[str] | None = None) -> int:
    """Run the driver until its duration elapses or it is interrupted; exit status."""
    from rclpy.experimental import EventsExecutor

    from petcat_runtime.transport import use_loopback_transport

    use_loopback_transport()
    rclpy.init(args=args)
    node: KinematicDriverNode | None = None
    try:
        try:
            node = KinematicDriverNode()
        except ValueError as exc:
            print(f"{NODE_NAME}: bad parameter: {exc}", flush=True)
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.finished:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
