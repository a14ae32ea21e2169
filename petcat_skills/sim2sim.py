#!/usr/bin/env python3
"""Sim-to-sim check: every skill's evaluation in the nominal physics and in one no skill was
trained or tuned in, side by side.

The shifted physics (petcat_sim/physics_shift.py): implicitfast integrator, elliptic
friction cones, 20 solver and 20 line-search iterations instead of Euler / pyramidal / 1 / 5,
and per trial a contact friction coefficient in 0.4-1.2, each motor's strength x0.85-1.15,
each joint's damping and armature x0.7-1.3, and 0-40 ms from command to motor. Each row runs
the skill's own evaluation script with ``--physics nominal`` and ``--physics shifted``:

    python scripts/eval_sim2sim.py                         # the full check (~40 min, 2 cores)
    python scripts/eval_sim2sim.py --smoke                 # a few cases of each (CI)
    python scripts/eval_sim2sim.py --only get_up,crouch --physics shifted

Targets in the shifted physics (issue 14): walk grid >= 12/14 in target and 0 falls in the
random-command rollouts, get_up >= 95 % of falls standing within 8 s, crouch >= 95 % of
episodes passing, 0 falls in the transitions. Prints a Markdown table, writes JSON.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_sim.physics_shift import PHYSICS_CHOICES  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402

EVALUATIONS = ("walk", "get_up", "crouch", "transitions")


@dataclass
class Args:
    """Command line of eval_sim2sim.py."""

    only: str = ",".join(EVALUATIONS)  # comma-separated subset of the evaluations
    physics: str = field(default="both", metadata={"choices": ("both", *PHYSICS_CHOICES)})
    """which physics to run: both (the side-by-side table), nominal or shifted"""
    walk_rollouts: int = 100  # random-command rollouts of walk (30 s each; and as many pushed)
    get_up_falls: int = 200  # seeded random falls for get_up
    crouch_episodes: int = 100  # seeded crouch episodes (4 height commands each)
    transitions_per_pair: int = 4  # seeded trials of each of the 144 skill pairs
    seed: int = 0  # seed of every evaluation
    jobs: int = 2  # worker processes of the transition evaluation
    smoke: bool = False  # a few cases of each evaluation (CI): minutes, not a measurement
    out_dir: str = "runs/sim2sim"  # where each evaluation's JSON and the summary go


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n\n")[0])


def commands(args: Args, physics: str, out: pathlib.Path) -> dict[str, list[str]]:
    """Each evaluation's command line for ``physics``, writing its JSON under ``out``."""
    py = [sys.executable]
    common = ["--physics", physics, "--seed", str(args.seed)]
    if args.smoke:
        walk = ["--commands", "smoke", "--rollouts", "2", "--rollout-seconds", "5"]
        get_up, crouch = ["--n", "3"], ["--episodes", "2", "--no-transitions"]
        transitions = ["--per-pair", "1", "--only-from", "walk_0.5,stay,get_up",
                       "--only-to", "stay,crouch_0.16"]
    else:
        walk = ["--rollouts", str(args.walk_rollouts)]
        get_up = ["--n", str(args.get_up_falls)]
        crouch = ["--episodes", str(args.crouch_episodes), "--no-baseline"]
        transitions = ["--per-pair", str(args.transitions_per_pair)]
    return {
        "walk": [*py, "scripts/eval_walk.py", "--teacher", "", *walk, *common,
                 "--out", str(out / f"walk_{physics}.json")],
        "get_up": [*py, "scripts/eval_skills.py", "--only", "get_up", *get_up, *common,
                   "--out", str(out / f"get_up_{physics}.json")],
        "crouch": [*py, "scripts/eval_crouch.py", *crouch, *common,
                   "--out", str(out / f"crouch_{physics}.json")],
        "transitions": [*py, "scripts/eval_transitions.py", *transitions, "--jobs",
                        str(args.jobs), *common,
                        "--out", str(out / f"transitions_{physics}.json")],
    }


def summarize(name: str, report: dict) -> dict:
    """The figures the table shows, from one evaluation's JSON report."""
    if name == "walk":
        s = report["summary"]
        return {"grid_pass": s["grid_pass"], "grid_commands": s["grid_commands"],
                "worst_linear_rmse": s["worst_linear_rmse"], "worst_yaw_rmse": s["worst_yaw_rmse"],
                "falls_random_commands": s["falls_random_commands"],
                "falls_with_push": s["falls_with_push"], "rollouts": s["rollouts"]}
    if name == "get_up":
        g = report["get_up"]
        return {"n": g["n"], "success_rate": g["success_rate"],
                "median_time_to_stand_s": g["median_time_to_stand_s"],
                "p95_time_to_stand_s": g["p95_time_to_stand_s"],
                "over_speed_limit": g["runs_over_joint_speed_limit"]}
    if name == "crouch":
        key = next(k for k in report["summary"] if k.startswith("policy"))
        s = report["summary"][key]
        return {"episodes": s["episodes"], "episodes_passed": s["episodes_passed"],
                "falls": s["falls"], "settle_s_p95": s["settle_s_p95"],
                "commands": s["commands"], "settled": s["commands_settled_within_1.5s"]}
    s = report["summary"]
    return {"transitions": s["transitions"], "falls": s["falls"],
            "failed_before_switch": s["fell_before_switch"],
            "commands_outside_go1_range": s["commands_outside_go1_range"]}


def passes_shifted(name: str, s: dict) -> bool:
    """Issue 14's targets in the shifted physics."""
    if name == "walk":
        bar = 12 if s["grid_commands"] == 14 else s["grid_commands"] - 1
        return s["grid_pass"] >= bar and s["falls_random_commands"] == 0
    if name == "get_up":
        return s["success_rate"] >= 0.95
    if name == "crouch":
        return s["episodes_passed"] >= 0.95 * s["episodes"]
    return s["falls"] == 0 and s["failed_before_switch"] == 0


def cell(name: str, s: dict | None) -> str:
    if s is None:
        return "not run"
    if name == "walk":
        return (f"grid {s['grid_pass']}/{s['grid_commands']} (worst {s['worst_linear_rmse']:.3f}"
                f" m/s, {s['worst_yaw_rmse']:.3f} rad/s); falls {s['falls_random_commands']}/"
                f"{s['rollouts']}, pushed {s['falls_with_push']}/{s['rollouts']}")
    if name == "get_up":
        return (f"{s['success_rate']:.1%} of {s['n']} (median {s['median_time_to_stand_s']} s,"
                f" p95 {s['p95_time_to_stand_s']} s; {s['over_speed_limit']:.1%} over speed)")
    if name == "crouch":
        return (f"{s['episodes_passed']}/{s['episodes']} episodes, {s['falls']} falls, "
                f"{s['settled']}/{s['commands']} settled (p95 {s['settle_s_p95']:.2f} s)")
    return (f"{s['falls']}/{s['transitions']} falls, {s['failed_before_switch']} from-skill "
            f"failures, {s['commands_outside_go1_range']} targets outside the Go1 range")


TARGETS = {
    "walk": ">= 12/14 grid, 0 falls",
    "get_up": ">= 95 %",
    "crouch": ">= 95 % episodes",
    "transitions": "0 falls",
}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    wanted = [w.strip() for w in args.only.split(",") if w.strip()]
    unknown = sorted(set(wanted) - set(EVALUATIONS))
    if unknown:
        print(f"unknown evaluation(s) {unknown}; use {', '.join(EVALUATIONS)}")
        return 2
    physics = list(PHYSICS_CHOICES) if args.physics == "both" else [args.physics]
    out = REPO / args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, dict]] = {name: {} for name in wanted}
    walls: dict[str, float] = {}
    for p in physics:
        cmds = commands(args, p, out)
        for name in wanted:
            print(f"\n=== {name}, {p} physics: {' '.join(cmds[name][1:])}", flush=True)
            t0 = time.perf_counter()
            rc = subprocess.run(cmds[name], cwd=REPO).returncode
            walls[f"{name}_{p}"] = round(time.perf_counter() - t0, 1)
            path = pathlib.Path(cmds[name][-1])
            if not path.exists():
                print(f"{name} ({p}) wrote no report (exit {rc}); see its output above")
                return 1
            results[name][p] = summarize(name, json.loads(path.read_text()))
            results[name][p]["exit_code"] = rc

    # Evaluations left out by --only keep their last reports in --out-dir in the table.
    earlier = []
    for name in EVALUATIONS:
        for p in PHYSICS_CHOICES:
            path = out / f"{name}_{p}.json"
            if name not in wanted and path.exists():
                results.setdefault(name, {})[p] = summarize(name, json.loads(path.read_text()))
                earlier.append(path.name)
    wanted = [name for name in EVALUATIONS if name in results]
    if earlier:
        print(f"\nfrom earlier runs in {out}: {', '.join(earlier)}")
    print("\n| evaluation | nominal physics | shifted physics | target (shifted) | met |")
    print("|---|---|---|---|---|")
    verdicts = {}
    for name in wanted:
        shifted = results[name].get("shifted")
        verdicts[name] = None if shifted is None else passes_shifted(name, shifted)
        met = "-" if shifted is None else ("yes" if verdicts[name] else "**no**")
        print(f"| {name} | {cell(name, results[name].get('nominal'))} | {cell(name, shifted)} "
              f"| {TARGETS[name]} | {met} |")
    report = {"args": asdict(args), "results": results, "shifted_targets_met": verdicts,
              "wall_s": walls, "from_earlier_runs": earlier}
    (out / "sim2sim.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"\nwall per evaluation (s): {walls}\nreport written to {out / 'sim2sim.json'}")
    if args.smoke:  # a few cases measure nothing: the smoke checks that everything runs
        return 0
    return 0 if all(v is not False for v in verdicts.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
