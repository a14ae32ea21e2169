"""Walk evaluation: command-grid tracking, random-command rollouts, pushes, inference timing.

Tracking is measured on the instantaneous trunk velocity in base_link (what /odom reports),
after a settling time. ``linear_rmse`` is the RMS of the planar error vector
sqrt(mean((vx - cx)^2 + (vy - cy)^2)); the per-axis RMSEs are reported too.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import robot
from petcat_sim.physics_shift import PhysicsShift
from petcat_skills.velocity_estimator import VelocityEstimator
from petcat_skills.walk.env import PushConfig, WalkEnv, eval_config

Policy = Callable[[np.ndarray], np.ndarray]

#: The issue's grid: single-axis commands (vx, vy, wz).
GRID: tuple[tuple[float, float, float], ...] = (
    *[(vx, 0.0, 0.0) for vx in (-0.5, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 1.5)],
    *[(0.0, vy, 0.0) for vy in (-0.3, 0.3)],
    *[(0.0, 0.0, wz) for wz in (-1.0, -0.3, 0.3, 1.0)],
)
#: Targets (issue 4): on every grid command with |command| >= 0.1.
LINEAR_RMSE_TARGET = 0.06
YAW_RMSE_TARGET = 0.15
LATENCY_LINEAR_RMSE_TARGET = 0.10
#: Targets (issue 14) when the velocity input is estimated from what a Go1 measures.
ESTIMATED_LINEAR_RMSE_TARGET = 0.08
ESTIMATED_YAW_RMSE_TARGET = 0.20


@dataclass
class TrackingResult:
    command: tuple[float, float, float]
    latency_steps: int
    mean: tuple[float, float, float]
    rmse_axes: tuple[float, float, float]
    linear_rmse: float
    yaw_rmse: float
    fell: bool
    #: the shifted physics' draw (petcat_sim.physics_shift), None in the nominal physics
    physics: dict | None = None

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def track_command(
    policy: Policy,
    command: tuple[float, float, float],
    latency_steps: int = 0,
    seconds: float = 10.0,
    settle: float = 2.0,
    seed: int = 0,
    velocity_estimator: VelocityEstimator | None = None,
    physics_shift: PhysicsShift | None = None,
) -> TrackingResult:
    """Hold ``command`` for ``seconds`` from standing; measure after ``settle`` seconds.
    With ``velocity_estimator`` the policy observes its estimate instead of the odometry;
    with ``physics_shift`` it walks in that physics (one seeded draw)."""
    env = WalkEnv(eval_config(latency_steps=latency_steps, fixed_command=command,
                              episode_seconds=seconds, physics_shift=physics_shift), seed=seed,
                  velocity_estimator=velocity_estimator)
    obs, _ = env.reset(seed=seed)
    settle_steps = int(round(settle / 0.02))
    vel = []
    fell = False
    for k in range(env.max_steps):
        obs, _, fell, _, info = env.step(policy(obs))
        if fell:
            break
        if k >= settle_steps:
            vel.append(info["velocity"])
    v = np.array(vel) if vel else np.full((1, 3), np.nan)
    err = v - np.asarray(command)
    return TrackingResult(
        command=tuple(float(c) for c in command),
        latency_steps=latency_steps,
        mean=tuple(float(x) for x in v.mean(0)),
        rmse_axes=tuple(float(x) for x in np.sqrt(np.mean(err**2, axis=0))),
        linear_rmse=float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))),
        yaw_rmse=float(np.sqrt(np.mean(err[:, 2] ** 2))),
        fell=bool(fell),
        physics=env.shift_sample.as_dict() if env.shift_sample else None,
    )


def passes(result: TrackingResult, linear_target: float, yaw_target: float) -> bool:
    return (not result.fell and result.linear_rmse <= linear_target
            and result.yaw_rmse <= yaw_target)


@dataclass
class RolloutSummary:
    rollouts: int
    falls: int
    seconds: float
    push_speed: float
    linear_rmse: float
    yaw_rmse: float
    #: per fall: the rollout, the second it fell and the shifted physics' draw (or None)
    fell: list[dict] = dataclasses.field(default_factory=list)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def random_command_rollouts(
    policy: Policy,
    rollouts: int = 100,
    seconds: float = 30.0,
    push_speed: float = 0.0,
    push_interval: float = 5.0,
    latency_steps: int = 0,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    velocity_estimator: VelocityEstimator | None = None,
    physics_shift: PhysicsShift | None = None,
) -> RolloutSummary:
    """Commands from the training distribution (standing, single-axis, combined, slow-weighted)
    changing every 1-4 s; optionally a sideways shove of ``push_speed`` every ``push_interval``
    seconds. Tracking RMSE counts from 1 s after each command change."""
    cfg = eval_config(latency_steps=latency_steps, episode_seconds=seconds,
                      push=PushConfig(speed=push_speed, interval=(push_interval,) * 2,
                                      lateral=True),
                      physics_shift=physics_shift)
    fell_in: list[dict] = []
    sq_lin, sq_yaw, n = 0.0, 0.0, 0
    for r in range(rollouts):
        env = WalkEnv(cfg, seed=seed + r, velocity_estimator=velocity_estimator)
        obs, _ = env.reset(seed=seed + r)
        since_change, last_cmd = 0, env.command.copy()
        for step in range(env.max_steps):
            obs, _, fell, _, info = env.step(policy(obs))
            if fell:
                fell_in.append({"rollout": r, "seed": seed + r,
                                "at_s": round((step + 1) * robot.CONTROL_DT, 2),
                                "physics": env.shift_sample.as_dict() if env.shift_sample
                                else None})
                break
            since_change = 0 if not np.array_equal(info["command"], last_cmd) else since_change + 1
            last_cmd = info["command"]
            if since_change >= 50:
                err = info["velocity"] - info["command"]
                sq_lin += float(np.sum(err[:2] ** 2))
                sq_yaw += float(err[2] ** 2)
                n += 1
        if progress:
            progress(r)
    return RolloutSummary(rollouts, len(fell_in), seconds, push_speed,
                          float(np.sqrt(sq_lin / max(n, 1))), float(np.sqrt(sq_yaw / max(n, 1))),
                          fell_in)


def inference_latency(policy: Policy, calls: int = 5000, seed: int = 0) -> dict:
    """Wall time of single observations through ``policy`` (call from one thread)."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(calls, 48)).astype(np.float32)
    for o in obs[:200]:
        policy(o)
    times = np.empty(calls)
    for i, o in enumerate(obs):
        t0 = time.perf_counter()
        policy(o)
        times[i] = time.perf_counter() - t0
    ms = times * 1e3
    return {"calls": calls, "p50_ms": float(np.percentile(ms, 50)),
            "p99_ms": float(np.percentile(ms, 99)), "max_ms": float(ms.max())}
