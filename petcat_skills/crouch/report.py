#!/usr/bin/env python3
"""Measure the crouch policy against issue 5's bar; print a table, write JSON.

    python scripts/eval_crouch.py                         # models/crouch.pt, 100 episodes
    python scripts/eval_crouch.py --episodes 5            # CI
    python scripts/eval_crouch.py --randomized            # + the training distribution probe
    python scripts/eval_crouch.py --policy runs/crouch/crouch.pt --models-dir runs/crouch

Bar (petcat_skills/crouch/evaluate.py): over ``--episodes`` seeded episodes with random
initial stances and random height commands in [0.12, 0.26] m (4 per episode, 3 s each),
|z - h| <= 0.02 m within 1.5 s of each command change (and held until the next one), zero
falls, no foot off the ground for more than 0.2 s; and the executor transitions
stand -> crouch -> stand -> lie_belly -> get_up -> crouch all succeed (SkillExecutorCore
in-process on the physics core).

The "nominal stance" row runs the same episodes with a zero residual (the interpolated
stance the policy is a residual around, no learning): what the RL adds over it.
"""

from __future__ import annotations

import json
import pathlib
import time
from dataclasses import asdict, dataclass, field

REPO = pathlib.Path(__file__).resolve().parents[2]

from petcat_runtime import manifest  # noqa: E402
from petcat_sim.physics_shift import PHYSICS_CHOICES  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.crouch import env as crouch_env  # noqa: E402
from petcat_skills.crouch import evaluate as crouch_eval  # noqa: E402
from petcat_skills.policy import load_policy, load_policy_file  # noqa: E402


@dataclass
class Args:
    """Command line of eval_crouch.py (every field is a --flag)."""

    episodes: int = 100  # seeded evaluation episodes (issue 5: 100)
    seed: int = 0  # episode i uses default_rng([seed, i])
    policy: str = ""  # a policy file to evaluate unverified; '' = models/crouch.pt (verified)
    models_dir: str = str(manifest.MODELS_DIR)  # what the executor check loads crouch.pt from
    randomized: bool = False  # also evaluate on the training distribution (DR, noise, shoves)
    baseline: bool = True  # also run the nominal stance (zero residual) on the same episodes
    transitions: bool = True  # run the executor transition check
    physics: str = field(default="nominal", metadata={"choices": PHYSICS_CHOICES})
    """'shifted': the sim-to-sim check's solver, friction, motors, joints and delay
    (petcat_sim.physics_shift), drawn per episode"""
    out: str = "runs/eval_crouch.json"  # where the JSON report goes


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n")[0])


def nominal_stance(obs):
    return crouch_env.nominal_action(float(obs[-1]))


ROW = "{:<44s} {:>8s} {:>9s} {:>7s} {:>7s} {:>7s} {:>6s} {:>9s} {:>9s}"


def table(rows: dict[str, dict]) -> str:
    lines = [ROW.format("policy / setting", "episodes", "commands", "p95 s", "max s", "never",
                        "falls", "foot off", "err mm")]
    for name, s in rows.items():
        def f(x, fmt="{:.2f}"):
            return "-" if x is None else fmt.format(x)
        lines.append(ROW.format(
            name, f"{s['episodes_passed']}/{s['episodes']}",
            f"{s['commands_settled_within_1.5s']}/{s['commands']}", f(s["settle_s_p95"]),
            f(s["settle_s_max"]), str(s["never_settled"]), str(s["falls"]),
            f(s["max_foot_off_s"]), f(s["mean_abs_height_error_settled_m"] and
                                      s["mean_abs_height_error_settled_m"] * 1000, "{:.1f}")))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    args = parse_args(argv)
    policy = load_policy_file(pathlib.Path(args.policy)) if args.policy else \
        load_policy("crouch.pt", pathlib.Path(args.models_dir))
    t0 = time.perf_counter()
    settings = [False, True] if args.randomized else [False]
    summaries: dict[str, dict] = {}
    episodes: dict[str, list] = {}
    for randomized in settings:
        cfg = crouch_eval.EvalConfig(episodes=args.episodes, seed=args.seed,
                                     randomized=randomized, physics=args.physics)
        where = "randomised+shoves" if randomized else "nominal"
        if args.physics != "nominal":
            where += f", {args.physics} physics"
        candidates = {"policy": policy.act}
        if args.baseline:
            candidates["nominal stance (no RL)"] = nominal_stance
        for name, act in candidates.items():
            key = f"{name} [{where}]"
            summaries[key], results = crouch_eval.evaluate(act, cfg)
            episodes[key] = [asdict(r) for r in results]
    transitions = crouch_eval.transition_check(pathlib.Path(args.models_dir)) \
        if args.transitions else None
    wall = time.perf_counter() - t0

    print(f"crouch policy {policy.source}  (bar: |z-h| <= {crouch_eval.HEIGHT_TOLERANCE} m "
          f"within {crouch_eval.SETTLE_LIMIT} s, 0 falls, foot off <= "
          f"{crouch_eval.MAX_FOOT_OFF} s)")
    print(table(summaries))
    if transitions is not None:
        print("\nexecutor transitions (SkillExecutorCore in-process):")
        for p in transitions["phases"]:
            d = p["detail"]
            extra = ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                              for k, v in d.items() if k in ("settle_s", "final_z", "ticks",
                                                             "max_foot_off_s", "handed_back_to"))
            target = "" if p["target_height"] is None else f" h {p['target_height']:.2f}"
            print(f"  {'PASS' if p['passed'] else 'FAIL'}  {p['phase']:<28s}{target}  {extra}")
    main_key = "policy [nominal" + ("" if args.physics == "nominal"
                                    else f", {args.physics} physics") + "]"
    passed = summaries[main_key]["passed"] and (transitions is None or transitions["passed"])
    print(f"\n{'PASSED' if passed else 'FAILED'} ({wall:.0f} s)")
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "policy": policy.source, "args": asdict(args), "passed": bool(passed),
        "summary": summaries, "transitions": transitions, "wall_s": round(wall, 1),
        "episodes": episodes}, indent=1))
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
