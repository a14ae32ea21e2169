"""Test helpers shared by several test files (imported as ``helpers``: pytest puts tests/
on sys.path)."""

from __future__ import annotations

import collections
import pathlib
import time
from collections.abc import Callable

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import ChildProcess, ros_node_command  # noqa: E402


def _ppid(pid: int) -> int | None:
    try:
        return int(pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def descendants(root: int) -> set[int]:
    """Every live process below ``root`` (the nodes run in their own sessions, so process
    groups do not find them: parent links do)."""
    parents = {}
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit():
            parent = _ppid(int(entry.name))
            if parent is not None:
                parents[int(entry.name)] = parent
    found, frontier = set(), {root}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    """The processes of ``pids`` that still run (not gone, not zombies)."""
    out = set()
    for pid in pids:
        try:
            state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out


class SimProcess(ChildProcess):
    """``python -m petcat_sim --ros-args -p ...`` with its output kept for failure reports."""

    def __init__(self, **params: object) -> None:
        super().__init__(ros_node_command("petcat_sim", **params), name="sim")


class TopicProbe:
    """A test node recording (wall receipt time, message) per topic and publishing motor
    commands, spun in bounded loops that fail, with its output, when ``child`` exits."""

    def __init__(self, context: object, child: ChildProcess, node_name: str) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from std_msgs.msg import Float64MultiArray

        from petcat_msgs_py import topics
        from petcat_msgs_py.ros import qos

        self.child = child
        self.node = rclpy.create_node(node_name, context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, object]]] = collections.defaultdict(list)
        self.command_pub = self.node.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND,
                                                      qos.COMMAND)
        self.commands_sent = 0

    def subscribe(self, topic: str, msg_type: type, profile: object = None) -> None:
        """Record ``topic`` (QoS: the contract's profile for it unless given)."""
        from petcat_msgs_py.ros import qos

        profile = profile if profile is not None else qos.for_topic(topic)

        def store(msg: object, topic: str = topic) -> None:
            self.received[topic].append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, store, profile)

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   every: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + timeout
        while not done():
            if not self.child.running:
                raise AssertionError(f"{self.child.name} exited (status "
                                     f"{self.child.returncode}) while waiting for {what}:\n"
                                     f"{self.child.output()[-3000:]}")
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}\n"
                                     f"{self.child.name} output:\n"
                                     f"{self.child.output()[-3000:]}")
            self.executor.spin_once(timeout_sec=0.005)
            if every is not None:
                every()

    def spin_up_to(self, done: Callable[[], bool], seconds: float) -> bool:
        """Spin until ``done()`` (True) or ``seconds`` pass (False); raise if the child exits."""
        end = time.monotonic() + seconds
        self.spin_until(lambda: done() or time.monotonic() > end, seconds + 5.0, "a reply")
        return bool(done())

    def spin_for(self, seconds: float, every: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 5.0, "time", every)

    def send(self, cmd: object) -> None:
        from petcat_msgs_py.ros.codec import encode_motor_command

        self.command_pub.publish(encode_motor_command(cmd))
        self.commands_sent += 1

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def call_resending(client: object, request: object,
                   spin: Callable[[Callable[[], bool], float], object], *,
                   timeout: float = 15.0, resend_after: float = 3.0) -> object:
    """The reply to ``request`` on a service whose repeat is harmless, sent again every
    ``resend_after`` s without one: a server that has not yet matched our reply reader
    drops its reply ("failed to send response (timeout)", seen under a busy core).
    ``spin(done, seconds)`` spins until ``done()`` or ``seconds`` pass."""
    deadline = time.monotonic() + timeout
    futures = []
    while not any(f.done() for f in futures):
        if time.monotonic() >= deadline:
            raise AssertionError(f"no reply from {client.srv_name} in {timeout:g} s "
                                 f"({len(futures)} requests, one every {resend_after:g} s)")
        futures.append(client.call_async(request))
        wait = min(resend_after, deadline - time.monotonic())
        spin(lambda: any(f.done() for f in futures), max(wait, 0.0))
    return next(f for f in futures if f.done()).result()


def sim_fixture(**params: object):
    """Body of a sim fixture: a SimProcess with ``params`` until the fixture ends, then
    stopped (resumed first, in case a test paused it with SIGSTOP); it must exit 0."""
    import signal

    sim = SimProcess(**params)
    try:
        yield sim
    finally:
        if sim.running:
            sim.proc.send_signal(signal.SIGCONT)
        rc = sim.stop()
        assert rc == 0, f"sim exited with {rc}"


def bad_motor_commands(good: object) -> dict[str, object]:
    """One /petcat/motor_command message per rejection reason of petcat_msgs_py.errors, each
    a corruption of the valid MotorCommand ``good``: {reason: Float64MultiArray}."""
    import math

    import numpy as np

    from petcat_msgs_py import robot, topics
    from petcat_msgs_py.ros import codec
    from petcat_msgs_py.types import MotorCommand

    def valid():
        return codec.encode_motor_command(good)

    wrong_size = valid()
    wrong_size.data = list(wrong_size.data)[:-1]
    non_finite = valid()
    data = list(non_finite.data)
    data[7] = math.nan
    non_finite.data = data
    joint_names = valid()
    joint_names.layout.dim[0].label = topics.MOTOR_ROWS_LABEL.replace("RL_calf_joint",
                                                                      "RL_tail_joint")
    out_of_range = codec.encode_motor_command(MotorCommand(
        q=good.q, dq=good.dq, kp=np.full(robot.NUM_JOINTS, 500.0), kd=good.kd, tau=good.tau))
    bad_layout = valid()
    bad_layout.layout.data_offset = 3
    return {"wrong_size": wrong_size, "non_finite": non_finite, "joint_names": joint_names,
            "out_of_range": out_of_range, "bad_layout": bad_layout}


class FakePolicy:
    """A LoadedPolicy stand-in with a constant action (no torch needed); ``seen`` keeps the
    observations it was given. Command box: the walk policy's unless given."""

    class metadata:  # noqa: N801 - mirrors LoadedPolicy.metadata
        command_names = ["vx", "vy", "wz"]
        action_scale = 0.5

    source = "fake"

    def __init__(self, action: float = 0.1, command_low: tuple = (-1.0, -0.5, -1.0),
                 command_high: tuple = (1.0, 0.5, 1.0)) -> None:
        import numpy as np

        from petcat_msgs_py import robot

        self._np = np
        self.action = action
        self.default_pose = robot.HOME_POSE
        self.kp = np.full(robot.NUM_JOINTS, 35.0)
        self.kd = np.zeros(robot.NUM_JOINTS)
        self.command_low = np.asarray(command_low, dtype=float)
        self.command_high = np.asarray(command_high, dtype=float)
        from petcat_skills.observation import ActionDecoder

        self.actions = ActionDecoder(self.default_pose, self.metadata.action_scale, self.kp,
                                     self.kd)
        self.seen: list = []

    def act(self, obs):
        self.seen.append(obs)
        return self._np.full(len(self.default_pose), self.action)

    def joint_targets(self, action):
        return self.actions.joint_targets(action)
