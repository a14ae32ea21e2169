"""The MuJoCo sim as a ROS 2 node: the robot side of the contract (docs/contract.md).

Publishes /joint_states, /imu/data, /odom (sensor QoS) and /clock at ``state_rate_hz``,
/petcat/play_target (the ball in odom) at ``play_target_rate_hz``, the latched
/petcat/entities, and /diagnostics; runs whatever arrives on /petcat/motor_command. All
stamps are sim time. The loop logic lives in ``petcat_sim.runner.SimRunner`` (no rclpy);
this node wires it to topics and parameters.

``realtime``: physics runs in a paced background thread (rclpy timers drop ticks at 250 Hz)
while the executor serves the command subscription in the main thread. ``lockstep``: each
valid command advances exactly one 20 ms control period inside the subscription callback;
sim time (and so the 100 ms command watchdog) only moves on commands.

Run it with ``python -m petcat_sim --ros-args -p clock_mode:=lockstep`` or
``python bringup/run_sim.py --clock lockstep``.
"""

from __future__ import annotations

import array
import os
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from petcat_msgs_py import robot, topics
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import qos
from petcat_msgs_py.ros.codec import decode_motor_command
from petcat_msgs_py.ros.diagnostics import build_diagnostic_array
from petcat_msgs_py.ros.entities import encode_entities
from petcat_msgs_py.types import RobotState
from petcat_runtime.params import ConfigError
from petcat_runtime.realtime import apply_realtime_priority
from petcat_runtime.ros_node import run_node
from petcat_runtime.ros_params import declare_parameters, log_scheduling
from petcat_sim import scene as scene_mod
from petcat_sim.runner import SimConfig, SimRunner

NODE_NAME = SimConfig.node_name
HARDWARE_ID = "go1_mujoco"


def _split_stamp(t: float) -> tuple[int, int]:
    ns = int(round(max(0.0, t) * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def _array_view(msg: object, field: str, n: int) -> np.ndarray:
    """Give ``msg.field`` n zeros and return a numpy view onto the message's own float64
    array.array (the setter copies, so the view is taken after assignment): filling the
    message is then one vectorised copy, and rclpy serialises the array without conversion."""
    setattr(msg, field, array.array("d", bytes(8 * n)))
    return np.frombuffer(getattr(msg, field), dtype=np.float64)


class StateMessages:
    """Reused /joint_states, /imu/data, /odom and /clock messages filled in place.

    Equivalent to ``petcat_msgs_py.ros.codec.encode_robot_state`` (tests check it decodes back
    with the codec) but allocation-free: at 250 Hz x 4 topics the codec's per-message
    construction and list conversion cost a noticeable share of a core in Python.
    """

    def __init__(self) -> None:
        n = robot.NUM_JOINTS
        self.joint = JointState()
        self.joint.header.frame_id = topics.BASE_FRAME
        self.joint.name = list(robot.JOINT_NAMES)
        self._q = _array_view(self.joint, "position", n)
        self._dq = _array_view(self.joint, "velocity", n)
        self._tau = _array_view(self.joint, "effort", n)
        self.imu = Imu()
        self.imu.header.frame_id = topics.IMU_FRAME
        self.odom = Odometry()
        self.odom.header.frame_id = topics.ODOM_FRAME
        self.odom.child_frame_id = topics.BASE_FRAME
        self.clock = Clock()
        self._stamps = (self.joint.header.stamp, self.imu.header.stamp,
                        self.odom.header.stamp, self.clock.clock)

    def fill(self, state: RobotState) -> None:
        sec, nanosec = _split_stamp(state.stamp)
        for stamp in self._stamps:
            stamp.sec = sec
            stamp.nanosec = nanosec
        self._q[:] = state.joints.position
        self._dq[:] = state.joints.velocity
        self._tau[:] = state.joints.effort
        imu = self.imu
        w, x, y, z = state.imu.orientation.tolist()
        o = imu.orientation
        o.w, o.x, o.y, o.z = w, x, y, z
        g = imu.angular_velocity
        g.x, g.y, g.z = state.imu.angular_velocity.tolist()
        a = imu.linear_acceleration
        a.x, a.y, a.z = state.imu.linear_acceleration.tolist()
        pose, twist = self.odom.pose.pose, self.odom.twist.twist
        p = pose.position
        p.x, p.y, p.z = state.base.position.tolist()
        w, x, y, z = state.base.orientation.tolist()
        o = pose.orientation
        o.w, o.x, o.y, o.z = w, x, y, z
        v = twist.linear
        v.x, v.y, v.z = state.base.linear_velocity.tolist()
        v = twist.angular
        v.x, v.y, v.z = state.base.angular_velocity.tolist()


#: Wall seconds the sim holds time at 0 at most for ``wait_for_subscribers``.
SUBSCRIBER_WAIT_LIMIT = 15.0


class SimNode(Node):
    """Thin ROS wrapper of ``SimRunner``: parameters, publishers, subscription, timers."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter("use_sim_time").value:
            # The sim is the clock: its own timers (diagnostics, lockstep idle republish) must
            # run on wall time, or a lockstep sim waiting for its first command never ticks.
            self.get_logger().warning("use_sim_time:=true ignored: the sim publishes /clock")
            self.set_parameters([Parameter("use_sim_time", value=False)])
        self.config = declare_parameters(self, SimConfig)
        self._messages = StateMessages()
        self._publish_lock = threading.Lock()
        self._play = PointStamped()
        self._play.header.frame_id = topics.ODOM_FRAME
        self._pub_joint = self.create_publisher(JointState, topics.JOINT_STATES, qos.SENSOR)
        self._pub_imu = self.create_publisher(Imu, topics.IMU, qos.SENSOR)
        self._pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.SENSOR)
        self._pub_clock = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self._pub_play = self.create_publisher(PointStamped, topics.PLAY_TARGET, qos.SENSOR)
        self._pub_entities = self.create_publisher(MarkerArray, topics.ENTITIES, qos.LATCHED)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DEFAULT)
        self.runner = SimRunner(self.config, sink=self, log=self.get_logger().warning)
        self.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, self._on_command,
                                 qos.COMMAND)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(1.0 / self.config.diagnostics_rate_hz, self.publish_diagnostics)
        if self.runner.lockstep:
            self.create_timer(0.05, self.runner.idle_tick)
        # before the physics thread starts, so that it inherits the policy
        self.scheduling = log_scheduling(
            self, apply_realtime_priority(self.config.realtime_priority))

        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._started_at: float | None = None
        self._holding = self.config.wait_for_subscribers > 0

    # ------------------------------------------------------------------ lifecycle
    def start(self, viewer: object | None = None) -> None:
        """Reset to the initial pose (publishing entities and the first state) and, in
        realtime mode, start the physics thread."""
        if viewer is not None:
            self.runner.attach_viewer(viewer)
        self.runner.reset()
        self._started_at = time.monotonic()
        if not self.runner.lockstep:
            self._thread = threading.Thread(target=self._physics_thread, name="physics",
                                            daemon=True)
            self._thread.start()
        c = self.config
        if self.runner.lockstep:
            timing = (f"one {robot.CONTROL_DT * 1e3:.0f} ms control period per "
                      f"{topics.MOTOR_COMMAND}; state republished while idle")
        else:
            timing = f"state {c.state_rate_hz:g} Hz, real-time factor {c.real_time_factor:g}"
        self.get_logger().info(f"{c.clock_mode} sim of scene {c.scene!r} started ({timing}, "
                               f"initial pose {c.initial_pose})")

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + SUBSCRIBER_WAIT_LIMIT
        while self._still_holding() and not self._stop.is_set():
            time.sleep(max(0.0, min(0.01, deadline - time.monotonic())))

    def _still_holding(self) -> bool:
        """Whether sim time still waits for ``wait_for_subscribers`` (False once they are
        there or the limit has passed, with a warning then)."""
        if not self._holding:
            return False
        wanted, have = self.config.wait_for_subscribers, self._pub_joint.get_subscription_count()
        waited = time.monotonic() - (self._started_at or time.monotonic())
        if have >= wanted or waited >= SUBSCRIBER_WAIT_LIMIT:
            self._holding = False
            if have < wanted:
                self.get_logger().warning(
                    f"starting with {have} of {wanted} /joint_states subscribers after "
                    f"{SUBSCRIBER_WAIT_LIMIT:g} s (wait_for_subscribers)")
        return self._holding

    def _physics_thread(self) -> None:
        try:
            self._wait_for_subscribers()
            self.runner.run_realtime(self._stop)
        except Exception as exc:  # a dead physics thread must not leave a silent node
            self.get_logger().fatal(f"physics loop died: {exc!r}; stopping the sim")
            self._stop.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    @property
    def finished(self) -> bool:
        """Duration elapsed, physics thread dead, or the viewer window closed."""
        if self._stop.is_set() or self.runner.viewer_closed:
            return True
        duration = self.config.duration
        if duration <= 0.0 or self._started_at is None:
            return False
        if self.runner.sim_elapsed >= duration:
            return True
        # Lockstep time only moves on commands: without a controller, give up after as long
        # in wall time, so a forgotten lockstep sim does not run forever.
        return self.runner.lockstep and self.runner.wall_since_command >= duration

    # ------------------------------------------------------------------ SimSink
    # The physics thread publishes, and so does a reset from the service callback: the
    # reused messages are filled and sent under one lock so neither sees the other's half.
    def publish_state(self, state: RobotState) -> None:
        with self._publish_lock:
            m = self._messages
            m.fill(state)
            self._pub_joint.publish(m.joint)
            self._pub_imu.publish(m.imu)
            self._pub_odom.publish(m.odom)
            self._pub_clock.publish(m.clock)

    def publish_play_target(self, position: np.ndarray, stamp: float) -> None:
        with self._publish_lock:
            msg = self._play
            msg.header.stamp.sec, msg.header.stamp.nanosec = _split_stamp(stamp)
            p = msg.point
            p.x, p.y, p.z = position.tolist()
            self._pub_play.publish(msg)

    def publish_entities(self, stamp: float) -> None:
        entities = scene_mod.ENTITIES if self.config.scene == "living_room" else ()
        self._pub_entities.publish(encode_entities(entities, stamp))

    # ------------------------------------------------------------------ callbacks
    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            cmd = decode_motor_command(msg)
        except ContractError as err:
            line = self.runner.on_rejected(topics.MOTOR_COMMAND, err)
            if line:
                self.get_logger().warning(
                    f"{line}. Build commands with petcat_msgs_py.ros.codec.encode_motor_command.")
            return
        except Exception as exc:  # never let a malformed message take the node down
            err = ContractError(f"could not decode: {exc!r}")
            line = self.runner.on_rejected(topics.MOTOR_COMMAND, err)
            if line:
                self.get_logger().error(line)
            return
        if self.runner.lockstep and self._still_holding():
            return  # a lockstep sim's time moves with commands: held, it stays at t = 0
        self.runner.on_command(cmd)

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        state = self.runner.reset()
        response.success = True
        response.message = f"reset to {self.config.initial_pose} at t={state.stamp:.3f} s"
        return response

    def publish_diagnostics(self) -> None:
        level, message, values, rejections = self.runner.status()
        values["scheduling"] = self.scheduling.summary
        msg = build_diagnostic_array(f"{NODE_NAME}: sim", float(values["sim_time"]), level,
                                     message, values, rejections, hardware_id=HARDWARE_ID)
        self._pub_diag.publish(msg)


def _open_viewer(node: SimNode) -> object:
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ConfigError("viewer:=true needs a display, but DISPLAY is unset; run headless "
                          "(the default) or grab frames with petcat_sim.render.FrameGrabber")
    import glfw
    import mujoco.viewer

    if not glfw.init():  # else the viewer prints an error and exits the whole process
        raise ConfigError(f"viewer:=true, but no window can be opened on display "
                          f"{os.environ.get('DISPLAY')!r}; check DISPLAY or run headless")
    core = node.runner.core
    return mujoco.viewer.launch_passive(core.model, core.data)


def main(args: list[str] | None = None) -> int:
    """Run the sim node until its duration elapses or SIGINT / SIGTERM; exit status (2 for a
    bad parameter). A signal ends the spin loop; the physics thread is stopped after it."""
    viewers: list[object] = []

    def start(node: SimNode) -> None:
        if node.config.viewer:
            viewers.append(_open_viewer(node))
        node.start(viewers[0] if viewers else None)

    def stop(node: SimNode, _signal_name: str | None) -> None:
        node.stop()
        for viewer in viewers:
            viewer.close()

    return run_node("petcat_sim", SimNode, args, start=start,
                    finished=lambda node: node.finished, stop=stop)
