"""Evaluation of a crouch policy against issue 5's bar (used by scripts/eval_crouch.py, the
training script's final check and the tests).

Episodes: a random initial stance (env.StartConfig: the home stand or a perturbed stance at a
random height, tilted, dropped), then ``commands`` random heights in [0.12, 0.26] m, each held
``segment_seconds``, on the nominal model without noise or pushes (env.eval_config). Per
command: the settling time is the first instant after which |z - h| <= 0.02 m holds for the
rest of the segment; it must be <= 1.5 s. Per episode: no fall, and no foot off the ground
(foot centre above env.FOOT_OFF_HEIGHT) for more than 0.2 s in a row.

The executor check drives the real SkillExecutorCore in-process on a PhysicsCore, one 20 ms
tick at a time as the executor node drives the lockstep sim, through
stand -> crouch -> stand -> lie_belly -> get_up -> crouch (see ``transition_check``).
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import GET_UP_SKILL, Mode, SkillId
from petcat_sim.physics_shift import PhysicsShift
from petcat_skills import fall
from petcat_skills.crouch import env as crouch_env
from petcat_skills.crouch.env import CrouchEnv, eval_config

if TYPE_CHECKING:
    from petcat_skills.rig import SkillRig

#: Issue 5's bar.
HEIGHT_TOLERANCE = 0.02
SETTLE_LIMIT = 1.5
MAX_FOOT_OFF = 0.2

#: obs -> total action (what an exported policy's ``act`` returns)
Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class EvalConfig:
    episodes: int = 100
    seed: int = 0
    commands: int = 4
    segment_seconds: float = 3.0
    #: False: the issue's setting (nominal model, no noise, no pushes); True: the training
    #: distribution (domain randomisation, sensor noise, latency, shoves) as a robustness probe
    randomized: bool = False
    #: "shifted": the sim-to-sim check's physics (petcat_sim.physics_shift), drawn per episode
    physics: str = "nominal"

    def env_config(self) -> crouch_env.CrouchEnvConfig:
        cfg = crouch_env.CrouchEnvConfig() if self.randomized else eval_config()
        if self.physics == "shifted":
            cfg = dataclasses.replace(cfg, physics_shift=PhysicsShift())
        return cfg


@dataclass
class EpisodeResult:
    seed: int
    start: str
    heights: list[float]
    settle_s: list[float | None]
    fell: bool
    max_foot_off_s: float
    mean_abs_error_settled: float
    passed: bool = field(default=False)


def settle_time(z: np.ndarray, h: float, tolerance: float = HEIGHT_TOLERANCE) -> float | None:
    """Seconds after the command until |z - h| <= tolerance for the rest of ``z``."""
    bad = np.flatnonzero(np.abs(np.asarray(z) - h) > tolerance)
    if bad.size == 0:
        return 0.0
    if bad[-1] == len(z) - 1:
        return None
    return float((bad[-1] + 1) * robot.CONTROL_DT)


def longest_run(flags: np.ndarray) -> int:
    """Longest run of True in a 1-D boolean array."""
    best = run = 0
    for f in np.asarray(flags, dtype=bool):
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def run_episode(policy: Policy, seed: int, cfg: EvalConfig,
                env: CrouchEnv | None = None) -> EpisodeResult:
    """One seeded evaluation episode of ``policy``."""
    rng = np.random.default_rng([cfg.seed, seed])
    heights = [float(h) for h in rng.uniform(crouch_env.HEIGHT_LOW, crouch_env.HEIGHT_HIGH,
                                             size=cfg.commands)]
    env = env or CrouchEnv(cfg.env_config())
    obs, _ = env.reset(seed=int(rng.integers(2**31)),
                       options={"height": heights[0], "fixed_commands": True})
    start = "home" if np.allclose(env.state.joints.position, robot.HOME_POSE) else "perturbed"
    ticks = int(round(cfg.segment_seconds / robot.CONTROL_DT))
    settle, settled_errors, foot_off = [], [], []
    fell = False
    for k, h in enumerate(heights):
        if k:
            env.set_height(h)
            obs = env.observe()
        z = []
        for _ in range(ticks):
            obs, _, terminated, _, info = env.step_action(policy(obs))
            z.append(info["trunk_z"])
            foot_off.append(info["foot_z"] > crouch_env.FOOT_OFF_HEIGHT)
            if terminated:
                fell = True
                break
        if fell:
            settle.append(None)
            break
        t = settle_time(np.array(z), h)
        settle.append(t)
        if t is not None:
            settled_errors.extend(np.abs(np.array(z[int(round(t / robot.CONTROL_DT)):]) - h))
    off = np.array(foot_off)
    max_off = max(longest_run(off[:, i]) for i in range(off.shape[1])) * robot.CONTROL_DT
    result = EpisodeResult(
        seed=seed, start=start, heights=heights, settle_s=settle, fell=fell,
        max_foot_off_s=float(max_off),
        mean_abs_error_settled=float(np.mean(settled_errors)) if settled_errors else float("nan"),
    )
    result.passed = (not fell and max_off <= MAX_FOOT_OFF + 1e-9
                     and all(t is not None and t <= SETTLE_LIMIT + 1e-9 for t in settle))
    return result


def evaluate(policy: Policy, cfg: EvalConfig) -> tuple[dict, list[EpisodeResult]]:
    """Run ``cfg.episodes`` episodes; (summary, per-episode results)."""
    env = CrouchEnv(cfg.env_config())
    results = [run_episode(policy, i, cfg, env) for i in range(cfg.episodes)]
    return summarize(results, cfg), results


def summarize(results: list[EpisodeResult], cfg: EvalConfig) -> dict:
    settles = [t for r in results for t in r.settle_s]
    reached = [t for t in settles if t is not None]
    errors = [r.mean_abs_error_settled for r in results if np.isfinite(r.mean_abs_error_settled)]
    commands_ok = sum(t is not None and t <= SETTLE_LIMIT + 1e-9 for t in settles)
    summary = {
        "episodes": len(results),
        "seed": cfg.seed,
        "commands_per_episode": cfg.commands,
        "segment_s": cfg.segment_seconds,
        "randomized": cfg.randomized,
        "physics": cfg.physics,
        "episodes_passed": sum(r.passed for r in results),
        "commands": len(settles),
        "commands_settled_within_1.5s": int(commands_ok),
        "settle_s_p50": float(np.percentile(reached, 50)) if reached else None,
        "settle_s_p95": float(np.percentile(reached, 95)) if reached else None,
        "settle_s_max": float(max(reached)) if reached else None,
        "never_settled": int(sum(t is None for t in settles)),
        "falls": int(sum(r.fell for r in results)),
        "max_foot_off_s": float(max(r.max_foot_off_s for r in results)),
        "mean_abs_height_error_settled_m": float(np.mean(errors)) if errors else None,
    }
    summary["passed"] = bool(summary["episodes_passed"] == len(results) and results)
    return summary


# ---------------------------------------------------------------------- executor check
LIE_MAX_HEIGHT = 0.10
PHASE_SECONDS = 3.0
LIE_MAX_TICKS = 405
GET_UP_MAX_TICKS = 400


@dataclass
class PhaseResult:
    phase: str
    skill: str
    target_height: float | None
    passed: bool
    detail: dict


def _crouch_phase(rig: SkillRig, phase: str, height_fn: Callable[[], float]) -> PhaseResult:
    """Run the crouch skill for PHASE_SECONDS from its first tick; check the bar."""
    z, skills, heights = [], [], []
    rig.foot_z = []
    fell = False
    for _ in range(int(round(PHASE_SECONDS / robot.CONTROL_DT))):
        skills.append(rig.tick()[1])
        heights.append(height_fn())
        z.append(float(rig.state.base.position[2]))
        fell = fell or crouch_env.is_fallen(rig.state)
    h = heights[-1]
    t = settle_time(np.array(z), h)
    off = np.array(rig.foot_z) > crouch_env.FOOT_OFF_HEIGHT
    max_off = max(longest_run(off[:, i]) for i in range(4)) * robot.CONTROL_DT
    passed = (all(s == "crouch" for s in skills) and not fell and t is not None
              and t <= SETTLE_LIMIT + 1e-9 and max_off <= MAX_FOOT_OFF + 1e-9)
    return PhaseResult(phase, "crouch", h, bool(passed), {
        "settle_s": t, "final_z": z[-1], "fell": fell, "max_foot_off_s": float(max_off),
        "skills": sorted(set(skills))})


def transition_check(models_dir: pathlib.Path, scene: str = "flat",
                     crouch_mode: Mode = Mode.STALKING,
                     final_mode: Mode = Mode.RESTING) -> dict:
    """stand -> crouch -> stand -> lie_belly -> get_up -> crouch through SkillExecutorCore.

    * stand: the home stand held by ``stay`` (the executor's initial skill) for 1 s;
    * crouch: request crouch in ``crouch_mode``; the executor picks the height by mode;
    * stand: the crouch skill commanded to the top of its range (0.26 m): the executor has no
      per-mode "stand" height yet, so this phase sets the active PolicySkill's command_fn;
    * lie_belly: request lie_belly, run until done: trunk z <= 0.10 m, belly down;
    * get_up: request crouch in ``final_mode`` and ``recover()`` (belly-down is not
      "fallen"): get_up must stand the robot up and hand back within 8 s;
    * crouch: the handed-back crouch must reach its mode's height.
    """
    from petcat_skills.executor import SkillExecutorCore
    from petcat_skills.rig import SkillRig
    from petcat_skills.skills.base import SkillContext
    from petcat_skills.skills.policy_skill import PolicySkill, crouch_command

    models_dir = pathlib.Path(models_dir)
    rig = SkillRig(scene, lambda: SkillExecutorCore(models_dir=models_dir), record_feet=True)
    rig.state = rig.physics.reset("home")
    ex = rig.executor
    phases: list[PhaseResult] = []

    def mode_height() -> float:
        skill = ex.active
        if isinstance(skill, PolicySkill):
            values = skill.command_fn(rig.state, SkillContext(mode=ex.mode))
            return float(skill.command_vector(values)[0])
        return float("nan")

    # stand
    skills = [rig.tick()[1] for _ in range(50)]
    phases.append(PhaseResult("stand", "stay", None, fall.is_standing(rig.state) and
                              set(skills) == {"stay"},
                              {"final_z": float(rig.state.base.position[2])}))
    # crouch
    ex.set_mode(crouch_mode)
    ex.request_skill(SkillId.CROUCH)
    phases.append(_crouch_phase(rig, f"crouch ({crouch_mode.value})", mode_height))
    # stand (crouch at the top of its range)
    skill = ex.active
    if isinstance(skill, PolicySkill):
        skill.command_fn = lambda state, context: {"height": crouch_env.HEIGHT_HIGH}
        phases.append(_crouch_phase(rig, "stand (crouch at 0.26 m)", mode_height))
        skill.command_fn = crouch_command
    else:
        phases.append(PhaseResult("stand (crouch at 0.26 m)", str(ex.active_name), None, False,
                                  {"why": "crouch is not active (policy not installed?)",
                                   "policy_missing": dict(ex.stats.policy_missing)}))
    # lie_belly
    ex.request_skill(SkillId.LIE_BELLY)
    skills = []
    for _ in range(LIE_MAX_TICKS):
        skills.append(rig.tick()[1])
        if ex.active is not None and ex.active.name == "lie_belly" and ex.active.done:
            break
    s = rig.state
    phases.append(PhaseResult("lie_belly", "lie_belly", None, bool(
        s.base.position[2] <= LIE_MAX_HEIGHT and fall.is_level(s)
        and ex.active.name == "lie_belly" and ex.active.done),
        {"final_z": float(s.base.position[2]), "ticks": len(skills)}))
    # get_up
    ex.set_mode(final_mode)
    ex.request_skill(SkillId.CROUCH)
    ex.recover()
    skills, stood = [], False
    for _ in range(GET_UP_MAX_TICKS):
        active = rig.tick()[1]
        skills.append(active)
        stood = stood or (active == GET_UP_SKILL and fall.is_standing(rig.state))
        if active != GET_UP_SKILL and GET_UP_SKILL in skills:
            break
    handed_back = bool(skills and skills[-1] == "crouch")
    phases.append(PhaseResult("get_up", "get_up", None, bool(GET_UP_SKILL in skills and stood
                                                            and handed_back),
                              {"ticks": len(skills), "stood": stood,
                               "handed_back_to": skills[-1] if skills else None}))
    # crouch again (from the stand get_up handed over)
    phases.append(_crouch_phase(rig, f"crouch ({final_mode.value})", mode_height))
    return {
        "scene": scene,
        "phases": [asdict(p) for p in phases],
        "passed": all(p.passed for p in phases),
        "executor": ex.diagnostics(),
    }
