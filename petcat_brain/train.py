"""Train the brain: SB3 PPO on CPU in the brain env (physics + skills + mood + attractor).

    python scripts/train_brain.py                       # from scratch -> models/brain.zip
    python scripts/train_brain.py --resume              # continue runs/brain from its checkpoint
    python scripts/train_brain.py --smoke               # seconds: the whole pipeline, tiny

Each env process plays its rollout of ``n_steps`` decisions on its own with a copy of the
current policy (``petcat_brain.async_rollouts``: no lockstep wait for the slowest env at
every decision); the PPO update is SB3's. Hyperparameters are the paper's (appendix B): lr
3e-4, entropy 0.05, clip 0.2, gamma 0.99, GAE lambda 0.95, n_steps 64, batch 64, n_epochs
2. One env step is one brain decision (1.5-8 s of simulated physics, by personality), which
is why the step budget is far below a locomotion task's; the chosen budget and its
measurement are written into the manifest entry.

Outputs in ``run_dir``: ``episodes.csv`` (every finished episode), ``ppo.csv`` (PPO losses
per update), ``checkpoints/`` (model + ICM + progress, resumable), ``learning_curve.png``,
``eval.json`` (trained vs uniform-random on common seeds). Unless ``--no-install``, the model
and the ICM state training ended in (where every evaluation episode starts its curiosity
model) are copied to ``models/`` and recorded in models/MANIFEST.json.
"""

from __future__ import annotations

import csv
import functools
import json
import pathlib
import platform
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch

from petcat_brain.async_rollouts import AsyncRolloutPPO, RolloutWorker
from petcat_brain.brain_core import BRAIN_MODEL, RandomPolicy, SB3Policy
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_brain.evaluate import ICM_MODEL, evaluate, format_table, save_icm, summarize
from petcat_brain.personality import personality_names
from petcat_runtime import manifest
from petcat_skills.cli import given_flags
from petcat_skills.sb3_training import (
    PPO_LOSS_COLUMNS,
    TrainingProgress,
    attach_tensorboard,
    resume_point,
    tensorboard_dir,
    vec_env,
)


@dataclass
class Args:
    """Command line of train_brain.py (every field is a --flag)."""

    total_timesteps: int = 150_000  # env steps (= brain decisions) in all: the paper's scale
    n_envs: int = 4  # parallel envs (1: DummyVecEnv, more: SubprocVecEnv, one process each),
    # each playing its own rollouts (petcat_brain.async_rollouts); 4 on the 2 cores keeps
    # both busy while one process finishes its rollout (scripts/bench_brain_env.py)
    personalities: str = "paper,house_cat,kitten"  # each episode's personality is drawn
    # from these (comma-separated bundled names or YAML paths): one brain for all of them
    seed: int = 0  # seed of PPO, the envs (env i: seed + i) and the ICMs
    learning_rate: float = 3e-4  # paper appendix B
    ent_coef: float = 0.05  # paper: keeps the brain from collapsing onto one skill
    clip_range: float = 0.2
    gamma: float = 0.99
    gae_lambda: float = 0.95
    n_steps: int = 64  # rollout length per env between updates
    batch_size: int = 64
    n_epochs: int = 2
    normalize_reward: bool = True  # scale rewards by the running std of the return (training
    # only: VecNormalize without observation normalisation, so the deployed policy reads the
    # raw 15-dim observation); without it the value net never fits returns of 50-100
    episode_decisions: int = 128  # decisions per episode (about 350 s of sim time)
    checkpoint_every: int = 2048  # env steps between resumable checkpoints
    keep_checkpoint_every: int = 15_000  # besides the newest 3, keep the first checkpoint
    # after every multiple of this (the learning curve evaluates them); 0 = newest 3 only
    run_dir: str = "runs/brain"  # logs, checkpoints, curve, eval
    resume: bool = False  # continue from the newest checkpoint in run_dir
    tensorboard_dir: str = ""  # SB3's TensorBoard logs; "" = run_dir/tensorboard, "off" = none
    eval_episodes: int = 16  # episodes per policy in the trained-vs-random comparison
    eval_seed: int = 100_000  # eval episode i uses seed eval_seed + i (never a training seed)
    install: bool = True  # copy the model to models_dir and record it in the manifest
    models_dir: str = str(manifest.MODELS_DIR)
    torch_threads: int = 1  # the machine is shared; PPO on a 64x64 MLP needs no more
    max_train_minutes: float = 90.0  # >0: stop at the first step after this much wall time
    smoke: bool = False  # tiny run of the whole pipeline (CI); never installs into models/


SMOKE = {"total_timesteps": 128, "n_envs": 2, "n_steps": 32, "episode_decisions": 24,
         "checkpoint_every": 64,
         "eval_episodes": 2, "install": False, "max_train_minutes": 0.0}


def parse_args(argv: list[str] | None = None) -> Args:
    given, _ = given_flags(Args, argv, __doc__.split("\n")[0])
    if given.get("smoke"):
        given = {**SMOKE, "run_dir": "runs/brain_smoke", **given, "install": False}
    args = Args(**given)
    if args.eval_episodes < 1:
        raise SystemExit(f"--eval-episodes {args.eval_episodes}: the trained-vs-random "
                         "evaluation needs at least 1 episode per policy")
    return args


# --------------------------------------------------------------------------- envs


def env_config(args: Args) -> BrainEnvConfig:
    return BrainEnvConfig(max_decisions=args.episode_decisions,
                          models_dir=pathlib.Path(args.models_dir),
                          personalities=personality_names(args.personalities))


def make_vec_env(args: Args):
    config = env_config(args)
    venv = vec_env(lambda rank: BrainEnv(replace(config, icm_seed=args.seed + rank)),
                   args.n_envs, args.seed, subprocesses=args.n_envs > 1,
                   outer=lambda env, rank: RolloutWorker(env, sampling_seed=args.seed + rank))
    if args.normalize_reward:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=args.gamma)
    return venv


def reward_scale_state(venv) -> dict | None:
    """The running return statistics of VecNormalize (JSON-able), or None."""
    rms = getattr(venv, "ret_rms", None)
    if rms is None:
        return None
    return {"mean": float(rms.mean), "var": float(rms.var), "count": float(rms.count)}


def set_reward_scale_state(venv, state: dict | None) -> None:
    rms = getattr(venv, "ret_rms", None)
    if rms is not None and state is not None:
        rms.mean, rms.var, rms.count = state["mean"], state["var"], state["count"]


def icm_states(venv) -> list[dict]:
    return venv.env_method("icm_state")


def set_icm_states(venv, states: list[dict]) -> None:
    for i, state in enumerate(states[: venv.num_envs]):
        venv.env_method("load_icm_state", state, indices=[i])


# --------------------------------------------------------------------------- logging


class Progress(TrainingProgress):
    """The brain's episodes.csv rows (reward terms) and checkpoints (model, ICMs, reward scale)."""

    DESC = "brain PPO"
    EPISODE_FIELDS = ("step", "wall_s", "episode_reward", "decisions", "sim_time",
                      "curiosity", "comfort", "play", "hold")
    PPO_FIELDS = ("step", *PPO_LOSS_COLUMNS)

    def __init__(self, args: Args, run_dir: pathlib.Path, start_step: int, wall_before: float):
        super().__init__(args, run_dir, start_step, wall_before)
        self.recent: list[float] = []

    def episode(self, step: int, info: dict) -> None:
        terms = info.get("episode_terms", {})
        reward = float(info["episode"]["r"])
        self._ep_writer.writerow([step, round(self.wall(), 2), reward, int(info["episode"]["l"]),
                                  terms.get("sim_time", "")] +
                                 [terms.get(k, "") for k in ("curiosity", "comfort", "play",
                                                             "hold")])
        self._episodes.flush()
        self.recent = (self.recent + [reward])[-10:]
        self.bar.set_postfix(ep_reward=f"{np.mean(self.recent):.2f}", refresh=False)

    def ppo_row(self, model, step: int) -> None:
        losses = self.ppo_losses(model)
        if losses is None:
            return
        self._ppo_writer.writerow([step] + losses)
        self._ppo.flush()

    def checkpoint(self, model, step: int) -> None:
        model.save(self.ckpt_dir / f"step_{step:08d}.zip")
        torch.save(icm_states(model.get_env()), self.ckpt_dir / f"icm_{step:08d}.pt")
        self.write_progress(step, f"step_{step:08d}.zip",
                            reward_scale=reward_scale_state(model.get_env()))
        for old in prunable(sorted(self.ckpt_dir.glob("step_*.zip")),
                            self.args.keep_checkpoint_every):
            old.unlink()
            (self.ckpt_dir / old.name.replace("step_", "icm_").replace(".zip", ".pt")
             ).unlink(missing_ok=True)


def checkpoint_step(path: pathlib.Path) -> int:
    """step_00012345.zip -> 12345."""
    return int(path.stem.split("_")[1])


def prunable(checkpoints: list[pathlib.Path], keep_every: int) -> list[pathlib.Path]:
    """Checkpoints (sorted by step) that may go: all but the newest three and, when
    ``keep_every`` > 0, the first one at or after each multiple of it (the learning-curve
    evaluation, ``python -m petcat_brain.learning_curve``, replays those)."""
    milestones: dict[int, pathlib.Path] = {}
    for path in checkpoints:
        if keep_every > 0:
            milestones.setdefault(checkpoint_step(path) // keep_every, path)
    keep = set(checkpoints[-3:]) | set(milestones.values())
    return [p for p in checkpoints if p not in keep]


def plot_learning_curve(run_dir: pathlib.Path) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    steps = np.array([float(r["step"]) for r in rows])
    reward = np.array([float(r["episode_reward"]) for r in rows])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    ax.plot(steps, reward, ".", alpha=0.35, label="episode")
    if len(reward) >= 2:
        k = min(10, len(reward))
        smooth = np.convolve(reward, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1:], smooth, "-", lw=2, label=f"mean of {k}")
    ax.set_ylabel("episode reward")
    ax.set_title("brain PPO training episodes (each env's ICM learning from scratch)\n"
                 "trained vs random, measured alike: python -m petcat_brain.learning_curve",
                 fontsize=9)
    ax.legend()
    for term in ("curiosity", "comfort", "play", "hold"):
        vals = np.array([float(r[term]) if r[term] else np.nan for r in rows])
        ax2.plot(steps, vals, ".-", ms=3, lw=0.8, label=term)
    ax2.set_xlabel("env steps (decisions)")
    ax2.set_ylabel("per-step mean (unweighted)")
    ax2.legend()
    fig.tight_layout()
    path = run_dir / "learning_curve.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- main


def checkpoint_files(run_dir: pathlib.Path, info: dict) -> tuple[pathlib.Path, pathlib.Path]:
    """The model and ICM files of the checkpoint that progress.json ``info`` names."""
    model = run_dir / "checkpoints" / info["checkpoint"]
    icm = model.with_name(model.name.replace("step_", "icm_").replace(".zip", ".pt"))
    return model, icm


def train(args: Args) -> dict:
    torch.set_num_threads(args.torch_threads)
    run_dir = pathlib.Path(args.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    venv = make_vec_env(args)
    ppo_kwargs = dict(learning_rate=args.learning_rate, n_steps=args.n_steps,
                      batch_size=args.batch_size, n_epochs=args.n_epochs, gamma=args.gamma,
                      gae_lambda=args.gae_lambda, clip_range=args.clip_range,
                      ent_coef=args.ent_coef)
    info = resume_point(run_dir, args.resume)
    if info is not None:
        model_path, icm_path = checkpoint_files(run_dir, info)
        model = AsyncRolloutPPO.load(model_path, env=venv, device="cpu", **ppo_kwargs)
        set_icm_states(venv, torch.load(icm_path, weights_only=True))
        set_reward_scale_state(venv, info.get("reward_scale"))
        start, wall_before = int(info["step"]), float(info["wall_s"])
        print(f"resuming {model_path} at step {start} ({wall_before:.0f} s so far)", flush=True)
    else:
        model = AsyncRolloutPPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0,
                                **ppo_kwargs)
        start, wall_before = 0, 0.0
    attach_tensorboard(model, tensorboard_dir(run_dir, args.tensorboard_dir))
    (run_dir / "args.json").write_text(json.dumps(asdict(args), indent=2))

    progress = Progress(args, run_dir, start, wall_before)
    progress.learn(model, start)
    train_wall = progress.wall()
    env_steps = int(model.num_timesteps)
    model_path = run_dir / BRAIN_MODEL
    model.save(model_path)
    icm_state = icm_states(venv)[0]
    trained_with = venv.get_attr("skills")[0]
    skills = sorted(s.skill_name for s in trained_with)
    venv.close()
    save_icm(icm_state, run_dir / ICM_MODEL)

    t_eval = time.perf_counter()
    seeds = [args.eval_seed + i for i in range(args.eval_episodes)]
    # Both policies get the skills training had, even if a model lands or goes meanwhile.
    results = evaluate({"uniform-random": RandomPolicy,
                        "trained": functools.partial(SB3Policy, model_path)},
                       seeds, replace(env_config(args), skills=trained_with), icm_state,
                       workers=min(args.n_envs, 2))
    summary = summarize(results)
    eval_wall = time.perf_counter() - t_eval
    (run_dir / "eval.json").write_text(json.dumps(
        {"seeds": seeds, "summary": summary,
         "episodes": {k: [asdict(r) for r in v] for k, v in results.items()}}, indent=2))
    curve = plot_learning_curve(run_dir)
    print(format_table(summary), flush=True)

    report = {
        "env_steps": env_steps,
        "train_wall_s": round(train_wall, 1),
        "env_steps_per_s": round(env_steps / max(train_wall, 1e-9), 2),
        "eval_wall_s": round(eval_wall, 1),
        "stopped_by_wall_limit": progress.stopped_by_wall_limit,
        "skills_installed": skills,
        "eval": {"seeds": [seeds[0], seeds[-1]], "episode_decisions": args.episode_decisions,
                 **summary},
        "learning_curve": str(curve),
    }
    print(json.dumps({k: v for k, v in report.items() if k != "eval"}, indent=2), flush=True)
    if args.install:
        install(args, run_dir, report)
    return report


def install(args: Args, run_dir: pathlib.Path, report: dict) -> None:
    """Copy model + ICM + curve into models/ and record them in the manifest."""
    models_dir = pathlib.Path(args.models_dir)
    for name in (BRAIN_MODEL, ICM_MODEL):
        shutil.copyfile(run_dir / name, models_dir / name)
    shutil.copyfile(run_dir / "learning_curve.png", models_dir / "brain_learning_curve.png")
    command = "python scripts/train_brain.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    hyper = {k: getattr(args, k) for k in ("learning_rate", "ent_coef", "clip_range", "gamma",
                                           "gae_lambda", "n_steps", "batch_size", "n_epochs",
                                           "n_envs", "seed", "episode_decisions",
                                           "normalize_reward", "personalities")}
    common = {"command": command.strip(), "trained_with_skills": report["skills_installed"],
              "machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
    manifest.record(BRAIN_MODEL, {
        **common,
        "kind": "stable-baselines3 PPO (MlpPolicy), Discrete(5) over the 15-dim brain obs",
        "env_steps": report["env_steps"], "train_wall_s": report["train_wall_s"],
        "env_steps_per_s": report["env_steps_per_s"], "hyperparameters": hyper,
        "stopped_by_wall_limit": report["stopped_by_wall_limit"],
        "eval": report["eval"], "eval_wall_s": report["eval_wall_s"],
        "eval_command": "python scripts/eval_brain.py",
        "budget": budget_note(report["env_steps_per_s"], report["env_steps"],
                              report["stopped_by_wall_limit"], report["skills_installed"]),
    }, models_dir=models_dir)
    manifest.record(ICM_MODEL, {
        **common,
        "kind": "torch state_dicts of petcat_brain.rewards.ICM and its Adam optimiser "
                f"(tensors only) as training left them; every evaluation episode of "
                f"{BRAIN_MODEL} starts its curiosity model here",
    }, models_dir=models_dir)
    manifest.record("brain_learning_curve.png", {
        "command": common["command"],
        "kind": f"learning curve (PNG) of the {BRAIN_MODEL} training run (copied from "
                "the run directory's learning_curve.png)",
    }, models_dir=models_dir)
    print(f"installed {models_dir / BRAIN_MODEL} and {models_dir / ICM_MODEL}", flush=True)


def budget_note(steps_per_s: float, env_steps: int, stopped: bool, skills: list[str]) -> str:
    """Why the budget is what it is, with this run's measurement (goes into the manifest)."""
    paper_hours = 150_000 / max(steps_per_s, 1e-9) / 3600.0
    missing = [s for s in ("walk", "crouch") if s not in skills]
    return (
        "One env step = one decision = 1-8 s of physics (the episode's personality sets the "
        "decision period; mean about 3.4 s over paper, house_cat and kitten): about 170 "
        "control ticks of the skill executor + 5 mj_steps each, in Python, n_envs processes "
        f"on the 2 cores. This run measured {steps_per_s:.1f} env steps/s (PPO updates and "
        f"the online ICM included), so the paper's ~150k steps take {paper_hours:.1f} h. The "
        f"brain is trained on physics only (no kinematic stage) for {env_steps} steps"
        + (" (stopped by the wall-clock limit)" if stopped else "")
        + f". Skills usable in training: {', '.join(skills)}"
        + (f" ({' and '.join(missing)} not installed, masked to HOLD: retrain when "
           f"{'it lands' if len(missing) == 1 else 'they land'})" if missing else "")
        + ". See brain_learning_curve.png and the eval (trained vs uniform-random on common "
        "seeds)."
    )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    train(args)
    return 0
