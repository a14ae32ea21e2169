"""Node-level tests of the brain: ``BrainNode`` in-process, probed over DDS by a harness node.

Each test has its own rclpy Context and one SingleThreadedExecutor spinning both nodes in
bounded loops. The decision-period test drives sim time: the harness publishes /clock in
100 ms steps as fast as the node follows, so 200 periods (~550 s of sim time) take seconds.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("rclpy")

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from scipy import stats  # noqa: E402
from std_msgs.msg import Float32MultiArray, String, UInt8  # noqa: E402

from petcat_brain.decision import PERIOD_HIGH_S, PERIOD_LOW_S  # noqa: E402
from petcat_brain.node import BrainNode, ConfigError  # noqa: E402
from petcat_msgs_py import topics  # noqa: E402
from petcat_msgs_py.diagnostics import Level  # noqa: E402
from petcat_msgs_py.ros import codec, qos  # noqa: E402
from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array  # noqa: E402
from petcat_msgs_py.types import BaseSample, Mode, RobotState, SkillId  # noqa: E402

pytestmark = pytest.mark.ros

CLOCK_STEP = 0.1


def odom_message(x: float = 0.0, y: float = 0.0, frame: str = topics.ODOM_FRAME) -> Odometry:
    base = BaseSample(np.array([x, y, 0.27]), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3))
    msg = codec.encode_odometry(RobotState(0.0, None, None, base))  # only .base is read
    msg.header.frame_id = frame
    return msg


class Harness:
    """The rest of the graph: publishes robot-side topics, records what the brain says."""

    def __init__(self, context, **brain_params: object) -> None:
        self.context = context
        self.node = rclpy.create_node("brain_test_harness", context=context)
        overrides = [Parameter(k, value=v) for k, v in brain_params.items()]
        self.brain = BrainNode(context=context, parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.brain)
        self.skills: list[tuple[float, SkillId]] = []
        self.goals: list[np.ndarray] = []
        self.modes: list[str] = []
        n = self.node
        n.create_subscription(UInt8, topics.SKILL, self._on_skill, qos.DECISION)
        n.create_subscription(PointStamped, topics.GOAL, self._on_goal, qos.DECISION)
        n.create_subscription(String, topics.MODE, lambda m: self.modes.append(m.data),
                              qos.LATCHED)
        self.pub_odom = n.create_publisher(Odometry, topics.ODOM, qos.SENSOR)
        self.pub_clock = n.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.pub_active = n.create_publisher(String, topics.ACTIVE_SKILL, qos.LATCHED)

    def _on_skill(self, msg: UInt8) -> None:
        self.skills.append((time.monotonic(), codec.decode_skill(msg)))

    def _on_goal(self, msg: PointStamped) -> None:
        self.goals.append(codec.decode_point(msg)[1])

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   tick: Callable[[], None] | None = None) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            if tick is not None:
                tick()
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float, tick: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if tick is not None:
                tick()
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.brain.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def make_harness(ros_context):
    made: list[Harness] = []

    def make(**params: object) -> Harness:
        h = Harness(ros_context, **params)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def odom_ticker(h: Harness, period: float = 0.05) -> Callable[[], None]:
    last = [-math.inf]

    def tick() -> None:
        if time.monotonic() - last[0] >= period:
            last[0] = time.monotonic()
            h.pub_odom.publish(odom_message())

    return tick


# --------------------------------------------------------------------------- tests


def test_200_decision_periods_are_uniform_on_1_5_to_4_s_in_sim_time(make_harness):
    h = make_harness(use_sim_time=True, seed=3)
    brain = h.brain
    sim_time = [100.0]

    def publish_clock() -> None:
        msg = Clock()
        msg.clock = codec.stamp_to_msg(sim_time[0])
        h.pub_clock.publish(msg)

    def brain_follows() -> bool:
        return abs(brain.get_clock().now().nanoseconds * 1e-9 - sim_time[0]) < 1e-6

    # discovery: repeat the first clock sample until the brain's clock has it
    h.spin_until(brain_follows, 10.0, "the brain to follow /clock", tick=publish_clock)
    h.spin_until(lambda: brain._odom_raw is not None, 5.0, "the brain to hear /odom",
                 tick=lambda: h.pub_odom.publish(odom_message()))
    # sim time stands still meanwhile: no decision slot is skipped for loading
    h.spin_until(lambda: not brain.runner.models_loading(), 60.0, "the policy and skill models")
    needed = 201
    deadline = time.monotonic() + 120.0
    step = 0
    while len(brain.runner.decision_times) < needed:
        assert time.monotonic() < deadline, f"only {len(brain.runner.decision_times)} decisions"
        sim_time[0] += CLOCK_STEP
        step += 1
        if step % 5 == 0:  # odometry at 2 Hz of sim time keeps the brain's state fresh
            h.pub_odom.publish(odom_message())
        publish_clock()
        h.spin_until(brain_follows, 5.0, f"sim time {sim_time[0]:.2f}", tick=None)
        h.executor.spin_once(timeout_sec=0)  # run the decision timer if it is due
    h.spin_until(lambda: len(h.skills) >= needed and len(h.goals) >= needed, 5.0,
                 "the skill and goal messages")

    periods = np.array(brain.runner.decision_periods)[1:needed]
    assert len(periods) == 200
    assert periods.min() >= PERIOD_LOW_S and periods.max() <= PERIOD_HIGH_S
    ks = stats.kstest(periods, "uniform", args=(PERIOD_LOW_S, PERIOD_HIGH_S - PERIOD_LOW_S))
    assert ks.pvalue > 0.01, ks
    # the timer honours each sampled period on the node clock (to one clock step)
    intervals = np.diff(np.array(brain.runner.decision_times)[:needed])
    assert np.all(intervals >= periods - 1e-6)
    assert np.all(intervals <= periods + CLOCK_STEP + 1e-6)
    assert intervals.min() >= PERIOD_LOW_S and intervals.max() <= PERIOD_HIGH_S + CLOCK_STEP
    assert brain.runner.counts["decisions"] == len(brain.runner.decision_times)
    assert len(h.goals) >= needed and all(np.all(np.abs(g[:2]) < 3.0) for g in h.goals)


def test_fixed_decision_period(make_harness):
    h = make_harness(decision_period="0.3")
    tick = odom_ticker(h)
    h.spin_until(lambda: len(h.brain.runner.decision_times) >= 6, 10.0, "6 decisions", tick=tick)
    assert set(list(h.brain.runner.decision_periods)[:6]) == {0.3}
    intervals = np.diff(list(h.brain.runner.decision_times))
    assert np.all(intervals > 0.29) and np.median(intervals) < 0.4


def test_a_late_subscriber_gets_the_current_mode_at_once(make_harness):
    h = make_harness(initial_mode="STALKING")
    h.spin_for(0.3)
    got: list[str] = []
    late = rclpy.create_node("late_listener", context=h.context)
    try:
        late.create_subscription(String, topics.MODE, lambda m: got.append(m.data), qos.LATCHED)
        h.executor.add_node(late)
        t0 = time.monotonic()
        h.spin_until(lambda: bool(got), 5.0, "the latched mode")
        assert got[0] == h.brain.core.mode.value == "STALKING"
        assert time.monotonic() - t0 < 2.0
    finally:
        h.executor.remove_node(late)
        late.destroy_node()


def test_forced_mode_works_and_a_bad_value_is_rejected(make_harness):
    h = make_harness(initial_mode="RESTING", decision_period="0.2")
    tick = odom_ticker(h)
    client = AsyncParameterClient(h.node, "brain")
    h.spin_until(lambda: client.services_are_ready(), 10.0, "the brain's parameter services")

    def set_param(name: str, value: object):
        future = client.set_parameters([Parameter(name, value=value)])
        h.spin_until(future.done, 5.0, f"set {name}", tick=tick)
        return future.result().results[0]

    result = set_param("forced_mode", "PLAYING")
    assert result.successful, result.reason
    h.spin_until(lambda: h.modes and h.modes[-1] == "PLAYING", 5.0, "mode PLAYING")
    n = h.brain.runner.counts["decisions"]
    h.spin_until(lambda: h.brain.runner.counts["decisions"] >= n + 5, 10.0, "decisions", tick=tick)
    assert h.brain.runner.last_decision.mode is Mode.PLAYING

    bad = set_param("forced_mode", "SLEEPY")
    assert not bad.successful
    assert "SLEEPY" in bad.reason and "PLAYING" in bad.reason  # names the valid modes
    assert h.brain.core.mode is Mode.PLAYING
    assert h.brain.get_parameter("forced_mode").value == "PLAYING"
    bad_period = set_param("decision_period", "soon")
    assert not bad_period.successful and "stochastic" in bad_period.reason
    assert set_param("decision_period", 0.25).successful  # a number works, too
    assert set_param("seed", 5).successful is False  # read-only

    assert set_param("forced_mode", "").successful
    assert h.brain.core.forced_mode is None


def test_no_decision_is_published_while_get_up_is_active(make_harness):
    h = make_harness(decision_period="0.1")
    tick = odom_ticker(h)
    h.pub_active.publish(String(data="stay"))
    h.spin_until(lambda: len(h.skills) >= 3, 10.0, "decisions while standing", tick=tick)

    h.pub_active.publish(String(data="get_up"))
    h.spin_until(lambda: h.brain.runner.active_skill == "get_up", 5.0, "get_up to arrive",
                 tick=tick)
    h.spin_for(0.1, tick=tick)  # drain decisions already in flight
    published, received = h.brain.runner.counts["decisions"], len(h.skills)
    skipped = h.brain.runner.counts["skipped_get_up"]
    h.spin_for(1.2, tick=tick)
    assert h.brain.runner.counts["decisions"] == published
    assert len(h.skills) == received
    assert h.brain.runner.counts["skipped_get_up"] >= skipped + 8  # the timer kept running

    h.pub_active.publish(String(data="stay"))
    h.spin_until(lambda: len(h.skills) > received + 2, 5.0, "decisions to resume", tick=tick)


class SlowLoadingPolicy:
    """A policy still loading in the background until ``ready`` is set; act() waits for it
    like SB3Policy does."""

    name = "slow-loading test policy"

    def __init__(self) -> None:
        self.ready = threading.Event()

    @property
    def loaded(self) -> bool:
        return self.ready.is_set()

    def act(self, obs: np.ndarray) -> int:
        # A node that calls act() before the load finished fails the test instead of hanging.
        if not self.ready.wait(timeout=5.0):
            raise AssertionError("act() was called while the policy was still loading")
        return 0


def test_decisions_wait_for_a_loading_policy_without_blocking_the_node(make_harness):
    # Waiting for the load inside the decision callback froze the node's mood and mode
    # timers for seconds and then published the missed mode changes in one burst.
    h = make_harness(decision_period="0.1")
    policy = SlowLoadingPolicy()
    h.brain.core.policy = policy
    tick = odom_ticker(h)
    moods: list = []
    h.node.create_subscription(Float32MultiArray, topics.MOOD, moods.append, qos.DEFAULT)
    h.spin_until(lambda: h.brain.runner.counts["waiting_for_models"] >= 5 and len(moods) >= 3, 10.0,
                 "decision slots skipped while loading, with mood still published", tick=tick)
    assert h.brain.runner.counts["decisions"] == 0 and h.skills == []
    level, message, values = h.brain.status()
    assert level is Level.OK and "loading" in message
    assert values["models_loaded"] is False  # what run_all's lockstep start waits for
    policy.ready.set()
    h.spin_until(lambda: h.brain.runner.counts["decisions"] >= 2, 5.0, "decisions once loaded",
                 tick=tick)
    _, message, values = h.brain.status()
    assert message == "deciding" and values["models_loaded"] is True


def test_bad_messages_are_counted_and_ignored(make_harness):
    h = make_harness(decision_period="0.2")
    h.pub_odom.publish(odom_message(frame="map"))
    h.pub_active.publish(String(data="dancing"))
    runner = h.brain.runner
    h.spin_until(lambda: runner.rejections.total >= 2 and runner.counts["waiting_for_odom"],
                 5.0, "the rejections and a decision slot without odometry",
                 tick=lambda: h.pub_odom.publish(odom_message(frame="map")))
    assert h.brain.runner.rejections.count(topics.ODOM, "wrong_frame") >= 1
    assert h.brain.runner.rejections.count(topics.ACTIVE_SKILL, "unknown_id") == 1
    assert not runner.odometry_fresh(h.brain._now()) and runner.counts["decisions"] == 0
    level, message, values = h.brain.status()
    assert level is Level.WARN and "waiting" in message and values["waiting_for_odom"] >= 1
    reports: list = []
    h.node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: reports.append(parse_diagnostic_array(m)["brain"]), qos.DEFAULT)
    h.spin_until(lambda: bool(reports), 3.0, "/diagnostics")
    assert reports[-1].rejected(topics.ODOM, "wrong_frame") >= 1
    assert reports[-1].rejected(topics.ACTIVE_SKILL, "unknown_id") == 1
    tick = odom_ticker(h)
    h.spin_until(lambda: h.brain.runner.counts["decisions"] >= 2, 5.0, "decisions", tick=tick)


@pytest.mark.parametrize("params, match", [
    ({"initial_mode": "NAPPING"}, "valid modes"),
    ({"decision_period": "0.001"}, "outside"),
    ({"forced_mode": "PLAYING", "attractor_enabled": False}, "attractor_enabled is false"),
    ({"policy": "smart"}, "not one of"),
    ({"personality": "grumpy"}, "not one of .*house_cat"),
])
def test_a_bad_startup_parameter_is_a_config_error(ros_context, params, match):
    with pytest.raises(ConfigError, match=match):
        BrainNode(context=ros_context,
                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_the_personality_parameter_reaches_the_core(make_harness) -> None:
    h = make_harness(personality="house_cat", policy="random")
    personality = h.brain.core.config.personality
    assert personality.name == "house_cat" and personality.mode_persistence > 0
    assert h.brain.core.attractor.persistence == personality.mode_persistence
    assert h.brain.core.attractor.min_dwell == personality.min_dwell_s


def test_people_topics_reach_the_brain_and_bad_ones_are_refused(make_harness) -> None:
    """A touch moves a house cat's mood (sociability up), a person is known for a while,
    and out-of-range or foreign-frame messages are counted, never crash the node."""
    from std_msgs.msg import Float32

    h = make_harness(personality="house_cat", policy="random", mood_enabled=True)
    pub_touch = h.node.create_publisher(Float32, topics.TOUCH, qos.DEFAULT)
    pub_person = h.node.create_publisher(PointStamped, topics.PERSON, qos.SENSOR)
    runner = h.brain.runner
    before = h.brain.core.mood.latent
    h.spin_until(lambda: runner.counts["touches_felt"] >= 1, 5.0, "a felt touch",
                 tick=lambda: pub_touch.publish(codec.encode_touch(1.0)))
    shift = h.brain.core.mood.latent - before
    assert shift[2] > 0.5 and shift[4] > 0.3  # sociability and comfort up (minus drift)
    h.spin_until(lambda: runner.counts["person_updates"] >= 1, 5.0, "a person",
                 tick=lambda: pub_person.publish(codec.encode_point(np.array([1.0, 0.5, 0]),
                                                                    0.0)))
    person = runner.inputs(h.brain._now()).person
    np.testing.assert_allclose(person[:2], [1.0, 0.5])
    far = codec.encode_point(np.array([1.0, 0.5, 0.0]), 0.0)
    far.header.frame_id = "map"
    h.spin_until(lambda: runner.rejections.count(topics.TOUCH, "out_of_range") >= 1
                 and runner.rejections.count(topics.PERSON, "wrong_frame") >= 1, 5.0,
                 "both rejections", tick=lambda: (pub_touch.publish(Float32(data=3.0)),
                                                  pub_person.publish(far)))
