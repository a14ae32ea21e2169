"""Benchmark the brain's training env (not a test): physics-backed decisions per wall second.

``n_envs`` BrainEnvs (one process each beyond one, SB3's SubprocVecEnv), each decision
1.5-8 s of physics, skills and brain (the personality's decision period), collected two
ways: ``async`` as ``train_brain.py`` does (each process plays a whole rollout of
``rollout`` decisions with a copy of an untrained PPO policy,
``petcat_brain.async_rollouts``), and ``lockstep`` as SB3's own PPO does (every decision of
all envs together, uniform-random actions). Prints a table and writes JSON; target: >= 30
decisions/s on the 2-core machine.

    python scripts/bench_brain_env.py                          # n_envs 1, 2, 4; both ways
    python scripts/bench_brain_env.py --n-envs 2 --collectors async --personalities paper

The machine's load average is recorded next to the numbers (other jobs slow it).
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from petcat_skills.cli import parse_dataclass_args


@dataclass
class Args:
    n_envs: str = "1,2,4"  # comma-separated env counts to measure
    collectors: str = "async,lockstep"  # how decisions are collected (see above)
    rollout: int = 64  # async: decisions per env per rollout (train_brain's n_steps)
    seconds: float = 60.0  # wall seconds of stepping per measurement (after one warm-up step)
    personalities: str = "paper,house_cat,kitten"  # drawn per episode, as training does;
    # "" = the env's default (paper) without the option (also runs on older checkouts)
    episode_decisions: int = 128
    seed: int = 0
    out: str = "runs/bench_brain_env.json"  # JSON results


def make_env(args: Args, rank: int):
    from petcat_brain.env import BrainEnv, BrainEnvConfig

    config = BrainEnvConfig(max_decisions=args.episode_decisions, icm_seed=args.seed + rank)
    names = tuple(n.strip() for n in args.personalities.split(",") if n.strip())  # (not
    # personality_names: this also runs on checkouts from before personalities)
    if names:
        config = replace(config, personalities=names)
    return BrainEnv(config)


def measure(args: Args, n_envs: int, collector: str) -> dict[str, object]:
    from petcat_brain.async_rollouts import RolloutWorker
    from petcat_skills.sb3_training import vec_env

    venv = vec_env(lambda rank: make_env(args, rank), n_envs, args.seed,
                   subprocesses=n_envs > 1,
                   outer=lambda env, rank: RolloutWorker(env, sampling_seed=args.seed + rank))
    rng = np.random.default_rng(args.seed)
    play = _async_rounds(venv, args) if collector == "async" else _lockstep_steps(venv, rng)
    try:
        venv.reset()
        next(play)  # warm-up: policies load on first use
        decisions, sim_time = 0, 0.0
        cpu0, t0 = os.times(), time.perf_counter()
        while time.perf_counter() - t0 < args.seconds:
            infos = next(play)
            decisions += len(infos)
            sim_time += sum(float(info.get("period", 0.0)) for info in infos)
        wall = time.perf_counter() - t0
        cpu1 = os.times()
    finally:
        venv.close()
    return {"collector": collector, "n_envs": n_envs, "decisions": decisions,
            "wall_s": round(wall, 2),
            "decisions_per_s": round(decisions / wall, 2),
            "sim_s_per_wall_s": round(sim_time / wall, 2),
            "mean_decision_sim_s": round(sim_time / max(decisions, 1), 3),
            "cpu_s_main_process": round((cpu1.user + cpu1.system) - (cpu0.user + cpu0.system),
                                        2),
            "cpu_s_children": round((cpu1.children_user + cpu1.children_system)
                                    - (cpu0.children_user + cpu0.children_system), 2)}


def _lockstep_steps(venv, rng: np.random.Generator):
    """Each ``next``: one decision of every env, together (SB3's PPO collection)."""
    while True:
        yield venv.step(rng.integers(5, size=venv.num_envs))[3]


def _async_rounds(venv, args: Args):
    """Each ``next``: one rollout of ``args.rollout`` decisions per env, the envs apart."""
    from stable_baselines3 import PPO

    from petcat_brain.async_rollouts import policy_payload

    spec, weights = policy_payload(PPO("MlpPolicy", venv, seed=args.seed, device="cpu"))
    while True:
        parts = venv.env_method("collect", spec, weights, args.rollout)
        yield [info for part in parts for info in part["infos"]]


def format_table(rows: list[dict[str, object]]) -> str:
    lines = ["| collector | n_envs | decisions/s | sim s per wall s | mean decision (sim s) "
             "| decisions |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['collector']} | {r['n_envs']} | {r['decisions_per_s']:.1f} "
                     f"| {r['sim_s_per_wall_s']:.1f}"
                     f" | {r['mean_decision_sim_s']:.2f} | {r['decisions']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    args = parse_dataclass_args(Args, description=__doc__, argv=argv)
    counts = [int(n) for n in args.n_envs.split(",") if n.strip()]
    load_before = os.getloadavg()
    collectors = [c.strip() for c in args.collectors.split(",") if c.strip()]
    unknown = sorted(set(collectors) - {"async", "lockstep"})
    if unknown:
        raise SystemExit(f"--collectors: unknown {', '.join(unknown)}; use async and/or "
                         "lockstep")
    rows = [measure(args, n, c) for c in collectors for n in counts]
    table = format_table(rows)
    print(table, flush=True)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"args": asdict(args), "rows": rows,
                               "loadavg_before": load_before,
                               "loadavg_after": os.getloadavg(),
                               "cpu_count": os.cpu_count()}, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
