#!/usr/bin/env python3
"""Train the crouch policy (models/crouch.pt) from scratch: SB3 PPO on CPU in CrouchEnv.

    python scripts/train_crouch.py                     # from scratch -> models/crouch.pt
    python scripts/train_crouch.py --resume            # continue runs/crouch from its checkpoint
    python scripts/train_crouch.py --smoke             # seconds, for CI; never touches models/
    python scripts/train_crouch.py --bench-vec-env     # DummyVecEnv vs SubprocVecEnv speed

The policy is a residual around a height-interpolated nominal stance (petcat_skills/crouch/
env.py); observations are normalised by SB3's VecNormalize, whose statistics are baked into
the exported TorchScript module (petcat_skills/crouch/export.py). After training the policy
is exported, evaluated with the issue's bar (petcat_skills/crouch/evaluate.py: random
initial stances and height commands, plus the executor transition check) and, unless
--smoke / --no-install, installed as models/crouch.pt with its MANIFEST.json entry (exact
command, training wall time, eval summary).

Outputs in --run-dir: episodes.csv, ppo.csv, checkpoints/ (model + VecNormalize + progress,
resumable), learning_curve.png, eval.json, crouch.pt (the exported policy).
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
from dataclasses import asdict, dataclass

import numpy as np
import torch

REPO = pathlib.Path(__file__).resolve().parents[2]

from petcat_runtime import manifest  # noqa: E402
from petcat_skills.cli import given_flags  # noqa: E402
from petcat_skills.crouch import evaluate as crouch_eval  # noqa: E402
from petcat_skills.crouch.env import CrouchEnv, CrouchEnvConfig  # noqa: E402
from petcat_skills.crouch.export import (  # noqa: E402
    MODEL_NAME,
    PROVENANCE,
    export_crouch,
    from_sb3,
    record_crouch,
)
from petcat_skills.policy import load_policy_file  # noqa: E402
from petcat_skills.sb3_training import (  # noqa: E402
    PPO_LOSS_COLUMNS,
    TrainingProgress,
    attach_tensorboard,
    resume_point,
    tensorboard_dir,
    vec_env,
)


@dataclass
class Args:
    """Command line of train_crouch.py (every field is a --flag)."""

    total_timesteps: int = 1_200_000  # env steps (20 ms each) in all
    n_envs: int = 16  # envs per VecEnv
    vec_env: str = "dummy"  # dummy (one process) or subproc (one process per env)
    seed: int = 0  # seed of PPO and the envs (env i: seed + i)
    learning_rate: float = 3e-4
    n_steps: int = 256  # rollout length per env between updates
    batch_size: int = 1024
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.6  # initial exploration std of the residual: exp(-1.6) = 0.2
    net_arch: str = "128,128"  # hidden layers of the actor and the critic
    episode_seconds: float = 10.0
    checkpoint_every: int = 100_000  # env steps between resumable checkpoints
    run_dir: str = "runs/crouch"  # logs, checkpoints, curve, eval, exported policy
    resume: bool = False  # continue from the newest checkpoint in run_dir
    tensorboard_dir: str = ""  # SB3's TensorBoard logs; "" = run_dir/tensorboard, "off" = none
    max_train_minutes: float = 0.0  # >0: stop training at the first update past this
    eval_episodes: int = 100  # episodes of the final evaluation (issue 5: 100)
    eval_seed: int = 0  # seed of the evaluation episodes
    install: bool = True  # copy the policy to models/ and record it in the manifest
    models_dir: str = str(manifest.MODELS_DIR)
    torch_threads: int = 1  # the machine is shared; a 128x128 MLP needs no more
    smoke: bool = False  # tiny run of the whole pipeline (CI); never installs into models/
    bench_vec_env: bool = False  # only time DummyVecEnv vs SubprocVecEnv, write bench json
    eval_checkpoints: bool = False  # only evaluate every checkpoint in run_dir (time to bar)
    bench_steps: int = 8192  # env steps per benchmark configuration


SMOKE = {"total_timesteps": 256, "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
         "episode_seconds": 1.0, "checkpoint_every": 128, "eval_episodes": 2,
         "run_dir": "runs/crouch_smoke", "install": False}


def parse_args(argv: list[str] | None = None) -> Args:
    given, p = given_flags(Args, argv, __doc__.split("\n")[0])
    if given.get("smoke"):
        given = {**SMOKE, **given, "install": False}
    args = Args(**given)
    if args.vec_env not in ("dummy", "subproc"):
        p.error(f"--vec-env {args.vec_env!r}: use dummy or subproc")
    return args


# --------------------------------------------------------------------------- envs
def make_vec_env(args: Args, kind: str | None = None, n_envs: int | None = None):
    config = CrouchEnvConfig(episode_seconds=args.episode_seconds)
    return vec_env(lambda rank: CrouchEnv(config, seed=args.seed + rank), n_envs or args.n_envs,
                   args.seed, subprocesses=(kind or args.vec_env) != "dummy",
                   info_keywords=("mean_height_error",))


def normalized(venv, args: Args, stats: pathlib.Path | None = None):
    from stable_baselines3.common.vec_env import VecNormalize

    if stats is not None:
        env = VecNormalize.load(str(stats), venv)
        env.training = True
        return env
    return VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0,
                        gamma=args.gamma)


def bench_vec_env(args: Args) -> dict:
    """Env steps/s of PPO's rollout + update loop for each VecEnv kind, same settings."""
    from stable_baselines3 import PPO

    rows = {}
    load_before = os.getloadavg()[0]
    configs = [("dummy", args.n_envs), ("subproc", 2), ("subproc", args.n_envs)]
    for kind, n in configs:
        venv = normalized(make_vec_env(args, kind, n), args)
        n_steps = max(args.bench_steps // (2 * n), 8)
        model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0,
                    **ppo_kwargs(args, n_steps=n_steps, batch_size=min(args.batch_size,
                                                                          n_steps * n)))
        t0 = time.perf_counter()
        model.learn(total_timesteps=n_steps * n * 2)
        dt = time.perf_counter() - t0
        venv.close()
        rows[f"{kind}x{n}"] = {"env_steps": model.num_timesteps, "seconds": round(dt, 2),
                               "steps_per_s": round(model.num_timesteps / dt, 1)}
        print(f"{kind:8s} x{n:3d}: {rows[f'{kind}x{n}']['steps_per_s']:8.1f} env steps/s "
              f"({model.num_timesteps} steps, {dt:.1f} s)", flush=True)
    report = {"machine": machine(args), "load_avg_1m_before": load_before,
              "load_avg_1m_after": os.getloadavg()[0],
              "torch_threads": args.torch_threads, "results": rows}
    out = pathlib.Path(args.run_dir) / "bench_vec_env.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    return report


def ppo_kwargs(args: Args, **overrides: object) -> dict:
    arch = [int(x) for x in args.net_arch.split(",") if x]
    kwargs = dict(learning_rate=args.learning_rate, n_steps=args.n_steps,
                  batch_size=args.batch_size, n_epochs=args.n_epochs, gamma=args.gamma,
                  gae_lambda=args.gae_lambda, clip_range=args.clip_range,
                  ent_coef=args.ent_coef,
                  policy_kwargs=dict(net_arch=dict(pi=arch, vf=arch),
                                     activation_fn=torch.nn.ELU,
                                     log_std_init=args.log_std_init))
    kwargs.update(overrides)
    return kwargs


def machine(args: Args) -> str:
    return (f"{platform.machine()}, {os.cpu_count()} cores (shared with other training runs), "
            f"torch threads {args.torch_threads}")


# --------------------------------------------------------------------------- logging
class Progress(TrainingProgress):
    """The crouch episodes.csv rows (height error), ppo.csv rows with the load average, and
    checkpoints (model + VecNormalize, all kept), taken between updates."""

    DESC = "crouch PPO"
    EPISODE_FIELDS = ("step", "wall_s", "episode_reward", "length", "mean_height_error")
    PPO_FIELDS = ("step", "wall_s", "load_avg_1m", *PPO_LOSS_COLUMNS, "std")
    CHECKPOINT_AT_ROLLOUT_START = True

    def __init__(self, args: Args, run_dir: pathlib.Path, start_step: int, wall_before: float):
        super().__init__(args, run_dir, start_step, wall_before)
        self.recent: list[tuple[float, float]] = []
        self.loads: list[float] = []

    def episode(self, step: int, info: dict) -> None:
        ep = info["episode"]
        err = float(ep.get("mean_height_error", np.nan))
        self._ep_writer.writerow([step, round(self.wall(), 2), round(float(ep["r"]), 3),
                                  int(ep["l"]), round(err, 5)])
        self.recent = (self.recent + [(float(ep["r"]), err)])[-50:]
        r, e = np.mean(self.recent, axis=0)
        self.bar.set_postfix(ep_reward=f"{r:.1f}", height_err=f"{e * 1000:.1f}mm", refresh=False)

    def ppo_row(self, model, step: int) -> None:
        load = os.getloadavg()[0]
        self.loads.append(load)
        losses = self.ppo_losses(model, extra=("std",))
        if losses is None:
            return
        self._ppo_writer.writerow([step, round(self.wall(), 1), load] + losses)
        self._ppo.flush()
        self._episodes.flush()

    def checkpoint(self, model, step: int) -> None:
        name = f"step_{step:08d}"
        model.save(self.ckpt_dir / f"{name}.zip")
        model.get_env().save(str(self.ckpt_dir / f"{name}_vecnormalize.pkl"))
        self.write_progress(step, name)
        # every checkpoint is kept (about 0.4 MB each): --eval-checkpoints measures when
        # training first reached the bar
        with open(self.ckpt_dir / "index.csv", "a") as f:
            f.write(f"{step},{self.wall():.1f},{name}\n")


def plot_learning_curve(run_dir: pathlib.Path) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    steps = np.array([float(r["step"]) for r in rows])
    reward = np.array([float(r["episode_reward"]) / max(float(r["length"]), 1) for r in rows])
    err = np.array([float(r["mean_height_error"]) for r in rows]) * 1000
    length = np.array([float(r["length"]) for r in rows])
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    k = max(1, min(50, len(rows) // 10))
    for ax, y, label in ((axes[0], reward, "reward per step"),
                         (axes[1], err, "mean |z - h| (mm)"),
                         (axes[2], length, "episode length (steps)")):
        ax.plot(steps, y, ".", alpha=0.2, ms=2)
        if len(y) >= k:
            ax.plot(steps[k - 1:], np.convolve(y, np.ones(k) / k, mode="valid"), "-", lw=2,
                    label=f"mean of {k}")
            ax.legend()
        ax.set_ylabel(label)
    axes[1].axhline(20, color="k", ls="--", lw=0.8)
    axes[0].set_title("crouch PPO (training distribution: randomised model, noise, shoves)")
    axes[2].set_xlabel("env steps")
    fig.tight_layout()
    path = run_dir / "learning_curve.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- main
def train(args: Args, command: str) -> dict:
    from stable_baselines3 import PPO

    torch.set_num_threads(args.torch_threads)
    run_dir = pathlib.Path(args.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    found = resume_point(run_dir, args.resume)
    if found is not None:
        ckpt = run_dir / "checkpoints" / found["checkpoint"]
        venv = normalized(make_vec_env(args), args,
                          ckpt.with_name(ckpt.name + "_vecnormalize.pkl"))
        model = PPO.load(ckpt.with_name(ckpt.name + ".zip"), env=venv, device="cpu")
        start, wall_before = int(found["step"]), float(found["wall_s"])
        commands = json.loads((run_dir / "args.json").read_text()).get("commands", [])
        print(f"resuming {ckpt} at step {start} ({wall_before:.0f} s so far)", flush=True)
    else:
        venv = normalized(make_vec_env(args), args)
        model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0,
                    **ppo_kwargs(args))
        start, wall_before, commands = 0, 0.0, []
    attach_tensorboard(model, tensorboard_dir(run_dir, args.tensorboard_dir))
    commands.append(command)
    (run_dir / "args.json").write_text(json.dumps({**asdict(args), "commands": commands},
                                                  indent=2))
    progress = Progress(args, run_dir, start, wall_before)
    if start == 0:
        progress.checkpoint(model, 0)  # the untrained policy, for --eval-checkpoints
    progress.learn(model, start)
    train_wall = progress.wall()
    policy = from_sb3(model, venv.obs_rms, venv.clip_obs, venv.epsilon)
    venv.close()
    exported = run_dir / MODEL_NAME
    export_crouch(policy, exported)
    curve = plot_learning_curve(run_dir)
    loads = progress.loads or [os.getloadavg()[0]]
    return {
        "env_steps": int(model.num_timesteps),
        "train_wall_s": round(train_wall, 1),
        "env_steps_per_s": round(model.num_timesteps / max(train_wall, 1e-9), 1),
        "stopped_by_wall_limit": progress.stopped_by_wall_limit,
        "load_avg_1m_during_training": {"mean": round(float(np.mean(loads)), 2),
                                        "max": round(float(np.max(loads)), 2)},
        "exported": str(exported),
        "learning_curve": str(curve),
        "commands": commands,
    }


def run_eval(args: Args, policy_path: pathlib.Path, models_dir: pathlib.Path) -> dict:
    policy = load_policy_file(policy_path)
    t0 = time.perf_counter()
    cfg = crouch_eval.EvalConfig(episodes=args.eval_episodes, seed=args.eval_seed)
    summary, _ = crouch_eval.evaluate(policy.act, cfg)
    transitions = crouch_eval.transition_check(models_dir)
    return {"episodes": summary,
            "transitions": {"passed": transitions["passed"],
                            "phases": {p["phase"]: p["passed"] for p in transitions["phases"]}},
            "eval_wall_s": round(time.perf_counter() - t0, 1)}


def eval_checkpoints(args: Args) -> list[dict]:
    """Export and evaluate (episodes only, --eval-episodes) every checkpoint of run_dir, in
    step order; writes checkpoints_eval.json with the training wall time of each."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    run_dir = pathlib.Path(args.run_dir)
    index = run_dir / "checkpoints" / "index.csv"
    if not index.exists():
        raise SystemExit(f"no {index}: train first")
    rows = []
    seen = set()
    for line in index.read_text().splitlines():
        step, wall, name = line.split(",")
        if name in seen:
            continue
        seen.add(name)
        ckpt = run_dir / "checkpoints" / name
        model = PPO.load(ckpt.with_name(name + ".zip"), device="cpu")
        stats = VecNormalize.load(str(ckpt.with_name(name + "_vecnormalize.pkl")),
                                  make_vec_env(args, "dummy", 1))
        path = run_dir / "checkpoints" / f"{name}.pt"
        export_crouch(from_sb3(model, stats.obs_rms, stats.clip_obs, stats.epsilon), path)
        cfg = crouch_eval.EvalConfig(episodes=args.eval_episodes, seed=args.eval_seed)
        summary, _ = crouch_eval.evaluate(load_policy_file(path).act, cfg)
        rows.append({"step": int(step), "train_wall_s": float(wall), **summary})
        print(f"{name}: {float(wall) / 60:5.1f} min  passed {summary['episodes_passed']}/"
              f"{summary['episodes']}  falls {summary['falls']}  err "
              f"{summary['mean_abs_height_error_settled_m'] * 1000:.2f} mm", flush=True)
    (run_dir / "checkpoints_eval.json").write_text(json.dumps(rows, indent=1))
    return rows


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    if args.bench_vec_env:
        bench_vec_env(args)
        return 0
    if args.eval_checkpoints:
        eval_checkpoints(args)
        return 0
    command = "python scripts/train_crouch.py " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    report = train(args, command.strip())
    run_dir = pathlib.Path(args.run_dir)
    exported = pathlib.Path(report["exported"])
    models_dir = pathlib.Path(args.models_dir)
    if args.install:
        models_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(exported, models_dir / MODEL_NAME)
    else:
        # evaluate through the executor from the run dir, with its own manifest
        models_dir = run_dir
        (run_dir / manifest.MANIFEST_NAME).unlink(missing_ok=True)
    entry = {
        "provenance": PROVENANCE,
        "command": " && ".join(dict.fromkeys(report["commands"])),
        "training_wall_time_s": report["train_wall_s"],
        "env_steps": report["env_steps"],
        "env_steps_per_s": report["env_steps_per_s"],
        "training_machine": machine(args),
        "load_avg_1m_during_training": report["load_avg_1m_during_training"],
        "vec_env": f"{args.vec_env} x{args.n_envs}",
        "seed": args.seed,
    }
    record_crouch(entry, models_dir)
    evaluation = run_eval(args, models_dir / MODEL_NAME, models_dir)
    (run_dir / "eval.json").write_text(json.dumps({"train": report, **evaluation}, indent=2))
    s = evaluation["episodes"]
    entry["eval"] = {
        "command": f"python scripts/eval_crouch.py --episodes {args.eval_episodes} "
                   f"--seed {args.eval_seed}",
        "passed": bool(s["passed"] and evaluation["transitions"]["passed"]),
        **{k: s[k] for k in ("episodes", "episodes_passed", "commands",
                             "commands_settled_within_1.5s", "settle_s_p95", "settle_s_max",
                             "falls", "max_foot_off_s", "mean_abs_height_error_settled_m")},
        "transitions": evaluation["transitions"],
    }
    record_crouch(entry, models_dir)
    print(json.dumps({"train": {k: v for k, v in report.items() if k != "commands"},
                      "eval": entry["eval"]}, indent=2), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
