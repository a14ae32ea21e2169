"""When the brain may decide, on what, and what it reports (no rclpy).

``BrainRunner`` wraps a ``BrainCore`` for both of its drivers, the brain node and the
training env (``petcat_brain.env``), so they share one implementation of:

- **may I decide now**: not while the executor's active skill is ``get_up`` or the trunk is
  fallen, not without fresh odometry, not while the policy or the installed-skill check is
  still loading (``waiting``);
- **time in skill**: seconds since the executor's active skill last changed (from the start
  until the first report);
- **mode changes**: every change goes to the sink at once (the latched /petcat/mode), and a
  change that hard-blocks the running skill also sends ``stay`` at once, not at the next
  decision (a get_up in between would otherwise return to the blocked walk);
- **a clock that starts late**: before sim time is valid the node clock reads 0; the core
  starts there and is re-anchored, without elapsed time, once the clock moves;
- counts, the decision history and the /diagnostics status.
"""

from __future__ import annotations

import collections
import math
import threading
from collections.abc import Callable
from typing import Protocol

import numpy as np

from petcat_brain.brain_core import BrainCore, Decision
from petcat_brain.observation import ObservationInputs
from petcat_msgs_py import topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.types import BRAIN_SKILLS, MOOD_LABELS, BaseSample, Mode, SkillId
from petcat_msgs_py.types import GET_UP_SKILL as GET_UP
from petcat_runtime import manifest
from petcat_runtime.log import Log, Throttle

#: A play target not heard from for this long is no longer seen.
PLAY_TARGET_TIMEOUT_S = 1.0
#: A person not heard from for this long is gone (a tracker publishes while it sees them).
PERSON_TIMEOUT_S = 2.0
#: Odometry / IMU older than this is not used: the brain waits for fresh data.
STATE_TIMEOUT_S = 2.0
#: Sampled periods and decision times kept for inspection (tests, dashboards).
HISTORY = 1000
#: Repeated lines of one kind (waiting for odometry, a failed decision): one every this (s).
LOG_PERIOD = 5.0
#: What a decision waits for (``BrainRunner.waiting``), as counted on /diagnostics.
WAIT_GET_UP, WAIT_ODOMETRY, WAIT_MODELS = "skipped_get_up", "waiting_for_odom", \
    "waiting_for_models"


class BrainSink(Protocol):
    """Where decisions go (the node's publishers, or the env's in-process executor)."""

    def send_decision(self, decision: Decision) -> None:
        """The goal, then the skill."""

    def send_skill(self, skill: SkillId) -> None:
        """A skill alone (the stop a mode change sends)."""

    def send_mode(self, mode: Mode) -> None:
        """The new mode (latched)."""


class BrainRunner:
    """A ``BrainCore`` with its inputs' freshness, its gating and its status."""

    def __init__(self, core: BrainCore, sink: BrainSink, log: Log,
                 find_installed: Callable[[], frozenset[SkillId]] | None = None,
                 policy_warning: str | None = None) -> None:
        """``find_installed`` runs in the background (it imports torch), after the policy's
        own load; the first decision then masks to what it found."""
        self.core = core
        self.sink = sink
        self.log = log
        self.policy_warning = policy_warning
        self.rejections = RejectionCounter()
        self.counts: collections.Counter = collections.Counter()
        self.decision_periods: collections.deque[float] = collections.deque(maxlen=HISTORY)
        """the periods sampled for the decision timer, in order"""
        self.decision_times: collections.deque[float] = collections.deque(maxlen=HISTORY)
        """times of the dispatched decisions"""
        self.last_decision: Decision | None = None
        self.active_skill: str | None = None
        self._skill_since: float | None = None
        self._base: BaseSample | None = None
        self._base_at = -math.inf
        self._fallen = False
        self._fallen_at = -math.inf
        self._play_target: np.ndarray | None = None
        self._play_target_at = -math.inf
        self._person: np.ndarray | None = None
        self._person_at = -math.inf
        self._entities_heard = False
        self._clock_valid = False
        self._started_at = 0.0
        self._throttle = Throttle(LOG_PERIOD)
        self._installed: frozenset[SkillId] | None = None
        self._finder: threading.Thread | None = None
        if find_installed is not None:
            self._finder = threading.Thread(target=self._find_installed,
                                            args=(find_installed,), daemon=True)
            self._finder.start()

    # ------------------------------------------------------------------ time
    def start(self, now: float, clock_valid: bool | None = None) -> None:
        """Start the core at ``now``. ``clock_valid`` None: a node clock reading 0 is a sim
        clock that has not arrived yet (re-anchored once it moves); True: ``now`` is real."""
        self._clock_valid = now > 0.0 if clock_valid is None else clock_valid
        self._started_at = now
        self._send_mode_changes(self.core.start(now))

    def advance(self, now: float) -> bool:
        """Advance the core to ``now``, sending its mode changes. True when this call found
        the clock valid for the first time (the node then arms its decision timer)."""
        became_valid = not self._clock_valid and now > 0.0
        if became_valid:
            self._clock_valid = True
            self._started_at = now
            self.core.rebase(now)
        self._send_mode_changes(self.core.advance(now))
        return became_valid

    @property
    def clock_valid(self) -> bool:
        return self._clock_valid

    def next_period(self) -> float:
        """Seconds to the next decision (sampled, and kept in ``decision_periods``)."""
        period = self.core.next_period()
        self.decision_periods.append(period)
        return period

    def force_mode(self, mode: Mode | None, now: float) -> None:
        self.log.info(f"forced_mode -> {mode.value if mode else 'free'}")
        self._send_mode_changes(self.core.set_forced_mode(mode, now))

    def _send_mode_changes(self, changes: list) -> None:
        for change in changes:
            self.sink.send_mode(change.mode)
            self.counts["mode_changes"] += 1
            self.log.info(f"mode {change.previous.value if change.previous else '-'} -> "
                          f"{change.mode.value} ({change.reason})")
        stop = self.core.stop_blocked() if changes else None
        if stop is not None:  # e.g. walking when RESTING begins: stay now, not next decision
            self.sink.send_skill(stop)
            self.counts["held_skill_replaced"] += 1

    # ------------------------------------------------------------------ inputs
    def on_base(self, base: BaseSample, now: float) -> None:
        """The newest odometry (position, yaw, velocity)."""
        self._base, self._base_at = base, now

    def on_fallen(self, fallen: bool, now: float) -> None:
        """The IMU's (or the state's) verdict on the trunk: fallen or not."""
        self._fallen, self._fallen_at = bool(fallen), now

    def on_play_target(self, xyz: np.ndarray, now: float) -> None:
        self._play_target, self._play_target_at = np.asarray(xyz), now

    def on_person(self, xyz: np.ndarray, now: float) -> None:
        """Where a person is (odom); known for PERSON_TIMEOUT_S."""
        self._person, self._person_at = np.asarray(xyz, dtype=float), now
        self.counts["person_updates"] += 1

    def on_touch(self, intensity: float, now: float) -> None:
        """The cat is touched (petting intensity in [0, 1]); the personality decides what
        it does to the mood."""
        self.counts["touches"] += 1
        if self.core.touch(intensity, now):
            self.counts["touches_felt"] += 1
            self.log.info(f"touched (intensity {intensity:.2f}): mood "
                          + ", ".join(f"{k} {v:+.2f}" for k, v in
                                      zip(MOOD_LABELS, self.core.mood.values, strict=True)))

    def on_active_skill(self, name: str, now: float) -> None:
        """The executor's active skill; a change restarts the time in skill."""
        if name != self.active_skill:
            if name == GET_UP:
                self.log.info("get_up active: the brain waits")
            self.active_skill, self._skill_since = name, now

    def on_entities(self, entities: tuple) -> None:
        self.core.set_entities(entities)
        self._entities_heard = True
        self.counts["entity_updates"] += 1

    def reject(self, topic: str, exc: ContractError, now: float) -> None:
        """Count a bad message (logged once a second per topic and reason at most)."""
        if self.rejections.record_error(topic, exc, now):
            self.log.warning(self.rejections.log_line(topic, exc.reason))

    def odometry_fresh(self, now: float) -> bool:
        return self._base is not None and now - self._base_at <= STATE_TIMEOUT_S

    def fallen(self, now: float) -> bool:
        """The trunk is fallen (by a recent report); the executor's get_up is the primary
        signal, this guards the gap before it reports."""
        return self._fallen and now - self._fallen_at <= STATE_TIMEOUT_S

    def time_in_skill(self, now: float) -> float:
        """Seconds since the active skill changed (since the start before the first)."""
        since = self._skill_since if self._skill_since is not None else self._started_at
        return max(0.0, now - since)

    def inputs(self, now: float) -> ObservationInputs:
        """What the brain observes at ``now`` (besides its mood)."""
        seen = now - self._play_target_at <= PLAY_TARGET_TIMEOUT_S
        person_known = now - self._person_at <= PERSON_TIMEOUT_S
        return ObservationInputs(base=self._base, time_in_skill=self.time_in_skill(now),
                                 play_target=self._play_target if seen else None,
                                 person=self._person if person_known else None)

    # ------------------------------------------------------------------ decisions
    def waiting(self, now: float) -> str | None:
        """Why no decision may be taken at ``now`` (a ``WAIT_*`` name), or None."""
        if self.active_skill == GET_UP or self.fallen(now):
            return WAIT_GET_UP
        if not self.odometry_fresh(now):
            return WAIT_ODOMETRY
        if self.models_loading():
            return WAIT_MODELS
        return None

    def decide(self, now: float) -> Decision | None:
        """One decision by the core's policy, sent; None (nothing sent) while waiting."""
        self.advance(now)
        reason = self.waiting(now)
        if reason is not None:
            self.counts[reason] += 1
            if reason == WAIT_ODOMETRY and self._throttle(reason, now):
                self.log.warning(f"no valid {topics.ODOM} in the last {STATE_TIMEOUT_S} s: not "
                                 "deciding (is the sim or robot driver running, on this "
                                 "ROS_DOMAIN_ID?)")
            elif reason == WAIT_MODELS and self._throttle(reason, now):
                # Waiting for them here would block the caller's mood and mode updates for
                # seconds (tens of sim seconds in lockstep), then send the missed changes at
                # once.
                self.log.info("the policy and skill models are still loading: not deciding "
                              "yet")
            return None
        self._use_installed_skills()
        try:
            decision = self.core.decide(self.inputs(now), now)
        except ValueError as exc:  # a non-finite observation from odd but valid input
            self.counts["decision_errors"] += 1
            if self._throttle("decision_errors", now):
                self.log.error(f"brain decision failed: {exc}")
            return None
        self.dispatch(decision)
        return decision

    def dispatch(self, decision: Decision) -> None:
        """Send a decision (the node's own, or the training env's PPO action) and count it."""
        self.sink.send_decision(decision)
        self.decision_times.append(decision.time)
        self.last_decision = decision
        self.counts["decisions"] += 1
        self.counts[f"outcome/{decision.outcome.value}"] += 1
        if decision.not_installed:
            self.counts["masked_not_installed"] += 1

    # ------------------------------------------------------------------ installed skills
    def _find_installed(self, find: Callable[[], frozenset[SkillId]]) -> None:
        # After the policy's own background load: two threads importing torch at once can
        # deadlock (a respawned brain once never decided again).
        wait_loaded = getattr(self.core.policy, "wait_loaded", None)
        if wait_loaded is not None:
            wait_loaded()
        try:
            self._installed = find()
        except Exception:  # noqa: BLE001 - never without a mask: the scripted skills only
            self._installed = frozenset(s for s in BRAIN_SKILLS if s not in (SkillId.WALK,
                                                                        SkillId.CROUCH))

    def models_loading(self) -> bool:
        """The policy or the installed-skill check is still loading in the background."""
        return (not getattr(self.core.policy, "loaded", True)
                or (self._finder is not None and self._finder.is_alive()))

    def _use_installed_skills(self) -> None:
        """Mask decisions to the installed skills, as in training (once, at the first one)."""
        if self._finder is None:
            return
        self._finder.join()
        self._finder = None
        self.core.installed = self._installed
        missing = sorted(s.skill_name for s in BRAIN_SKILLS if s not in self._installed)
        if missing:
            self.log.warning(f"no verified policy for {', '.join(missing)} in "
                             f"{manifest.MODELS_DIR}: decisions for them become HOLD, as in "
                             "training (see README 'Retraining')")

    def join(self, timeout: float = 60.0) -> None:
        """Let the background check finish: a thread still importing torch when the
        interpreter exits aborts the process."""
        if self._finder is not None:
            self._finder.join(timeout=timeout)

    # ------------------------------------------------------------------ status
    def status(self, now: float) -> tuple[Level, str, dict[str, object]]:
        """/diagnostics level, message and values."""
        core = self.core
        mode = core.mode
        values: dict[str, object] = {
            "mode": mode.value if mode else "none (attractor off)",
            "forced_mode": core.forced_mode.value if core.forced_mode else "",
            "policy": core.policy.name,
            # bringup's lockstep start waits for this before the sim's clock may move
            "models_loaded": not self.models_loading(),
            "active_skill": self.active_skill or "",
            "node_time": now,
            "last_period_s": self.decision_periods[-1] if self.decision_periods else 0.0,
            "entities_from_topic": self._entities_heard,
            "skills_installed": ",".join(sorted(s.skill_name for s in core.installed)),
            **{f"mood/{k}": float(v) for k, v in zip(MOOD_LABELS, core.mood.values,
                                                     strict=True)},
            **dict(sorted(self.counts.items())),
        }
        if not self.odometry_fresh(now):
            return Level.WARN, f"waiting for {topics.ODOM}", values
        if self.active_skill == GET_UP or self.fallen(now):
            return Level.OK, "waiting: get_up", values
        if self.models_loading():
            return Level.OK, "waiting: loading the policy and skill models", values
        if self.policy_warning:
            return Level.WARN, "deciding with a uniform-random policy (no trained brain)", values
        return Level.OK, "deciding", values
