"""The gymnasium ids of the training envs (petcat/Walk-v0, petcat/Crouch-v0, petcat/Brain-v0):
registered on import, rgb_array rendering through the project's renderer, gymnasium's own
env checker; and scripts/play_skill.py filming a skill into an MP4."""

from __future__ import annotations

import pathlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import petcat_brain.gym_envs  # noqa: F401  (registers the three ids)
from petcat_brain.gym_envs import BRAIN_ID
from petcat_sim.render import RenderUnavailableError
from petcat_skills import play
from petcat_skills.gym_envs import CROUCH_ID, WALK_ID
from petcat_skills.walk.env import WalkEnv

SKILL_IDS = (WALK_ID, CROUCH_ID)


def _rendered(env: gym.Env) -> np.ndarray:
    try:
        return env.render()
    except RenderUnavailableError as exc:
        pytest.skip(f"no offscreen GL backend on this machine: {exc}")


def _check(env: gym.Env) -> None:
    """gymnasium's check_env, render check included; its warnings (the observation boxes
    are unbounded by design) are not failures, its assertions are."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            check_env(env.unwrapped)
        except RenderUnavailableError as exc:
            pytest.skip(f"no offscreen GL backend on this machine: {exc}")


def test_the_ids_are_registered():
    for env_id in (*SKILL_IDS, BRAIN_ID):
        assert env_id in gym.registry
    # "module:id" imports the registering module first (here: already imported)
    env = gym.make("petcat_skills.gym_envs:" + CROUCH_ID)
    assert env.spec.id == CROUCH_ID
    env.close()


@pytest.mark.parametrize("env_id", SKILL_IDS)
def test_skill_env_passes_check_env_and_renders(env_id: str):
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        _check(env)
        env.reset(seed=3)
        first = _rendered(env)
        for _ in range(10):
            env.step(env.action_space.sample())
        later = _rendered(env)
    finally:
        env.close()
    assert first.shape == (480, 640, 3) and first.dtype == np.uint8
    assert first.std() > 5.0, "a blank frame"
    assert np.abs(first.astype(int) - later).mean() > 0.0, "the robot moved"
    assert env.metadata["render_fps"] == 50


def test_without_a_render_mode_render_returns_none_and_opens_no_context():
    env = gym.make(CROUCH_ID)
    env.reset(seed=0)
    assert env.render() is None
    assert env.unwrapped._renderer._grabber is None
    # (gym.make itself turns "human" into a window around rgb_array frames)
    with pytest.raises(ValueError, match="render_mode"):
        WalkEnv(render_mode="depth_array")


@pytest.mark.slow
def test_brain_env_passes_check_env_and_renders():
    """About 30 s here (every step runs 1.5-4 s of the graph in lockstep). The online ICM
    makes same-seed episodes reward-different by design; frozen, a seed replays exactly."""
    env = gym.make(BRAIN_ID, render_mode="rgb_array", icm_learning=False, max_decisions=8)
    try:
        _check(env)
        env.reset(seed=1)
        frame = _rendered(env)
    finally:
        env.close()
    assert frame.shape == (480, 640, 3) and frame.std() > 5.0
    assert env.unwrapped.config.max_decisions == 8


def test_play_skill_films_an_mp4(tmp_path: pathlib.Path, capsys):
    av = pytest.importorskip("av")  # the "record" extra
    out = tmp_path / "walk.mp4"
    try:
        assert play.main(["walk", "--vx", "0.5", "--seconds", "0.6", "--video", str(out)]) == 0
    except RenderUnavailableError as exc:
        pytest.skip(f"no offscreen GL backend on this machine: {exc}")
    assert "frames: 15" in capsys.readouterr().out  # 0.6 s at 25 frames/s
    with av.open(str(out)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 15
    assert frames[0].shape == (480, 640, 3) and frames[-1].std() > 5.0


def test_play_skill_refuses_what_it_cannot_play():
    with pytest.raises(ValueError, match="unknown skill"):
        play.play_skill("fly")
    with pytest.raises(ValueError, match="fps"):
        play.play_skill("stay", fps=30)
