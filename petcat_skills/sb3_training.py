"""The one SB3 PPO training helper: the vectorised envs (``vec_env``) and what a training
run keeps while it learns (``TrainingProgress``): a tqdm bar,
``episodes.csv`` and ``ppo.csv`` in the run directory (appended to on resume), resumable
checkpoints described by ``checkpoints/progress.json``, and a stop at a wall-clock limit
counted across resumes.

A training script subclasses :class:`TrainingProgress`, names its CSV columns and writes its
own rows and checkpoint files (``episode``, ``ppo_row``, ``checkpoint``); the bar, the files,
the SB3 callback and ``learn``, the wall-clock accounting and progress.json live here. Used
by the crouch training (``petcat_skills.crouch.train``) and the brain's
(``petcat_brain.train``).
"""

from __future__ import annotations

import csv
import json
import pathlib
import time
from collections.abc import Callable
from typing import Any, Protocol

from tqdm import tqdm

# SB3's logger keys of the PPO update, and the ppo.csv column each is written under.
PPO_LOSS_KEYS = ("entropy_loss", "policy_gradient_loss", "value_loss", "approx_kl",
                 "clip_fraction", "explained_variance")
PPO_LOSS_COLUMNS = ("entropy_loss", "policy_loss", "value_loss", "approx_kl",
                    "clip_fraction", "explained_variance")

PROGRESS_FILE = "progress.json"
#: ``tensorboard_dir`` of a training's arguments: "" logs under the run directory, "off" not
#: at all.
TENSORBOARD_SUBDIR = "tensorboard"
TENSORBOARD_OFF = "off"


def tensorboard_dir(run_dir: pathlib.Path, choice: str) -> pathlib.Path | None:
    """Where a training writes its TensorBoard events: ``choice`` as a path, ``run_dir /
    tensorboard`` for "", None for "off"."""
    if choice == TENSORBOARD_OFF:
        return None
    return pathlib.Path(choice) if choice else pathlib.Path(run_dir) / TENSORBOARD_SUBDIR


def attach_tensorboard(model: Any, log_dir: pathlib.Path | None) -> pathlib.Path | None:
    """Give ``model`` an SB3 logger that writes TensorBoard events into ``log_dir`` (SB3's
    own ``train/*``, ``rollout/*`` and ``time/*`` values, stepped by env steps); the
    directory, or None when off or the ``tensorboard`` package is missing (a training never
    fails for want of its charts, so that is a printed note, not an error).

    One directory per run rather than SB3's ``PPO_1``, ``PPO_2``...: a resumed run appends
    a new events file there and its steps continue, so TensorBoard shows one curve."""
    if log_dir is None:
        return None
    try:
        import tensorboard  # noqa: F401  (SB3's TensorBoard format needs it)
    except ImportError:
        print(f"note: no TensorBoard logs in {log_dir}: the tensorboard package is not "
              "installed (pip install -e '.[train]')", flush=True)
        return None
    from stable_baselines3.common.logger import configure

    log_dir.mkdir(parents=True, exist_ok=True)
    model.set_logger(configure(str(log_dir), ["tensorboard"]))
    return log_dir


def vec_env(make_env: Callable[[int], Any], n_envs: int, seed: int, subprocesses: bool,
            info_keywords: tuple[str, ...] = (),
            outer: Callable[[Any, int], Any] | None = None) -> Any:
    """``n_envs`` envs ``make_env(rank)``, each in a ``Monitor`` (``info_keywords`` go into
    its episode records) with one torch thread, in a ``SubprocVecEnv`` (one process each) or
    a ``DummyVecEnv``, seeded with ``seed`` (env i: seed + i). ``outer(monitored, rank)``,
    when given, wraps each Monitor once more (e.g. ``petcat_brain.async_rollouts``'
    ``RolloutWorker``). SB3's own ``make_vec_env`` builds every env from the same arguments;
    these envs take their rank."""
    import torch
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def factory(rank: int) -> Callable[[], Any]:
        def make() -> Any:
            torch.set_num_threads(1)
            monitored = Monitor(make_env(rank), info_keywords=info_keywords)
            return monitored if outer is None else outer(monitored, rank)
        return make

    makers = [factory(i) for i in range(n_envs)]
    venv = SubprocVecEnv(makers) if subprocesses else DummyVecEnv(makers)
    venv.seed(seed)
    return venv


class TrainingBudget(Protocol):
    """The fields of a training script's arguments that the progress keeper reads."""

    total_timesteps: int  # env steps in all (the bar's total)
    checkpoint_every: int  # env steps between resumable checkpoints
    max_train_minutes: float  # >0: stop at the first check after this much wall time


def read_progress(run_dir: pathlib.Path) -> dict | None:
    """The newest checkpoint's progress.json of ``run_dir`` (step, wall_s, checkpoint, ...),
    or None when the run has none."""
    path = pathlib.Path(run_dir) / "checkpoints" / PROGRESS_FILE
    return json.loads(path.read_text()) if path.exists() else None


def resume_point(run_dir: pathlib.Path, resume: bool) -> dict | None:
    """The progress to resume from when ``resume`` is asked for (says so when there is none)."""
    if not resume:
        return None
    found = read_progress(run_dir)
    if found is None:
        print(f"no checkpoint in {run_dir}/checkpoints: starting from scratch", flush=True)
    return found


class TrainingProgress:
    """tqdm bar, episodes.csv, ppo.csv and checkpoints, driven by an SB3 callback.

    Subclasses set the class attributes and implement ``episode``, ``ppo_row`` and
    ``checkpoint``; ``checkpoint`` should end with ``write_progress``.
    """

    DESC = "PPO"  # the bar's label
    EPISODE_FIELDS: tuple[str, ...] = ()  # header of episodes.csv
    PPO_FIELDS: tuple[str, ...] = ()  # header of ppo.csv
    # False: the checkpoint cadence is checked after every env step; True: only when a
    # rollout starts (between PPO updates, so a checkpoint never falls inside a rollout).
    CHECKPOINT_AT_ROLLOUT_START = False

    def __init__(self, args: TrainingBudget, run_dir: pathlib.Path, start_step: int,
                 wall_before: float):
        self.args, self.run_dir = args, run_dir
        self.ckpt_dir = run_dir / "checkpoints"
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        self.wall_before = wall_before
        self.t0 = time.perf_counter()
        self.last_ckpt = start_step
        self.stopped_by_wall_limit = False
        mode = "a" if start_step > 0 else "w"
        self._episodes = open(run_dir / "episodes.csv", mode, newline="")
        self._ep_writer = csv.writer(self._episodes)
        self._ppo = open(run_dir / "ppo.csv", mode, newline="")
        self._ppo_writer = csv.writer(self._ppo)
        if start_step == 0:
            self._ep_writer.writerow(self.EPISODE_FIELDS)
            self._ppo_writer.writerow(self.PPO_FIELDS)
        self.bar = tqdm(total=args.total_timesteps, initial=start_step, unit="step",
                        desc=self.DESC, dynamic_ncols=True, mininterval=2.0)

    def wall(self) -> float:
        """Training wall time in seconds, earlier runs of a resumed training included."""
        return self.wall_before + time.perf_counter() - self.t0

    def callback(self):
        """The SB3 callback that drives this object (pass it to ``model.learn``)."""
        from stable_baselines3.common.callbacks import BaseCallback

        progress = self

        class _Callback(BaseCallback):
            def _on_step(self) -> bool:
                progress.bar.update(self.training_env.num_envs)
                for info in self.locals["infos"]:
                    if "episode" in info:
                        progress.episode(self.num_timesteps, info)
                if not progress.CHECKPOINT_AT_ROLLOUT_START:
                    progress.checkpoint_if_due(self.model, self.num_timesteps)
                return not progress.past_wall_limit()

            def _on_rollout_start(self) -> None:
                progress.ppo_row(self.model, self.num_timesteps)
                if progress.CHECKPOINT_AT_ROLLOUT_START:
                    progress.checkpoint_if_due(self.model, self.num_timesteps)

        return _Callback()

    def learn(self, model, start_step: int) -> None:
        """Train ``model`` from ``start_step`` up to ``total_timesteps`` (or the wall-clock
        limit) under this keeper, checkpoint where it ended, and close the files."""
        try:
            remaining = max(0, self.args.total_timesteps - start_step)
            if remaining:
                model.learn(total_timesteps=remaining, callback=self.callback(),
                            reset_num_timesteps=start_step == 0)
            self.checkpoint(model, model.num_timesteps)
        finally:
            self.close()

    def checkpoint_if_due(self, model, step: int) -> None:
        if step - self.last_ckpt >= self.args.checkpoint_every:
            self.checkpoint(model, step)

    def past_wall_limit(self) -> bool:
        limit = self.args.max_train_minutes * 60.0
        if limit > 0 and self.wall() >= limit:
            self.stopped_by_wall_limit = True
        return self.stopped_by_wall_limit

    @staticmethod
    def ppo_losses(model, extra: tuple[str, ...] = ()) -> list[Any] | None:
        """The last PPO update's losses (PPO_LOSS_KEYS, then ``extra`` logger keys), or None
        before the first update."""
        values = model.logger.name_to_value
        if "train/entropy_loss" not in values:
            return None
        return [values.get(f"train/{k}", "") for k in PPO_LOSS_KEYS + extra]

    def write_progress(self, step: int, checkpoint: str, **extra: Any) -> None:
        """Record ``checkpoint`` (a name in checkpoints/) as the one to resume from."""
        (self.ckpt_dir / PROGRESS_FILE).write_text(json.dumps(
            {"step": step, "wall_s": self.wall(), "checkpoint": checkpoint, **extra}))
        self.last_ckpt = step

    def episode(self, step: int, info: dict) -> None:
        """Write the row of an episode that finished at ``step`` (``info["episode"]``)."""
        raise NotImplementedError

    def ppo_row(self, model, step: int) -> None:
        """Called as each rollout starts, i.e. after each PPO update but the first call."""
        raise NotImplementedError

    def checkpoint(self, model, step: int) -> None:
        """Save what resuming at ``step`` needs, then ``write_progress``."""
        raise NotImplementedError

    def close(self) -> None:
        self.bar.close()
        self._episodes.close()
        self._ppo.close()
