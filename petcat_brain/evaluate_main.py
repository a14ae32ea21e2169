#!/usr/bin/env python3
"""Trained brain vs a uniform-random policy through the same masks: mean episode reward.

Both play the same seeded episodes of the training env (same spawn, ball rolls, mood and
mode streams); every episode starts the curiosity model from models/brain_icm.pt (the state
training ended in) and lets it learn online as in training (``--frozen-icm``: keep it fixed).
Prints two tables and writes JSON: reward by term, and behaviour read from the robot's
state (posture budget, time in comfort spots, at and touching the ball, how far the ball
moved, walk goals reached, mode and skill switches per minute), each with the paired
difference trained - random and its standard error. Episodes draw their personality as the
brain's training did (``--personalities``; default: what the manifest says it was trained
with).

    python scripts/eval_brain.py                       # 16 episodes, seeds 100000..100015
    python scripts/eval_brain.py --episodes 16 --seed 200000
"""

from __future__ import annotations

import argparse
import functools
import json
import pathlib
import sys
import time
from dataclasses import asdict

import torch

from petcat_brain.brain_core import BRAIN_MODEL, RandomPolicy, SB3Policy
from petcat_brain.env import BrainEnvConfig
from petcat_brain.evaluate import (
    evaluate,
    format_behaviour_table,
    format_table,
    load_icm,
    summarize,
    trained_personalities,
    trained_skills,
)
from petcat_brain.installed import installed_skills
from petcat_brain.personality import personality_names
from petcat_runtime import manifest


def main(argv: list[str] | None = None) -> int:
    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--seed", type=int, default=100_000, help="episode i uses seed + i")
    p.add_argument("--episode-decisions", type=int, default=128)
    p.add_argument("--models-dir", default=str(manifest.MODELS_DIR))
    p.add_argument("--workers", type=int, default=2,
                   help="episodes run in this many processes (the results do not change)")
    p.add_argument("--frozen-icm", action="store_true", help="do not let the ICM learn")
    p.add_argument("--personalities", default=None,
                   help="comma-separated personalities drawn per episode (default: those "
                        "the brain was trained with, from the manifest; else paper)")
    p.add_argument("--write-manifest", action="store_true",
                   help="write this evaluation into the models/brain.zip manifest entry")
    p.add_argument("--out", default="runs/brain_eval.json")
    args = p.parse_args(argv)
    models_dir = pathlib.Path(args.models_dir)
    try:
        model = manifest.verified_bytes(BRAIN_MODEL, models_dir)
        icm = load_icm(models_dir)
    except manifest.ModelIntegrityError as exc:
        print(f"eval_brain: {exc}", flush=True)
        return 2
    seeds = [args.seed + i for i in range(args.episodes)]
    # Both policies act through the masks the brain was trained with.
    skills = trained_skills(models_dir)
    installed = installed_skills(models_dir)
    if skills is not None and skills != installed:
        print(f"WARNING: {BRAIN_MODEL} was trained with {sorted(s.skill_name for s in skills)}, "
              f"installed now: {sorted(s.skill_name for s in installed)}; evaluating with the "
              "training skills. Retrain with `python scripts/train_brain.py`.", flush=True)
    personalities = personality_names(args.personalities if args.personalities is not None
                                      else trained_personalities(models_dir))
    config = BrainEnvConfig(max_decisions=args.episode_decisions, models_dir=models_dir,
                            skills=skills, personalities=personalities)
    t0 = time.perf_counter()
    results = evaluate({"uniform-random": RandomPolicy,
                        "trained": functools.partial(SB3Policy, models_dir / BRAIN_MODEL,
                                                     data=model)}, seeds, config, icm,
                       icm_learning=not args.frozen_icm, workers=args.workers)
    summary = summarize(results)
    print(format_table(summary))
    print()
    print(format_behaviour_table(summary))
    print(f"(personalities drawn per episode from: {', '.join(personalities) or 'paper'}; "
          f"{len(seeds)} episodes x {args.episode_decisions} decisions per policy, "
          f"{time.perf_counter() - t0:.0f} s wall)")
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"seeds": seeds, "personalities": list(personalities),
                               "summary": summary, "episodes": {
        k: [asdict(r) for r in v] for k, v in results.items()}}, indent=2))
    print(f"wrote {out}")
    if args.write_manifest:
        entry = dict(manifest.read_manifest(models_dir)["models"][BRAIN_MODEL])
        entry.pop("sha256", None)
        entry["eval"] = {"seeds": [seeds[0], seeds[-1]],
                         "episode_decisions": args.episode_decisions,
                         "icm": "frozen" if args.frozen_icm else "online from brain_icm.pt",
                         "personalities": list(personalities),
                         **summary}
        entry["eval_command"] = "python scripts/eval_brain.py " + " ".join(
            a for a in (argv if argv is not None else sys.argv[1:]) if a != "--write-manifest")
        entry["eval_command"] = entry["eval_command"].strip()
        manifest.record(BRAIN_MODEL, entry, models_dir=models_dir)
        print(f"recorded the evaluation in {models_dir / manifest.MANIFEST_NAME}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
