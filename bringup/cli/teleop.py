"""``petcat teleop``: drive the cat from the keyboard (``/cmd_vel``, geometry_msgs/Twist),
for a graph started with ``petcat run --no-brain``.

The executor's ``walk`` follows a /cmd_vel younger than 0.5 s, so the current command is sent
at ``--rate`` Hz all the time, and ``walk`` is requested on ``/petcat/skill`` once a second
while the command is not zero (``stay`` when teleop ends; ``--no-skill`` sends neither).
Three ways to give keys:

- a terminal: keys are read in raw mode, one at a time, as you press them;
- ``--vx/--vy/--wz [--duration S]``: one constant command, no keys (for scripts and tests);
- anything else on stdin (a pipe, a file): each character is a key, applied one every
  ``--key-interval`` s; the end of the input quits.
"""

from __future__ import annotations

import os
import select
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from bringup.cli.graph import START_HINT, CliError, Graph, domain
from petcat_msgs_py import robot, topics
from petcat_msgs_py.types import SkillId

QUIT = "quit"
STOP = "stop"
#: key -> (axis index in (vx, vy, wz), sign); arrow keys arrive as escape sequences
MOTION_KEYS: dict[str, tuple[int, float]] = {
    "w": (0, +1.0), "\x1b[A": (0, +1.0),
    "s": (0, -1.0), "\x1b[B": (0, -1.0),
    "q": (1, +1.0), "e": (1, -1.0),
    "a": (2, +1.0), "\x1b[D": (2, +1.0),
    "d": (2, -1.0), "\x1b[C": (2, -1.0),
}
STOP_KEYS = (" ", "k")
#: While moving, walk is requested again this often (s).
WALK_REQUEST_PERIOD = 1.0
QUIT_KEYS = ("x", "\x03", "\x04")  # x, Ctrl-C, Ctrl-D
KEY_MAP = """petcat teleop: /cmd_vel for the skill executor (graph: petcat run --no-brain)
  w / up      forward  (+vx)        s / down   backward (-vx)
  a / left    turn left (+wz)       d / right  turn right (-wz)
  q           strafe left (+vy)     e          strafe right (-vy)
  space / k   stop                  x / Ctrl-C quit (sends a stop first)
  limits |vx| <= {0:g} m/s, |vy| <= {1:g} m/s, |wz| <= {2:g} rad/s (robot.MAX_CMD_VEL)"""


class KeySource(Protocol):
    def read(self, timeout: float) -> str | None:
        """The next key within ``timeout`` s: a key, ``""`` when none came, ``None`` when the
        input has ended."""


class NoKeys:
    """The fixed-command mode: nothing to read, only time passing."""

    def read(self, timeout: float) -> str | None:
        time.sleep(max(0.0, timeout))
        return ""


class TerminalKeys:
    """A TTY in raw mode (restored by ``close``); escape sequences (arrows) are one key."""

    def __init__(self, fd: int) -> None:
        import termios
        import tty

        self.fd = fd
        self.saved = termios.tcgetattr(fd)
        tty.setraw(fd, termios.TCSANOW)  # keys typed already are kept

    def _byte(self, timeout: float) -> str | None:
        ready, _, _ = select.select([self.fd], [], [], max(0.0, timeout))
        if not ready:
            return ""
        data = os.read(self.fd, 1)
        return data.decode(errors="replace") if data else None

    def read(self, timeout: float) -> str | None:
        key = self._byte(timeout)
        if key == "\x1b":  # an arrow key sends ESC [ A..D within a few ms
            for _ in range(2):
                more = self._byte(0.05)
                if not more:
                    break
                key += more
        return key

    def close(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)


class StreamKeys:
    """Keys from a pipe or file, one every ``interval`` s (so each one's effect is seen)."""

    def __init__(self, fd: int, interval: float) -> None:
        self.fd = fd
        self.interval = interval
        self.next_at = time.monotonic()
        self.pending = ""
        self.ended = False

    def read(self, timeout: float) -> str | None:
        end = time.monotonic() + timeout
        wait_key = max(0.0, self.next_at - time.monotonic())
        if wait_key > timeout:
            time.sleep(max(0.0, timeout))
            return ""
        time.sleep(wait_key)
        if not self.pending and not self.ended:
            ready, _, _ = select.select([self.fd], [], [], max(0.0, end - time.monotonic()))
            if not ready:
                return ""
            data = os.read(self.fd, 4096)
            self.pending = data.decode(errors="replace")
            self.ended = not data
        if not self.pending:
            return None if self.ended else ""
        key, self.pending = self.pending[0], self.pending[1:]
        self.next_at = time.monotonic() + self.interval
        return key


@dataclass
class Command:
    """The current (vx, vy, wz), changed by keys in steps and held to the walk's limits."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.vx, self.vy, self.wz)

    def moving(self) -> bool:
        return any(abs(v) > 1e-9 for v in self.as_tuple())

    def apply(self, key: str, linear_step: float, angular_step: float) -> str | None:
        """Change the command for ``key``; returns QUIT, STOP, "move" or None (unknown)."""
        if key in QUIT_KEYS:
            return QUIT
        if key in STOP_KEYS:
            self.vx = self.vy = self.wz = 0.0
            return STOP
        if key.lower() in MOTION_KEYS or key in MOTION_KEYS:
            axis, sign = MOTION_KEYS.get(key, MOTION_KEYS.get(key.lower(), (0, 0.0)))
            values = list(self.as_tuple())
            step = angular_step if axis == 2 else linear_step
            limit = float(robot.MAX_CMD_VEL[axis])
            values[axis] = round(max(-limit, min(limit, values[axis] + sign * step)), 6)
            self.vx, self.vy, self.wz = values
            return "move"
        return None

    def describe(self) -> str:
        return f"vx {self.vx:+.2f} m/s  vy {self.vy:+.2f} m/s  wz {self.wz:+.2f} rad/s"


def check_fixed(vx: float, vy: float, wz: float) -> Command:
    """The ``--vx/--vy/--wz`` command, or a CliError when it is beyond the walk's limits."""
    command = Command(vx, vy, wz)
    for axis, (name, value) in enumerate(zip(("vx", "vy", "wz"), command.as_tuple(), strict=True)):
        limit = float(robot.MAX_CMD_VEL[axis])
        if abs(value) > limit:
            raise CliError(f"--{name} {value:g} is beyond the walk's limit {limit:g} "
                           f"(robot.MAX_CMD_VEL; the executor rejects faster /cmd_vel)")
    return command


def teleop_command(*, fixed: Command | None, duration: float, rate: float, linear_step: float,
                   angular_step: float, key_interval: float, request_skill: bool,
                   wait: float) -> int:
    from geometry_msgs.msg import Twist
    from std_msgs.msg import UInt8

    from petcat_msgs_py.ros import codec, qos

    fd = sys.stdin.fileno() if sys.stdin is not None else -1
    interactive = fixed is None and fd >= 0 and os.isatty(fd)
    newline = "\r\n" if interactive else "\n"

    def say(text: str) -> None:
        sys.stdout.write(text.replace("\n", newline) + newline)
        sys.stdout.flush()

    with Graph("teleop") as graph:
        pub_twist = graph.node.create_publisher(Twist, topics.CMD_VEL, qos.DEFAULT)
        pub_skill = graph.node.create_publisher(UInt8, topics.SKILL, qos.DECISION)
        ready: Callable[[], bool] = lambda: pub_twist.get_subscription_count() > 0 and (  # noqa: E731
            not request_skill or pub_skill.get_subscription_count() > 0)
        if not graph.spin_until(ready, wait):
            raise CliError(f"no skill executor listening on {topics.CMD_VEL} (ROS_DOMAIN_ID="
                           f"{domain()}) within {wait:g} s: {START_HINT}")
        keys: KeySource  # raw mode before the key map: no key typed after it is lost
        if fixed is not None:
            keys = NoKeys()
        elif interactive:
            keys = TerminalKeys(fd)
        else:
            keys = StreamKeys(fd, key_interval)
        command = fixed or Command()
        walking = False
        period = 1.0 / rate
        sent = 0

        def send_skill(skill: SkillId, quiet: bool = False) -> None:
            if request_skill:
                pub_skill.publish(UInt8(data=int(skill)))
                if not quiet:
                    say(f"requested skill {skill.skill_name} on {topics.SKILL}")

        try:
            say(KEY_MAP.format(*robot.MAX_CMD_VEL.tolist()) if fixed is None else
                f"petcat teleop: {fixed.describe()} on {topics.CMD_VEL}"
                + (f" for {duration:g} s" if duration else " until Ctrl-C"))
            start = next_publish = next_walk_request = time.monotonic()
            while not duration or time.monotonic() - start < duration:
                key = keys.read(max(0.0, next_publish - time.monotonic()))
                if key is None:
                    break
                if key:
                    action = command.apply(key, linear_step, angular_step)
                    if action == QUIT:
                        break
                    if action is not None:
                        say(command.describe())
                if command.moving() and time.monotonic() >= next_walk_request:
                    # Again every second while moving (for the active skill it is a HOLD):
                    # an executor that matched late or fell back to stay walks again.
                    send_skill(SkillId.WALK, quiet=walking)
                    walking = True
                    next_walk_request = time.monotonic() + WALK_REQUEST_PERIOD
                if time.monotonic() >= next_publish:
                    pub_twist.publish(codec.encode_twist(*command.as_tuple()))
                    sent += 1
                    next_publish = max(next_publish + period, time.monotonic())
                graph.spin_once(0.0)
        except KeyboardInterrupt:
            pass
        finally:
            if isinstance(keys, TerminalKeys):
                keys.close()
            for _ in range(3):  # a stop that is not lost behind a queued command
                pub_twist.publish(codec.encode_twist(0.0, 0.0, 0.0))
                graph.drain(0.05)
            if walking:
                send_skill(SkillId.STAY)
            graph.drain(0.3)  # deliver them (reliable) before the node goes
        say(f"stopped; sent {sent} Twist message(s) on {topics.CMD_VEL}")
    return 0
