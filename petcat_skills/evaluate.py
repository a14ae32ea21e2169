#!/usr/bin/env python3
"""Measure the scripted skills against issue 3's targets; print a table, write JSON.

Everything runs through the real code path: the physics core (PhysicsCore, the contract's
motor model) driven by the SkillExecutorCore, one 20 ms tick at a time, exactly as the
executor node drives the sim in lockstep mode.

    python scripts/eval_skills.py                      # all: lie_belly, stay, get_up (n 200)
    python scripts/eval_skills.py --only get_up --n 200 --seed 0
    python scripts/eval_skills.py --only lie_belly,stay

Targets: lie_belly from standing -> trunk z <= 0.10 m, belly down and upright (projected
gravity z < -0.9), stable for 2 s, within 405 control steps; stay -> joint drift <= 0.02 rad
over 600 steps from standing, crouched and lying (counted 0.5 s after stay starts: it holds
what it found clipped into the Go1's range, and lying the calves first move back to it);
get_up -> >= 98 % of seeded random falls standing (trunk z >= 0.25 m, projected gravity
z < -0.95, held 0.5 s) within 8 s of dispatch.
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import GET_UP_SKILL, SkillId
from petcat_sim.physics_shift import PHYSICS_CHOICES, PhysicsShift
from petcat_skills import fall, keyframes
from petcat_skills.cli import parse_dataclass_args
from petcat_skills.rig import SkillRig

# Targets of issue 3.
LIE_MAX_HEIGHT = 0.10
LIE_STABLE_TICKS = 100  # 2 s
LIE_MAX_STEPS = 405
LIE_MAX_SPEED = 0.05  # m/s: "stable" = trunk at rest
STAY_STEPS = 600
STAY_SETTLE_STEPS = 25  # 0.5 s
STAY_MAX_DRIFT = 0.02
GET_UP_MIN_SUCCESS = 0.98
GET_UP_LIMIT_TICKS = 400  # 8 s
STAND_HOLD_TICKS = 25  # standing must hold 0.5 s to count (not a tick mid-roll)


@dataclass
class Args:
    """Command line of eval_skills.py."""

    only: str = "lie_belly,stay,get_up"  # comma-separated subset of the evaluations
    n: int = 200  # number of random falls for get_up
    seed: int = 0  # seed of the random falls (fall i uses default_rng([seed, i]))
    scene: str = "living_room"  # physics scene
    physics: str = field(default="nominal", metadata={"choices": PHYSICS_CHOICES})
    """'shifted': the sim-to-sim check's solver, friction, motors, joints and delay
    (petcat_sim.physics_shift), drawn per fall from default_rng([seed, i, 1])"""
    out: str = "runs/eval_skills.json"  # where the JSON report goes


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n")[0])


# ---------------------------------------------------------------------- lie_belly
def eval_lie_belly(rig: SkillRig) -> dict:
    rig.stand()
    ex = rig.fresh_executor()
    ex.request_skill(SkillId.LIE_BELLY)
    z, gz, speed, done_at = [], [], [], None
    for t in range(LIE_MAX_STEPS):
        s, active = rig.tick()
        assert active == "lie_belly", active
        z.append(s.base.position[2])
        gz.append(s.projected_gravity[2])
        speed.append(np.linalg.norm(s.base.linear_velocity))
        if done_at is None and ex.active.done:
            done_at = t + 1
    ok = (np.array(z) <= LIE_MAX_HEIGHT) & (np.array(gz) < fall.LEVEL_GRAVITY_Z) \
        & (np.array(speed) < LIE_MAX_SPEED)
    # first tick that starts LIE_STABLE_TICKS consecutive good ticks
    window = np.convolve(ok.astype(int), np.ones(LIE_STABLE_TICKS, int), "valid")
    starts = np.flatnonzero(window == LIE_STABLE_TICKS)
    lying_from = int(starts[0]) + 1 if starts.size else None
    return {
        "lying_from_step": lying_from,
        "stable_until_step": None if lying_from is None else lying_from + LIE_STABLE_TICKS - 1,
        "skill_done_step": done_at,
        "final_trunk_z": float(z[-1]),
        "final_gravity_z": float(gz[-1]),
        "min_trunk_z": float(np.min(z)),
        "passed": lying_from is not None,
    }


# ---------------------------------------------------------------------- stay
def eval_stay(rig: SkillRig, start: str) -> dict:
    rig.stand()
    if start == "after get_up":
        # The executor's own path to standing: get_up (tuck, stand) hands back to stay.
        ex = rig.fresh_executor()
        ex.recover()
        for _ in range(GET_UP_LIMIT_TICKS):
            _, active = rig.tick()
            if active == "stay":
                break
        assert active == "stay", "get_up did not hand back to stay"
    elif start == "crouched":
        rig.ramp_to(keyframes.CROUCH_POSE, 50, 50)
    elif start == "lying":
        ex = rig.fresh_executor()
        ex.request_skill(SkillId.LIE_BELLY)
        for _ in range(LIE_MAX_STEPS):
            rig.tick()
    ex = rig.executor if start in ("lying", "after get_up") else rig.fresh_executor()
    ex.request_skill(SkillId.STAY)
    q_found = rig.state.joints.position.copy()
    z0 = rig.state.base.position[2]
    # stay holds what it found clipped into the Go1's range: lying, the calves start past it
    # and move back to the limit in the first STAY_SETTLE_STEPS; drift counts from then on.
    for _ in range(STAY_SETTLE_STEPS):
        _, active = rig.tick()
    settle = float(np.max(np.abs(rig.state.joints.position - q_found)))
    q0 = rig.state.joints.position.copy()
    drift = np.zeros(robot.NUM_JOINTS)
    for _ in range(STAY_STEPS):
        s, active = rig.tick()
        assert active == "stay", active
        drift = np.maximum(drift, np.abs(s.joints.position - q0))
    worst = int(np.argmax(drift))
    return {
        "start": start,
        "trunk_z": float(z0),
        "settle_to_go1_range_rad": settle,
        "max_drift_rad": float(drift[worst]),
        "worst_joint": robot.JOINT_NAMES[worst],
        "final_drift_rad": float(np.max(np.abs(rig.state.joints.position - q0))),
        "passed": bool(drift[worst] <= STAY_MAX_DRIFT),
    }


# ---------------------------------------------------------------------- get_up
def posture(gravity: np.ndarray) -> str:
    if gravity[2] < -0.8:
        return "belly"
    if gravity[2] > 0.8:
        return "back"
    return "side"


def eval_get_up_once(rig: SkillRig, rng: np.random.Generator) -> dict:
    s0 = rig.physics.reset_fallen(rng)
    rig.state = s0
    ex = rig.fresh_executor()
    ex.recover()  # dispatch get_up now, also for belly-down tangles the tilt test lets pass
    standing_run, stood_at, handed_back_at, swings = 0, None, None, 0
    # Largest |dq| / the motors' no-load speed, overall and where the motor was driving the
    # joint (torque along the motion); the torque-speed line keeps the latter below 1, so
    # what exceeds it is the joint back-driven (an impact, the trunk's weight) while braking.
    peak_speed = peak_driven = 0.0
    for t in range(GET_UP_LIMIT_TICKS + STAND_HOLD_TICKS):
        s, active = rig.tick()
        ratio = np.abs(s.joints.velocity) / robot.VELOCITY_LIMIT
        peak_speed = max(peak_speed, float(np.max(ratio)))
        driving = s.joints.effort * s.joints.velocity > 0
        peak_driven = max(peak_driven, float(np.max(ratio, where=driving, initial=0.0)))
        swings = max(swings, ex.get_up.righting_swings)
        if handed_back_at is None and t > 0 and active != GET_UP_SKILL:
            handed_back_at = t + 1
        standing_run = standing_run + 1 if fall.is_standing(s) else 0
        if standing_run == STAND_HOLD_TICKS:
            stood_at = t + 2 - STAND_HOLD_TICKS  # ticks from dispatch to the first standing
            break
    g0 = s0.projected_gravity
    return {
        "success": stood_at is not None and stood_at <= GET_UP_LIMIT_TICKS,
        "time_to_stand_s": None if stood_at is None else stood_at * robot.CONTROL_DT,
        "handed_back_s": None if handed_back_at is None else handed_back_at * robot.CONTROL_DT,
        "righting_swings": swings,
        "peak_joint_speed_ratio": round(peak_speed, 3),
        "peak_driven_joint_speed_ratio": round(peak_driven, 3),
        "initial_posture": posture(g0),
        "initial_gravity": [round(float(v), 3) for v in g0],
        "initial_trunk_z": round(float(s0.base.position[2]), 3),
        "initial_joints": [round(float(v), 3) for v in s0.joints.position],
        "final_gravity": [round(float(v), 3) for v in rig.state.projected_gravity],
        "final_trunk_z": round(float(rig.state.base.position[2]), 3),
        "phases": ex.get_up.history[-8:],
    }


def eval_get_up(rig: SkillRig, n: int, seed: int) -> dict:
    runs = []
    for i in range(n):
        shift = rig.draw_physics(np.random.default_rng([seed, i, 1]))
        r = eval_get_up_once(rig, np.random.default_rng([seed, i]))
        r["fall"] = i
        if shift is not None:
            r["physics"] = shift
        runs.append(r)
    times = [r["time_to_stand_s"] for r in runs if r["success"]]
    by_posture = {}
    for p in ("belly", "side", "back"):
        sel = [r for r in runs if r["initial_posture"] == p]
        by_posture[p] = f"{sum(r['success'] for r in sel)}/{len(sel)}"
    rate = sum(r["success"] for r in runs) / max(n, 1)
    speeds = np.array([r["peak_joint_speed_ratio"] for r in runs])
    return {
        "n": n,
        "seed": seed,
        "success_rate": rate,
        "median_time_to_stand_s": round(float(np.median(times)), 3) if times else None,
        "p95_time_to_stand_s": round(float(np.percentile(times, 95)), 3) if times else None,
        "max_time_to_stand_s": float(np.max(times)) if times else None,
        "by_initial_posture": by_posture,
        "median_peak_joint_speed_ratio": float(np.median(speeds)),
        "runs_over_joint_speed_limit": float(np.mean(speeds > 1.0)),
        "runs_over_joint_speed_limit_driven": float(np.mean(
            np.array([r["peak_driven_joint_speed_ratio"] for r in runs]) > 1.0)),
        "failures": [r for r in runs if not r["success"]],
        "passed": rate >= GET_UP_MIN_SUCCESS,
        "_runs": runs,
    }


# ---------------------------------------------------------------------- report
def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    wanted = {w.strip() for w in args.only.split(",") if w.strip()}
    unknown = wanted - {"lie_belly", "stay", "get_up"}
    if unknown:
        print(f"unknown evaluation(s) {sorted(unknown)}; use lie_belly, stay, get_up")
        return 2
    rig = SkillRig(args.scene,
                   physics_shift=PhysicsShift() if args.physics == "shifted" else None)
    report: dict = {"args": asdict(args)}
    rows: list[tuple[str, str, str, bool]] = []
    t0 = time.perf_counter()
    if "lie_belly" in wanted:
        r = report["lie_belly"] = eval_lie_belly(rig)
        rows.append(("lie_belly from standing",
                     f"lying (z<={LIE_MAX_HEIGHT}, gz<{fall.LEVEL_GRAVITY_Z}, still) "
                     f"2 s by step {LIE_MAX_STEPS}",
                     f"lying from step {r['lying_from_step']}, stable to "
                     f"{r['stable_until_step']}; z {r['final_trunk_z']:.3f} m", r["passed"]))
    if "stay" in wanted:
        report["stay"] = []
        for start in ("standing", "crouched", "lying", "after get_up"):
            r = eval_stay(rig, start)
            report["stay"].append(r)
            rows.append((f"stay from {start} (z {r['trunk_z']:.2f})",
                         f"drift <= {STAY_MAX_DRIFT} rad / {STAY_STEPS} steps",
                         f"{r['max_drift_rad']:.4f} rad ({r['worst_joint']}); settled "
                         f"{r['settle_to_go1_range_rad']:.3f} rad into the Go1 range first",
                         r["passed"]))
    if "get_up" in wanted:
        r = eval_get_up(rig, args.n, args.seed)
        runs = r.pop("_runs")
        report["get_up"] = r
        report["get_up_runs"] = [{k: v for k, v in x.items() if k != "initial_joints"}
                                 for x in runs]
        where = "" if args.physics == "nominal" else f", {args.physics} physics"
        rows.append((f"get_up, {args.n} falls (seed {args.seed}{where})",
                     f">= {GET_UP_MIN_SUCCESS:.0%} standing within 8 s",
                     f"{r['success_rate']:.1%}; median {r['median_time_to_stand_s']} s, "
                     f"p95 {r['p95_time_to_stand_s']} s; {r['by_initial_posture']}",
                     r["passed"]))
        rows.append(("get_up joint speed (info)", "peak |dq| within Go1 limits",
                     f"median peak {r['median_peak_joint_speed_ratio']:.2f} x limit; "
                     f"{r['runs_over_joint_speed_limit']:.1%} of falls exceed it, "
                     f"{r['runs_over_joint_speed_limit_driven']:.1%} while the motor drives",
                     True))
    report["wall_s"] = round(time.perf_counter() - t0, 1)

    w = [max(len(x[i]) for x in rows) for i in range(3)]
    print(f"{'evaluation':<{w[0]}}  {'target':<{w[1]}}  {'measured':<{w[2]}}  result")
    for name, target, measured, passed in rows:
        print(f"{name:<{w[0]}}  {target:<{w[1]}}  {measured:<{w[2]}}  "
              f"{'PASS' if passed else 'FAIL'}")
    if "get_up" in report and report["get_up"]["failures"]:
        print("\nget_up failures (initial state):")
        for f in report["get_up"]["failures"]:
            print(f"  fall {f['fall']}: {f['initial_posture']}, gravity {f['initial_gravity']}, "
                  f"trunk z {f['initial_trunk_z']}, joints {f['initial_joints']} -> final "
                  f"gravity {f['final_gravity']}, z {f['final_trunk_z']}")
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, default=str) + "\n")
    print(f"\nwall {report['wall_s']} s; report written to {out}")
    return 0 if all(r[3] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
