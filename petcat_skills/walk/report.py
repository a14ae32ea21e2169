#!/usr/bin/env python3
"""Evaluate the walk policy against the teacher: command grid (with and without one control
step of latency), random-command rollouts, lateral pushes, inference time. Seeded; prints
tables and writes JSON.

    python scripts/eval_walk.py                        # models/walk.pt vs the teacher
    python scripts/eval_walk.py --commands smoke --rollouts 2 --rollout-seconds 5   # CI

Tracking uses the instantaneous trunk velocity in base_link (what /odom reports), measured
after --settle seconds of each --seconds run from standing; linear RMSE is the RMS of the
planar error vector, the per-axis RMSEs are in the JSON too.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
from dataclasses import dataclass

import torch

REPO = pathlib.Path(__file__).resolve().parents[2]

from petcat_msgs_py import robot  # noqa: E402
from petcat_runtime import manifest  # noqa: E402
from petcat_sim.physics_shift import PHYSICS_CHOICES, PhysicsShift  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_skills.policy import load_policy, load_policy_file  # noqa: E402
from petcat_skills.velocity_estimator import (  # noqa: E402
    VelocityEstimator,
    load_estimator,
    load_estimator_file,
)
from petcat_skills.walk import evaluate as ev  # noqa: E402
from petcat_skills.walk.export import record_walk  # noqa: E402
from petcat_skills.walk.teacher import DEFAULT_TEACHER_PATH, TeacherPolicy  # noqa: E402

SMOKE_COMMANDS = ((0.15, 0.0, 0.0), (0.0, 0.0, 1.0))


@dataclass
class Args:
    policy: str = "models/walk.pt"
    """the exported policy; models/walk.pt is loaded through its manifest check"""
    teacher: str = str(DEFAULT_TEACHER_PATH)
    """the ONNX teacher for the side-by-side columns; '' to skip it"""
    commands: str = "grid"
    """'grid' (the issue's 14 commands) or 'smoke' (2 commands, for CI)"""
    seconds: float = 10.0
    settle: float = 2.0
    rollouts: int = 100
    """random-command rollouts per condition (no push, push)"""
    rollout_seconds: float = 30.0
    push_speed: float = 0.5
    push_interval: float = 5.0
    teacher_rollouts: bool = False
    """also run the random-command rollouts for the teacher (doubles the time)"""
    velocity: str = dataclasses.field(default="estimator",
                                      metadata={"choices": ("estimator", "odometry")})
    """where the student's velocity input comes from: 'estimator' (what a real Go1 has) or
    'odometry' (the sim's ground truth); the teacher always reads the odometry"""
    estimator: str = "models/velocity_estimator.pt"
    """the velocity estimator; models/ files are loaded through their manifest check"""
    physics: str = dataclasses.field(default="nominal", metadata={"choices": PHYSICS_CHOICES})
    """'shifted': the sim-to-sim check's solver, friction, motors, joints and delay
    (petcat_sim.physics_shift), one draw per grid command (seed + its index) and per rollout"""
    seed: int = 0
    threads: int = 1
    out: str = "runs/walk_eval.json"
    write_manifest: bool = False
    """add the summary to the models/walk.pt manifest entry"""


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n\n")[0])


def load_velocity_estimator(args: Args) -> VelocityEstimator | None:
    if args.velocity == "odometry":
        return None
    p = pathlib.Path(args.estimator)
    if p.parent.resolve() == (REPO / "models").resolve():
        return load_estimator(p.name)
    return load_estimator_file(p)


def load_student(path: str):
    p = (REPO / path).resolve()
    if p == (manifest.MODELS_DIR / p.name).resolve():
        return load_policy(p.name)
    return load_policy_file(p)


def fmt_result(r: ev.TrackingResult | None) -> str:
    if r is None:
        return " " * 34
    mean = "(" + ",".join(f"{x:+.2f}" for x in r.mean) + ")"
    return f"{mean:<20} {r.linear_rmse:5.3f} {r.yaw_rmse:5.3f}{' FELL' if r.fell else '     '}"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.write_manifest and args.physics != "nominal":
        print("--write-manifest writes the manifest's evaluation, which is the nominal "
              "physics'; drop --write-manifest or --physics")
        return 2
    shift = PhysicsShift() if args.physics == "shifted" else None
    torch.set_num_threads(args.threads)
    student = load_student(args.policy)
    estimator = load_velocity_estimator(args)
    linear_target, yaw_target_0 = ((ev.ESTIMATED_LINEAR_RMSE_TARGET, ev.ESTIMATED_YAW_RMSE_TARGET)
                                   if estimator else (ev.LINEAR_RMSE_TARGET, ev.YAW_RMSE_TARGET))
    print(f"student's velocity input: {args.velocity}"
          + (f" ({args.estimator})" if estimator else " (ground truth)")
          + f"; {args.physics} physics")
    teacher = TeacherPolicy(args.teacher) if args.teacher else None
    commands = ev.GRID if args.commands == "grid" else SMOKE_COMMANDS
    t_start = time.perf_counter()
    out: dict = {"policy": args.policy, "args": dataclasses.asdict(args), "grid": {}}

    for latency, target in ((0, linear_target),
                            (robot.SUBSTEPS, ev.LATENCY_LINEAR_RMSE_TARGET)):
        label = "no latency" if latency == 0 else "one control step (20 ms) of latency"
        print(f"\nTracking, {label} ({args.seconds:g} s each, measured after "
              f"{args.settle:g} s); targets: linear <= {target} m/s"
              + (f", yaw <= {yaw_target_0} rad/s" if latency == 0 else ""))
        print(f"{'command (vx,vy,wz)':<20} | {'teacher mean':<20} {'lin':>5} {'yaw':>5}      "
              f"| {'student mean':<20} {'lin':>5} {'yaw':>5}      | pass")
        rows = []
        for index, c in enumerate(commands):
            seed = args.seed if shift is None else args.seed + index
            s = ev.track_command(student.act, c, latency, args.seconds, args.settle, seed,
                                 velocity_estimator=estimator, physics_shift=shift)
            t = (ev.track_command(teacher.act, c, latency, args.seconds, args.settle, seed,
                                  physics_shift=shift)
                 if teacher else None)
            yaw_target = yaw_target_0 if latency == 0 else float("inf")
            ok = ev.passes(s, target, yaw_target)
            rows.append({"student": s.as_dict(), "teacher": t.as_dict() if t else None,
                         "pass": ok})
            cmd = "(" + ",".join(f"{x:+.2f}" for x in c) + ")"
            print(f"{cmd:<20} | {fmt_result(t)} | {fmt_result(s)} | {'yes' if ok else 'NO'}",
                  flush=True)
        out["grid"][f"latency_{latency}"] = rows

    print(f"\nRandom commands every 1-4 s, {args.rollouts} x {args.rollout_seconds:g} s"
          f" (push: {args.push_speed} m/s sideways every {args.push_interval:g} s)")
    out["rollouts"] = {}
    policies = [("student", student.act, estimator)] + (
        [("teacher", teacher.act, None)] if teacher and args.teacher_rollouts else [])
    for name, policy, velocity_estimator in policies:
        for push in (0.0, args.push_speed):
            summary = ev.random_command_rollouts(policy, args.rollouts, args.rollout_seconds,
                                                 push_speed=push,
                                                 push_interval=args.push_interval,
                                                 seed=args.seed,
                                                 velocity_estimator=velocity_estimator,
                                                 physics_shift=shift)
            out["rollouts"][f"{name}_push_{push}"] = summary.as_dict()
            print(f"  {name:<8} push {push:3.1f} m/s: falls {summary.falls}/{summary.rollouts}"
                  f"  tracking RMSE linear {summary.linear_rmse:.3f} m/s, "
                  f"yaw {summary.yaw_rmse:.3f} rad/s", flush=True)

    latency = ev.inference_latency(student.act)
    out["inference"] = latency
    print(f"\nInference (one thread, batch 1, through LoadedPolicy.act): "
          f"p50 {latency['p50_ms']:.3f} ms, p99 {latency['p99_ms']:.3f} ms")

    g0, g1 = out["grid"]["latency_0"], out["grid"][f"latency_{robot.SUBSTEPS}"]
    r = out["rollouts"]
    summary = {
        "grid_pass": sum(x["pass"] for x in g0), "grid_commands": len(g0),
        "grid_latency_pass": sum(x["pass"] for x in g1),
        "worst_linear_rmse": max(x["student"]["linear_rmse"] for x in g0),
        "worst_yaw_rmse": max(x["student"]["yaw_rmse"] for x in g0),
        "worst_linear_rmse_latency": max(x["student"]["linear_rmse"] for x in g1),
        "falls_random_commands": r["student_push_0.0"]["falls"],
        "falls_with_push": r[f"student_push_{args.push_speed}"]["falls"],
        "rollouts": args.rollouts, "rollout_seconds": args.rollout_seconds,
        "inference_p99_ms": latency["p99_ms"],
        "velocity_input": args.velocity,
        "physics": args.physics,
        "linear_rmse_target": linear_target, "yaw_rmse_target": yaw_target_0,
        "command": "python scripts/eval_walk.py " + " ".join(argv if argv is not None
                                                             else sys.argv[1:]),
    }
    out["summary"] = summary
    out["wall_s"] = time.perf_counter() - t_start
    path = REPO / args.out
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    print(f"\nsummary: {json.dumps(summary)}\nwrote {path} ({out['wall_s']:.0f} s)")
    if args.write_manifest:
        entry = dict(manifest.read_manifest()["models"]["walk.pt"])
        entry.pop("sha256", None)
        entry["eval_summary"] = summary
        record_walk(entry)
        print("recorded the summary in models/MANIFEST.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
