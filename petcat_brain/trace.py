"""A brain env's transitions on fixed seeds and actions, to compare two envs bit for bit.

    python -m petcat_brain.trace --write tests/data/brain_env_trace.json   # after a change
                                                                            # that is meant
                                                                            # to alter dynamics

``tests/test_fast_env.py`` replays the committed trace through the training envs (one
process and several) and asserts every observation, reward, sim time and outcome equals
it exactly: a speed-up of the env must not change what the brain learns from.
"""

from __future__ import annotations

import argparse
import json
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: Seeds and actions of the committed trace: two episodes, every skill proposed.
TRACE_SEEDS = (3, 11)
TRACE_DECISIONS = 24
TRACE_FILE = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / \
    "brain_env_trace.json"


def trace_actions(seed: int, decisions: int = TRACE_DECISIONS) -> list[int]:
    """The fixed action sequence of an episode (uniform over the 5 skills)."""
    return [int(a) for a in np.random.default_rng([seed, 99]).integers(5, size=decisions)]


def transition_record(obs: np.ndarray, reward: float, info: dict) -> dict[str, Any]:
    """What is compared of one transition (floats as Python floats: JSON keeps them exact)."""
    return {"obs": [float(x) for x in np.asarray(obs, dtype=np.float32)],
            "reward": float(reward), "sim_time": float(info["sim_time"]),
            "mode": info["mode"], "skill": info["skill"], "outcome": info["outcome"],
            "active_skill": info["active_skill"]}


def trace_env(env: Any, seed: int, actions: Sequence[int]) -> list[dict[str, Any]]:
    """Reset ``env`` (a gym env) on ``seed`` and record its transitions under ``actions``."""
    obs, _ = env.reset(seed=seed)
    records = [{"obs": [float(x) for x in np.asarray(obs, dtype=np.float32)]}]
    for action in actions:
        obs, reward, _, truncated, info = env.step(int(action))
        records.append(transition_record(obs, reward, info))
        if truncated:
            break
    return records


def trace(make_env: Callable[[], Any], seeds: Sequence[int] = TRACE_SEEDS,
          decisions: int = TRACE_DECISIONS) -> dict[str, list[dict[str, Any]]]:
    """Every seed's episode, each in a fresh env from ``make_env``."""
    out = {}
    for seed in seeds:
        env = make_env()
        try:
            out[str(seed)] = trace_env(env, seed, trace_actions(seed, decisions))
        finally:
            env.close()
    return out


def reference_env() -> Any:
    """The env the committed trace comes from: deployment settings, the installed models,
    the ICM learning online from seed 0, episodes longer than the trace."""
    from petcat_brain.env import BrainEnv, BrainEnvConfig

    return BrainEnv(BrainEnvConfig(max_decisions=TRACE_DECISIONS + 1))


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=pathlib.Path, default=TRACE_FILE,
                        help="where to write the trace (default: %(default)s)")
    args = parser.parse_args(argv)
    args.write.parent.mkdir(parents=True, exist_ok=True)
    args.write.write_text(json.dumps(trace(reference_env), indent=0) + "\n")
    print(f"wrote {args.write}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
