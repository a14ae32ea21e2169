#!/usr/bin/env python3
"""Tune get_up's keyframes (petcat_skills.keyframes.GetUpKeyframes) by CMA-ES in simulation.

Each candidate runs the real executor + physics core on the same seeded random falls
(training seeds, disjoint from eval_skills.py's default seed 0) and is scored by

    cost = FAILURE_WEIGHT * failure_rate + mean time-to-stand (s, successes only)
           + FAILURE_WEIGHT * share of falls whose peak joint speed exceeds the Go1's limit
           + SPEED_WEIGHT * mean excess of that peak over the limit

so one failure in a hundred weighs as much as FAILURE_WEIGHT / 100 s of mean time, and a
get_up that spins a joint faster than a Go1 motor can counts as a failure. The speed terms
matter: the physics clips torque but not joint speed, and an unpenalised search finds
2-tick "snap" swings that spin the thighs at 1.6x what a Go1 motor can (measured). Every
pose the search can reach lies inside the range a real Go1 may be sent
(``robot.ENFORCE_LOWER/UPPER``): the righting swing's thigh at most 2.966 rad, its calf at
least -2.721 rad. The search is CMA-ES from the ``cma`` package, in the normalised box
[0, 1]^d with the tick counts as integer variables. The
physics core runs far faster than real time with no policy in the loop (about 15 ms per
fall), so a search of a few hundred candidates takes minutes on one core. The best
candidate is re-checked on ``--check-n`` fresh falls and written, with the command line,
to ``--out``; paste its ``keyframes`` block into GetUpKeyframes' defaults.

    python scripts/tune_get_up.py --start hand_set --generations 16 --popsize 10 --n 80
    python scripts/tune_get_up.py --generations 2 --popsize 4 --n 4 --check-n 4   # smoke
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from dataclasses import asdict, dataclass, replace

import cma
import numpy as np
from tqdm import tqdm

from petcat_msgs_py import robot  # noqa: E402
from petcat_skills import keyframes  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.evaluate import eval_get_up_once  # noqa: E402
from petcat_skills.executor import SkillExecutorCore  # noqa: E402
from petcat_skills.rig import SkillRig  # noqa: E402

FAILURE_WEIGHT = 300.0
SPEED_WEIGHT = 20.0

#: (field of GetUpKeyframes, low, high, integer?)
SEARCH_SPACE: tuple[tuple[str, float, float, bool], ...] = (
    ("right_hip", 0.4, 0.863, False),
    ("right_thigh", 2.0, float(robot.ENFORCE_UPPER[1]), False),
    ("right_calf", float(robot.ENFORCE_LOWER[2]), -0.9, False),
    ("right_ramp_ticks", 4, 20, True),
    ("right_hold_ticks", 5, 40, True),
    ("right_kp", 40.0, 100.0, False),
    ("push_hip", -float(robot.ENFORCE_UPPER[0]), float(robot.ENFORCE_UPPER[0]), False),
    ("push_thigh", float(robot.ENFORCE_LOWER[1]), float(robot.ENFORCE_UPPER[1]), False),
    ("push_calf", float(robot.ENFORCE_LOWER[2]), float(robot.ENFORCE_UPPER[2]), False),
    ("fold_ramp_ticks", 4, 30, True),
    ("fold_hold_ticks", 0, 30, True),
    ("tuck_ramp_ticks", 4, 30, True),
    ("tuck_hold_ticks", 0, 30, True),
    ("tuck_kp", 40.0, 100.0, False),
    ("stand_ramp_ticks", 15, 60, True),
    ("stand_hold_ticks", 0, 30, True),
    ("stand_kp", 50.0, 100.0, False),
    ("kd", 0.5, 3.0, False),
    ("belly_down_gravity_z", -0.95, -0.6, False),
    ("back_gravity_y", 0.02, 0.4, False),
)


@dataclass
class Args:
    """Command line of tune_get_up.py."""

    generations: int = 12  # CMA-ES generations
    popsize: int = 10  # candidates per generation
    n: int = 80  # training falls per candidate
    seed: int = 1000  # seed of the training falls (eval_skills.py uses 0 by default)
    sigma: float = 0.15  # initial step size in the normalised [0, 1] search space
    check_n: int = 200  # fresh falls to re-check the best candidate on
    check_seed: int = 2000  # their seed
    start: str = "current"  # start point: "current" (keyframes.GET_UP) or "hand_set"
    scene: str = "living_room"  # physics scene
    out: str = "runs/tune_get_up.json"  # where the result goes


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n")[0])


def encode(frames: keyframes.GetUpKeyframes) -> np.ndarray:
    """The keyframes as a point of the normalised box (clipped into it: a start point outside
    the Go1 range starts at its edge)."""
    return np.clip([(getattr(frames, n) - lo) / (hi - lo) for n, lo, hi, _ in SEARCH_SPACE],
                   0.0, 1.0)


def decode(x: np.ndarray, base: keyframes.GetUpKeyframes) -> keyframes.GetUpKeyframes:
    values = {}
    for (name, lo, hi, integer), u in zip(SEARCH_SPACE, np.clip(x, 0.0, 1.0), strict=True):
        v = lo + u * (hi - lo)
        values[name] = int(round(v)) if integer else round(float(v), 3)
    return replace(base, **values)


def score(rig: SkillRig, frames: keyframes.GetUpKeyframes, n: int, seed: int) -> dict:
    rig.make_executor = lambda: SkillExecutorCore(get_up_frames=frames)
    runs = [eval_get_up_once(rig, np.random.default_rng([seed, i])) for i in range(n)]
    times = [r["time_to_stand_s"] for r in runs if r["success"]]
    fail = 1.0 - len(times) / n
    mean_t = float(np.mean(times)) if times else 8.0
    speed = np.array([r["peak_joint_speed_ratio"] for r in runs])
    excess = float(np.mean(np.maximum(speed - 1.0, 0.0)))
    over = float(np.mean(speed > 1.0))
    return {
        "cost": FAILURE_WEIGHT * (fail + over) + mean_t + SPEED_WEIGHT * excess,
        "speed_excess": excess,
        "over_speed_runs": over,
        "success_rate": 1.0 - fail,
        "mean_time_s": mean_t,
        "p95_time_s": float(np.percentile(times, 95)) if times else None,
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    rig = SkillRig(args.scene)
    if args.start not in ("current", "hand_set"):
        print(f"--start {args.start!r}: use 'current' or 'hand_set'")
        return 2
    base = keyframes.GET_UP if args.start == "current" else keyframes.GET_UP_HAND_SET
    t0 = time.perf_counter()
    start = score(rig, base, args.n, args.seed)
    print(f"current keyframes: {start}")
    best = (start["cost"], base, start)
    integer = [k for k, (*_, is_int) in enumerate(SEARCH_SPACE) if is_int]
    es = cma.CMAEvolutionStrategy(encode(base), args.sigma, {
        "bounds": [0.0, 1.0], "popsize": args.popsize, "seed": args.seed + 1,
        "integer_variables": integer, "verbose": -9})
    curve = []
    bar = tqdm(range(args.generations), desc="cma-es")
    for gen in bar:
        xs = np.array(es.ask())
        costs = []
        for x in xs:
            frames = decode(x, base)
            r = score(rig, frames, args.n, args.seed)
            costs.append(r["cost"])
            if r["cost"] < best[0]:
                best = (r["cost"], frames, r)
        es.tell(list(xs), costs)
        curve.append({"generation": gen, "best_cost": best[0], "gen_best": min(costs),
                      "gen_median": float(np.median(costs)), "sigma": es.sigma})
        bar.set_postfix(best=f"{best[0]:.2f}", succ=f"{best[2]['success_rate']:.3f}",
                        t=f"{best[2]['mean_time_s']:.2f}")
    check_base = score(rig, base, args.check_n, args.check_seed)
    check_best = score(rig, best[1], args.check_n, args.check_seed)
    result = {
        "command": " ".join(["python", "scripts/tune_get_up.py", *(argv or sys.argv[1:])]),
        "args": asdict(args),
        "wall_s": round(time.perf_counter() - t0, 1),
        "start": start,
        "best_train": best[2],
        "check_current": check_base,
        "check_best": check_best,
        "keyframes": {name: getattr(best[1], name) for name, *_ in SEARCH_SPACE},
        "curve": curve,
    }
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"{'':<14}{'train cost':>11}{'check success':>15}{'check mean s':>14}")
    print(f"{'current':<14}{start['cost']:>11.2f}{check_base['success_rate']:>15.3f}"
          f"{check_base['mean_time_s']:>14.2f}")
    print(f"{'best':<14}{best[0]:>11.2f}{check_best['success_rate']:>15.3f}"
          f"{check_best['mean_time_s']:>14.2f}")
    print(json.dumps(result["keyframes"], indent=1))
    print(f"wall {result['wall_s']} s; written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
