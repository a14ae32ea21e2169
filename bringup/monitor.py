"""The live status line and end-of-run summary of run_all.py (a small rclpy listener)."""

from __future__ import annotations

import time
from collections import Counter, defaultdict

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float32MultiArray, String

from petcat_brain.params import BrainParams
from petcat_msgs_py import MOOD_LABELS, topics
from petcat_msgs_py.diagnostics import StatusReport
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import codec, qos
from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array
from petcat_msgs_py.types import GET_UP_SKILL

BARS = " ▁▂▃▄▅▆▇█"


def mood_bars(values: list[float]) -> str:
    """Mood dims in [-1, 1] as one bar glyph each, labelled by initial."""
    out = []
    for label, v in zip(MOOD_LABELS, values, strict=False):
        level = int(round((max(-1.0, min(1.0, v)) + 1) / 2 * (len(BARS) - 1)))
        out.append(f"{label[0]}{BARS[level]}")
    return " ".join(out)


class SimClock:
    """Simulated time as heard on /clock, robust to what other participants do.

    The sim's clock moves forward in small steps, except when the sim resets or respawns
    (its clock starts again) or this listener misses a stretch. A stamp that breaks the
    run (behind the clock, or more than ``MAX_STEP`` ahead) starts a new stretch only once
    ``CONFIRM`` stamps in a row go on rising from it; a lone stamp that breaks it (another
    node publishing /clock, a replay, an out-of-order message) moves nothing and is counted
    in ``ignored``; repeats of one stamp (a held sim) move nothing. ``advance`` returns the
    simulated seconds a stamp moved the clock on, so that time per mode adds up to the
    clock's own steps."""

    MAX_STEP = 2.0
    CONFIRM = 3

    def __init__(self) -> None:
        self.now: float | None = None
        self.resets = 0
        self.ignored = 0
        self.simulated = 0.0
        """simulated seconds over every stretch, the first counted from 0 (the sim's clock
        starts there, even when this listener hears it late)"""
        self._candidate: list[float] = []

    def advance(self, stamp: float) -> float:
        if self.now is None:
            self.now = self.simulated = stamp
            return 0.0
        if stamp == self.now or (self._candidate and stamp == self._candidate[-1]):
            return 0.0
        if self.now < stamp <= self.now + self.MAX_STEP:
            self.ignored += len(self._candidate)  # the clock went on: they were strays
            self._candidate.clear()
            return self._move(stamp - self.now, stamp)
        last = self._candidate[-1] if self._candidate else None
        if last is not None and last < stamp <= last + self.MAX_STEP:
            self._candidate.append(stamp)
        else:
            self.ignored += len(self._candidate)
            self._candidate = [stamp]
        if len(self._candidate) < self.CONFIRM:
            return 0.0
        first, last = self._candidate[0], self._candidate[-1]
        self._candidate.clear()
        if first > self.now:  # a stretch this listener did not hear: the time still passed
            return self._move(last - self.now, last)
        self.resets += 1  # the sim's clock started again: the new stretch counts from there
        return self._move(last - first, last)

    def _move(self, step: float, stamp: float) -> float:
        self.now = stamp
        self.simulated += step
        return step

    @property
    def pending(self) -> int:
        """Stamps held back as a possible restart, not yet counted either way."""
        return len(self._candidate)


class ModeLog:
    """Time spent in each mode, in simulated seconds: every forward step of the clock counts
    for the mode current when it came (a mode latched before the first /clock counts from
    the first clock), so the times add up to the simulated time heard."""

    def __init__(self) -> None:
        self.mode: str | None = None
        self.time_in: dict[str, float] = defaultdict(float)
        self.visits: Counter[str] = Counter()
        self.skill: str | None = None
        self.falls = 0

    def on_mode(self, mode: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.visits[mode] += 1
        self.time_in[mode] += 0.0

    def on_progress(self, seconds: float) -> None:
        if self.mode is not None and seconds > 0.0:
            self.time_in[self.mode] += seconds

    def on_skill(self, skill: str) -> None:
        if skill == GET_UP_SKILL and self.skill != GET_UP_SKILL:
            self.falls += 1
        self.skill = skill


def brain_models_loaded(report: StatusReport | None) -> bool:
    """The brain's /diagnostics status says its policy and skill models have loaded."""
    return report is not None and report.values.get("models_loaded") == "true"


class Monitor:
    def __init__(self, live: bool = True) -> None:
        # run_all owns SIGINT/SIGTERM (it must stop the children first), so rclpy must not.
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("petcat_monitor")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.live = live
        self.clock = SimClock()
        self.mood: list[float] = []
        self.log = ModeLog()
        self._last_print = 0.0
        self._rtf_ref: tuple[float, float] | None = None
        self.rtf: float | None = None
        self._moving_since: tuple[float, float] | None = None
        """(simulated, wall) where sim time first moved: a held sim repeats its t = 0"""
        self.brain_ready = False
        """the brain's diagnostics said its policy and skill models have loaded"""
        n = self.node
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.SENSOR)
        n.create_subscription(String, topics.MODE, self._on_mode, qos.LATCHED)
        n.create_subscription(String, topics.ACTIVE_SKILL, self._on_skill, qos.LATCHED)
        n.create_subscription(Float32MultiArray, topics.MOOD, self._on_mood, qos.DEFAULT)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                              qos.DEFAULT)

    @property
    def sim_time(self) -> float | None:
        """The sim's clock now (what the status line shows)."""
        return self.clock.now

    @property
    def simulated(self) -> float:
        """Simulated seconds so far, over sim resets and respawns."""
        return self.clock.simulated

    def _on_clock(self, msg: Clock) -> None:
        step = self.clock.advance(codec.stamp_from_msg(msg.clock))
        if step > 0.0 and self._moving_since is None:
            self._moving_since = (self.clock.simulated - step, time.monotonic())
        self.log.on_progress(step)

    def _on_mode(self, msg: String) -> None:
        self.log.on_mode(msg.data)

    def _on_skill(self, msg: String) -> None:
        self.log.on_skill(msg.data)

    def _on_mood(self, msg: Float32MultiArray) -> None:
        self.mood = list(msg.data)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        try:
            brain = parse_diagnostic_array(msg).get(BrainParams.node_name)
        except ContractError:
            return
        if brain is not None:
            self.brain_ready = brain_models_loaded(brain)

    def spin_once(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def tick(self, supervisor) -> None:
        now = time.monotonic()
        if now - self._last_print < 1.0:
            return
        self._last_print = now
        if self.sim_time is not None:
            if self._rtf_ref is not None and now > self._rtf_ref[1]:
                self.rtf = (self.simulated - self._rtf_ref[0]) / (now - self._rtf_ref[1])
            self._rtf_ref = (self.simulated, now)
        if not self.live:
            return
        alive = "".join(("+" if supervisor.alive(n) else "x") for n in supervisor.children)
        sim = f"{self.sim_time:7.1f}s" if self.sim_time is not None else "   --   "
        rtf = f"{self.rtf:4.2f}" if self.rtf is not None else " -- "
        print(f"[petcat] t={sim} rtf={rtf} nodes={alive} mode={self.log.mode or '--':9s} "
              f"skill={self.log.skill or '--':9s} {mood_bars(self.mood)}", flush=True)

    def summary(self, wall: float, supervisor) -> str:
        lines = ["", "== petcat run summary =="]
        clock = self.clock
        if clock.now is not None:
            rtf = ""
            if self._moving_since is not None:
                sim0, wall0 = self._moving_since
                wall_span = max(1e-9, time.monotonic() - wall0)
                rtf = f" (real-time factor {(clock.simulated - sim0) / wall_span:.2f})"
            lines.append(f"simulated {clock.simulated:.1f} s in {wall:.1f} s wall{rtf}")
            if clock.resets:
                lines.append(f"sim clock restarted {clock.resets} time(s) (sim reset or "
                             "respawn): the time above adds up every stretch")
            if clock.ignored:
                lines.append(f"ignored {clock.ignored} stray /clock stamp(s) that the clock "
                             "did not go on from (another node publishing /clock?)")
        else:
            lines.append(f"ran {wall:.1f} s wall (no /clock seen)")
        if self.log.visits:
            lines.append("modes visited: " + ", ".join(
                f"{m} x{self.log.visits[m]} ({self.log.time_in[m]:.0f} s)"
                for m in sorted(self.log.visits)))
        else:
            lines.append("modes visited: none (no /petcat/mode received)")
        lines.append(f"falls (get_up dispatches): {self.log.falls}")
        restarts = len(supervisor.restart_events)
        lines.append(f"node restarts: {restarts}")
        return "\n".join(lines)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
