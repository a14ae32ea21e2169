"""Sensor noise of the skill training envs (no rclpy): zero-mean Gaussian noise on the
``RobotState`` a robot reports, before the shared observation function reads it, so noise
never needs a second observation function. Used by the walk and crouch envs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py.types import RobotState


@dataclass
class SensorNoise:
    """Standard deviations of zero-mean Gaussian noise on the reported robot state."""

    joint_position: float = 0.01  # rad
    joint_velocity: float = 0.4  # rad/s
    gyro: float = 0.08  # rad/s
    tilt: float = 0.02  # rad, random small rotation of the IMU orientation
    linear_velocity: float = 0.05  # m/s, odometry twist
    # Signals only the velocity estimator reads; 0 draws nothing, so the policies' training
    # streams stay what they were.
    accelerometer: float = 0.0  # m/s^2
    joint_effort: float = 0.0  # N m, the motors' torque estimate


NO_NOISE = SensorNoise(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _small_rotation(rng: np.random.Generator, sigma: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a random rotation with angle about N(0, sigma)."""
    axis_angle = rng.normal(0.0, sigma, size=3)
    angle = float(np.linalg.norm(axis_angle))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis_angle / angle])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def _plus_noise(x: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    return x + rng.normal(0, sigma, x.shape) if sigma > 0 else x


def noisy_state(state: RobotState, rng: np.random.Generator, noise: SensorNoise) -> RobotState:
    """``state`` as a noisy sensor suite would report it."""
    if noise == NO_NOISE:
        return state
    j, imu, base = state.joints, state.imu, state.base
    quat = _quat_mul(imu.orientation, _small_rotation(rng, noise.tilt))
    return dataclasses.replace(
        state,
        joints=dataclasses.replace(
            j,
            position=j.position + rng.normal(0, noise.joint_position, j.position.shape),
            velocity=j.velocity + rng.normal(0, noise.joint_velocity, j.velocity.shape),
            effort=_plus_noise(j.effort, rng, noise.joint_effort),
        ),
        imu=dataclasses.replace(
            imu,
            orientation=quat / np.linalg.norm(quat),
            angular_velocity=imu.angular_velocity + rng.normal(0, noise.gyro, 3),
            linear_acceleration=_plus_noise(imu.linear_acceleration, rng, noise.accelerometer),
        ),
        base=dataclasses.replace(
            base,
            linear_velocity=base.linear_velocity + rng.normal(0, noise.linear_velocity, 3),
            angular_velocity=base.angular_velocity + rng.normal(0, noise.gyro, 3),
        ),
    )
