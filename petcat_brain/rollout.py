"""In-process brain rollouts on physics and the paper's section 4.2-4.3 measurements.

A rollout is one long ``BrainEnv`` episode (no truncation by decisions) driven by a brain
policy exactly as the node drives it (observe -> policy -> masks -> goal -> executor), with
the physics core and the skill executor ticked in lockstep. From its log it measures what
the paper's Table 1 and ablations talk about (the timeline rules are
``petcat_brain.metrics``', shared with the report of a graph recording):

- mode visits: number, mean and std of the dwell of completed visits (the last, cut off by
  the end of the rollout, counts in the time but not in the dwell statistics);
- skill dispatches per mode, paper style: a dispatch is a change of the executor's active
  skill (what the robot really does, after masks), counted in the mode it happened in;
- skill switches per minute and the median skill run-length (time between switches);
- the interval CV (std / mean of the time between switches; 0 = metronomic);
- walk dispatched in RESTING or GROOMING (brain decisions and executor switches): must be 0.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from petcat_brain.attractor import MODES, Outcome
from petcat_brain.brain_core import BrainConfig, BrainPolicy
from petcat_brain.env import BrainEnv, BrainEnvConfig
from petcat_brain.metrics import timeline_metrics
from petcat_brain.personality import Personality
from petcat_msgs_py.types import Mode

#: Mean dwell per mode must lie in this range (issue 6), seconds.
DWELL_TARGET = (8.0, 20.0)
NO_WALK_MODES = (Mode.RESTING.value, Mode.GROOMING.value)
#: Walks a personality directs past the mode's hard block (to a nap spot, a person, food).
DIRECTED_WALKS = frozenset(o.value for o in (Outcome.TO_REST_SPOT, Outcome.TO_PERSON,
                                             Outcome.TO_FOOD))


@dataclass(frozen=True)
class Variant:
    name: str
    attractor_enabled: bool = True
    decision_period: float | None = None
    mood_enabled: bool = True
    meaning: str = ""

    def brain_config(self, seed: int, personality: Personality | None = None) -> BrainConfig:
        return BrainConfig(seed=seed, attractor_enabled=self.attractor_enabled,
                           decision_period=self.decision_period,
                           mood_enabled=self.mood_enabled,
                           personality=personality or Personality())


FULL = Variant("full", meaning="the full brain: attractor on, T ~ U(1.5, 4.0) s, mood on")
ATTRACTOR_OFF = Variant("attractor_off", attractor_enabled=False,
                        meaning="no modes and no masks: every skill exposed to the policy")
FIXED_PERIOD = Variant("fixed_period_2s", decision_period=2.0,
                       meaning="decisions every 2.0 s instead of U(1.5, 4.0) s")
MOOD_ZERO = Variant("mood_zero", mood_enabled=False,
                    meaning="mood held at zero: uniform mode softmax, equal reward weights")
ABLATIONS = (FULL, ATTRACTOR_OFF, FIXED_PERIOD, MOOD_ZERO)


def run_rollout(policy: BrainPolicy, duration: float, seed: int, variant: Variant = FULL,
                env_config: BrainEnvConfig | None = None,
                personality: Personality | None = None) -> tuple[BrainEnv, dict]:
    """Roll the policy out for ``duration`` s of sim time; returns the env and the metrics."""
    base = env_config or BrainEnvConfig()
    config = replace(base, brain=variant.brain_config(seed, personality), max_decisions=None,
                     max_sim_time=duration, record=True, icm_learning=False)
    env = BrainEnv(config)
    obs, _ = env.reset(seed=seed)
    start = env.episode_start  # the reset ran the first decision period already
    done, total_reward, steps, info = False, 0.0, 0, {}
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total_reward += reward
        steps += 1
        done = terminated or truncated
    metrics = measure(env, start, env.physics.time)
    metrics["personality"] = (personality or Personality()).name
    metrics.update(seed=seed, variant=variant.name, policy=policy.name,
                   mean_step_reward=total_reward / max(steps, 1))
    if "behaviour" in info:
        metrics["behaviour"] = info["behaviour"]
    return env, metrics


def measure(env: BrainEnv, start: float, end: float) -> dict:
    modes = ([(c.time, c.mode.value) for c in env.core.attractor.history]
             if env.core.attractor is not None else [])
    metrics = timeline_metrics(modes, env.log.skill_switches, start, end,
                               [m.value for m in MODES])
    dispatches = metrics["skill_dispatches"]
    decisions = env.log.decisions
    walk_decided = sum(1 for d in decisions if d["mode"] in NO_WALK_MODES and d["skill"] == "walk"
                       and d["outcome"] not in DIRECTED_WALKS)
    walk_switched = sum(dispatches.get(mode, {}).get("walk", 0) for mode in NO_WALK_MODES)
    # A decision deferred while get_up stands the robot up is not a period the brain drew:
    # the gap before it spans one period or more plus the get_up, so it is left out here.
    periods = np.array([b["time"] - a["time"] for a, b in zip(decisions, decisions[1:],
                                                               strict=False)
                        if not b.get("waited_for_get_up", False)])

    metrics.update({
        "decisions": len(decisions),
        "decision_period_mean_s": float(periods.mean()) if periods.size else None,
        "decision_period_range_s": [float(periods.min()), float(periods.max())]
        if periods.size else None,
        "decision_outcomes": dict(Counter(d["outcome"] for d in decisions)),
        "policy_choices": dict(Counter(d["policy"] for d in decisions)),
        "decided_skills": dict(Counter(d["skill"] for d in decisions)),
        "walk_decided_in_resting_or_grooming": walk_decided,
        "walk_switched_in_resting_or_grooming": walk_switched,
        "decisions_skipped_for_get_up": env.log.skipped_for_get_up,
        "falls_detected": env.executor.stats.falls_detected,
        "ball_rolls": len(env.log.ball_rolls),
        "skills_installed": sorted(s.skill_name for s in env.skills),
    })
    metrics["checks"] = checks(metrics, attractor=env.core.attractor is not None,
                               personality=env.core.config.personality)
    return metrics


def checks(m: dict, attractor: bool, personality: Personality | None = None
           ) -> dict[str, bool]:
    """The paper's pass/fail criteria for one rollout (the 8-20 s dwell band is the paper's
    personality's; another is held to its own minimum dwell). A personality that walks to
    a nap spot, a person or food in RESTING/GROOMING is held to no walk *the policy* chose
    there; the executor's walks in those modes then include the directed ones."""
    personality = personality or Personality()
    directs_walks = (personality.walk_to_rest or personality.approach_person
                     or personality.drives.enabled)
    out = {"no_walk_in_resting_or_grooming": m["walk_decided_in_resting_or_grooming"] == 0
           and (directs_walks or m["walk_switched_in_resting_or_grooming"] == 0)}
    if attractor:
        dwell = [v["mean_dwell_s"] for v in m["modes"].values()]
        out["all_six_modes_visited"] = m["modes_visited"] == len(MODES)
        if personality.name == Personality().name:
            out["mean_dwell_8_to_20_s"] = all(
                d is not None and DWELL_TARGET[0] <= d <= DWELL_TARGET[1] for d in dwell)
        out["min_dwell_respected"] = all(
            v["mean_dwell_s"] is None or v["mean_dwell_s"] >= personality.min_dwell_s - 1e-6
            for v in m["modes"].values())
    return out


# --------------------------------------------------------------------------- tables


def table1(m: dict, top: int = 3) -> str:
    """The paper's Table 1: mode, n, mean, std, top skill dispatches."""
    lines = [f"{'Mode':<10} {'n':>3} {'Mean (s)':>9} {'Std (s)':>8} {'time (s)':>9}  "
             "Top skill dispatches", "-" * 78]
    for mode, v in m["modes"].items():
        d = m["skill_dispatches"].get(mode, {})
        tops = ", ".join(f"{k}:{n}" for k, n in list(d.items())[:top]) or "-"
        mean = f"{v['mean_dwell_s']:.1f}" if v["mean_dwell_s"] is not None else "-"
        std = f"{v['std_dwell_s']:.1f}" if v["std_dwell_s"] is not None else "-"
        lines.append(f"{mode:<10} {v['visits']:>3} {mean:>9} {std:>8} {v['time_s']:>9.1f}  "
                     f"{tops}")
    if "none" in m["skill_dispatches"]:
        d = m["skill_dispatches"]["none"]
        lines.append(f"{'(no mode)':<10} {'':>3} {'':>9} {'':>8} {'':>9}  "
                     + ", ".join(f"{k}:{n}" for k, n in list(d.items())[:top]))
    return "\n".join(lines)


def summary_line(m: dict) -> str:
    med, cv = m["median_run_length_s"], m["switch_interval_cv"]
    parts = [f"switches/min {m['switches_per_min']:.2f}",
             f"median run-length {med:.2f} s" if med is not None else "median run-length -",
             f"interval CV {cv:.2f}" if cv is not None else "interval CV -",
             f"decisions {m['decisions']}", f"outcomes {m['decision_outcomes']}"]
    return ", ".join(parts)


def side_by_side(rows: list[dict]) -> str:
    """Ablations table: one row per (variant, seed), then the mean per variant."""
    head = (f"{'variant':<16} {'seed':>4} {'modes':>5} {'mean dwell':>10} {'switch/min':>10} "
            f"{'median run':>10} {'CV':>5} {'decisions':>9} {'hold-outs':>9}")
    lines = [head, "-" * len(head)]

    def fmt(v: float | None, spec: str) -> str:
        return format(v, spec) if v is not None else "-"

    for r in rows:
        dwell = [v["mean_dwell_s"] for v in r["modes"].values() if v["mean_dwell_s"]]
        o = r["decision_outcomes"]
        held = o.get("suppressed", 0) + o.get("hard_blocked", 0)
        lines.append(
            f"{r['variant']:<16} {r['seed']:>4} {r['modes_visited']:>5} "
            f"{fmt(float(np.mean(dwell)) if dwell else None, '10.1f')} "
            f"{r['switches_per_min']:>10.2f} {fmt(r['median_run_length_s'], '10.2f')} "
            f"{fmt(r['switch_interval_cv'], '5.2f')} {r['decisions']:>9} {held:>9}")
    return "\n".join(lines)


def variant_means(rows: list[dict]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for name in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == name]
        med = [r["median_run_length_s"] for r in mine if r["median_run_length_s"] is not None]
        cv = [r["switch_interval_cv"] for r in mine if r["switch_interval_cv"] is not None]
        out[name] = {
            "seeds": [r["seed"] for r in mine],
            "switches_per_min": float(np.mean([r["switches_per_min"] for r in mine])),
            "median_run_length_s": float(np.mean(med)) if med else None,
            "switch_interval_cv": float(np.mean(cv)) if cv else None,
            "decisions": float(np.mean([r["decisions"] for r in mine])),
        }
    return out


def thrashing_check(means: dict[str, dict]) -> dict[str, bool] | None:
    """Attractor off must thrash more: switches/min up and median run-length down."""
    full, off = means.get(FULL.name), means.get(ATTRACTOR_OFF.name)
    if full is None or off is None:
        return None
    return {
        "attractor_off_more_switches_per_min": off["switches_per_min"] > full["switches_per_min"],
        "attractor_off_shorter_median_run_length": (
            off["median_run_length_s"] is not None and full["median_run_length_s"] is not None
            and off["median_run_length_s"] < full["median_run_length_s"]),
    }
