"""The walk policy's command map: how a target (vx, vy, wz) becomes a command the gait
network walks at, and how much its joint offsets are shrunk.

The teacher (and a network that imitates it) stands still below |vx|, |vy| ~ 0.3 m/s and
|wz| ~ 0.5 rad/s: its gait only switches on for commands it was trained to walk at. Two
knobs of its interface reach below that: an amplified command c' (which switches the gait
on) and a shrunken action, q* = q_home + 0.5 * alpha * a with alpha < 1 (shorter, lower
steps), where the gait network sees its own unshrunk last action a = last / alpha.
Measured on this physics core: c' = 0.35, alpha = 0.6 walks at 0.08 m/s with 0.03 m/s of
ripple. Sideways the shrunken gait is fragile (falls at c' 0.3-0.35 with alpha 0.7-0.8), so
only vx and wz use alpha < 1.

``calibrate`` measures the single-axis speed of a gait network over a grid of (c', alpha);
``build_command_map`` inverts that table into ``CommandMap``, a TorchScript-able module with
regular-grid lookup tables: alpha = the largest alpha any commanded axis asks for (a
piecewise-linear schedule per axis), c'_i = G_i(c_i, alpha).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from petcat_msgs_py import robot
from petcat_skills.observation import PROPRIO_SIZE

#: Index range of the last action inside the shared observation.
LAST_ACTION = slice(PROPRIO_SIZE - robot.NUM_JOINTS, PROPRIO_SIZE)
#: Observation entries of the measured (vx, vy) at the IMU and the yaw rate (gyro z).
MEASURED_VELOCITY = (0, 1, 5)
#: A gait network in its own (teacher) coordinates: observation -> unshrunk action.
GaitPolicy = Callable[[np.ndarray], np.ndarray]


@dataclass
class CalibrationGrid:
    """(c', alpha) grid measured per axis; c' stays inside the teacher's training range."""

    commands: tuple[tuple[float, ...], ...] = (
        (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.8, 1.0, 1.25, 1.5,
         -0.25, -0.3, -0.35, -0.4, -0.5, -0.6, -0.8, -1.0, -1.25),
        (0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, -0.3, -0.35, -0.4, -0.45, -0.5, -0.6, -0.7),
        (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, -0.5, -0.6, -0.7, -0.8, -0.9, -1.0, -1.2),
    )
    alphas: tuple[tuple[float, ...], ...] = (
        (0.6, 0.7, 0.8, 0.9, 1.0),
        (1.0,),
        (0.8, 0.85, 0.9, 0.95, 1.0),
    )
    seconds: float = 8.0
    settle: float = 2.0


#: A tiny grid (seconds of compute) for CI smoke runs: two walking commands per half-axis.
SMOKE_GRID = CalibrationGrid(
    commands=((0.5, 1.0, -0.5, -1.0), (0.4, 0.6, -0.4, -0.6), (0.9, 1.2, -0.9, -1.2)),
    alphas=((1.0,), (1.0,), (1.0,)),
    seconds=3.0, settle=1.5,
)


def shrunk_observation(obs: np.ndarray, command: np.ndarray, alpha: float) -> np.ndarray:
    """The observation in gait-network coordinates: last action / alpha, command c'."""
    out = np.array(obs, dtype=np.float32, copy=True)
    out[LAST_ACTION] = out[LAST_ACTION] / alpha
    out[PROPRIO_SIZE:] = command
    return out


def calibrate(gait: GaitPolicy, grid: CalibrationGrid | None = None, seed: int = 0) -> dict:
    """Mean and std of the single-axis speed of ``alpha * gait`` at each (c', alpha): nominal
    model, no noise, no latency, from standing. ``mean`` is None where it fell."""
    from petcat_skills.walk.env import WalkEnv, eval_config

    grid = grid or CalibrationGrid()
    rows = []
    for axis in range(3):
        for c in grid.commands[axis]:
            for alpha in grid.alphas[axis]:
                command = np.zeros(3)
                command[axis] = c
                env = WalkEnv(eval_config(episode_seconds=grid.seconds), seed=seed)
                obs, _ = env.reset(seed=seed)
                settle = int(round(grid.settle / robot.CONTROL_DT))
                speeds, fell = [], False
                for k in range(env.max_steps):
                    action = alpha * gait(shrunk_observation(obs, command, alpha))
                    obs, _, fell, _, info = env.step(action)
                    if fell:
                        break
                    if k >= settle:
                        speeds.append(info["velocity"][axis])
                rows.append({
                    "axis": axis, "command": float(c), "alpha": float(alpha),
                    "mean": None if fell else float(np.mean(speeds)),
                    "std": None if fell else float(np.std(speeds)),
                })
    return {"grid": dataclasses.asdict(grid), "rows": rows}


@dataclass
class CommandMapConfig:
    """alpha schedule per axis: piecewise-linear knots (|target|, alpha); the map uses the
    largest alpha any commanded axis asks for."""

    alpha_knots: tuple[tuple[tuple[float, float], ...], ...] = (
        ((0.15, 0.6), (0.5, 1.0)),
        ((0.0, 1.0), (1.0, 1.0)),  # sideways: never shrunk
        ((0.2, 0.9), (0.28, 1.0)),
    )
    #: below this |target| an axis counts as not commanded; c' ramps linearly from 0 to it
    standstill: tuple[float, float, float] = (0.04, 0.04, 0.06)
    #: a measured speed above this also sets alpha: braking from 1.4 m/s, or catching a
    #: shove, needs full-size steps whatever the new target is
    moving: tuple[float, float, float] = (0.25, 0.25, 0.4)
    #: a calibrated speed counts as walking above this
    walking_speed: tuple[float, float, float] = (0.04, 0.04, 0.06)
    #: c' stays inside the teacher's command box
    teacher_limit: tuple[float, float, float] = (1.5, 0.7, 1.2)
    #: lookup-table resolution: target step (per axis range) and alpha levels
    target_range: tuple[float, float, float] = (1.6, 0.6, 1.2)
    target_points: int = 161
    alpha_levels: tuple[float, ...] = (0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0)


def _walking_rows(calibration: dict, axis: int, sign: int,
                  walking: float) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """alpha -> (|c'| sorted, speed made monotone) over the walking rows of one half-axis."""
    rows = [r for r in calibration["rows"] if r["axis"] == axis]
    out = {}
    for alpha in sorted({r["alpha"] for r in rows}):
        pts = sorted(
            (abs(r["command"]), sign * r["mean"]) for r in rows
            if r["alpha"] == alpha and np.sign(r["command"]) == sign
            and r["mean"] is not None and sign * r["mean"] >= walking
        )
        if len(pts) >= 2:
            out[alpha] = (np.array([p[0] for p in pts]),
                          np.maximum.accumulate(np.array([p[1] for p in pts])))
    return out


def _invert(row: tuple[np.ndarray, np.ndarray], speed: float) -> float:
    """|c'| that walks at ``speed``: below the row's slowest walk, its slowest command (closer
    than standing); above its fastest, the last slope extrapolated."""
    cmd, measured = row
    if speed > measured[-1] and measured[-1] > measured[-2]:
        slope = (cmd[-1] - cmd[-2]) / (measured[-1] - measured[-2])
        return float(cmd[-1] + slope * (speed - measured[-1]))
    return float(np.interp(speed, measured, cmd))


def _invert_at_alpha(table: dict[float, tuple[np.ndarray, np.ndarray]], speed: float,
                     alpha: float) -> float:
    levels = sorted(table)
    lo = max([a for a in levels if a <= alpha], default=levels[0])
    hi = min([a for a in levels if a >= alpha], default=levels[-1])
    w = 0.0 if hi == lo else (alpha - lo) / (hi - lo)
    return (1 - w) * _invert(table[lo], speed) + w * _invert(table[hi], speed)


def merge_calibrations(calibration: dict, fallback: dict,
                       config: CommandMapConfig | None = None) -> tuple[dict, list[str]]:
    """``calibration`` with every half-axis that has no walking rows taken from ``fallback``
    (e.g. a barely trained gait network measured against the teacher's table); returns the
    merged table and the names of the half-axes that were replaced."""
    cfg = config or CommandMapConfig()
    rows, replaced = list(calibration["rows"]), []
    for axis in range(3):
        for sign in (1, -1):
            if not _walking_rows(calibration, axis, sign, cfg.walking_speed[axis]):
                replaced.append(f"{'+-'[sign < 0]}{('vx', 'vy', 'wz')[axis]}")
                rows = [r for r in rows if not (r["axis"] == axis
                                                and np.sign(r["command"]) == sign)]
                rows += [r for r in fallback["rows"] if r["axis"] == axis
                         and np.sign(r["command"]) == sign]
    return {**calibration, "rows": rows, "replaced_from_fallback": replaced}, replaced


def build_command_map(calibration: dict, config: CommandMapConfig | None = None) -> CommandMap:
    """Invert a calibration table into lookup tables G_i(target, alpha)."""
    cfg = config or CommandMapConfig()
    alphas = np.asarray(cfg.alpha_levels, dtype=np.float64)
    tables = np.zeros((3, len(alphas), cfg.target_points))
    for axis in range(3):
        targets = np.linspace(-cfg.target_range[axis], cfg.target_range[axis], cfg.target_points)
        halves = {s: _walking_rows(calibration, axis, s, cfg.walking_speed[axis]) for s in (1, -1)}
        for j, alpha in enumerate(alphas):
            for k, t in enumerate(targets):
                sign = 1 if t >= 0 else -1
                table = halves[sign]
                if not table:
                    raise ValueError(f"calibration has no walking rows for {'+-'[sign < 0]}"
                                     f"{('vx', 'vy', 'wz')[axis]}; widen its command grid")
                stand = cfg.standstill[axis]
                mag = _invert_at_alpha(table, max(abs(t), stand), alpha)
                if abs(t) < stand:
                    mag *= abs(t) / stand
                tables[axis, j, k] = sign * min(mag, cfg.teacher_limit[axis])
    return CommandMap(tables, alphas, np.asarray(cfg.target_range), cfg)


class CommandMap(nn.Module):
    """(B, 3) targets -> ((B, 3) gait commands c', (B, 1) alpha); TorchScript-able.

    The bilinear lookup of G_i(target, alpha) is written as hat-function weights on the two
    regular grids and one batched matmul, so a call is a couple of dozen tensor ops whatever the
    table size (a policy call has to stay well under a millisecond on a loaded CPU)."""

    def __init__(self, tables: np.ndarray, alphas: np.ndarray, target_range: np.ndarray,
                 config: CommandMapConfig) -> None:
        super().__init__()
        _, n_alpha, n_points = tables.shape
        steps = np.diff(alphas)
        if not np.allclose(steps, steps[0]):
            raise ValueError(f"alpha levels {alphas} must be evenly spaced")
        # stored (axis, point, alpha) for one batched matmul over the axes
        self.register_buffer("tables", torch.as_tensor(tables, dtype=torch.float32)
                             .transpose(1, 2).contiguous())
        # closed-loop trim (see ``trim``): offset of every c'_i when axis j alone is commanded,
        # on the same target points, stored (j, point, i); zero until trimmed
        self.register_buffer("residual", torch.zeros(3, n_points, 3))
        self.register_buffer("alpha_grid", torch.arange(n_alpha, dtype=torch.float32))
        self.register_buffer("point_grid", torch.arange(n_points, dtype=torch.float32))
        self.alpha0: float = float(alphas[0])
        self.alpha_scale: float = float(1.0 / steps[0])
        self.register_buffer("target_range", torch.as_tensor(target_range, dtype=torch.float32))
        self.register_buffer("point_scale", torch.as_tensor(
            (n_points - 1) / (2 * np.asarray(target_range)), dtype=torch.float32))
        for knots in config.alpha_knots:
            if len(knots) != 2:
                raise ValueError(f"alpha schedule {knots}: give exactly two knots per axis "
                                 "(alpha is clamped-linear in |target| between them)")
        knots = np.array(config.alpha_knots, dtype=np.float64)  # (axis, knot, (x, y))
        x0, y0, x1, y1 = knots[:, 0, 0], knots[:, 0, 1], knots[:, 1, 0], knots[:, 1, 1]
        slope = (y1 - y0) / (x1 - x0)
        self.register_buffer("knot_slope", torch.as_tensor(slope, dtype=torch.float32))
        self.register_buffer("knot_offset", torch.as_tensor(y0 - slope * x0,
                                                            dtype=torch.float32))
        self.register_buffer("alpha_lo", torch.as_tensor(np.minimum(y0, y1), dtype=torch.float32))
        self.register_buffer("alpha_hi", torch.as_tensor(np.maximum(y0, y1), dtype=torch.float32))
        self.register_buffer("standstill", torch.as_tensor(config.standstill,
                                                           dtype=torch.float32))
        self.register_buffer("teacher_limit", torch.as_tensor(config.teacher_limit,
                                                              dtype=torch.float32))
        self.register_buffer("moving", torch.as_tensor(config.moving, dtype=torch.float32))

    def alpha(self, target: torch.Tensor, measured: torch.Tensor) -> torch.Tensor:
        """(B, 1): the largest alpha a commanded axis asks for, counting an axis the robot is
        moving fast along at its measured speed; 1 when no axis counts."""
        target_mag = torch.abs(target)
        measured_mag = torch.abs(measured)
        moving = measured_mag >= self.moving
        mags = torch.maximum(target_mag, measured_mag * moving)
        per_axis = torch.clamp(torch.addcmul(self.knot_offset, mags, self.knot_slope),
                               self.alpha_lo, self.alpha_hi)
        counts = (target_mag >= self.standstill) | moving
        best = (per_axis * counts).amax(dim=1, keepdim=True)
        return best + (best <= 0.0).to(best.dtype)

    def forward(self, target: torch.Tensor,
                measured: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Gait commands and alpha for targets (B, 3) at measured (vx, vy, wz) (B, 3)."""
        alpha = self.alpha(target, measured)
        # hat weights on the alpha levels (B, A) and on each axis' target points (B, 3, N)
        ua = (alpha - self.alpha0) * self.alpha_scale
        wa = torch.relu(1.0 - torch.abs(ua - self.alpha_grid))
        clamped = torch.clamp(target, -self.target_range, self.target_range)
        ut = (clamped + self.target_range) * self.point_scale
        wt = torch.relu(1.0 - torch.abs(ut.unsqueeze(2) - self.point_grid))
        per_axis = wt.transpose(0, 1)  # (3, B, N)
        per_level = torch.bmm(per_axis, self.tables)  # (3, B, A)
        trim = torch.bmm(per_axis, self.residual).sum(dim=0)  # (B, 3)
        command = (per_level * wa).sum(dim=2).t() + trim
        return torch.clamp(command, -self.teacher_limit, self.teacher_limit), alpha

    def target_points(self) -> np.ndarray:
        """(3, N) target values of the table points of each axis."""
        r = self.target_range.numpy()[:, None]
        n = self.point_grid.shape[0]
        return np.linspace(-1.0, 1.0, n)[None, :] * r

    def set_trim(self, nodes: tuple[tuple[float, ...], ...], offsets: list[np.ndarray]) -> None:
        """Residual offsets (len(nodes[j]), 3) at the single-axis targets ``nodes[j]``,
        interpolated linearly (0 at target 0, held beyond the outermost nodes)."""
        points = self.target_points()
        residual = np.zeros((3, points.shape[1], 3))
        for j in range(3):
            xs = np.array([0.0, *nodes[j]])
            order = np.argsort(xs)
            for i in range(3):
                ys = np.array([0.0, *offsets[j][:, i]])
                residual[j, :, i] = np.interp(points[j], xs[order], ys[order])
        self.residual.copy_(torch.as_tensor(residual, dtype=torch.float32))

    def numpy(self, target: np.ndarray,
              measured: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """One target (at rest unless ``measured`` (vx, vy, wz) is given)."""
        m = np.zeros(3) if measured is None else measured
        with torch.no_grad():
            c, a = self(torch.as_tensor(np.asarray(target, dtype=np.float32))[None],
                        torch.as_tensor(np.asarray(m, dtype=np.float32))[None])
        return c[0].numpy().astype(np.float64), float(a[0, 0])

    def of_observation(self, obs: np.ndarray) -> tuple[np.ndarray, float]:
        """Gait command and alpha for one shared observation (its target and velocity)."""
        return self.numpy(obs[PROPRIO_SIZE:], obs[list(MEASURED_VELOCITY)])


@dataclass
class TrimConfig:
    """Closed-loop trim of a whole policy on single-axis commands (nominal model)."""

    #: targets per axis; deliberately off the evaluation grid's values where it can be
    nodes: tuple[tuple[float, ...], ...] = (
        (-1.0, -0.7, -0.35, -0.12, 0.12, 0.25, 0.4, 0.7, 1.2, 1.5),
        (-0.5, -0.25, 0.25, 0.5),
        (-1.0, -0.7, -0.45, -0.2, 0.2, 0.45, 0.7, 1.0),
    )
    iterations: int = 3
    #: fraction of the measured error (m/s or rad/s) added to c' per iteration
    gain: float = 0.6
    seconds: float = 8.0
    settle: float = 2.0


SMOKE_TRIM = TrimConfig(nodes=((-0.5, 0.5), (0.3,), (1.0,)), iterations=1, seconds=2.0,
                        settle=1.0)


def trim(policy: nn.Module, config: TrimConfig | None = None, seed: int = 0) -> list[dict]:
    """Fixed-point correction of ``policy.command_map`` so the whole policy (gait network
    and map) walks at the target on each node, with no drift on the other axes: every
    iteration measures the mean (vx, vy, wz) at each node and adds gain * error to that
    node's offsets. Returns the per-iteration errors."""
    from petcat_skills.walk.env import WalkEnv, eval_config

    cfg = config or TrimConfig()
    cmap = policy.command_map
    offsets = [np.zeros((len(n), 3)) for n in cfg.nodes]
    log = []
    for it in range(cfg.iterations + 1):
        cmap.set_trim(cfg.nodes, offsets)
        errors = []
        for j in range(3):
            for k, t in enumerate(cfg.nodes[j]):
                command = np.zeros(3)
                command[j] = t
                env = WalkEnv(eval_config(fixed_command=tuple(command),
                                          episode_seconds=cfg.seconds), seed=seed)
                obs, _ = env.reset(seed=seed)
                settle = int(round(cfg.settle / robot.CONTROL_DT))
                vel = []
                for step in range(env.max_steps):
                    obs, _, fell, _, info = env.step(policy.act(obs))
                    if fell:
                        break
                    if step >= settle:
                        vel.append(info["velocity"])
                err = command - (np.mean(vel, axis=0) if vel else np.zeros(3))
                errors.append({"command": command.tolist(), "error": err.tolist(),
                               "fell": bool(fell)})
                if it < cfg.iterations and not fell:
                    offsets[j][k] += cfg.gain * err
        worst = max(float(np.abs(e["error"]).max()) for e in errors)
        log.append({"iteration": it, "worst_mean_error": worst, "nodes": errors})
    return log
