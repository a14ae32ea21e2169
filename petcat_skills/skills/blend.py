"""Blending on every skill switch: a torque cross-fade with rate-limited joint targets.

When the executor switches skills, the new skill's first command can be far from what the
motors were just told (a policy's stance vs. a folded belly pose, other gains, a hold
torque, or a fresh start after damping). Over ``GAIN_BLEND_TICKS`` the blender sends the
single PD command whose torque, at any joint state, is ``(1 - a) T_old + a T_new`` with
``a`` going 0 -> 1 (gains and feed-forward mix linearly; the target is the gain-weighted
mix of the two targets), so the motor torque is continuous across the switch. On top, no
joint target moves more than ``MAX_BLEND_STEP`` between two ticks until the blend has caught
up with the new skill; from then on its commands pass through untouched (a learned policy
must see its own targets).

``T_old`` is the last command sent. Where there is none (start-up) it is the torque the
motors are measured to produce (``state.joints.effort``); after the damping safe state it is
that damping command.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand

#: Largest change of any joint target between two consecutive ticks while blending
#: (rad per 20 ms tick, i.e. 12.5 rad/s: below the Go1's 20-30 rad/s joint speed limit, so
#: the target never outruns a joint that is free to follow it).
MAX_BLEND_STEP = 0.25
#: Ticks over which the torque cross-fades from the old command to the new skill's.
GAIN_BLEND_TICKS = 10


class Blender:
    """Filters the executor's outgoing commands; ``start`` on every switch."""

    def __init__(
        self, max_step: float = MAX_BLEND_STEP, gain_ticks: int = GAIN_BLEND_TICKS
    ) -> None:
        if max_step <= 0 or gain_ticks < 1:
            raise ValueError("max_step must be > 0 and gain_ticks >= 1")
        self.max_step = float(max_step)
        self.gain_ticks = int(gain_ticks)
        self.last: MotorCommand | None = None
        self._from: MotorCommand | None = None
        self._q = np.zeros(robot.NUM_JOINTS)
        self._tick = 0
        self.blending = False

    def start(self, measured_q: np.ndarray, measured_torque: np.ndarray) -> None:
        """Begin a blend from the last command (or from what the motors do now)."""
        q = np.clip(measured_q, robot.JOINT_LOWER, robot.JOINT_UPPER)
        last = self.last
        if last is None:
            tau = np.clip(np.nan_to_num(measured_torque), -robot.EFFORT_LIMIT,
                          robot.EFFORT_LIMIT)
            last = MotorCommand.create(q=q, kp=0.0, kd=0.0, tau=tau)
        elif not np.any(last.kp > 0):
            # Limp (damping): its target means nothing; continue from where the joints are.
            last = MotorCommand.create(q=q, kp=0.0, kd=last.kd, dq=last.dq, tau=last.tau)
        self._from = last
        self._q = last.q.copy()
        self._tick = 0
        self.blending = True

    def record(self, cmd: MotorCommand) -> None:
        """Remember a command sent around the blender (the damping safe state)."""
        self.last = cmd
        self.blending = False

    def apply(self, cmd: MotorCommand) -> MotorCommand:
        """The command to send this tick, given the active skill's ``cmd``."""
        f = self._from
        if not self.blending or f is None:
            self.last = cmd
            return cmd
        a = min(1.0, (self._tick + 1) / self.gain_ticks)
        kp = (1 - a) * f.kp + a * cmd.kp
        weighted = (1 - a) * f.kp * f.q + a * cmd.kp * cmd.q
        q_mix = np.where(kp > 0, weighted / np.where(kp > 0, kp, 1.0),
                         (1 - a) * f.q + a * cmd.q)
        q = self._q + np.clip(q_mix - self._q, -self.max_step, self.max_step)
        self._q = q
        out = MotorCommand.create(
            q=q,
            kp=kp,
            kd=(1 - a) * f.kd + a * cmd.kd,
            dq=(1 - a) * f.dq + a * cmd.dq,
            tau=(1 - a) * f.tau + a * cmd.tau,
        )
        self._tick += 1
        if a >= 1.0 and np.array_equal(q, cmd.q):
            self.blending = False
            out = cmd
        self.last = out
        return out
