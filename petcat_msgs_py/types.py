"""Plain-Python contract types (no rclpy): commands, robot state, mood, skill ids, modes.

These are what the cores, training envs and tests use. ``petcat_msgs_py.ros.codec`` converts
them to and from the standard ROS messages of docs/contract.md.
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass, field

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.errors import (
    NonFiniteError,
    RangeError,
    SizeError,
    UnknownIdError,
)


class SkillId(enum.IntEnum):
    """Skill ids on /petcat/skill. The first five are the brain policy's action space,
    Discrete(5) (``BRAIN_SKILLS``); ``sit``, ``groom`` and ``eat`` are the cat postures a
    personality may dispatch instead (``Personality.cat_postures``). ``get_up`` is not
    selectable (see ACTIVE_SKILLS)."""

    HOLD = 0
    WALK = 1
    CROUCH = 2
    LIE_BELLY = 3
    STAY = 4
    SIT = 5
    GROOM = 6
    EAT = 7

    @property
    def skill_name(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, value: int) -> SkillId:
        """Turn a wire value into a SkillId or raise UnknownIdError naming the valid ids."""
        try:
            return cls(int(value))
        except (ValueError, TypeError):
            valid = ", ".join(f"{s.value} {s.skill_name}" for s in cls)
            raise UnknownIdError(
                f"unknown skill id {value!r}; valid ids are {valid}"
            ) from None


#: The brain policy's action space, Discrete(5): what the paper's brain chooses among.
BRAIN_SKILLS: tuple[SkillId, ...] = tuple(SkillId)[:5]
#: Cat postures (scripted skills) a personality dispatches in place of a brain choice.
CAT_POSTURES: tuple[SkillId, ...] = (SkillId.SIT, SkillId.GROOM, SkillId.EAT)


def as_brain_skill(skill: SkillId) -> SkillId:
    """``skill`` in the brain's action space: a cat posture is a still pose, so ``stay``."""
    return SkillId.STAY if skill in CAT_POSTURES else skill

#: The recovery the executor dispatches on a fall (never requested on /petcat/skill).
GET_UP_SKILL = "get_up"
#: The executor's safe state (no fresh robot state, or no skill yet).
DAMPING_SKILL = "damping"
#: Names published on /petcat/active_skill.
ACTIVE_SKILLS: tuple[str, ...] = ("walk", "crouch", "lie_belly", "stay", "sit", "groom",
                                  "eat", GET_UP_SKILL, DAMPING_SKILL)


class Mode(str, enum.Enum):
    """Behavioural modes of the attractor, published on /petcat/mode as their names."""

    RESTING = "RESTING"
    OBSERVING = "OBSERVING"
    STALKING = "STALKING"
    PLAYING = "PLAYING"
    GROOMING = "GROOMING"
    EXPLORING = "EXPLORING"

    @classmethod
    def parse(cls, value: str) -> Mode:
        try:
            return cls(str(value).strip().upper())
        except ValueError:
            valid = ", ".join(m.value for m in cls)
            raise UnknownIdError(f"unknown mode {value!r}; valid modes are {valid}") from None


def as_vector(values: object, size: int, what: str) -> np.ndarray:
    """Return ``values`` as a finite float64 vector of ``size`` or raise a ContractError."""
    try:
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise SizeError(f"{what}: not a numeric array ({exc})") from None
    if arr.size != size:
        raise SizeError(f"{what}: expected {size} values, got {arr.size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise NonFiniteError(
            f"{what}: non-finite value at index {int(np.flatnonzero(bad)[0])}; "
            "send finite numbers only"
        )
    return arr


def _check_bounds(
    values: np.ndarray, lower: np.ndarray, upper: np.ndarray, what: str, tol: float = 0.0
) -> None:
    bad = (values < lower - tol) | (values > upper + tol)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise RangeError(
            f"{what}[{robot.JOINT_NAMES[i]}] = {values[i]:.4g} is outside "
            f"[{lower[i]:.4g}, {upper[i]:.4g}]"
        )


# Targets slightly past a joint stop are harmless (the PD pushes into the stop); far past is
# a bug in the sender (wrong units, wrong order), so we reject it.
JOINT_TARGET_TOLERANCE = 0.1


#: What MotorCommand.validated accepts, as rows in MotorCommand.FIELDS order.
_COMMAND_LOWER = np.stack([robot.JOINT_LOWER - JOINT_TARGET_TOLERANCE, -robot.VELOCITY_LIMIT,
                           np.zeros(robot.NUM_JOINTS), np.zeros(robot.NUM_JOINTS),
                           -robot.EFFORT_LIMIT])
_COMMAND_UPPER = np.stack([robot.JOINT_UPPER + JOINT_TARGET_TOLERANCE, robot.VELOCITY_LIMIT,
                           np.full(robot.NUM_JOINTS, robot.KP_MAX),
                           np.full(robot.NUM_JOINTS, robot.KD_MAX), robot.EFFORT_LIMIT])


@dataclass(frozen=True)
class MotorCommand:
    """One low-level command per motor: tau = kp (q - q_m) + kd (dq - dq_m) + tau_ff.

    Fields are 12-vectors in JOINT_NAMES order. Maps 1:1 onto a Unitree LowCmd motor entry.
    """

    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau: np.ndarray

    FIELDS = ("q", "dq", "kp", "kd", "tau")

    @classmethod
    def create(
        cls,
        q: object,
        kp: object,
        kd: object,
        dq: object = 0.0,
        tau: object = 0.0,
    ) -> MotorCommand:
        """Build and validate a command; scalars broadcast to all 12 joints."""
        # Fast path (every skill builds one or more per 20 ms tick): one 5 x 12 matrix, one
        # finiteness and one range check; anything it does not pass takes the per-field
        # checks below, which name the field and joint at fault.
        fields = np.empty((len(cls.FIELDS), robot.NUM_JOINTS))
        try:
            fields[0], fields[1], fields[2], fields[3], fields[4] = q, dq, kp, kd, tau
        except (TypeError, ValueError):
            pass
        else:
            if (np.isfinite(fields).all() and (fields >= _COMMAND_LOWER).all()
                    and (fields <= _COMMAND_UPPER).all()):
                fields.setflags(write=False)
                return cls(q=fields[0], dq=fields[1], kp=fields[2], kd=fields[3],
                           tau=fields[4])
        n = robot.NUM_JOINTS
        return cls.validated(
            q=np.broadcast_to(np.asarray(q, dtype=np.float64), (n,)).copy(),
            dq=np.broadcast_to(np.asarray(dq, dtype=np.float64), (n,)).copy(),
            kp=np.broadcast_to(np.asarray(kp, dtype=np.float64), (n,)).copy(),
            kd=np.broadcast_to(np.asarray(kd, dtype=np.float64), (n,)).copy(),
            tau=np.broadcast_to(np.asarray(tau, dtype=np.float64), (n,)).copy(),
        )

    @classmethod
    def validated(cls, **fields: object) -> MotorCommand:
        """Check sizes, finiteness and ranges of every field; raise a ContractError."""
        n = robot.NUM_JOINTS
        arrs = {k: as_vector(fields[k], n, f"motor command {k}") for k in cls.FIELDS}
        _check_bounds(
            arrs["q"], robot.JOINT_LOWER, robot.JOINT_UPPER, "motor command q",
            JOINT_TARGET_TOLERANCE,
        )
        _check_bounds(arrs["dq"], -robot.VELOCITY_LIMIT, robot.VELOCITY_LIMIT, "motor command dq")
        zeros = np.zeros(n)
        _check_bounds(arrs["kp"], zeros, np.full(n, robot.KP_MAX), "motor command kp")
        _check_bounds(arrs["kd"], zeros, np.full(n, robot.KD_MAX), "motor command kd")
        _check_bounds(arrs["tau"], -robot.EFFORT_LIMIT, robot.EFFORT_LIMIT, "motor command tau")
        for a in arrs.values():
            a.setflags(write=False)
        return cls(**arrs)

    @classmethod
    def damping(cls, q: object | None = None, kd: float = robot.DAMPING_KD) -> MotorCommand:
        """The safe mode: no stiffness, joint damping only."""
        q = robot.HOME_POSE if q is None else np.clip(q, robot.JOINT_LOWER, robot.JOINT_UPPER)
        return cls.create(q=q, kp=0.0, kd=kd)

    def with_q(self, q: object) -> MotorCommand:
        """The same command with other joint targets (validated)."""
        return MotorCommand.create(q=q, kp=self.kp, kd=self.kd, dq=self.dq, tau=self.tau)

    def as_matrix(self) -> np.ndarray:
        """12 x 5 matrix, columns q, dq, kp, kd, tau (the wire layout)."""
        return np.stack([self.q, self.dq, self.kp, self.kd, self.tau], axis=1)

    def torque(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Motor torque this command produces at joint state (q, dq), clipped to what the
        motors can give at that speed (``robot.torque_limits``)."""
        tau = self.kp * (self.q - q) + self.kd * (self.dq - dq) + self.tau
        return np.clip(tau, *robot.torque_limits(dq))


@dataclass(frozen=True)
class JointSample:
    """Content of /joint_states, in JOINT_NAMES order."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class ImuSample:
    """Content of /imu/data in imu_link: orientation (w, x, y, z, imu_link in odom), gyro, accel."""

    orientation: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class BaseSample:
    """Content of /odom: base_link pose in odom (quat w, x, y, z) and twist in base_link."""

    position: np.ndarray
    orientation: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class RobotState:
    """Everything the robot side reports at one instant (sim time or robot clock, seconds)."""

    stamp: float
    joints: JointSample
    imu: ImuSample
    base: BaseSample

    @functools.cached_property
    def projected_gravity(self) -> np.ndarray:
        """Unit gravity direction in imu_link: (0, 0, -1) when level, z > -0.5 when fallen.

        Computed once per state (fall checks, the estimator and the policies all read it
        every tick) and read-only, as the state's other arrays are meant to be."""
        gravity = projected_gravity(self.imu.orientation)
        gravity.setflags(write=False)
        return gravity


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat_wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """World gravity direction (0, 0, -1) expressed in the body frame of ``quat_wxyz``."""
    # Third row of R, negated: R^T @ (0, 0, -1).
    w, x, y, z = quat_wxyz
    return -np.array([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)])


def yaw_of(quat_wxyz: np.ndarray) -> float:
    """Heading (rotation about world z) of a quaternion (w, x, y, z)."""
    w, x, y, z = quat_wxyz
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


MOOD_LABELS: tuple[str, ...] = (
    "energy",
    "alertness",
    "sociability",
    "curiosity",
    "comfort",
    "play",
)


@dataclass(frozen=True)
class Mood:
    """The 6-dim mood latent in [-1, 1]; dims 3-5 weight curiosity, comfort and play."""

    values: np.ndarray = field(default_factory=lambda: np.zeros(len(MOOD_LABELS)))

    @classmethod
    def validated(cls, values: object) -> Mood:
        arr = as_vector(values, len(MOOD_LABELS), "mood")
        if np.any(np.abs(arr) > 1.0 + 1e-6):
            i = int(np.flatnonzero(np.abs(arr) > 1.0 + 1e-6)[0])
            raise RangeError(f"mood[{MOOD_LABELS[i]}] = {arr[i]:.4g} is outside [-1, 1]")
        return cls(arr)

    def __getitem__(self, label: str) -> float:
        return float(self.values[MOOD_LABELS.index(label)])
