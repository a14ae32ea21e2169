#!/usr/bin/env python3
"""Train the body-velocity estimator (models/velocity_estimator.pt) on CPU.

    python scripts/train_velocity_estimator.py             # -> models/velocity_estimator.pt
    python scripts/train_velocity_estimator.py --smoke     # seconds, for CI; never touches models/

A real Go1 does not measure its trunk's linear velocity, which the walk policy observes.
The estimator (petcat_skills/velocity_estimator.py) infers it from 0.2 s of joint
position / velocity / torque and IMU readings. Training is supervised regression on walk
rollouts in the training world (randomised model, sensor noise, latency, pushes, random
commands), DAgger style: round 0 walks on the odometry's velocity, every later round walks
on the estimate of the round before, so the data covers the states the estimator's own
errors lead to. Each round's data is scored before it is trained on (a held-out, in-the-loop
error), then aggregated and refit.

Outputs in --run-dir: rounds.csv, learning_curve.png, velocity_estimator.pt, report.json;
with --install (default) the model goes to models/ with its MANIFEST.json entry.
"""

from __future__ import annotations

import csv
import json
import os
import pathlib
import platform
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
from tqdm import tqdm

REPO = pathlib.Path(__file__).resolve().parents[2]

from petcat_runtime import manifest  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.observation import imu_linear_velocity  # noqa: E402
from petcat_skills.policy import load_policy, load_policy_file  # noqa: E402
from petcat_skills.sensor_noise import SensorNoise  # noqa: E402
from petcat_skills.velocity_estimator import (  # noqa: E402
    MODEL_NAME,
    EstimatorMetadata,
    VelocityEstimator,
    VelocityNet,
    export_estimator,
)
from petcat_skills.walk.env import PushConfig, WalkEnv, WalkEnvConfig  # noqa: E402

PROVENANCE = ("supervised MLP on DAgger-style walk rollouts (the estimate in the loop from "
              "round 1 on) in the randomised training world")


@dataclass
class Args:
    """Command line of train_velocity_estimator.py (every field is a --flag)."""

    rounds: int = 5  # collect / aggregate / refit rounds (round 0 walks on the odometry)
    steps_per_round: int = 40_000  # control steps (20 ms) collected per round
    updates_per_round: int = 3000  # Adam minibatch steps on the aggregate after each round
    batch_size: int = 1024
    learning_rate: float = 1e-3
    hidden: str = "256,128"  # hidden layer sizes of the MLP
    episode_seconds: float = 20.0
    push_speed: float = 0.5  # m/s shove every 2-6 s in collection (what pushes look like)
    command_delay: float = 0.0  # most extra command delay (s) per episode (0.020: 0-40 ms)
    seed: int = 0  # seed of the collection envs (episode k of round r: seed + 1000 r + k)
    policy: str = "models/walk.pt"  # the walk policy that drives the rollouts
    eval_steps: int = 20_000  # control steps of a final in-the-loop check on unseen seeds
    run_dir: str = "runs/velocity_estimator"
    install: bool = True  # copy the result to models/ and record it in MANIFEST.json
    models_dir: str = "models"
    torch_threads: int = 1
    smoke: bool = False  # tiny sizes, for CI (implies --no-install)


def smoke_sized(args: Args) -> Args:
    return replace(args, rounds=2, steps_per_round=300, updates_per_round=20, eval_steps=200,
                   install=False, hidden="32")


def collection_config(args: Args) -> WalkEnvConfig:
    """The walk's training world, with noise on the signals only the estimator reads."""
    noise = replace(SensorNoise(), accelerometer=0.2, joint_effort=0.3)
    return WalkEnvConfig(episode_seconds=args.episode_seconds, noise=noise,
                         push=PushConfig(speed=args.push_speed, interval=(2.0, 6.0)),
                         command_delay=(0.0, args.command_delay))


def load_walk(path: str):
    p = pathlib.Path(path)
    if p.parent.resolve() == (REPO / "models").resolve():
        return load_policy(p.name)
    return load_policy_file(p)


# --------------------------------------------------------------------------- collection
def collect(env: WalkEnv, walk, steps: int, seed: int, desc: str
            ) -> tuple[np.ndarray, np.ndarray, int]:
    """(windows, true IMU-point velocities, falls) of ``steps`` control steps of walking."""
    windows = np.empty((steps, env.velocity_estimator.window.size), dtype=np.float32)
    truth = np.empty((steps, 3), dtype=np.float32)
    obs, _ = env.reset(seed=seed)
    episode, falls = 0, 0
    for t in tqdm(range(steps), desc=desc, unit="step", leave=False, mininterval=2.0):
        obs, _, fell, truncated, _ = env.step(walk.act(obs))
        windows[t] = env.velocity_estimator.window
        truth[t] = imu_linear_velocity(env.state)
        if fell or truncated:
            falls += int(fell)
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    return windows, truth, falls


def rmse(estimator: VelocityNet, windows: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-axis RMSE (m/s) of ``estimator`` on a data set."""
    with torch.no_grad():
        pred = estimator(torch.from_numpy(windows)).numpy()
    return np.sqrt(np.mean((pred - truth) ** 2, axis=0))


# --------------------------------------------------------------------------- fitting
def fit(net: VelocityNet, optimizer: torch.optim.Optimizer, windows: np.ndarray,
        truth: np.ndarray, updates: int, batch_size: int, rng: np.random.Generator) -> float:
    """``updates`` Adam steps of MSE on random minibatches; returns the last 100's mean loss."""
    x, y = torch.from_numpy(windows), torch.from_numpy(truth)
    net.set_normalization(x.mean(0), x.std(0))
    losses = []
    for _ in range(updates):
        idx = torch.from_numpy(rng.integers(0, len(x), size=min(batch_size, len(x))))
        loss = torch.mean((net(x[idx]) - y[idx]) ** 2)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return float(np.mean(losses[-100:]))


def plot_curve(rows: list[dict], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    rounds = [r["round"] for r in rows]
    for axis in ("vx", "vy", "vz"):
        ax.plot(rounds, [r[f"in_loop_rmse_{axis}"] for r in rows], marker="o", label=axis)
    ax.set_xlabel("round (its data scored before it is trained on)")
    ax.set_ylabel("RMSE, m/s")
    ax.set_title("velocity estimator: error with the estimate in the loop")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass_args(Args, argv, __doc__.split("\n\n")[0])
    command = "python scripts/train_velocity_estimator.py " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    if args.smoke:
        args = smoke_sized(args)
    torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    run_dir = pathlib.Path(args.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    walk = load_walk(args.policy)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    net = VelocityNet(hidden)
    optimizer = torch.optim.Adam(net.parameters(), lr=args.learning_rate)
    config = collection_config(args)

    start = time.perf_counter()
    data_x, data_y, rows = [], [], []
    for r in range(args.rounds):
        # Round 0 walks on the odometry (an estimator with no network only keeps history).
        in_loop = VelocityEstimator(torch.jit.script(net.eval()) if r else None)
        env = WalkEnv(config, seed=args.seed + 1000 * r, velocity_estimator=in_loop)
        t0 = time.perf_counter()
        x, y, falls = collect(env, walk, args.steps_per_round, args.seed + 1000 * r,
                              f"round {r} collect")
        collect_s = time.perf_counter() - t0
        held_out = rmse(net.eval(), x, y) if r else np.full(3, np.nan)
        data_x.append(x)
        data_y.append(y)
        net.train()
        loss = fit(net, optimizer, np.concatenate(data_x), np.concatenate(data_y),
                   args.updates_per_round, args.batch_size, rng)
        row = {"round": r, "samples": int(sum(len(a) for a in data_x)), "falls": falls,
               "collect_s": round(collect_s, 1), "train_loss": loss,
               "wall_s": round(time.perf_counter() - start, 1),
               **{f"in_loop_rmse_{a}": float(v) for a, v in zip(("vx", "vy", "vz"), held_out,
                                                                   strict=True)}}
        rows.append(row)
        print(f"round {r}: {row['samples']} samples, falls {falls}, loss {loss:.4f}, in-loop "
              f"RMSE (before training on it) vx {held_out[0]:.3f} vy {held_out[1]:.3f} "
              f"vz {held_out[2]:.3f} m/s, {row['wall_s']:.0f} s", flush=True)
    train_wall = time.perf_counter() - start

    with (run_dir / "rounds.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot_curve(rows, run_dir / "learning_curve.png")

    exported = run_dir / MODEL_NAME
    meta = EstimatorMetadata(provenance=f"{PROVENANCE}; {command.strip()}")
    export_estimator(net, meta, exported)

    # The final check: unseen seeds, the exported estimator in the loop.
    from petcat_skills.velocity_estimator import load_estimator_file

    final = load_estimator_file(exported)
    env = WalkEnv(config, seed=args.seed + 99_000, velocity_estimator=final)
    x, y, falls = collect(env, walk, args.eval_steps, args.seed + 99_000, "final check")
    check = rmse(final.module, x, y)
    report = {
        "args": asdict(args), "rounds": rows, "train_wall_s": round(train_wall, 1),
        "final_check": {"steps": args.eval_steps, "falls": falls,
                        "rmse_m_s": {a: round(float(v), 4) for a, v in
                                     zip(("vx", "vy", "vz"), check, strict=True)}},
    }
    (run_dir / "report.json").write_text(json.dumps(report, indent=2))
    print(f"final check ({args.eval_steps} unseen steps, estimate in the loop): RMSE vx "
          f"{check[0]:.3f} vy {check[1]:.3f} vz {check[2]:.3f} m/s, falls {falls}; "
          f"trained in {train_wall:.0f} s; wrote {exported}", flush=True)
    if args.install:
        models_dir = pathlib.Path(args.models_dir)
        shutil.copyfile(exported, models_dir / MODEL_NAME)
        manifest.record(MODEL_NAME, {
            "provenance": PROVENANCE,
            "command": command.strip(),
            "training_wall_time_s": round(train_wall, 1),
            "training_machine": f"{platform.machine()}, {os.cpu_count()} cores, torch threads "
                                f"{args.torch_threads}",
            "seed": args.seed,
            "walk_policy": args.policy,
            "eval": {"final_check": report["final_check"],
                     "walk": "python scripts/eval_walk.py (velocity from this estimator)"},
        }, models_dir)
        print(f"installed {models_dir / MODEL_NAME} and its MANIFEST.json entry")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
