"""The brain's gymnasium env: one step = one brain decision, on the real physics and skills.

Everything the brain node does at a decision happens here, through the same objects:

- a ``BrainCore`` holds mood, attractor, soft mask and goals (``observe`` then ``apply``, the
  split of the node's ``decide``), inside the node's own ``BrainRunner`` (when a decision
  may be taken, time in skill, mode-change stops), advanced at the node's mood-timer rate
  (5 Hz) between decisions; what the runner sends reaches the in-process executor as the
  node's topics would;
- the time to the next decision is ``BrainCore.next_period()``: T ~ U(1.5, 4.0) s, the
  node's one-shot timer, fired on the first 20 ms control tick at or after it;
- ``PhysicsCore("living_room")`` + ``SkillExecutorCore`` run in-process in the
  evaluations' ``SkillRig``, one 20 ms tick at a time (5 physics steps each) exactly as the
  lockstep graph ticks them, with fall detection
  and automatic ``get_up``; while ``get_up`` is active no decision is taken (the node waits,
  re-arming its timer with a fresh period) and the step lasts until it is done.

Skills that are not installed are masked, explicitly and automatically: ``walk`` and
``crouch`` need a verified ``models/walk.pt`` / ``models/crouch.pt``. Without one the
action becomes HOLD before the mode mask (outcome counted as ``not_installed``), so the
policy learns that it does nothing; once the file lands the env uses it with no change and
``python scripts/train_brain.py`` retrains the brain with it (the manifest records which
skills a brain was trained with).

The ball (the play target) moves in two ways. The robot bumps it by contact physics when it
walks or lies into it. And, so that play has something to do even while the cat sits still,
someone rolls it now and then (``petcat_sim.ball.BallRoller``, the same person the sim node
has on the graph): a Poisson process, mean every 15 s of sim time, of rolls of the resting
ball, half of them aimed at the robot. The ball is always seen (the sim publishes
/petcat/play_target at 20 Hz), so the play-target features are never zero here.

Reward per decision (``petcat_brain.rewards``): R = w_cur r_curiosity + w_com r_comfort +
w_play r_play + r_hold with the mood's weights at the decision; comfort, play and hold are
averaged over the step (sampled at 10 Hz) (so a step's reward does not grow with its random
length); curiosity is the ICM forward error of (observation, dispatched skill, next
observation), the ICM learning online from the env's own transitions (``icm_learning``).
"""

from __future__ import annotations

import logging
import pathlib
from collections import Counter, deque
from dataclasses import dataclass, field, replace

import gymnasium as gym
import numpy as np
import torch

from petcat_brain import rewards
from petcat_brain.behaviour import BehaviourTracker
from petcat_brain.brain_core import BrainConfig, BrainCore, Decision
from petcat_brain.decision import (
    default_entities,
    footprint_of,
    room_half_extent,
    soft_footprints,
)
from petcat_brain.geometry import distance_to_footprint
from petcat_brain.installed import installed_skills
from petcat_brain.mood import RewardWeights
from petcat_brain.observation import OBS_DIM
from petcat_brain.personality import Personality, load_personality
from petcat_brain.runner import WAIT_GET_UP, BrainRunner
from petcat_msgs_py import robot
from petcat_msgs_py.types import BRAIN_SKILLS, Mode, RobotState, SkillId, as_brain_skill
from petcat_runtime import manifest
from petcat_sim.ball import BallRoller, BallRolls
from petcat_sim.env_render import RENDER_MODES, EnvRenderer
from petcat_sim.physics import PhysicsCore
from petcat_sim.scene import BALL_RADIUS
from petcat_skills import fall
from petcat_skills.executor import SkillExecutorCore
from petcat_skills.policy import LoadedPolicy, load_policy
from petcat_skills.rig import SkillRig

#: The node advances its core (and publishes mode changes) on its 5 Hz mood timer.
MOOD_TIMER_TICKS = 10
#: Comfort, play and hold are sampled every this many ticks (10 Hz): a roll of the ball
#: lasts seconds, and sampling every tick cost 13 % of the env's time.
REWARD_SAMPLE_TICKS = 5
#: A step that waits longer than this for get_up ends the episode (truncated), seconds.
GET_UP_TIMEOUT_S = 30.0
#: Spawn the robot and the ball at least this far from walls and furniture, m.
SPAWN_CLEARANCE = 0.5
_TIME_EPS = 1e-9
_log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class BrainEnvConfig:
    """Everything that defines the brain env; defaults are the deployment settings."""

    brain: BrainConfig = field(default_factory=BrainConfig)
    """attractor, mood and decision-period settings (its seed is replaced per episode)"""
    max_decisions: int | None = 128
    """episode length in decisions (truncation; about 350 s of sim time); None: no limit"""
    max_sim_time: float | None = None
    """end the episode when this much sim time has passed (rollouts; the last step is cut
    short there), seconds"""
    personalities: tuple[str, ...] = ()
    """draw each episode's personality from these (bundled names or YAML paths), uniformly
    from the episode seed; empty: ``brain.personality`` throughout"""
    scene: str = "living_room"
    random_start: bool = True
    """spawn at a random free spot and heading (else at the origin facing +x)"""
    ball_rolls: BallRolls = field(default_factory=BallRolls)
    """how the person in the room rolls the ball (as on the graph)"""
    icm_learning: bool = True
    """train the ICM online (False: a frozen curiosity model, e.g. for rollouts)"""
    icm_batch: int = 64
    icm_seed: int = 0
    models_dir: pathlib.Path = manifest.MODELS_DIR
    skills: frozenset[SkillId] | None = None
    """skills a decision may use; None: ``installed_skills(models_dir)``"""
    record: bool = False
    """keep a log of decisions, skill switches and mode changes (rollouts)"""
    record_behaviour: bool = False
    """track what the robot does (posture, comfort spots, ball, goals: ``behaviour``) and
    put its summary into the last step's info as ``behaviour``"""


@dataclass
class StepTerms:
    """Reward streams accumulated over one step's control ticks."""

    ticks: int = 0
    comfort: float = 0.0
    play: float = 0.0
    hold: float = 0.0

    def add(self, comfort: float, play: float, hold: float) -> None:
        self.ticks += 1
        self.comfort += comfort
        self.play += play
        self.hold += hold

    def means(self) -> tuple[float, float, float]:
        n = max(self.ticks, 1)
        return self.comfort / n, self.play / n, self.hold / n


@dataclass
class RolloutLog:
    """What a recorded episode did, in sim time."""

    decisions: list[dict] = field(default_factory=list)
    skill_switches: list[tuple[float, str]] = field(default_factory=list)
    """(time, active skill) at every change of the executor's active skill"""
    ball_rolls: list[float] = field(default_factory=list)
    skipped_for_get_up: int = 0


# --------------------------------------------------------------------------- env


class _ExecutorSink:
    """What the brain node publishes, handed to the env's in-process executor."""

    def __init__(self, env: BrainEnv) -> None:
        self.env = env

    def send_decision(self, decision: Decision) -> None:
        self.env.executor.set_goal(decision.goal[:2])
        self.env.executor.request_skill(decision.skill)

    def send_skill(self, skill: SkillId) -> None:
        self.env.executor.request_skill(skill)

    def send_mode(self, mode: Mode) -> None:
        self.env.executor.set_mode(mode)


class BrainEnv(gym.Env):
    """Discrete(5) skills over the 15-dim brain observation; see the module docstring."""

    # A step is one decision, 1.5-4 s of sim time: about one frame per 2.75 s of it.
    metadata = {"render_modes": RENDER_MODES, "render_fps": 1}

    def __init__(self, config: BrainEnvConfig | None = None,
                 render_mode: str | None = None) -> None:
        super().__init__()
        self.config = cfg = config or BrainEnvConfig()
        # the whole room: where the cat is, the furniture and the ball
        self._renderer = EnvRenderer(render_mode, camera="overview")
        self.render_mode = render_mode
        low = np.full(OBS_DIM, -np.inf, dtype=np.float32)
        high = np.full(OBS_DIM, np.inf, dtype=np.float32)
        low[0:6], high[0:6] = -1.0, 1.0  # mood
        low[8:10], high[8:10] = -1.0, 1.0  # cos, sin yaw
        low[11], low[12], high[12] = 0.0, 0.0, 1.0  # speed >= 0, time in skill in [0, 1]
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(len(BRAIN_SKILLS))

        self.skills = cfg.skills if cfg.skills is not None else installed_skills(cfg.models_dir)
        self.physics = PhysicsCore(cfg.scene, seed=cfg.icm_seed)
        self._entities = default_entities()
        self._soft = soft_footprints(self._entities)
        self._furniture = [footprint_of(e) for e in self._entities
                           if not e.name.startswith("wall") and not e.has_tag("play")
                           and (e.has_tag("obstacle") or e.has_tag("elevated")
                                or e.has_tag("soft"))]
        self._room_half = room_half_extent(self._entities)
        m = self.physics.model
        self._paw_sites = np.array([m.site(leg).id for leg in robot.LEG_NAMES])
        self._policy_cache: dict[str, LoadedPolicy] = {}
        self._personalities: dict[str, Personality] = {}
        for name in cfg.personalities:  # a bad name fails here, not episodes later
            self._personalities[name] = load_personality(name)
        self.core = BrainCore(cfg.brain, entities=self._entities, installed=self.skills)
        self.icm = rewards.ICM(seed=cfg.icm_seed)
        self._icm_buffer: deque[tuple[np.ndarray, int, np.ndarray]] = deque(maxlen=4096)
        self._icm_rng = np.random.default_rng(cfg.icm_seed)
        self.icm_losses: deque[float] = deque(maxlen=100)
        self.outcomes: Counter = Counter()
        """(outcome name) -> decisions, including ``not_installed``"""
        self.log = RolloutLog()
        self.rig = SkillRig(physics=self.physics, make_executor=lambda: SkillExecutorCore(
            cfg.models_dir, policy_loader=self._load_policy))
        self._reset_done = False
        self.episode_seed = 0
        self.person: np.ndarray | None = None
        """where a person is (odom xyz), reported like /petcat/person; None: nobody"""

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        cfg = self.config
        self.episode_seed = int(seed) if seed is not None else int(
            self.np_random.integers(2**31 - 1))
        ep = self.episode_seed
        self._rng = np.random.default_rng([ep, 1])  # spawn + ball rolls
        self._roller = BallRoller(cfg.ball_rolls, self._rng)
        self._icm_rng = np.random.default_rng([ep, 3])  # ICM minibatches
        self.core.config = replace(cfg.brain, seed=ep, personality=self._episode_personality(ep))
        self.core.reset(ep)
        self.physics.rng = np.random.default_rng([ep, 2])

        xy, yaw = (self._free_spot(None), self._rng.uniform(-np.pi, np.pi)) \
            if cfg.random_start else (np.zeros(2), 0.0)
        self.state = self.physics.reset("home", xy=tuple(xy), yaw=float(yaw))
        if self.physics.has_ball:
            ball_xy = self._free_spot(xy)
            self.physics.place_ball(np.array([*ball_xy, BALL_RADIUS]))
        self.rig.fresh_executor()
        self.person = None
        self._reset_done = True
        self.runner = BrainRunner(self.core, _ExecutorSink(self), _log)
        self.log = RolloutLog()
        self.behaviour = (BehaviourTracker(soft=self._soft, bowl=self.core.goals.food_bowl(),
                                           nap_spots=self.core.goals.nap_spots)
                          if cfg.record_behaviour else None)
        self._ticks = 0
        self._decisions = 0
        self._start_time = self.physics.time
        self._truncated_get_up = False
        self.warnings: list[str] = []
        self._episode_sums: Counter = Counter()

        self._now = self.physics.time
        self.runner.start(self._now, clock_valid=True)  # the initial mode, now
        self._run_periods(StepTerms())  # the node's first decision comes one period in
        obs = self._observe()
        return obs, {"mode": self._mode_name(), "episode_seed": ep,
                     "personality": self.personality.name,
                     "skills_installed": sorted(s.skill_name for s in self.skills)}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self._reset_done:
            raise RuntimeError("BrainEnv.reset() must be called before step()")
        obs_before, now = self._obs, self._now
        weights = self.core.reward_weights()
        proposed = SkillId.parse(int(action))
        decision = self.core.apply(int(proposed), self._inputs, now, observation=obs_before)
        outcome = "not_installed" if decision.not_installed else decision.outcome.value
        self.outcomes[outcome] += 1
        self.runner.dispatch(decision)
        self._decisions += 1
        if self.config.record:
            self.log.decisions.append({
                "time": now, "mode": self._mode_name(), "policy": proposed.skill_name,
                "proposed": decision.proposed.skill_name, "skill": decision.skill.skill_name,
                "outcome": outcome, "goal": decision.goal[:2].round(3).tolist(),
                "waited_for_get_up": self._waited_for_get_up})

        terms = StepTerms()
        self._run_periods(terms)
        if self.behaviour is not None:
            self.behaviour.decision(
                self._mode_name(), decision.goal if decision.skill == SkillId.WALK else None,
                self.state.base.position)
        obs = self._observe()
        comfort, play, hold = terms.means()
        curiosity = self._curiosity(obs_before, int(as_brain_skill(decision.skill)), obs)
        reward = rewards.composite_reward(
            weights, rewards.RewardTerms(curiosity=curiosity, comfort=comfort, play=play,
                                         hold=hold))
        truncated = self._truncated_get_up or self._out_of_time()
        info = {
            "mode": self._mode_name(), "skill": decision.skill.skill_name,
            "proposed": proposed.skill_name, "outcome": outcome,
            "active_skill": self.runner.active_skill, "sim_time": self.physics.time,
            "period": self._now - now,
            "terms": {"curiosity": curiosity, "comfort": comfort, "play": play, "hold": hold},
            "weights": {"curiosity": weights.curiosity, "comfort": weights.comfort,
                        "play": weights.play},
        }
        if self._truncated_get_up:
            info["get_up_timeout"] = True
        self._episode_sums.update({**info["terms"], "reward": reward, "steps": 1})
        if truncated:
            n = self._episode_sums["steps"]
            info["episode_terms"] = {k: v / n for k, v in self._episode_sums.items()
                                     if k != "steps"}
            info["episode_terms"]["sim_time"] = self.physics.time - self._start_time
            if self.behaviour is not None:
                info["behaviour"] = self.behaviour.summary()
        return obs, float(reward), False, bool(truncated), info

    def render(self) -> np.ndarray | None:
        """The room now (render_mode "rgb_array", the "overview" camera), else None."""
        return self._renderer.render(self.physics.model, self.physics.data)

    def close(self) -> None:
        self._renderer.close()

    # ------------------------------------------------------------------ pieces
    @property
    def executor(self) -> SkillExecutorCore:
        return self.rig.executor

    @property
    def state(self) -> RobotState:
        """The robot state the next tick hands to the executor."""
        return self.rig.state

    @state.setter
    def state(self, state: RobotState) -> None:
        self.rig.state = state

    def _run_periods(self, terms: StepTerms) -> None:
        """Run to the next decision: one period, plus fresh ones while get_up is active."""
        waited_from = self.physics.time
        self._waited_for_get_up = False
        cfg = self.config
        end = np.inf if cfg.max_sim_time is None else self._start_time + cfg.max_sim_time
        while True:
            target = min(self._now + self.core.next_period(), end)
            while self.physics.time < target - _TIME_EPS:
                self._tick(terms)
            self._now = self.physics.time
            self.runner.advance(self._now)
            self._report_state(self._now)
            if self.runner.waiting(self._now) != WAIT_GET_UP or self._out_of_time():
                return
            self.log.skipped_for_get_up += 1
            self._waited_for_get_up = True
            if self._now - waited_from > GET_UP_TIMEOUT_S:
                self._truncated_get_up = True
                return

    def _tick(self, terms: StepTerms) -> None:
        ph = self.physics
        now = ph.time
        self.rig.tick()
        out = self.rig.last_output
        if out.warnings:
            self.warnings.extend(out.warnings)
        if out.active_skill != self.runner.active_skill:
            self.runner.on_active_skill(out.active_skill, now)
            if self.behaviour is not None:
                self.behaviour.skill_switches += 1
            if self.config.record:
                self.log.skill_switches.append((now, out.active_skill))
        self._ticks += 1
        if self._roller.tick(ph, self._robot_xy) and self.config.record:
            self.log.ball_rolls.append(ph.time)
        if self._ticks % REWARD_SAMPLE_TICKS == 0:
            terms.add(*self._tick_terms(self.state))
        if self._ticks % MOOD_TIMER_TICKS == 0:
            self.runner.advance(ph.time)

    def _tick_terms(self, state: RobotState) -> tuple[float, float, float]:
        ball, ball_v = self.physics.ball_position(), self.physics.ball_velocity()
        paws = self.physics.data.site_xpos[self._paw_sites]
        comfort = rewards.r_comfort(state.base.position[:2], self._soft)
        play = rewards.r_play(ball, ball_v, paws)
        hold = rewards.r_hold(float(np.linalg.norm(state.base.linear_velocity)), ball_v)
        if self.behaviour is not None:
            v = state.base.linear_velocity
            self.behaviour.sample(self.physics.time, state.base.position, float(np.hypot(
                v[0], v[1])), float(state.projected_gravity[2]), ball, paws,
                gravity_x=float(state.projected_gravity[0]), joints=state.joints.position)
        return comfort, play, hold

    def _robot_xy(self) -> np.ndarray:
        return self.state.base.position[:2]

    def _report_state(self, now: float) -> None:
        """What the node hears on /odom, /imu/data and /petcat/play_target (the sim
        publishes the ball at 20 Hz, so it is always seen)."""
        self.runner.on_base(self.state.base, now)
        self.runner.on_fallen(fall.is_fallen(self.state), now)
        if self.physics.has_ball:
            self.runner.on_play_target(self.physics.ball_position(), now)
        if self.person is not None:
            self.runner.on_person(self.person, now)

    def touch(self, intensity: float) -> None:
        """The cat is touched now, as by a /petcat/touch message."""
        self.runner.on_touch(float(intensity), self.physics.time)

    def _observe(self) -> np.ndarray:
        self._report_state(self._now)
        self._inputs = self.runner.inputs(self._now)
        self._obs = self.core.observe(self._inputs, self._now)
        return self._obs

    def _out_of_time(self) -> bool:
        cfg = self.config
        if cfg.max_decisions is not None and self._decisions >= cfg.max_decisions:
            return True
        return cfg.max_sim_time is not None and \
            self.physics.time - self._start_time >= cfg.max_sim_time - _TIME_EPS

    def _curiosity(self, obs: np.ndarray, skill: int, next_obs: np.ndarray) -> float:
        r = rewards.r_curiosity(self.icm, obs, skill, next_obs)
        if self.config.icm_learning:
            self._icm_buffer.append((obs, skill, next_obs))
            n = min(len(self._icm_buffer), self.config.icm_batch)
            idx = self._icm_rng.choice(len(self._icm_buffer), size=n, replace=False)
            batch = [self._icm_buffer[i] for i in idx]
            self.icm_losses.append(self.icm.update(
                np.stack([b[0] for b in batch]), np.array([b[1] for b in batch]),
                np.stack([b[2] for b in batch])))
        return r

    def _free_spot(self, away_from: np.ndarray | None, min_distance: float = 0.8) -> np.ndarray:
        lim = self._room_half - SPAWN_CLEARANCE
        xy = np.zeros(2)
        for _ in range(200):
            xy = self._rng.uniform(-lim, lim, size=2)
            if any(distance_to_footprint(xy, f) < SPAWN_CLEARANCE for f in self._furniture):
                continue
            if away_from is not None and np.linalg.norm(xy - away_from) < min_distance:
                continue
            return xy
        return xy

    def _episode_personality(self, seed: int) -> Personality:
        names = self.config.personalities
        if not names:
            return self.config.brain.personality
        name = names[int(np.random.default_rng([seed, 4]).integers(len(names)))]
        if name not in self._personalities:
            self._personalities[name] = load_personality(name)
        return self._personalities[name]

    @property
    def personality(self) -> Personality:
        """This episode's personality."""
        return self.core.config.personality

    def _load_policy(self, name: str) -> LoadedPolicy:
        """Policies are verified and loaded once per env, not once per episode."""
        if name not in self._policy_cache:
            self._policy_cache[name] = load_policy(name, pathlib.Path(self.config.models_dir))
        return self._policy_cache[name]

    def _mode_name(self) -> str:
        return self.core.mode.value if self.core.mode is not None else "none"

    # ------------------------------------------------------------------ ICM state
    def icm_state(self) -> dict:
        """ICM weights and optimiser (for checkpoints and for a frozen evaluation)."""
        return {"model": self.icm.state_dict(), "optimizer": self.icm.optimizer.state_dict()}

    def load_icm_state(self, state: dict) -> None:
        """Restore the ICM (and its optimiser, else a fresh one); forget past transitions."""
        self.icm.load_state_dict(state["model"])
        if "optimizer" in state:
            self.icm.optimizer.load_state_dict(state["optimizer"])
        else:
            lr = self.icm.optimizer.param_groups[0]["lr"]
            self.icm.optimizer = torch.optim.Adam(self.icm.parameters(), lr=lr)
        self._icm_buffer.clear()

    @property
    def episode_start(self) -> float:
        """Sim time at which the episode began (before the first decision period)."""
        return self._start_time

    @property
    def reward_weights(self) -> RewardWeights:
        return self.core.reward_weights()

