#!/usr/bin/env python3
"""A brain rollout on in-process physics (paper 4.2) and its ablations (paper 4.3).

Runs the brain as the node runs it (observe -> policy -> masks -> goal) on PhysicsCore
("living_room") + SkillExecutorCore, ticked in lockstep; prints the paper's Table 1 and the
pass/fail checks, and writes JSON.

    python scripts/brain_rollout.py --duration 600 --seed 0
    python scripts/brain_rollout.py --duration 600 --seed 0 --attractor-off
    python scripts/brain_rollout.py --duration 600 --seed 0 --fixed-period 2.0
    python scripts/brain_rollout.py --duration 600 --seed 0 --mood-zero
    python scripts/brain_rollout.py --duration 600 --ablations --seeds 0 1 2   # side by side
    python scripts/brain_rollout.py --personality house_cat --duration 3600 --budget --mood-zero

``--budget`` also classifies the posture from the physics state, as
``scripts/behaviour_budget.py`` does from a graph recording, and prints the time budget
next to pet cats' (Smit et al. 2024): a fast in-process look (no ROS) at a personality.

``--policy auto`` (default) uses models/brain.zip when it verifies, else a uniform-random
policy through the same masks (with a warning); ``trained`` insists on the model.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import torch

from petcat_brain import posture, rollout
from petcat_brain.brain_core import BRAIN_MODEL, POLICY_KINDS, load_policy
from petcat_brain.env import BrainEnvConfig
from petcat_brain.installed import installed_skills
from petcat_brain.personality import DEFAULT, PersonalityError, bundled, load_personality
from petcat_runtime import manifest


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=600.0, help="sim seconds per rollout")
    p.add_argument("--seed", type=int, default=0, help="seed of the rollout (brain, spawn, ball)")
    p.add_argument("--seeds", type=int, nargs="+", help="several seeds (overrides --seed)")
    p.add_argument("--policy", choices=POLICY_KINDS, default="auto")
    p.add_argument("--attractor-off", action="store_true", help="ablation: no modes, no masks")
    p.add_argument("--fixed-period", type=float, help="ablation: fixed decision period, s")
    p.add_argument("--mood-zero", action="store_true", help="ablation: mood held at zero")
    p.add_argument("--ablations", action="store_true",
                   help="run the full brain and all three ablations on the same seeds")
    p.add_argument("--personality", default=DEFAULT,
                   help=f"a bundled personality ({', '.join(bundled())}) or a YAML file")
    p.add_argument("--budget", action="store_true",
                   help="also print the posture budget next to pet cats' (Smit et al. 2024)")
    p.add_argument("--out", default="runs/brain_rollout.json", help="JSON report")
    return p.parse_args(argv)


def chosen_variants(args: argparse.Namespace) -> list[rollout.Variant]:
    if args.ablations:
        return list(rollout.ABLATIONS)
    if not (args.attractor_off or args.fixed_period is not None or args.mood_zero):
        return [rollout.FULL]
    name = "+".join(n for n, on in (("attractor_off", args.attractor_off),
                                    (f"fixed_period_{args.fixed_period}s",
                                     args.fixed_period is not None),
                                    ("mood_zero", args.mood_zero)) if on)
    return [rollout.Variant(name, attractor_enabled=not args.attractor_off,
                            decision_period=args.fixed_period,
                            mood_enabled=not args.mood_zero)]


def budget_report(behaviour: dict) -> str:
    """The posture budget (percent of the time) next to Smit et al. 2024, and the naps."""
    ours = {c: behaviour.get(f"{c}_pct") or 0.0 for c in posture.CATEGORIES}
    spot = behaviour.get("lying_in_nap_spot_pct")
    return (posture.budget_table(ours)
            + f"\nlying in a nap spot: {'-' if spot is None else f'{spot:.0f} %'}, ball pushed "
            f"{behaviour.get('ball_pushed_m') or 0.0:.1f} m, mode switches "
            f"{behaviour['mode_switches_per_min']:.2f}/min")


def skills_note() -> str | None:
    """Warn when the committed brain was trained with other skills than are installed now."""
    try:
        entry = manifest.read_manifest()["models"].get(BRAIN_MODEL, {})
    except manifest.ModelIntegrityError:
        return None
    trained = entry.get("trained_with_skills")
    now = sorted(s.skill_name for s in installed_skills())
    if trained is not None and sorted(trained) != now:
        return (f"models/{BRAIN_MODEL} was trained with skills {trained}, installed now: {now}; "
                "retrain it with `python scripts/train_brain.py`")
    return None


def main(argv: list[str] | None = None) -> int:
    torch.set_num_threads(1)
    args = parse_args(argv)
    seeds = args.seeds or [args.seed]
    variants = chosen_variants(args)
    try:
        personality = load_personality(args.personality)
    except PersonalityError as exc:
        raise SystemExit(f"error: {exc}") from None
    rows, all_ok = [], True
    for warning in filter(None, [skills_note()]):
        print(f"WARNING: {warning}", flush=True)
    for variant in variants:
        for seed in seeds:
            policy, warning = load_policy(args.policy, seed=seed)
            if warning:
                print(f"WARNING: {warning}", flush=True)
            t0 = time.perf_counter()
            _, m = rollout.run_rollout(policy, args.duration, seed, variant,
                                       env_config=BrainEnvConfig(record_behaviour=args.budget),
                                       personality=personality)
            m["wall_s"] = round(time.perf_counter() - t0, 1)
            rows.append(m)
            print(f"\n== {variant.name}, seed {seed}, {m['policy']}, {args.duration:.0f} s sim "
                  f"in {m['wall_s']} s wall ({variant.meaning})", flush=True)
            print(rollout.table1(m))
            print(rollout.summary_line(m))
            if args.budget:
                print(budget_report(m["behaviour"]))
            print("checks:", ", ".join(f"{k} {'PASS' if v else 'FAIL'}"
                                      for k, v in m["checks"].items()), flush=True)
            if variant.name == rollout.FULL.name:
                all_ok &= all(m["checks"].values())
    means = rollout.variant_means(rows)
    thrash = rollout.thrashing_check(means)
    if len(rows) > 1:
        print("\n== side by side (same seeds)")
        print(rollout.side_by_side(rows))
        for name, v in means.items():
            print(f"mean {name:<16} switches/min {v['switches_per_min']:.2f}, median run-length "
                  f"{v['median_run_length_s'] or float('nan'):.2f} s, interval CV "
                  f"{v['switch_interval_cv'] or float('nan'):.2f}")
    if thrash is not None:
        print("thrashing:", ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in thrash.items()))
        all_ok &= all(thrash.values())
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"command": " ".join(["scripts/brain_rollout.py", *sys.argv[1:]]),
                               "duration_s": args.duration, "seeds": seeds,
                               "variants": [v.name for v in variants], "rollouts": rows,
                               "variant_means": means, "thrashing": thrash,
                               "all_checks_pass": all_ok}, indent=2))
    print(f"\nwrote {out}; all checks {'PASS' if all_ok else 'FAIL'}")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
