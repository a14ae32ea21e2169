"""The brain's learning curve a reader can compare: trained vs random, measured the same way.

    python -m petcat_brain.learning_curve --run-dir runs/brain          # after train_brain.py
    python -m petcat_brain.learning_curve --run-dir runs/brain --install  # -> models/

Training episodes are not comparable with an evaluation: each training env's curiosity model
learns from scratch, so early episodes pay out curiosity that a trained ICM no longer
does. Here every point is one evaluation protocol: at each kept checkpoint of the run (the
first after every ``keep_checkpoint_every`` decisions, and the final model), the policy as
it was then and a uniform-random policy play the same seeded episodes, both starting their
ICM from that checkpoint's curiosity model and learning online, as ``eval_brain.py`` does.
Both lines are drawn the same way (mean +- standard error over the episodes), on one axis,
with the per-step reward terms below. Writes ``learning_curve_eval.png`` and ``.json`` in
the run directory.
"""

from __future__ import annotations

import argparse
import functools
import json
import pathlib
import time
from dataclasses import replace

import numpy as np
import torch

from petcat_brain.brain_core import BRAIN_MODEL, RandomPolicy, SB3Policy
from petcat_brain.evaluate import ICM_MODEL, evaluate, summarize
from petcat_brain.train import Args, checkpoint_step, env_config
from petcat_runtime import manifest

CURVE_PNG = "learning_curve_eval.png"
INSTALLED_PNG = "brain_learning_curve.png"
#: Evaluation seeds of the curve: never training seeds (those are the run's seed + rank).
CURVE_SEED = 300_000


def curve_points(run_dir: pathlib.Path, points: int) -> list[tuple[int, pathlib.Path,
                                                                   pathlib.Path]]:
    """(decisions trained, model, ICM state) at up to ``points`` evenly spread kept
    checkpoints, always including the first and the final model."""
    found = []
    for model in sorted((run_dir / "checkpoints").glob("step_*.zip")):
        icm = model.with_name(model.name.replace("step_", "icm_").replace(".zip", ".pt"))
        if icm.exists():
            found.append((checkpoint_step(model), model, icm))
    final = run_dir / BRAIN_MODEL
    if final.exists() and (run_dir / ICM_MODEL).exists():
        progress = json.loads((run_dir / "checkpoints" / "progress.json").read_text())
        step = max(int(progress.get("step", 0)), found[-1][0] if found else 0)
        found = [f for f in found if f[0] < step] + [(step, final, run_dir / ICM_MODEL)]
    if not found:
        raise SystemExit(f"learning_curve: no checkpoints with ICM states in {run_dir}; "
                         "train first with python scripts/train_brain.py")
    if len(found) <= points:
        return found
    idx = np.unique(np.round(np.linspace(0, len(found) - 1, points)).astype(int))
    return [found[i] for i in idx]


def icm_of(path: pathlib.Path) -> dict:
    """The curiosity model a checkpoint holds (env 0's, for a checkpoint of several envs)."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    return state[0] if isinstance(state, list) else state


def measure(run_dir: pathlib.Path, points: int, episodes: int, workers: int,
            seed: int = CURVE_SEED) -> dict:
    args = Args(**{k: v for k, v in json.loads((run_dir / "args.json").read_text()).items()
                   if k in Args.__dataclass_fields__})
    config = env_config(args)
    seeds = [seed + i for i in range(episodes)]
    rows = []
    for step, model, icm in curve_points(run_dir, points):
        t0 = time.perf_counter()
        data = model.read_bytes()
        results = evaluate({"uniform-random": RandomPolicy,
                            "trained": functools.partial(SB3Policy, model, data=data)},
                           seeds, replace(config), icm_of(icm), workers=workers)
        rows.append({"decisions_trained": step, "checkpoint": model.name,
                     "summary": summarize(results),
                     "wall_s": round(time.perf_counter() - t0, 1)})
        s = rows[-1]["summary"]
        print(f"{step:>8} decisions: trained {s['trained']['mean_episode_reward']:8.2f}  "
              f"random {s['uniform-random']['mean_episode_reward']:8.2f}  "
              f"({rows[-1]['wall_s']:.0f} s)", flush=True)
    return {"run_dir": str(run_dir), "seeds": [seeds[0], seeds[-1]],
            "episode_decisions": args.episode_decisions,
            "personalities": args.personalities, "points": rows}


def plot(curve: dict, path: pathlib.Path) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["decisions_trained"] for r in curve["points"]])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    styles = {"trained": ("C0", "-o", "PPO brain at that checkpoint"),
              "uniform-random": ("k", "--s", "uniform-random (same episodes, same ICM)")}
    for name, (color, fmt, label) in styles.items():
        mean = np.array([r["summary"][name]["mean_episode_reward"] for r in curve["points"]])
        sem = np.array([r["summary"][name]["sem_episode_reward"] for r in curve["points"]])
        ax.errorbar(x, mean, yerr=sem, fmt=fmt, color=color, capsize=3, label=label)
        for term, tcolor in (("comfort", "C1"), ("play", "C2"), ("hold", "C3")):
            vals = [r["summary"][name]["per_step_means"][term] for r in curve["points"]]
            ax2.plot(x, vals, fmt, color=tcolor, ms=4,
                     label=f"{term} ({'trained' if name == 'trained' else 'random'})")
    n = curve["points"][0]["summary"]["trained"]["episodes"]
    ax.set_ylabel(f"episode reward ({curve['episode_decisions']} decisions)")
    ax.set_title(f"brain: evaluation reward at each checkpoint, mean +- s.e. over {n} "
                 f"episodes (seeds {curve['seeds'][0]}-{curve['seeds'][1]})", fontsize=9)
    ax.legend(fontsize=8)
    ax2.set_xlabel("decisions trained")
    ax2.set_ylabel("per-step mean (unweighted)")
    ax2.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run-dir", default="runs/brain", type=pathlib.Path)
    p.add_argument("--points", type=int, default=6, help="checkpoints evaluated (at most)")
    p.add_argument("--episodes", type=int, default=4, help="episodes per policy per point")
    p.add_argument("--workers", type=int, default=2, help="processes (results do not change)")
    p.add_argument("--install", action="store_true",
                   help=f"copy the PNG to models/{INSTALLED_PNG} and record it in the manifest")
    p.add_argument("--models-dir", default=str(manifest.MODELS_DIR), type=pathlib.Path)
    args = p.parse_args(argv)
    curve = measure(args.run_dir, args.points, args.episodes, args.workers)
    (args.run_dir / "learning_curve_eval.json").write_text(json.dumps(curve, indent=1) + "\n")
    png = plot(curve, args.run_dir / CURVE_PNG)
    print(f"wrote {png} and {png.with_suffix('.json')}")
    if args.install:
        (args.models_dir / INSTALLED_PNG).write_bytes(png.read_bytes())
        command = "python -m petcat_brain.learning_curve " + " ".join(
            a for a in (argv or []) if a != "--install")
        manifest.record(INSTALLED_PNG, {
            "command": command.strip() or "python -m petcat_brain.learning_curve",
            "kind": f"learning curve (PNG) of the {BRAIN_MODEL} training run: trained vs "
                    "uniform-random evaluated the same way at each kept checkpoint",
            "points": [{"decisions_trained": r["decisions_trained"],
                        "trained": r["summary"]["trained"]["mean_episode_reward"],
                        "uniform_random": r["summary"]["uniform-random"]
                        ["mean_episode_reward"]} for r in curve["points"]],
        }, models_dir=args.models_dir)
        print(f"installed {args.models_dir / INSTALLED_PNG}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
