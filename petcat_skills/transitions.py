#!/usr/bin/env python3
"""Every skill-to-skill transition, many seeded times: does the robot stay on its feet?

Each trial stands the robot up in the living room, runs the *from* skill through the skill
executor for a seeded 1.5-2.5 s (so the switch lands at a random instant of the gait
cycle), requests the *to* skill and runs it for 3 s: all through ``SkillExecutorCore`` and
the physics core, tick by tick, as the lockstep graph does. The start is planned so that
the switch happens on the room's clear north-south line facing along it: the walks measure
the transition, not a collision with the cat bed. A fall is a ``get_up`` the
executor dispatched (projected gravity z > -0.5) after the switch. ``get_up`` as the
*from* skill starts from a seeded random fall, recovers, and hands over to the *to* skill.
Also counted per trial: motor commands carrying a joint target outside the range a real Go1
may be sent (``robot.ENFORCE_LOWER/UPPER``).

    python scripts/eval_transitions.py                    # 14 per pair: 3,150 transitions
    python scripts/eval_transitions.py --per-pair 2 --only-from walk_1.0,stay
    python scripts/eval_transitions.py --jobs 2 --seed 7

Prints a from x to matrix of falls / trials, the worst pairs, and writes JSON.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import pathlib
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from tqdm import tqdm

from petcat_msgs_py import robot
from petcat_msgs_py.types import GET_UP_SKILL as GET_UP
from petcat_msgs_py.types import Mode, SkillId
from petcat_sim.physics_shift import PHYSICS_CHOICES, PhysicsShift
from petcat_skills import fall
from petcat_skills.cli import parse_dataclass_args

#: A foot lower than this (m, world z of the foot site) counts as on the floor.
FOOT_DOWN_HEIGHT = 0.03
FROM_SECONDS = (1.5, 2.5)
TO_SECONDS = 3.0
GET_UP_SECONDS = 8.0


@dataclass(frozen=True)
class Variant:
    """One skill as the brain uses it: which skill, in which mode, with what walk command."""

    name: str
    skill: SkillId
    mode: Mode = Mode.OBSERVING
    cmd_vel: tuple[float, float, float] | None = None  # walk: (vx, vy, wz), wz sign seeded

    @property
    def speed(self) -> float:
        return 0.0 if self.cmd_vel is None else abs(self.cmd_vel[0])


def _walk(speed: float, mode: Mode) -> Variant:
    return Variant(f"walk_{speed:.1f}", SkillId.WALK, mode, (speed, 0.0, 0.0))


#: Walk at each mode's speed (petcat_skills.skills.policy_skill.WALK_SPEED), walking and
#: turning at the same time, turning on the spot; crouch at each mode's height (CROUCH_HEIGHT).
VARIANTS: tuple[Variant, ...] = (
    _walk(0.2, Mode.STALKING), _walk(0.3, Mode.OBSERVING), _walk(0.5, Mode.EXPLORING),
    _walk(1.0, Mode.PLAYING),
    Variant("walk_turning", SkillId.WALK, Mode.OBSERVING, (0.3, 0.0, 1.0)),
    Variant("walk_spin", SkillId.WALK, Mode.OBSERVING, (0.0, 0.0, 1.0)),
    Variant("crouch_0.14", SkillId.CROUCH, Mode.RESTING),
    Variant("crouch_0.16", SkillId.CROUCH, Mode.STALKING),
    Variant("crouch_0.18", SkillId.CROUCH, Mode.PLAYING),
    Variant("crouch_0.20", SkillId.CROUCH, Mode.OBSERVING),
    Variant("lie_belly", SkillId.LIE_BELLY),
    Variant("stay", SkillId.STAY),
    # appended after the paper's skills, so every earlier pair keeps its seeds
    Variant("sit", SkillId.SIT),
    Variant("groom", SkillId.GROOM),
    Variant("eat", SkillId.EAT),
)
BY_NAME = {v.name: v for v in VARIANTS}
FROM_NAMES = (*BY_NAME, GET_UP)
TO_NAMES = tuple(BY_NAME)


@dataclass
class Args:
    """Command line of eval_transitions.py."""

    per_pair: int = 14  # seeded trials of every ordered (from, to) pair
    seed: int = 0  # trial k of pair (i, j) uses default_rng([seed, i, j, k])
    only_from: str = ""  # comma-separated from-skills (default: all)
    only_to: str = ""  # comma-separated to-skills (default: all)
    jobs: int = 2  # worker processes
    scene: str = "living_room"  # physics scene
    physics: str = field(default="nominal", metadata={"choices": PHYSICS_CHOICES})
    """'shifted': the sim-to-sim check's solver, friction, motors, joints and delay
    (petcat_sim.physics_shift), drawn per trial from default_rng([seed, i, j, k, 1])"""
    out: str = "runs/eval_transitions.json"  # where the JSON report goes


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass_args(Args, argv, __doc__.split("\n")[0])


def pairs(args: Args) -> list[tuple[str, str]]:
    def pick(spec: str, allowed: tuple[str, ...]) -> list[str]:
        names = [s.strip() for s in spec.split(",") if s.strip()] or list(allowed)
        unknown = [n for n in names if n not in allowed]
        if unknown:
            raise SystemExit(f"unknown skill variant(s) {unknown}; choose from {list(allowed)}")
        return names
    return [(a, b) for a in pick(args.only_from, FROM_NAMES)
            for b in pick(args.only_to, TO_NAMES) if a != b]


# ---------------------------------------------------------------------- one trial
_RIG = None


def _rig(scene: str, physics: str):
    global _RIG
    if _RIG is None:
        import torch

        from petcat_skills.rig import SkillRig
        torch.set_num_threads(1)
        _RIG = SkillRig(scene, physics_shift=PhysicsShift() if physics == "shifted" else None)
        _RIG.executor.preload_policies()
    return _RIG


def _yaw(rig) -> float:
    from petcat_msgs_py.types import yaw_of
    return float(yaw_of(rig.state.base.orientation))


def _run_from(rig, frm: Variant, sign: float, ticks: int, xy, yaw: float) -> tuple:
    """Stand at ``xy`` facing ``yaw`` and run the from-skill; (executor, commands outside the
    Go1 range)."""
    rig.stand(tuple(xy), yaw)
    ex = rig.fresh_executor()
    ex.preload_policies()
    ex.request_skill(frm.skill)
    outside = 0
    for _ in range(ticks):
        _apply(ex, frm, sign, rig.physics.time)
        rig.tick()
        outside += _outside(rig)
    return ex, outside


def _outside(rig) -> int:
    cmd = rig.physics.command
    return int(np.any(robot.stiff_targets_outside_enforce_range(cmd.q, cmd.kp)))


def _plan_start(rig, frm: Variant, to: Variant, sign: float, ticks: int,
                rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Where to start so that the switch happens on the room's clear north-south line, facing
    along it, with the to-skill's whole walk ahead of it clear of furniture and walls.

    A walk that turns ends up facing anywhere, so the from-skill is first run once from a
    known start; the floor is the same everywhere, so rotating and shifting that start
    rotates and shifts the whole run (checked on 16 walks: the real switch landed within
    0.05 m and 2 degrees of the plan)."""
    back = frm.speed * FROM_SECONDS[1] / 2
    probe_xy, probe_yaw = np.array([0.0, -back]), math.pi / 2
    _run_from(rig, frm, sign, ticks, probe_xy, probe_yaw)
    at, heading = rig.state.base.position[:2].copy(), _yaw(rig)
    want_heading = float(rng.choice([math.pi / 2, -math.pi / 2]) + rng.uniform(-0.1, 0.1))
    ahead = np.array([math.cos(want_heading), math.sin(want_heading)])
    # the walk before the switch and the one after it, centred on the middle of the room
    walked = float(np.linalg.norm(at - probe_xy))
    want_at = np.array([rng.uniform(-0.2, 0.2), 0.0]) \
        + (walked - to.speed * TO_SECONDS) / 2 * ahead
    turn = want_heading - heading
    c, s_ = math.cos(turn), math.sin(turn)
    rot = np.array([[c, -s_], [s_, c]])
    return want_at - rot @ (at - probe_xy), probe_yaw + turn


def _apply(ex, variant: Variant, sign: float, now: float) -> None:
    ex.set_mode(variant.mode)
    if variant.cmd_vel is not None:
        vx, vy, wz = variant.cmd_vel
        ex.set_cmd_vel((vx, vy, sign * wz), now)


def run_trial(scene: str, pair_index: tuple[int, int], k: int, seed: int,
              physics: str = "nominal") -> dict:
    i, j = pair_index
    a, b = FROM_NAMES[i], TO_NAMES[j]
    rng = np.random.default_rng([seed, i, j, k])
    rig = _rig(scene, physics)
    shift = rig.draw_physics(np.random.default_rng([seed, i, j, k, 1]))
    to = BY_NAME[b]
    sign = float(rng.choice([-1.0, 1.0]))
    from_ticks = int(round(rng.uniform(*FROM_SECONDS) / robot.CONTROL_DT))
    to_ticks = int(round(TO_SECONDS / robot.CONTROL_DT))
    if a == GET_UP:
        ex = rig.fresh_executor()
        ex.preload_policies()
        rig.state = rig.physics.reset_fallen(rng)
        _apply(ex, to, sign, rig.physics.time)
        ex.request_skill(to.skill)
        ex.recover()
        out_of_range, handed_back = 0, False
        for _ in range(int(GET_UP_SECONDS / robot.CONTROL_DT)):
            _apply(ex, to, sign, rig.physics.time)
            _, active = rig.tick()
            out_of_range += _outside(rig)
            if active != GET_UP and ex.stats.recoveries > 0:
                handed_back = True
                break
        fell_before = not handed_back  # get_up's own failure, reported apart
        from_ticks = 0
    else:
        frm = BY_NAME[a]
        xy, yaw = _plan_start(rig, frm, to, sign, from_ticks, rng)
        ex, out_of_range = _run_from(rig, frm, sign, from_ticks, xy, yaw)
        fell_before = ex.stats.falls_detected > 0
    switch_xy = rig.state.base.position[:2].copy()
    feet_down = int(np.sum(rig.physics.foot_heights() < FOOT_DOWN_HEIGHT))
    falls_at_switch = ex.stats.falls_detected
    ex.request_skill(to.skill)
    min_gz, min_z, fell_at = -1.0, np.inf, None
    for t in range(0 if fell_before else to_ticks):  # a failed from-skill is no transition
        _apply(ex, to, sign, rig.physics.time)
        s, _active = rig.tick()
        out_of_range += _outside(rig)
        min_gz = max(min_gz, float(s.projected_gravity[2]))
        min_z = min(min_z, float(s.base.position[2]))
        if fell_at is None and (ex.stats.falls_detected > falls_at_switch
                                or fall.is_fallen(s)):
            fell_at = (t + 1) * robot.CONTROL_DT
    return {
        "from": a, "to": b, "k": k, "from_s": round(from_ticks * robot.CONTROL_DT, 2),
        "feet_down_at_switch": feet_down, "fell_before_switch": bool(fell_before),
        "switch_xy": [round(float(v), 2) for v in switch_xy],
        "end_xy": [round(float(v), 2) for v in rig.state.base.position[:2]],
        "fell": fell_at is not None, "fell_after_s": fell_at,
        "worst_gravity_z": round(min_gz, 3), "min_trunk_z": round(float(min_z), 3),
        "commands_outside_go1_range": out_of_range,
        "ticks": from_ticks + (0 if fell_before else to_ticks),
        **({} if shift is None else {"physics": shift}),
    }


def _worker(job: tuple[str, tuple[int, int], int, int, str]) -> dict:
    return run_trial(*job)


# ---------------------------------------------------------------------- report
def matrix_table(trials: list[dict], froms: list[str], tos: list[str]) -> str:
    cell: dict[tuple[str, str], list[int]] = {}
    for t in trials:
        if t["fell_before_switch"]:
            continue
        c = cell.setdefault((t["from"], t["to"]), [0, 0])
        c[0] += int(t["fell"])
        c[1] += 1
    w = max(len(n) for n in froms) + 1
    head = "from / to".ljust(w) + "".join(f"{n[:11]:>12}" for n in tos)
    lines = [head]
    for a in froms:
        row = f"{a:<{w}}"
        for b in tos:
            falls, n = cell.get((a, b), (0, 0))
            row += f"{'-' if n == 0 else f'{falls}/{n}':>12}"
        lines.append(row)
    return "\n".join(lines)


def summarize(trials: list[dict]) -> dict:
    switched = [t for t in trials if not t["fell_before_switch"]]
    n = len(switched)
    falls = [t for t in switched if t["fell"]]
    by_feet: dict[int, list[int]] = {}
    for t in switched:
        if t["from"].startswith("walk"):
            c = by_feet.setdefault(t["feet_down_at_switch"], [0, 0])
            c[0] += int(t["fell"])
            c[1] += 1
    return {
        "transitions": n,
        "falls": len(falls),
        "fall_rate": len(falls) / max(n, 1),
        "fell_before_switch": sum(t["fell_before_switch"] for t in trials),
        "trials_with_commands_outside_go1_range": sum(
            t["commands_outside_go1_range"] > 0 for t in trials),
        "commands_outside_go1_range": sum(t["commands_outside_go1_range"] for t in trials),
        "commands": sum(t["ticks"] for t in trials),
        "after_walk_falls_by_feet_down_at_switch": {
            str(k): f"{v[0]}/{v[1]}" for k, v in sorted(by_feet.items())},
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    todo = pairs(args)
    if args.per_pair < 1 or args.jobs < 1:
        print("--per-pair and --jobs must be >= 1")
        return 2
    jobs = [(args.scene, (FROM_NAMES.index(a), TO_NAMES.index(b)), k, args.seed, args.physics)
            for a, b in todo for k in range(args.per_pair)]
    t0 = time.perf_counter()
    trials: list[dict] = []
    bar = tqdm(total=len(jobs), desc="transitions", unit="trial", disable=None)
    if args.jobs == 1:
        for job in jobs:
            trials.append(_worker(job))
            bar.update()
    else:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            for r in pool.imap_unordered(_worker, jobs, chunksize=4):
                trials.append(r)
                bar.update()
    bar.close()
    wall = time.perf_counter() - t0
    trials.sort(key=lambda t: (FROM_NAMES.index(t["from"]), TO_NAMES.index(t["to"]), t["k"]))
    froms = [a for a in FROM_NAMES if any(a == x for x, _ in todo)]
    tos = [b for b in TO_NAMES if any(b == y for _, y in todo)]
    summary = summarize(trials)
    print(f"\nfalls / trials after each switch ({args.per_pair} per pair, seed {args.seed}, "
          f"{args.physics} physics):")
    print(matrix_table(trials, froms, tos))
    print(f"\ntransitions {summary['transitions']}, falls {summary['falls']} "
          f"({summary['fall_rate']:.1%}); target 0")
    print(f"from-skill failed before the switch (a fall while walking, a get_up that did not "
          f"hand back within {GET_UP_SECONDS:.0f} s; not counted as transitions): "
          f"{summary['fell_before_switch']}")
    print(f"after walk, falls by feet on the floor at the switch: "
          f"{summary['after_walk_falls_by_feet_down_at_switch']}")
    print(f"motor commands outside the Go1 range: {summary['commands_outside_go1_range']} of "
          f"{summary['commands']} (in {summary['trials_with_commands_outside_go1_range']} "
          f"trials); target 0")
    report = {"args": asdict(args), "summary": summary, "wall_s": round(wall, 1),
              "trials": trials}
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wall {wall:.0f} s; report written to {out}")
    return 0 if summary["falls"] == 0 and summary["fell_before_switch"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
