"""The skill executor's core (no rclpy): requests in, one MotorCommand per 50 Hz tick out.

A thin node feeds it what arrives on the graph and ticks it (on a 50 Hz timer, or on each
state message in lockstep mode)::

    core = SkillExecutorCore()
    core.request_skill(msg.data)          # /petcat/skill (UInt8; HOLD = keep going)
    core.set_goal(xy) / core.set_cmd_vel(v, now) / core.set_mode(mode)
    core.update_state(state, now)         # from /joint_states + /imu/data + /odom
    out = core.tick(now)                  # -> out.command, out.active_skill, out.error ...

What the core guarantees, tick by tick:

- **Fall recovery.** Projected gravity z > -0.5 dispatches ``get_up`` whatever was asked;
  once ``get_up`` reports upright and stable, control returns to the last requested skill
  (requests that arrive meanwhile are remembered, not obeyed).
- **HOLD** keeps the active skill; requesting the active skill again is a HOLD too.
- **Blending** on every switch (skills.blend): no joint-target jump above
  ``MAX_BLEND_STEP`` rad per tick, gains cross-faded.
- **Stale state.** No fresh robot state for ``STALE_STATE_TIMEOUT`` -> a damping command,
  active skill ``damping`` and ``out.error`` set; on fresh state the skill is re-activated
  from where the robot is, blended up from limp.
- **No brain, no walking.** Without a skill request, goal or /cmd_vel for
  ``decision_timeout`` (robot-state) seconds a requested ``walk`` gives way to ``stay`` until
  the next request, once it has arrived at its goal (or has none), and after three times as
  long in any case (an unreachable goal): a dead brain must not leave the robot walking.
- **Walk stops before it hands over.** Switching away from ``walk`` (to any skill but
  ``get_up``) first runs the walk policy at a zero command until the joints are still
  (``WIND_DOWN_JOINT_SPEED`` for ``WIND_DOWN_STILL_TICKS``; at most ``WIND_DOWN_MAX_TICKS``):
  the policy brings the swinging feet down and stops the trunk in about 0.3 s, so ``stay``,
  ``crouch`` and ``lie_belly`` start from a four-footed stance instead of freezing a
  mid-stride one (which fell: 13 of 16 falls in two 600 s lives came right after walk ->
  stay). A walk request during the wind-down resumes walking.
- **Collapsed, then asked to stand.** A ``stay`` or ``walk`` request while the legs are
  folded under the trunk, where no skill of this executor put them (the robot's watchdog
  damped it while the executor was down or the state stale), runs ``get_up`` first.
- **Missing policies.** Requesting ``walk`` or ``crouch`` without a verified
  ``models/walk.pt`` / ``models/crouch.pt`` warns once (naming the file and the fix) and
  holds ``stay``.
- **Inside a real Go1's range.** Every command's joint targets are clipped to
  ``robot.ENFORCE_LOWER/UPPER`` (the Unitree SDK's range where it is narrower than the
  contract's) before they leave; the skills are designed inside it, so a clip is a finding,
  counted as ``commands_clipped`` (and per joint) on /diagnostics.
- **Never a bad command.** Every command is a validated ``MotorCommand``; a skill that fails
  (e.g. a policy emitting NaN) is reported and replaced by ``stay``.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.errors import ContractError, NonFiniteError
from petcat_msgs_py.types import DAMPING_SKILL as DAMPING
from petcat_msgs_py.types import Mode, MotorCommand, RobotState, SkillId, as_vector
from petcat_runtime import manifest
from petcat_skills import fall, keyframes
from petcat_skills.params import DECISION_TIMEOUT, WALK_VELOCITY_SOURCES
from petcat_skills.policy import LoadedPolicy, PolicyFormatError, load_policy
from petcat_skills.skills import (
    Blender,
    GetUpSkill,
    LieBellySkill,
    PolicySkill,
    Skill,
    SkillContext,
    StaySkill,
    posture,
)
from petcat_skills.skills.policy_skill import GOAL_TOLERANCE
from petcat_skills.velocity_estimator import (
    EstimatorFormatError,
    VelocityEstimator,
    load_estimator,
)

#: No fresh robot state for this long (s) -> damping + error (same as the robot's watchdog).
STALE_STATE_TIMEOUT = robot.WATCHDOG_TIMEOUT
#: Model file of each learned skill under models/.
POLICY_FILES = {SkillId.WALK: "walk.pt", SkillId.CROUCH: "crouch.pt"}
EstimatorLoader = Callable[[], VelocityEstimator]
#: A walk still on its way to the goal gives way to stay after this many decision timeouts
#: (``petcat_skills.params.DECISION_TIMEOUT``, the executor's decision_timeout parameter).
WALK_TO_GOAL_FACTOR = 3.0
#: Thigh and calf joints all within this (rad) of BELLY_POSE: the legs are folded under a
#: trunk that lies on the floor (a damped collapse ends there; crouch stays above 0.3 rad).
FOLDED_TOLERANCE = 0.3
#: Wind-down after walk: every joint slower than this (rad/s) counts as still ...
WIND_DOWN_JOINT_SPEED = 0.5
#: ... for this many consecutive ticks (the policy's feet are then all on the floor) ...
WIND_DOWN_STILL_TICKS = 3
#: ... and the hand-over happens after this many ticks whatever the joints do (1 s).
WIND_DOWN_MAX_TICKS = 50
_STOP = np.zeros(3)
#: Skills that fold the legs on purpose: folded legs after them are no collapse.
_LOWERING = ("lie_belly", "crouch", "sit", "groom", "eat")
_THIGH_CALF = np.array([i % 3 != 0 for i in range(robot.NUM_JOINTS)])


def is_folded(state: RobotState) -> bool:
    """The legs are folded under the trunk, as in the belly pose."""
    error = np.abs(state.joints.position - robot.BELLY_POSE)[_THIGH_CALF]
    return bool(np.all(error < FOLDED_TOLERANCE))

PolicyLoader = Callable[[str], LoadedPolicy]


@dataclass
class ExecutorStats:
    """Counters for /diagnostics."""

    ticks: int = 0
    switches: int = 0
    falls_detected: int = 0
    recoveries: int = 0
    stale_ticks: int = 0
    stale_episodes: int = 0
    rejected_requests: int = 0
    rejected_states: int = 0
    skill_failures: int = 0
    decision_timeouts: int = 0
    collapse_get_ups: int = 0
    commands_clipped: int = 0
    clipped_joints: dict[str, int] = field(default_factory=dict)
    wind_downs: int = 0
    wind_down_timeouts: int = 0
    policy_missing: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class ExecutorOutput:
    """What one tick produced: the command to send and what to report."""

    command: MotorCommand
    active_skill: str
    requested_skill: str
    switched: bool = False
    #: set while the core is in its damping safe state (stale robot state)
    error: str | None = None
    #: one-off problems to log (policy not installed, a skill failure)
    warnings: tuple[str, ...] = ()


class SkillExecutorCore:
    """Skill selection, fall recovery, blending and the stale-state safe mode."""

    def __init__(
        self,
        models_dir: pathlib.Path = manifest.MODELS_DIR,
        policy_loader: PolicyLoader | None = None,
        stale_timeout: float = STALE_STATE_TIMEOUT,
        initial_skill: SkillId = SkillId.STAY,
        get_up_frames: keyframes.GetUpKeyframes = keyframes.GET_UP,
        decision_timeout: float = DECISION_TIMEOUT,
        walk_velocity: str = "estimator",
        estimator_loader: EstimatorLoader | None = None,
    ) -> None:
        if walk_velocity not in WALK_VELOCITY_SOURCES:
            raise ValueError(f"walk_velocity is {walk_velocity!r}, expected one of "
                             f"{WALK_VELOCITY_SOURCES}")
        self.models_dir = pathlib.Path(models_dir)
        self.walk_velocity = walk_velocity
        self._load_estimator = estimator_loader or (
            lambda: load_estimator(models_dir=self.models_dir))
        #: updated every tick from the robot state (so its history is warm when walk starts)
        self.velocity_estimator: VelocityEstimator | None = None
        self._estimator_stamp: float | None = None
        self._load = policy_loader or (lambda name: load_policy(name, self.models_dir))
        self.stale_timeout = float(stale_timeout)
        self.decision_timeout = float(decision_timeout)
        self.stats = ExecutorStats()
        self.blender = Blender()
        self.stay = StaySkill()
        self.get_up = GetUpSkill(get_up_frames)
        self._skills: dict[SkillId, Skill] = {
            SkillId.STAY: self.stay,
            SkillId.LIE_BELLY: LieBellySkill(),
            SkillId.SIT: posture.sit(),
            SkillId.GROOM: posture.groom(),
            SkillId.EAT: posture.eat(),
        }
        self._policy_tried: set[SkillId] = set()
        self.requested = SkillId.STAY if initial_skill == SkillId.HOLD else initial_skill
        self.active: Skill | None = None
        self.goal_xy: np.ndarray | None = None
        self.cmd_vel: np.ndarray | None = None
        self._cmd_vel_at = -np.inf
        self.mode = Mode.OBSERVING
        self.state: RobotState | None = None
        self._state_at = -np.inf
        self._stale = False
        self._force_get_up = False
        self._warnings: list[str] = []
        self._requested_at: float | None = None  # robot-state time of the last request
        self._walk_timed_out = False
        self._lowered_by_skill = False  # a skill here (lie_belly, crouch) lowered the trunk
        self._wind_down_ticks: int | None = None  # ticks into a walk wind-down, if any
        self._still_ticks = 0

    # ------------------------------------------------------------------ inputs
    def request_skill(self, value: int | SkillId) -> SkillId:
        """A brain decision. HOLD keeps the active skill. Raises UnknownIdError (counted)."""
        try:
            skill = SkillId.parse(value)
        except ContractError:
            self.stats.rejected_requests += 1
            raise
        self._note_request()
        if skill != SkillId.HOLD:
            self.requested = skill
        if skill in (SkillId.STAY, SkillId.WALK):
            self.get_up_if_collapsed()
        return skill

    def get_up_if_collapsed(self, tilted_counts: bool = False) -> bool:
        """Run ``get_up`` first if the legs are folded under the trunk (with
        ``tilted_counts``, or the trunk is not upright) where no skill here put them: the
        robot's watchdog damped it while no executor ran or the state was stale. True if
        so (counted as ``collapse_get_ups``)."""
        state = self.state
        if state is None or self._lowered_by_skill or self.active is self.get_up:
            return False
        if not (is_folded(state) or (tilted_counts and not fall.is_upright(state))):
            return False
        self.stats.collapse_get_ups += 1
        self._force_get_up = True
        return True

    def _note_request(self) -> None:
        self._requested_at = None if self.state is None else self.state.stamp
        self._walk_timed_out = False

    def recover(self) -> None:
        """Run ``get_up`` from the next tick on, fallen or not (a tangled belly-down robot is
        not "fallen" by the tilt test), then return to the requested skill."""
        self._force_get_up = True

    def set_goal(self, xy: object) -> None:
        """Where ``walk`` should go (odom x, y). Raises a ContractError on bad input."""
        try:
            self.goal_xy = as_vector(xy, 2, "goal")
        except ContractError:
            self.stats.rejected_requests += 1
            raise
        self._note_request()

    def set_cmd_vel(self, velocity: object, now: float) -> None:
        """Manual (vx, vy, wz) for ``walk``; overrides the goal while fresh."""
        try:
            self.cmd_vel = as_vector(velocity, 3, "cmd_vel")
        except ContractError:
            self.stats.rejected_requests += 1
            raise
        self._cmd_vel_at = float(now)
        self._note_request()

    def set_mode(self, mode: Mode | str) -> None:
        try:
            self.mode = Mode.parse(mode.value if isinstance(mode, Mode) else mode)
        except ContractError:
            self.stats.rejected_requests += 1
            raise

    def update_state(self, state: RobotState, now: float) -> None:
        """The newest robot state, received at ``now``. Non-finite states are rejected."""
        for what, values in (
            ("joint position", state.joints.position),
            ("joint velocity", state.joints.velocity),
            ("joint effort", state.joints.effort),
            ("imu orientation", state.imu.orientation),
            ("imu angular velocity", state.imu.angular_velocity),
        ):
            if not np.isfinite(values).all():
                self.stats.rejected_states += 1
                raise NonFiniteError(f"robot state {what} is not finite; state ignored")
        self.state = state
        self._state_at = float(now)

    def diagnostics(self) -> dict[str, str]:
        """Key/values for a /diagnostics status (the node adds level and message)."""
        st = self.stats
        values = {
            "active_skill": self.active_name,
            "requested_skill": self.requested.skill_name,
            "mode": self.mode.value,
            "ticks": str(st.ticks),
            "switches": str(st.switches),
            "falls_detected": str(st.falls_detected),
            "recoveries": str(st.recoveries),
            "stale_state_ticks": str(st.stale_ticks),
            "stale_state_episodes": str(st.stale_episodes),
            "rejected_requests": str(st.rejected_requests),
            "rejected_states": str(st.rejected_states),
            "skill_failures": str(st.skill_failures),
            "decision_timeouts": str(st.decision_timeouts),
            "collapse_get_ups": str(st.collapse_get_ups),
            "commands_clipped": str(st.commands_clipped),
            "wind_downs": str(st.wind_downs),
            "wind_down_timeouts": str(st.wind_down_timeouts),
        }
        for joint, n in st.clipped_joints.items():
            values[f"clipped.{joint}"] = str(n)
        for skill, why in st.policy_missing.items():
            values[f"policy_missing.{skill}"] = why
        return values

    # ------------------------------------------------------------------ helpers
    @property
    def active_name(self) -> str:
        return DAMPING if self.active is None or self._stale else self.active.name

    def _context(self, now: float) -> SkillContext:
        # read (and so inferred) only for the skill that observes it
        velocity = (None if self.velocity_estimator is None
                    or self.active is None or not self.active.estimated_velocity
                    else self.velocity_estimator.velocity)
        if self._wind_down_ticks is not None:  # walk winding down: stand still, no goal
            return SkillContext(now=now, cmd_vel=_STOP, cmd_vel_age=0.0, mode=self.mode,
                                imu_velocity=velocity)
        return SkillContext(
            now=now,
            goal_xy=self.goal_xy,
            cmd_vel=self.cmd_vel,
            cmd_vel_age=now - self._cmd_vel_at,
            mode=self.mode,
            imu_velocity=velocity,
        )

    def _estimate_velocity(self, state: RobotState) -> None:
        """One estimator update per new robot state, at most one per tick (the estimator
        was trained on one frame per control period)."""
        if self.velocity_estimator is None or state.stamp == self._estimator_stamp:
            return
        self._estimator_stamp = state.stamp
        self.velocity_estimator.update(state)

    def _ensure_estimator(self) -> None:
        """Load the velocity estimator with walk; without a verified one, walk on odometry
        (one warning, and ``velocity_estimator_missing`` on /diagnostics)."""
        if self.walk_velocity != "estimator" or self.velocity_estimator is not None \
                or "velocity_estimator" in self.stats.policy_missing:
            return
        try:
            self.velocity_estimator = self._load_estimator()
        except (manifest.ModelIntegrityError, EstimatorFormatError, ValueError, TypeError,
                OSError, RuntimeError) as exc:
            self.stats.policy_missing["velocity_estimator"] = str(exc)
            self._warnings.append(
                f"velocity estimator not installed ({exc}): walk observes the odometry "
                f"twist instead, which a real Go1 does not measure; rebuild it with "
                f"python scripts/train_velocity_estimator.py")

    def preload_policies(self) -> list[str]:
        """Load every learned skill now (torch start-up takes seconds: doing it on the first
        request would stall the 50 Hz loop long enough for the robot's watchdog to damp).
        A missing or broken model is not reported here but when its skill is requested, as
        without preloading. Returns the names of the learned skills now available."""
        for skill, name in POLICY_FILES.items():
            if skill in self._skills:
                continue
            try:
                policy = self._load(name)
            except (manifest.ModelIntegrityError, PolicyFormatError, ValueError, TypeError,
                    OSError, RuntimeError):
                continue
            self._skills[skill] = self._make_policy_skill(skill, policy)
        return [s.skill_name for s in POLICY_FILES if s in self._skills]

    def _policy_skill(self, skill: SkillId) -> Skill | None:
        """The learned skill if its model verifies; None (and one warning) otherwise."""
        if skill in self._skills:
            return self._skills[skill]
        if skill in self._policy_tried:
            return None
        self._policy_tried.add(skill)
        name = POLICY_FILES[skill]
        try:
            policy = self._load(name)
        except (manifest.ModelIntegrityError, PolicyFormatError, ValueError, TypeError,
                OSError, RuntimeError) as exc:
            # Integrity and format errors are the expected ones; anything else a broken
            # file can raise while loading must not take the executor down either.
            self.stats.policy_missing[skill.skill_name] = str(exc)
            self._warnings.append(
                f"policy not installed: {skill.skill_name} needs a verified models/{name} "
                f"({exc}); holding stay instead"
            )
            return None
        self._skills[skill] = self._make_policy_skill(skill, policy)
        return self._skills[skill]

    def _make_policy_skill(self, skill: SkillId, policy: LoadedPolicy) -> PolicySkill:
        if skill != SkillId.WALK:
            return PolicySkill(skill.skill_name, policy)
        self._ensure_estimator()
        return PolicySkill(skill.skill_name, policy,
                           estimated_velocity=self.walk_velocity == "estimator")

    def _resolve(self, skill: SkillId) -> Skill:
        """The skill that serves a request (stay when a learned one is unavailable)."""
        if skill in POLICY_FILES:
            return self._policy_skill(skill) or self.stay
        return self._skills.get(skill, self.stay)

    def _switch(self, skill: Skill, state: RobotState) -> None:
        self._wind_down_ticks = None
        self.blender.start(state.joints.position, state.joints.effort)
        skill.activate(state)
        self.active = skill
        self.stats.switches += 1
        if skill.name in _LOWERING:
            self._lowered_by_skill = True

    def _walk_allowed(self, state: RobotState) -> bool:
        """False once no request came for ``decision_timeout`` s of robot time."""
        if self.decision_timeout <= 0.0:
            return True
        if self._requested_at is None or state.stamp < self._requested_at:
            self._requested_at = state.stamp  # the first state, or a sim reset
        idle = state.stamp - self._requested_at
        if idle <= self.decision_timeout:
            return True
        arrived = self.goal_xy is None or float(
            np.hypot(*(self.goal_xy - state.base.position[:2]))) < GOAL_TOLERANCE
        if not arrived and idle <= WALK_TO_GOAL_FACTOR * self.decision_timeout:
            return True
        if not self._walk_timed_out:
            self._walk_timed_out = True
            self.stats.decision_timeouts += 1
            where = "at its goal" if arrived else "still short of its goal"
            self._warnings.append(
                f"no skill request, goal or /cmd_vel for {idle:.1f} s of robot time (is the "
                f"brain running?): walk, {where}, gives way to stay until the next request")
        return False

    def _output(self, command: MotorCommand, switched: bool,
                error: str | None = None) -> ExecutorOutput:
        warnings, self._warnings = tuple(self._warnings), []
        return ExecutorOutput(
            command=command,
            active_skill=self.active_name,
            requested_skill=self.requested.skill_name,
            switched=switched,
            error=error,
            warnings=warnings,
        )

    # ------------------------------------------------------------------ the tick
    def tick(self, now: float) -> ExecutorOutput:
        """One 50 Hz control period at time ``now`` (same clock as ``update_state``)."""
        self.stats.ticks += 1
        state = self.state
        age = now - self._state_at
        # Same edge as the robot's watchdog: stale once ``stale_timeout`` has fully passed.
        if state is None or age >= self.stale_timeout - 1e-9:
            return self._damping(now, age)
        before = self.active_name
        if self._stale:
            self._stale = False
            # Re-activate from where the robot is now; a recovery that was cut off resumes.
            self._force_get_up = self._force_get_up or self.active is self.get_up
            self.active = None
            if self.velocity_estimator is not None:
                self.velocity_estimator.reset()  # its history is from before the gap
        self._estimate_velocity(state)
        self._select(state)
        if (self._lowered_by_skill and self.active.name not in _LOWERING
                and not is_folded(state)):
            # Up again (walk and get_up stand from lying): a later fold is not this skill's.
            self._lowered_by_skill = False
        try:
            cmd = self.active.step(state, self._context(now))
        except (ContractError, RuntimeError, ValueError) as exc:
            # A learned skill that fails (NaN action, torch error) is disabled until restart,
            # so the request resolves to stay instead of failing again every tick.
            self.stats.skill_failures += 1
            failed = self.active
            for sid, skill in list(self._skills.items()):
                if skill is failed and sid in POLICY_FILES:
                    del self._skills[sid]
                    self.stats.policy_missing[failed.name] = f"disabled after failure: {exc}"
            self._warnings.append(f"skill {failed.name} failed ({exc}); switching to stay")
            self._switch(self.stay, state)
            cmd = self.stay.step(state, self._context(now))
        out = self._inside_go1_range(self.blender.apply(cmd))
        self.blender.last = out
        return self._output(out, switched=self.active_name != before)

    def _inside_go1_range(self, cmd: MotorCommand) -> MotorCommand:
        """``cmd`` with its joint targets clipped to the range a real Go1 may be sent."""
        q = np.minimum(np.maximum(cmd.q, robot.ENFORCE_LOWER), robot.ENFORCE_UPPER)
        # (the blender's gain-weighted mix can land 1e-16 past a limit: not worth a count)
        changed = robot.stiff_targets_outside_enforce_range(cmd.q, cmd.kp)
        if not changed.any():
            return cmd if (q == cmd.q).all() else cmd.with_q(q)
        self.stats.commands_clipped += 1
        for i in np.flatnonzero(changed):
            name = robot.JOINT_NAMES[i]
            self.stats.clipped_joints[name] = self.stats.clipped_joints.get(name, 0) + 1
        return cmd.with_q(q)

    def _select(self, state: RobotState) -> None:
        """Fall detection first, then the requested skill."""
        if self.active is not self.get_up and (fall.is_fallen(state) or self._force_get_up):
            self.stats.falls_detected += int(fall.is_fallen(state))
            self._force_get_up = False
            self._switch(self.get_up, state)
            return
        if self.active is self.get_up:
            if not self.get_up.done:
                return
            self.stats.recoveries += 1
            self._requested_at = state.stamp  # the brain does not decide during get_up
        requested = self.requested
        if requested == SkillId.WALK and not self._walk_allowed(state):
            requested = SkillId.STAY
        wanted = self._resolve(requested)
        if wanted is self.active:
            self._wind_down_ticks = None  # walk asked for again while winding down
        elif self._winding_down(state):
            return
        else:
            self._switch(wanted, state)

    def _winding_down(self, state: RobotState) -> bool:
        """True while a walk that is being left should keep running (at a zero command)."""
        if self.active is None or self.active.name != SkillId.WALK.skill_name:
            return False
        if self._wind_down_ticks is None:
            self._wind_down_ticks, self._still_ticks = 0, 0
            self.stats.wind_downs += 1
        still = bool(np.max(np.abs(state.joints.velocity)) < WIND_DOWN_JOINT_SPEED)
        self._still_ticks = self._still_ticks + 1 if still else 0
        if self._still_ticks >= WIND_DOWN_STILL_TICKS:
            return False
        if self._wind_down_ticks >= WIND_DOWN_MAX_TICKS:
            self.stats.wind_down_timeouts += 1
            return False
        self._wind_down_ticks += 1
        return True

    def _damping(self, now: float, age: float) -> ExecutorOutput:
        self.stats.stale_ticks += 1
        entering = not self._stale
        if entering:
            self.stats.stale_episodes += 1
            self._lowered_by_skill = False  # under damping the robot sinks on its own
        self._stale = True
        q = self.state.joints.position if self.state is not None else None
        if self.state is None:
            why = "no robot state received yet"
        else:
            why = f"no fresh robot state for {age * 1000:.0f} ms (limit " \
                  f"{self.stale_timeout * 1000:.0f} ms)"
        error = f"{why}: sending damping; check the robot driver / sim and /joint_states"
        cmd = MotorCommand.damping(q=q)
        if q is not None:
            cmd = cmd.with_q(np.clip(q, robot.ENFORCE_LOWER, robot.ENFORCE_UPPER))
        self.blender.record(cmd)
        return self._output(cmd, switched=entering, error=error)
