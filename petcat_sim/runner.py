"""The sim loop (no rclpy): clock modes, publish schedule, command intake, diagnostics.

``SimRunner`` drives a ``PhysicsCore`` and hands what is due to a ``SimSink`` (the ROS node,
or anything with the same three methods), so the pacing and scheduling logic is testable
and reusable without a ROS graph.

Clock modes (``SimConfig.clock_mode``):

* ``realtime`` -- ``run_realtime`` steps physics in its own loop (meant for a background
  thread), one physics step per ``PHYSICS_DT / real_time_factor`` of wall time, and
  publishes the state (with /clock) whenever a state period of sim time has passed. The
  loop sleeps to absolute deadlines, so late wake-ups are made up by the next steps; a
  lag of more than ``MAX_LAG`` is given up (counted as an overrun) instead of racing.
  Commands (``on_command``) only replace what the motors execute.
* ``lockstep`` -- each valid command advances exactly one control period (``SUBSTEPS``
  physics steps) and then publishes the state once. ``idle_tick`` republishes the current
  state every ``LOCKSTEP_IDLE_REPUBLISH`` seconds of wall time while no command arrives,
  so a controller that starts late still gets a state to answer.

The command watchdog lives in ``PhysicsCore`` and counts sim time. In lockstep sim time
only moves when a command arrives, and every command re-arms the watchdog, so it never
trips there; the watchdog is a realtime-mode (and real robot) safety net.

All methods are thread-safe: one lock guards the physics core and the counters.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from petcat_msgs_py import robot, topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.types import MotorCommand, RobotState
from petcat_runtime.params import ParameterTable, param
from petcat_runtime.realtime import realtime_priority_param
from petcat_sim.ball import ROLL_INTERVAL_S, BallRoller, BallRolls
from petcat_sim.physics import PhysicsCore

CLOCK_MODES = ("realtime", "lockstep")
SCENES = ("living_room", "flat")
INITIAL_POSES = ("home", "belly", "fallen")

#: Wall-time lag after which realtime pacing gives up catching up (and counts an overrun).
#: Shorter stalls (a busy shared CPU) are made up by stepping without sleeping.
MAX_LAG = 0.25
#: Lockstep: republish the current state this often (wall s) while no command arrives.
LOCKSTEP_IDLE_REPUBLISH = 0.2
#: Realtime factor below this fraction of the target is reported as WARN.
RTF_WARN_FRACTION = 0.9
#: Viewer refresh period (wall s) when a viewer is attached.
VIEWER_PERIOD = 1.0 / 60.0


@dataclass(frozen=True)
class SimConfig(ParameterTable):
    """Sim node parameters: one place for their names, defaults, docs and valid ranges."""

    node_name: ClassVar[str] = "petcat_sim"

    clock_mode: str = param(
        "realtime", "realtime: paced to the wall clock like hardware; lockstep: each motor "
        "command advances one 20 ms control period (deterministic)", choices=CLOCK_MODES)
    state_rate_hz: float = param(
        250.0, "rate (sim time) of /joint_states, /imu/data, /odom and /clock in realtime "
        "mode; 250 = every physics step (lockstep publishes once per command)",
        low=1.0, high=1.0 / robot.PHYSICS_DT)
    play_target_rate_hz: float = param(
        20.0, "rate (sim time) of /petcat/play_target, the ball position in odom",
        low=1.0, high=1.0 / robot.PHYSICS_DT)
    realtime_priority: int = realtime_priority_param()
    diagnostics_rate_hz: float = param(
        1.0, "rate (wall time) of /diagnostics", low=0.1, high=10.0)
    real_time_factor: float = param(
        1.0, "realtime mode: sim seconds per wall second the loop is paced to",
        low=0.05, high=20.0)
    seed: int = param(0, "random seed (fallen initial pose, ball rolls)", low=0, high=2**31 - 1)
    scene: str = param("living_room", "living_room (tagged entities + ball) or flat (floor)",
                       choices=SCENES)
    ball_roll_interval_s: float = param(
        ROLL_INTERVAL_S, "living_room: someone rolls the resting ball about this often "
        "(mean sim seconds of a Poisson process; half the rolls aimed at the robot), as in "
        "the brain's training; 0: the ball only moves when the robot bumps it",
        low=0.0, high=3600.0)
    initial_pose: str = param("home", "home (standing), belly (lying) or fallen (random, "
                              "seeded)", choices=INITIAL_POSES)
    duration: float = param(0.0, "stop after this many seconds of sim time (lockstep: also "
                            "after as many wall seconds without a command); 0 runs until "
                            "interrupted", low=0.0, high=1e7)
    viewer: bool = param(False, "open MuJoCo's passive viewer (needs a display)")
    wait_for_subscribers: int = param(
        0, "hold sim time at 0 until /joint_states has this many subscribers (at most 15 s "
        "of wall time; lockstep: motor commands are not executed until then), so recorders "
        "and cameras started alongside see the whole run; 0 starts at once", low=0, high=32)


class SimSink(Protocol):
    """Where the runner sends what is due (the sim node publishes it)."""

    def publish_state(self, state: RobotState) -> None:
        """/joint_states, /imu/data, /odom and /clock at ``state.stamp``."""

    def publish_play_target(self, position: np.ndarray, stamp: float) -> None:
        """/petcat/play_target: the ball centre in odom."""

    def publish_entities(self, stamp: float) -> None:
        """/petcat/entities (latched): after start and after every reset."""


class _Schedule:
    """Fires once per ``period`` of sim time (tolerant to float round-off)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.next = -math.inf

    def restart(self, t: float) -> None:
        self.next = t  # fire on the first check

    def due(self, t: float) -> bool:
        if t + 1e-9 < self.next:
            return False
        self.next += self.period
        if self.next <= t + 1e-9:  # fell behind (e.g. a reset moved time): realign
            self.next = t + self.period
        return True


@dataclass
class _RateWindow:
    wall: float
    sim: float


class SimRunner:
    """Physics core + publish schedule + command intake + diagnostics for one sim."""

    def __init__(
        self,
        config: SimConfig,
        sink: SimSink,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        log: Callable[[str], None] | None = None,
    ) -> None:
        """``log`` receives one line per watchdog engage/release (the node's warning)."""
        self.config = config
        self.sink = sink
        self._log = log
        self._clock = clock
        self._sleep = sleep
        self.lock = threading.Lock()
        self.core = PhysicsCore(scene=config.scene, seed=config.seed)
        self.rng = np.random.default_rng(config.seed)
        self.ball_roller = BallRoller(BallRolls(interval_s=config.ball_roll_interval_s),
                                      np.random.default_rng([config.seed, 7]))
        self._roll_schedule = _Schedule(robot.CONTROL_DT)
        self.rejections = RejectionCounter()
        self.commands_accepted = 0
        self.last_command_at: float | None = None  # sim time of the last valid command
        self.overruns = 0
        self.states_published = 0
        self.resets = 0
        self._state_schedule = _Schedule(1.0 / config.state_rate_hz)
        self._play_schedule = _Schedule(1.0 / config.play_target_rate_hz)
        self._last_publish_wall = -math.inf
        self._window: _RateWindow | None = None
        self._rtf_recent = 0.0
        self._viewer = None
        self._last_viewer_sync = -math.inf
        self._sim_start: float | None = None
        self._sim_before_reset = 0.0
        self._last_command_wall = self._clock()

    @property
    def lockstep(self) -> bool:
        return self.config.clock_mode == "lockstep"

    @property
    def sim_elapsed(self) -> float:
        """Sim seconds run since start, summed over resets (fallen-pose settling excluded)."""
        if self._sim_start is None:
            return 0.0
        return self._sim_before_reset + self.core.time - self._sim_start

    @property
    def wall_since_command(self) -> float:
        """Wall seconds since the last valid command (or since the first reset)."""
        return self._clock() - self._last_command_wall

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> RobotState:
        """Reset the robot to ``initial_pose`` and publish entities and the new state."""
        with self.lock:
            if self._sim_start is not None:  # the core's clock restarts at a reset
                self._sim_before_reset += self.core.time - self._sim_start
            pose = self.config.initial_pose
            if pose == "fallen":
                self.core.reset_fallen(self.rng)
            else:
                self.core.reset(pose)
            self.resets += 1
            t = self.core.time
            if self._sim_start is None:
                self._last_command_wall = self._clock()
            self._sim_start = t
            self._state_schedule.restart(t)
            self._play_schedule.restart(t)
            self._roll_schedule.restart(t)
            self._window = _RateWindow(self._clock(), t)
            state, ball = self._due_outputs()  # both schedules fire at a restart
        self.sink.publish_entities(t)
        self._publish(state, ball)
        return state

    def attach_viewer(self, viewer: object) -> None:
        """A ``mujoco.viewer`` handle (``sync()``, ``is_running()``) refreshed from the loop."""
        self._viewer = viewer

    @property
    def viewer_closed(self) -> bool:
        return self._viewer is not None and not self._viewer.is_running()

    # ------------------------------------------------------------------ schedule
    def _due_outputs(self, force_state: bool = False) -> tuple[RobotState | None,
                                                               np.ndarray | None]:
        """Under the lock: the state and ball position due now (None when not due)."""
        t = self.core.time
        state = None
        if force_state or self._state_schedule.due(t):
            state = self.core.state()
        ball = None
        if self.core.has_ball and self._play_schedule.due(t):
            ball = self.core.ball_position()
        return state, ball

    def _publish(self, state: RobotState | None, ball: np.ndarray | None) -> None:
        if state is not None:
            self.sink.publish_state(state)
            self.states_published += 1
            self._last_publish_wall = self._clock()
        if ball is not None:
            self.sink.publish_play_target(ball, self.core.time if state is None
                                          else state.stamp)

    def _roll_ball(self) -> None:
        """Under the lock, once per control period: the person may roll the ball."""
        self.ball_roller.tick(self.core, lambda: self.core.state().base.position[:2])

    def _sync_viewer(self) -> None:
        """Under the lock: copy the physics into the viewer at most every VIEWER_PERIOD."""
        now = self._clock()
        if self._viewer is not None and now - self._last_viewer_sync >= VIEWER_PERIOD:
            self._last_viewer_sync = now
            if self._viewer.is_running():
                self._viewer.sync()

    # ------------------------------------------------------------------ realtime
    def step_realtime(self) -> None:
        """One physics step and whatever publishing it makes due."""
        with self.lock:
            was_damping = self.core.damping_engaged
            self.core.step(1)
            tripped = self.core.damping_engaged and not was_damping
            if self._roll_schedule.due(self.core.time):
                self._roll_ball()
            state, ball = self._due_outputs()
            self._sync_viewer()
        self._publish(state, ball)
        if tripped and self._log is not None:
            self._log(f"watchdog: no valid {topics.MOTOR_COMMAND} for "
                      f"{robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms of sim time; damping (kp 0, kd "
                      f"{robot.DAMPING_KD:g}) since t={self.core.watchdog.engaged_at:.3f} s")

    def run_realtime(self, stop: threading.Event) -> None:
        """Step physics paced to the wall clock until ``stop`` is set (thread body)."""
        period = robot.PHYSICS_DT / self.config.real_time_factor
        deadline = self._clock()
        while not stop.is_set():
            self.step_realtime()
            deadline += period
            delay = deadline - self._clock()
            if delay > 0.0:
                self._sleep(delay)
            elif delay < -MAX_LAG:
                with self.lock:
                    self.overruns += 1
                deadline = self._clock()

    # ------------------------------------------------------------------ commands
    def on_command(self, cmd: MotorCommand) -> RobotState | None:
        """A validated command: realtime -> the motors run it from the next physics step;
        lockstep -> run it for one control period and publish the resulting state."""
        with self.lock:
            released = self.core.damping_engaged
            self.core.apply_command(cmd)
            if released and self._log is not None:
                self._log(f"watchdog: released at t={self.core.time:.3f} s by a valid command")
            self.commands_accepted += 1
            self.last_command_at = self.core.time
            self._last_command_wall = self._clock()
            if not self.lockstep:
                return None
            self.core.step(robot.SUBSTEPS)
            self._roll_ball()
            state, ball = self._due_outputs(force_state=True)
            self._sync_viewer()
        self._publish(state, ball)
        return state

    def on_rejected(self, topic: str, err: ContractError) -> str | None:
        """Count a rejected message; the warning to log now, or None while throttled."""
        with self.lock:
            if self.rejections.record_error(topic, err, self._clock()):
                return self.rejections.log_line(topic, err.reason)
        return None

    def idle_tick(self) -> bool:
        """Lockstep: republish the current state if none went out for a while. Returns
        whether it did."""
        if not self.lockstep or self._clock() - self._last_publish_wall < LOCKSTEP_IDLE_REPUBLISH:
            return False
        with self.lock:
            state = self.core.state()
        self._publish(state, None)
        return True

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[Level, str, dict[str, object], RejectionCounter]:
        """(level, message, values, rejection snapshot) for /diagnostics. Also advances the
        real-time-factor window, so call it once per diagnostics period."""
        now = self._clock()
        with self.lock:
            t = self.core.time
            wd = self.core.watchdog
            damping = self.core.damping_engaged
            if self._window is not None and now > self._window.wall:
                self._rtf_recent = (t - self._window.sim) / (now - self._window.wall)
            self._window = _RateWindow(now, t)
            values: dict[str, object] = {
                "clock_mode": self.config.clock_mode,
                "sim_time": t,
                "real_time_factor": self._rtf_recent,
                "real_time_factor_target": self.config.real_time_factor,
                "state_rate_hz": self.config.state_rate_hz,
                "commands_accepted": self.commands_accepted,
                "last_command_at": -1.0 if self.last_command_at is None else self.last_command_at,
                "watchdog_engaged": damping,
                "watchdog_trips": wd.trips,
                "watchdog_engaged_at": -1.0 if wd.engaged_at is None else wd.engaged_at,
                "watchdog_released_at": -1.0 if wd.released_at is None else wd.released_at,
                "states_published": self.states_published,
                "overruns": self.overruns,
                "resets": self.resets,
                "ball_rolls": self.ball_roller.count,
                "scene": self.config.scene,
            }
            rejections = self.rejections.snapshot()
        level, problems = Level.OK, []
        if damping:
            level = Level.WARN
            problems.append(
                f"watchdog: damping since t={wd.engaged_at:.3f} s, no valid "
                f"{topics.MOTOR_COMMAND} for {robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms of sim time"
            )
        target = self.config.real_time_factor
        if not self.lockstep and self._rtf_recent < RTF_WARN_FRACTION * target:
            level = Level.WARN
            problems.append(f"real-time factor {self._rtf_recent:.3f} below target {target:g} "
                            "(CPU overloaded?)")
        if problems:
            message = "; ".join(problems)
        else:
            message = f"{self.config.clock_mode}, {self.commands_accepted} commands accepted"
        if rejections.total:
            message += f"; {rejections.total} messages rejected"
        return level, message, values, rejections
