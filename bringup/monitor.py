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
from petcat_msgs_py import MOOD_LABELS, codec, qos, topics
from petcat_msgs_py.diagnostics import StatusReport, parse_diagnostic_array
from petcat_msgs_py.errors import ContractError

BARS = " ▁▂▃▄▅▆▇█"


def mood_bars(values: list[float]) -> str:
    """Mood dims in [-1, 1] as one bar glyph each, labelled by initial."""
    out = []
    for label, v in zip(MOOD_LABELS, values, strict=False):
        level = int(round((max(-1.0, min(1.0, v)) + 1) / 2 * (len(BARS) - 1)))
        out.append(f"{label[0]}{BARS[level]}")
    return " ".join(out)


class ModeLog:
    """Time spent in each mode and skill, in simulated seconds.

    The brain latches its first mode at once, usually before the sim's first /clock: that
    mode's time counts from the first clock (``on_clock``)."""

    def __init__(self) -> None:
        self.mode: str | None = None
        self.mode_since: float | None = None
        self.time_in: dict[str, float] = defaultdict(float)
        self.visits: Counter[str] = Counter()
        self.skill: str | None = None
        self.falls = 0

    def on_mode(self, mode: str, now: float | None) -> None:
        if mode == self.mode:
            return
        self.close(now)
        self.mode, self.mode_since = mode, now
        self.visits[mode] += 1

    def on_clock(self, now: float) -> None:
        if self.mode is not None and self.mode_since is None:
            self.mode_since = now

    def on_skill(self, skill: str) -> None:
        if skill == "get_up" and self.skill != "get_up":
            self.falls += 1
        self.skill = skill

    def close(self, now: float | None) -> None:
        if self.mode is not None and self.mode_since is not None and now is not None:
            self.time_in[self.mode] += max(0.0, now - self.mode_since)
            self.mode_since = now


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
        self.sim_time: float | None = None
        self.mood: list[float] = []
        self.log = ModeLog()
        self._last_print = 0.0
        self._rtf_ref: tuple[float, float] | None = None
        self.rtf: float | None = None
        self._first_sim: tuple[float, float] | None = None
        self.brain_ready = False
        """the brain's diagnostics said its policy and skill models have loaded"""
        n = self.node
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.SENSOR)
        n.create_subscription(String, topics.MODE, self._on_mode, qos.LATCHED)
        n.create_subscription(String, topics.ACTIVE_SKILL, self._on_skill, qos.LATCHED)
        n.create_subscription(Float32MultiArray, topics.MOOD, self._on_mood, qos.DEFAULT)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                              qos.DEFAULT)

    def _on_clock(self, msg: Clock) -> None:
        self.sim_time = codec.stamp_from_msg(msg.clock)
        self.log.on_clock(self.sim_time)
        # Anchored where sim time starts to move: a held lockstep sim repeats t = 0.
        if self._first_sim is None or self._first_sim[0] == self.sim_time:
            self._first_sim = (self.sim_time, time.monotonic())

    def _on_mode(self, msg: String) -> None:
        self.log.on_mode(msg.data, self.sim_time)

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
                self.rtf = (self.sim_time - self._rtf_ref[0]) / (now - self._rtf_ref[1])
            self._rtf_ref = (self.sim_time, now)
        if not self.live:
            return
        alive = "".join(("+" if supervisor.alive(n) else "x") for n in supervisor.children)
        sim = f"{self.sim_time:7.1f}s" if self.sim_time is not None else "   --   "
        rtf = f"{self.rtf:4.2f}" if self.rtf is not None else " -- "
        print(f"[petcat] t={sim} rtf={rtf} nodes={alive} mode={self.log.mode or '--':9s} "
              f"skill={self.log.skill or '--':9s} {mood_bars(self.mood)}", flush=True)

    def summary(self, wall: float, supervisor) -> str:
        self.log.close(self.sim_time)
        lines = ["", "== petcat run summary =="]
        if self.sim_time is not None and self._first_sim is not None:
            sim_span = self.sim_time - self._first_sim[0]
            wall_span = max(1e-9, time.monotonic() - self._first_sim[1])
            lines.append(f"simulated {sim_span:.1f} s in {wall:.1f} s wall "
                         f"(real-time factor {sim_span / wall_span:.2f})")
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
