#!/usr/bin/env python3
"""Tune get_up's keyframes (petcat_skills.keyframes.GetUpKeyframes) by CMA-ES in simulation.

Each candidate runs the real executor + physics core on the same seeded random falls
(training seeds, disjoint from eval_skills.py's default seed 0) and is scored by

    cost = FAILURE_WEIGHT * failure_rate + mean time-to-stand (s, successes only)
           + SPEED_WEIGHT * mean excess of the peak joint speed over the Go1's limit

so one failure in a hundred weighs as much as FAILURE_WEIGHT / 100 s of mean time. The
speed term matters: the physics clips torque but not joint speed, and an unpenalised search
finds 2-tick "snap" swings that spin the thighs at 1.6x what a Go1 motor can (measured). The
physics core runs far faster than real time with no policy in the loop (about 15 ms per
fall), so a search of a few hundred candidates takes minutes on one core. The best
candidate is re-checked on ``--check-n`` fresh falls and written, with the command line,
to ``--out``; paste its ``keyframes`` block into GetUpKeyframes' defaults.

    python scripts/tune_get_up.py --start hand_set --generations 16 --popsize 10 --n 80
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from eval_skills import eval_get_up_once  # noqa: E402

from petcat_skills import keyframes  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.executor import SkillExecutorCore  # noqa: E402
from petcat_skills.rig import SkillRig  # noqa: E402

FAILURE_WEIGHT = 300.0
SPEED_WEIGHT = 20.0

#: (field of GetUpKeyframes, low, high, integer?)
SEARCH_SPACE: tuple[tuple[str, float, float, bool], ...] = (
    ("right_hip", 0.4, 0.863, False),
    ("right_thigh", 2.0, 4.45, False),
    ("right_calf", -2.8, -0.9, False),
    ("right_ramp_ticks", 4, 20, True),
    ("right_hold_ticks", 5, 40, True),
    ("right_kp", 40.0, 100.0, False),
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
    return np.array([(getattr(frames, n) - lo) / (hi - lo) for n, lo, hi, _ in SEARCH_SPACE])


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
    return {
        "cost": FAILURE_WEIGHT * fail + mean_t + SPEED_WEIGHT * excess,
        "speed_excess": excess,
        "over_speed_runs": float(np.mean(speed > 1.0)),
        "success_rate": 1.0 - fail,
        "mean_time_s": mean_t,
        "p95_time_s": float(np.percentile(times, 95)) if times else None,
    }


class CMAES:
    """Minimal (mu/mu_w, lambda)-CMA-ES (Hansen's tutorial), enough for ~20 dimensions."""

    def __init__(self, x0: np.ndarray, sigma: float, popsize: int, seed: int) -> None:
        n = x0.size
        self.rng = np.random.default_rng(seed)
        self.mean, self.sigma, self.lam = x0.astype(float), float(sigma), int(popsize)
        self.mu = self.lam // 2
        w = np.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.w = w / w.sum()
        self.mueff = 1.0 / np.sum(self.w**2)
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(1 - self.c1, 2 * (self.mueff - 2 + 1 / self.mueff)
                       / ((n + 2) ** 2 + self.mueff))
        self.damps = 1 + 2 * max(0.0, np.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.pc, self.ps = np.zeros(n), np.zeros(n)
        self.C = np.eye(n)
        self.chi_n = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.n = n
        self.gen = 0

    def ask(self) -> np.ndarray:
        vals, vecs = np.linalg.eigh(self.C)
        self._B, self._D = vecs, np.sqrt(np.maximum(vals, 1e-20))
        z = self.rng.standard_normal((self.lam, self.n))
        return self.mean + self.sigma * (z * self._D) @ self._B.T

    def tell(self, xs: np.ndarray, costs: np.ndarray) -> None:
        order = np.argsort(costs)
        sel = xs[order[: self.mu]]
        old = self.mean
        self.mean = self.w @ sel
        y = (self.mean - old) / self.sigma
        c_inv_sqrt = self._B @ np.diag(1 / self._D) @ self._B.T
        self.ps = (1 - self.cs) * self.ps + np.sqrt(self.cs * (2 - self.cs) * self.mueff) \
            * (c_inv_sqrt @ y)
        self.gen += 1
        hsig = np.linalg.norm(self.ps) / np.sqrt(1 - (1 - self.cs) ** (2 * self.gen)) \
            < (1.4 + 2 / (self.n + 1)) * self.chi_n
        self.pc = (1 - self.cc) * self.pc + hsig * np.sqrt(self.cc * (2 - self.cc) * self.mueff) * y
        ys = (sel - old) / self.sigma
        self.C = (1 - self.c1 - self.cmu) * self.C \
            + self.c1 * (np.outer(self.pc, self.pc) + (1 - hsig) * self.cc * (2 - self.cc)
                         * self.C) \
            + self.cmu * (ys.T * self.w) @ ys
        self.sigma *= np.exp((self.cs / self.damps) * (np.linalg.norm(self.ps) / self.chi_n - 1))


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
    es = CMAES(encode(base), args.sigma, args.popsize, seed=args.seed)
    curve = []
    bar = tqdm(range(args.generations), desc="cma-es")
    for gen in bar:
        xs = es.ask()
        costs = []
        for x in xs:
            frames = decode(x, base)
            r = score(rig, frames, args.n, args.seed)
            costs.append(r["cost"])
            if r["cost"] < best[0]:
                best = (r["cost"], frames, r)
        es.tell(xs, np.array(costs))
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
