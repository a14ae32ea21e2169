"""The brain env as training runs it gives the same transitions as the committed trace.

The trace (``tests/data/brain_env_trace.json``) was written by ``python -m
petcat_brain.trace`` from the env before its speed-ups (lazy velocity-estimator inference,
one-matrix motor-command checks): two seeded episodes of 24 decisions with every skill,
walk and crouch policies included. Equality is exact, on every observation, reward, sim
time and outcome: a faster env must not change the dynamics the brain learns.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from petcat_brain import trace

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads(trace.TRACE_FILE.read_text())


def test_one_env_reproduces_the_committed_trace_exactly(committed):
    assert trace.trace(trace.reference_env) == committed


def test_training_envs_in_subprocesses_reproduce_it_exactly(committed):
    """Both training workers at once, each on its own seed, stepped in lockstep."""
    from petcat_skills.sb3_training import vec_env

    seeds = [int(s) for s in committed]
    venv = vec_env(lambda rank: trace.reference_env(), len(seeds), 0, subprocesses=True)
    try:
        first = [venv.env_method("reset", seed=s, indices=[i])[0][0]
                 for i, s in enumerate(seeds)]
        got = {str(s): [{"obs": [float(x) for x in np.asarray(o, dtype=np.float32)]}]
               for s, o in zip(seeds, first, strict=True)}
        actions = np.array([trace.trace_actions(s) for s in seeds]).T
        for step_actions in actions:
            obs, rewards, dones, infos = venv.step(step_actions)
            assert not dones.any()
            for i, s in enumerate(seeds):
                got[str(s)].append(trace.transition_record(obs[i], rewards[i], infos[i]))
    finally:
        venv.close()
    assert got == committed


def test_the_trace_covers_every_skill_and_the_learned_ones(committed):
    """The comparison means something only if walk and crouch policies ran in it."""
    skills = {r["skill"] for ep in committed.values() for r in ep[1:]}
    active = {r["active_skill"] for ep in committed.values() for r in ep[1:]}
    assert {"walk", "crouch", "stay", "lie_belly", "hold"} <= skills
    assert {"walk", "crouch"} <= active
