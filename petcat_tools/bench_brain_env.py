"""Benchmark the brain's training env (not a test): physics-backed decisions per wall second.

The env as ``train_brain.py`` runs it: ``n_envs`` BrainEnvs (one process each beyond one,
SB3's SubprocVecEnv) stepped together with uniform-random actions, each decision 1.5-8 s
of physics, skills and brain (the personality's decision period). Prints a table and
writes JSON; target: >= 30 decisions/s on the 2-core machine.

    python scripts/bench_brain_env.py                          # n_envs 1 and 2, 60 s each
    python scripts/bench_brain_env.py --n-envs 2 --seconds 120 --personalities paper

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
    n_envs: str = "1,2"  # comma-separated env counts to measure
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


def measure(args: Args, n_envs: int) -> dict[str, object]:
    from petcat_skills.sb3_training import vec_env

    venv = vec_env(lambda rank: make_env(args, rank), n_envs, args.seed,
                   subprocesses=n_envs > 1)
    rng = np.random.default_rng(args.seed)
    try:
        venv.reset()
        venv.step(rng.integers(5, size=n_envs))  # warm-up: policies load on first use
        decisions, sim_time = 0, 0.0
        cpu0, t0 = os.times(), time.perf_counter()
        while time.perf_counter() - t0 < args.seconds:
            _, _, _, infos = venv.step(rng.integers(5, size=n_envs))
            decisions += n_envs
            sim_time += sum(float(info.get("period", 0.0)) for info in infos)
        wall = time.perf_counter() - t0
        cpu1 = os.times()
    finally:
        venv.close()
    return {"n_envs": n_envs, "decisions": decisions, "wall_s": round(wall, 2),
            "decisions_per_s": round(decisions / wall, 2),
            "sim_s_per_wall_s": round(sim_time / wall, 2),
            "mean_decision_sim_s": round(sim_time / max(decisions, 1), 3),
            "cpu_s_main_process": round((cpu1.user + cpu1.system) - (cpu0.user + cpu0.system),
                                        2),
            "cpu_s_children": round((cpu1.children_user + cpu1.children_system)
                                    - (cpu0.children_user + cpu0.children_system), 2)}


def format_table(rows: list[dict[str, object]]) -> str:
    lines = ["| n_envs | decisions/s | sim s per wall s | mean decision (sim s) | decisions |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n_envs']} | {r['decisions_per_s']:.1f} | {r['sim_s_per_wall_s']:.1f}"
                     f" | {r['mean_decision_sim_s']:.2f} | {r['decisions']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    args = parse_dataclass_args(Args, description=__doc__, argv=argv)
    counts = [int(n) for n in args.n_envs.split(",") if n.strip()]
    load_before = os.getloadavg()
    rows = [measure(args, n) for n in counts]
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
