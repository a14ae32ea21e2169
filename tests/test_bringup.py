"""bringup/run_all.py end to end: a short run exits 0, prints the summary, records every
contract topic at its rate, films the run, leaves no process behind; Ctrl-C stops it within
3 s; echo.py prints a latched mode. Each run_all test costs 10-20 s of a loaded machine.

Runs on the private ROS_DOMAIN_ID tests/conftest.py sets (inherited by the children).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from helpers import REPO, alive, descendants  # noqa: E402

from bringup.child import stop_processes  # noqa: E402
from petcat_msgs_py import topics  # noqa: E402
from petcat_msgs_py.ros import qos  # noqa: E402

#: Seconds run_all gets after SIGINT (it stops its nodes first), then SIGTERM, SIGKILL.
RUN_ALL_GRACE = (10.0, 3.0, 3.0)
RUN_ALL = [sys.executable, str(REPO / "bringup" / "run_all.py")]
#: Contract topics the graph publishes by itself (/cmd_vel, /petcat/person and
#: /petcat/touch come only from a user).
GRAPH_TOPICS = [t.name for t in topics.CONTRACT if t.publisher != "user"]
#: Expected rates per simulated second (realtime sim: 250 Hz state, 50 Hz commands).
RATES_HZ = {topics.JOINT_STATES: 250.0, topics.IMU: 250.0, topics.ODOM: 250.0,
            topics.CLOCK: 250.0, topics.MOTOR_COMMAND: 50.0, topics.PLAY_TARGET: 20.0}
RATE_TOLERANCE = 0.2


class ProbeNode:
    """A test-side node in its own context, spun by hand in bounded steps."""

    def __init__(self, context, name: str, step: float = 0.02) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.step = step

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=self.step)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


class ModeProbe(ProbeNode):
    """Listens for the first /petcat/mode (latched)."""

    def __init__(self, context) -> None:
        from std_msgs.msg import String

        super().__init__(context, "test_bringup_probe")
        self.first_mode: tuple[float, str] | None = None
        self.node.create_subscription(String, topics.MODE, self._on_mode, qos.LATCHED)

    def _on_mode(self, msg) -> None:
        if self.first_mode is None:
            self.first_mode = (time.monotonic(), msg.data)


def _watch(proc: subprocess.Popen, probe: ModeProbe, timeout: float) -> set[int]:
    """Spin the probe until run_all exits; returns every process seen below it."""
    seen: set[int] = set()
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        probe.spin(0.25)
        seen |= descendants(proc.pid)
    return seen


def _sim_times(clock_log: np.ndarray, clock_sim: np.ndarray, log: np.ndarray) -> np.ndarray:
    i = np.clip(np.searchsorted(clock_log, log, side="right") - 1, 0, len(clock_sim) - 1)
    return clock_sim[i]


def test_plain_run_exits_0_summarises_and_publishes_a_mode(ros_context) -> None:
    probe = ModeProbe(ros_context)
    proc = subprocess.Popen([*RUN_ALL, "--duration", "8", "--seed", "1", "--quiet"], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        seen = _watch(proc, probe, timeout=90)
        output = proc.communicate(timeout=30)[0]
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        probe.close()
    assert proc.returncode == 0, output
    assert "== petcat run summary ==" in output and "real-time factor" in output, output
    assert len(seen) >= 3, f"expected sim, skills and brain below run_all: {seen}"
    assert not alive(seen), f"left behind: {alive(seen)}"
    # The brain latches its first mode at start-up, before its models have loaded (~3 s on
    # an idle machine: how soon is machine-dependent and no target of this test).
    assert probe.first_mode is not None, f"no /petcat/mode during the run:\n{output}"


SUMMARY_SIMULATED = re.compile(r"simulated ([0-9.]+) s in ([0-9.]+) s wall "
                               r"\(real-time factor ([0-9.]+)\)")
SUMMARY_MODES = re.compile(r"([A-Z]+) x(\d+) \((\d+) s\)")
STATUS_TIME = re.compile(r"^\[petcat\] t=\s*([0-9.]+)s", re.MULTILINE)


class ExtraParticipant(ProbeNode):
    """What a user does from another terminal while the cat runs (the ROS 2 CLI's daemon,
    ``ros2 topic echo``, ``ros2 param set``): a node that joins mid-run, listens to
    /petcat/mode and /clock, forces a mode through the brain's parameter service, and, like
    a second clock source (a replay, ``ros2 topic pub /clock``, a stray sim), publishes old
    and far-ahead /clock stamps."""

    def __init__(self, context) -> None:
        from rcl_interfaces.srv import SetParameters
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        super().__init__(context, "test_bringup_extra_participant", step=0.01)
        self.sim: float | None = None
        self.modes: list[str] = []
        self.forced: object | None = None
        self.forced_at = 0.0
        self.strays_sent = 0
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.SENSOR)
        self.node.create_subscription(String, topics.MODE, self._on_mode, qos.LATCHED)
        self.clock_pub = self.node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.params = self.node.create_client(SetParameters, "/brain/set_parameters")

    def _on_clock(self, msg) -> None:
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        if self.sim is None or self.sim < t <= self.sim + 2.0:  # not our own strays
            self.sim = t

    def _on_mode(self, msg) -> None:
        self.modes.append(msg.data)

    def publish_stray(self, t: float) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(t), int(round((t % 1.0) * 1e9)) % 1_000_000_000
        self.clock_pub.publish(msg)
        self.strays_sent += 1

    def force_mode(self, mode: str) -> None:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=mode)
        request = SetParameters.Request(parameters=[Parameter(name="forced_mode", value=value)])
        self.forced = self.params.call_async(request)
        self.forced_at = time.monotonic()


def test_the_summary_matches_the_run_with_another_participant_on_the_graph(
        ros_context, tmp_path) -> None:
    """Regression: with other participants on the graph the summary once said "simulated
    17.4 s in 97.4 s wall" and "EXPLORING x1 (0 s)" for a 90 s run whose status line
    reached 89.6 s. The summary's time comes from the same clock steps as the status line
    and the per-mode times, and stray /clock stamps move none of them."""
    duration = 14.0
    out = tmp_path / "run_all.out"
    extra = ExtraParticipant(ros_context)
    with open(out, "w") as stdout:
        proc = subprocess.Popen([*RUN_ALL, "--duration", str(duration), "--seed", "2032"],
                                cwd=REPO, stdout=stdout, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < deadline:
            extra.spin(0.05)
            sim = extra.sim
            if sim is None or sim < 3.0:
                continue
            # (asked again after 3 s without a reply: a reply sent before the brain has
            # matched our reader is dropped, and setting the mode twice is harmless)
            if extra.params.service_is_ready() and (extra.forced is None or (
                    not extra.forced.done() and time.monotonic() - extra.forced_at > 3.0)):
                extra.force_mode("PLAYING")
            if extra.strays_sent < 60 and sim < duration - 3.0:
                # old stamps (a held sim at 0, an out-of-order message) and one far ahead
                extra.publish_stray(0.0 if extra.strays_sent % 3 else sim - 1.0)
                if extra.strays_sent % 20 == 1:
                    extra.publish_stray(sim + 500.0)
        code = proc.wait(timeout=30)
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        extra.close()
    text = out.read_text()
    assert code == 0, text
    assert extra.forced is not None and extra.forced.done(), f"forced_mode never set\n{text}"
    assert extra.strays_sent >= 20, f"only {extra.strays_sent} stray stamps sent\n{text}"
    simulated_m = SUMMARY_SIMULATED.search(text)
    assert simulated_m is not None, text
    simulated, _wall, rtf = map(float, simulated_m.groups())
    # run_all stops at the first /clock at or past the duration (250 Hz state, realtime)
    assert duration <= simulated <= duration + 0.5, text
    status_times = [float(t) for t in STATUS_TIME.findall(text)]
    assert status_times and max(status_times) <= simulated, text
    # A stamp 500 s ahead would have shown in the status line or ended the run at once.
    assert max(status_times) >= duration - 2.0, text
    assert "ignored" in text, f"the stray /clock stamps were not recognised\n{text}"
    modes = {m: (int(n), int(s)) for m, n, s in SUMMARY_MODES.findall(text)}
    assert "PLAYING" in modes, text
    assert set(extra.modes) <= set(modes), (extra.modes, text)
    # Per-mode times add up to the simulated time: each is rounded to 1 s, and the monitor
    # may hear the first /clock a little late (counted from 0 in the total, not per mode).
    total = sum(s for _n, s in modes.values())
    # (A mode may show 0 s: the far-ahead strays also jump the brain's own sim clock, and it
    # then re-samples several modes within milliseconds; the summary counts them truly.)
    assert simulated - 3.0 - 0.5 * len(modes) <= total <= simulated + 0.5 * len(modes), text
    # realtime: the factor is ~1, whatever the strays said
    assert 0.5 <= rtf <= 1.5, text


def test_recorded_and_filmed_run(ros_context, tmp_path) -> None:
    """One run with --record and --video checked for both, and for cleanup."""
    av = pytest.importorskip("av", reason="PyAV reads the MP4 back")
    from mcap.reader import make_reader

    mcap, mp4, out = tmp_path / "run.mcap", tmp_path / "run.mp4", tmp_path / "run_all.out"
    duration = 20.0  # the brain needs ~10 s of a loaded machine to load its policy
    probe = ModeProbe(ros_context)
    with open(out, "w") as stdout:
        proc = subprocess.Popen([*RUN_ALL, "--duration", str(duration), "--seed", "1", "--quiet",
                                 "--record", str(mcap), "--video", str(mp4)],
                                cwd=REPO, stdout=stdout, stderr=subprocess.STDOUT)
    try:
        seen = _watch(proc, probe, timeout=120)
        code = proc.wait(timeout=30)
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        probe.close()
    text = out.read_text()
    assert code == 0, text
    assert "== petcat run summary ==" in text and "modes visited:" in text, text
    assert len(seen) >= 5, f"expected sim, skills, brain, recorder, camera below run_all: {seen}"
    assert not alive(seen), f"left behind: {alive(seen)}"
    assert probe.first_mode is not None, f"no /petcat/mode during the run:\n{text}"

    with open(mcap, "rb") as f:
        reader = make_reader(f)
        log: dict[str, list[int]] = {name: [] for name in GRAPH_TOPICS}
        clock_log, clock_sim = [], []
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            log.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic == topics.CLOCK:
                clock_log.append(message.log_time)
        f.seek(0)
        from mcap_ros2.decoder import DecoderFactory

        decoded = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, msg in decoded.iter_decoded_messages([topics.CLOCK],
                                                            log_time_order=True):
            clock_sim.append(msg.clock.sec + msg.clock.nanosec * 1e-9)
    missing = [name for name in GRAPH_TOPICS if not log.get(name)]
    assert not missing, f"not in the recording: {missing}"
    clock_log_a, clock_sim_a = np.asarray(clock_log), np.asarray(clock_sim)
    sim_span = clock_sim_a[-1] - clock_sim_a[0]
    for name, hz in RATES_HZ.items():
        # Rate per simulated second over the stretch the topic was published in.
        t = _sim_times(clock_log_a, clock_sim_a, np.asarray(log[name]))
        span = t[-1] - t[0]
        assert span > 0.5 * sim_span, f"{name} only over {span:.1f} of {sim_span:.1f} sim s"
        rate = (len(t) - 1) / span
        # Never more than published; best-effort state topics may lose samples while the
        # recorder (normal priority) waits for a core: 194 of 250 Hz seen once.
        assert rate <= (1 + RATE_TOLERANCE) * hz, f"{name}: {rate:.1f} Hz, expected {hz}"
        assert rate >= 0.5 * hz, f"{name}: {rate:.1f} Hz, expected {hz}"

    # The sim starts at t = 0 (the recorder may miss the first best-effort /clock messages
    # while discovery matches it): the run simulated up to the last recorded /clock. /clock
    # is best-effort, so the last message or two (4 ms each) may be dropped too: CI once
    # recorded 19.996 s of a 20 s run.
    simulated = clock_sim_a[-1]
    assert simulated >= duration - 0.05, f"recorded /clock ends at {simulated:.3f} s"
    with av.open(str(mp4)) as container:
        stream = container.streams.video[0]
        frames = stream.frames or sum(1 for _ in container.decode(stream))
        seconds = frames / float(stream.average_rate)
    assert abs(seconds - simulated) <= 0.05 * simulated, (
        f"video {seconds:.2f} s ({frames} frames), simulated {simulated:.2f} s")


def test_lockstep_run_holds_sim_time_until_the_brain_has_loaded(ros_context, tmp_path) -> None:
    """Lockstep time moves with the executor's commands: run_all starts the executor only
    once the brain has loaded its models, so the first decision comes within the brain's
    first decision period (1.5-4 s) of sim time instead of after ~20 s of standing."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt8

    probe = ProbeNode(ros_context, "test_bringup_lockstep_probe", step=0.05)
    node = probe.node
    state: dict[str, float | None] = {"sim": None, "first_skill": None}

    def on_clock(msg) -> None:
        state["sim"] = msg.clock.sec + msg.clock.nanosec * 1e-9

    def on_skill(_msg) -> None:
        if state["first_skill"] is None:
            state["first_skill"] = state["sim"]

    node.create_subscription(Clock, topics.CLOCK, on_clock, qos.SENSOR)
    node.create_subscription(UInt8, topics.SKILL, on_skill, qos.DECISION)
    proc = subprocess.Popen([*RUN_ALL, "--clock", "lockstep", "--duration", "12", "--seed", "1",
                             "--quiet", "--log-dir", str(tmp_path)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            probe.spin(0.05)
        output = proc.communicate(timeout=30)[0]
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        probe.close()
    assert proc.returncode == 0, output
    assert "brain models loaded after" in output, output
    assert state["first_skill"] is not None, f"no /petcat/skill during the run:\n{output}"
    # 4 s period plus the brain's lag behind a clock running several times real time
    assert state["first_skill"] <= 6.0, (
        f"first decision at sim t={state['first_skill']:.1f} s\n{output}")


def test_sigint_stops_everything_within_3_s(ros_context) -> None:
    probe = ModeProbe(ros_context)
    proc = subprocess.Popen([*RUN_ALL, "--quiet"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        seen: set[int] = set()
        deadline = time.monotonic() + 60
        while probe.first_mode is None and time.monotonic() < deadline and proc.poll() is None:
            probe.spin(0.25)
            seen |= descendants(proc.pid)
        assert probe.first_mode is not None, "the graph did not come up within 60 s"
        seen |= descendants(proc.pid)
        assert len(seen) >= 3, f"expected sim, skills and brain below run_all: {seen}"
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
        stopped_s = time.monotonic() - sent
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        probe.close()
    output = proc.stdout.read()
    assert proc.returncode == 0, output
    # The escalation ends with SIGKILL 3 s after the signal; reaping the processes and this
    # test's own polling add a little (3.002 s seen once on a busy machine).
    assert stopped_s <= 3.5, f"took {stopped_s:.2f} s to stop\n{output}"
    assert not alive(seen), f"left behind: {alive(seen)}"
    assert "== petcat run summary ==" in output


def test_echo_prints_a_latched_mode(ros_context) -> None:
    import rclpy
    from std_msgs.msg import String

    node = rclpy.create_node("test_bringup_mode_publisher", context=ros_context)
    try:
        pub = node.create_publisher(String, topics.MODE, qos.LATCHED)
        pub.publish(String(data="GROOMING"))  # before echo exists: only latching delivers it
        result = subprocess.run(
            [sys.executable, str(REPO / "bringup" / "echo.py"), topics.MODE, "--once",
             "--timeout", "10"],
            cwd=REPO, capture_output=True, text=True, timeout=30, env=dict(os.environ))
    finally:
        node.destroy_node()
    assert result.returncode == 0, result.stderr
    assert "data: 'GROOMING'" in result.stdout
