"""After a touch, does the cat approach or settle near the person? Seeded trials in the env.

    python scripts/eval_people.py                          # house_cat and paper, 20 trials
    python scripts/eval_people.py --personalities house_cat --trials 40 --seed 500

Each trial: the cat lives ``--warmup-s`` of sim time in the brain env (physics, skills,
brain with the installed policy), a person comes, touches it (intensity 1, as a
/petcat/touch message) and sits down ``--person-distance`` m away (as /petcat/person, from
then on); the trial then runs ``--window-s`` more. It counts as a success when the trunk is
within ``--near`` m of the person at half or more of the decisions in the window (it came
over, or it stayed). ``paper`` ignores people, so its rate is what chance and the room give.
Prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
import torch

from petcat_brain.brain_core import BRAIN_MODEL, BrainConfig, RandomPolicy, SB3Policy
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_brain.evaluate import trained_skills
from petcat_brain.personality import load_personality, personality_names
from petcat_runtime import manifest


def person_spot(env: BrainEnv, rng: np.random.Generator, distance: float) -> np.ndarray:
    """A spot ``distance`` from the trunk, inside the room and clear of furniture."""
    xy = env.state.base.position[:2]
    for _ in range(100):
        heading = rng.uniform(-np.pi, np.pi)
        spot = xy + distance * np.array([np.cos(heading), np.sin(heading)])
        if env.core.goals.is_free(spot) and np.all(np.abs(spot) < env.core.goals.room_half
                                                   - 0.3):
            return np.array([*spot, 0.0])
    return np.array([*xy, 0.0])


def trial(env: BrainEnv, policy, seed: int, args: argparse.Namespace) -> dict:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng([seed, 77])
    start = env.physics.time
    while env.physics.time - start < args.warmup_s:
        obs, *_ = env.step(policy.act(obs))
    env.person = person_spot(env, rng, args.person_distance)
    env.touch(1.0)
    touched_at = env.physics.time
    distances = []
    while env.physics.time - touched_at < args.window_s:
        obs, _, _, truncated, info = env.step(policy.act(obs))
        distances.append(float(np.linalg.norm(env.state.base.position[:2] - env.person[:2])))
        if truncated:
            break
    near = float(np.mean(np.array(distances) < args.near)) if distances else 0.0
    return {"seed": seed, "near_fraction": near, "success": near >= 0.5,
            "closest_m": min(distances) if distances else None,
            "final_m": distances[-1] if distances else None, "decisions": len(distances),
            "mood_after_touch_sociability": float(env.core.mood.values[2])}


def main(argv: list[str] | None = None) -> int:
    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--personalities", default="house_cat,paper")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seed", type=int, default=500_000, help="trial i uses seed + i")
    p.add_argument("--warmup-s", type=float, default=20.0)
    p.add_argument("--window-s", type=float, default=60.0)
    p.add_argument("--person-distance", type=float, default=0.8)
    p.add_argument("--near", type=float, default=1.0)
    p.add_argument("--policy", choices=("trained", "random"), default="trained")
    p.add_argument("--models-dir", default=str(manifest.MODELS_DIR))
    p.add_argument("--out", default="runs/eval_people.json")
    args = p.parse_args(argv)
    models_dir = pathlib.Path(args.models_dir)
    seeds = [args.seed + i for i in range(args.trials)]
    rows, results = [], {}
    model = (manifest.verified_bytes(BRAIN_MODEL, models_dir) if args.policy == "trained"
             else None)  # checked once, not once per trial
    for name in personality_names(args.personalities):
        personality = load_personality(name)
        config = BrainEnvConfig(max_decisions=None, models_dir=models_dir, icm_learning=False,
                                skills=trained_skills(models_dir),
                                brain=BrainConfig(personality=personality))
        env = BrainEnv(config)  # (no curiosity model: behaviour does not depend on it)
        t0 = time.perf_counter()
        trials = []
        for s in seeds:
            policy = (SB3Policy(models_dir / BRAIN_MODEL, seed=s, data=model)
                      if model is not None else RandomPolicy(s))
            trials.append(trial(env, policy, s, args))
        results[name] = trials
        rate = float(np.mean([t["success"] for t in trials]))
        rows.append((name, personality.touch_response, personality.approach_person, rate,
                     float(np.median([t["near_fraction"] for t in trials])),
                     time.perf_counter() - t0))
        env.close()
    print("| personality | touch_response | approach_person | approached or settled near "
          "| median time near | wall |")
    print("|---|---|---|---|---|---|")
    for name, tr, ap, rate, med, wall in rows:
        print(f"| `{name}` | {tr:g} | {'yes' if ap else 'no'} | {100 * rate:.0f} % of "
              f"{args.trials} | {100 * med:.0f} % | {wall:.0f} s |")
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"args": vars(args), "seeds": [seeds[0], seeds[-1]],
                               "trials": results}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
