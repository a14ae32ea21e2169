"""The composite brain reward R = w_cur r_curiosity + w_com r_comfort + w_play r_play + r_hold.

Weights come from the mood (``mood.reward_weights_of``). Each term is a small named function
of plain arrays so the env, evaluation scripts and tests share it. Curiosity is an ICM
(Pathak et al. 2017): an encoder phi, an inverse head predicting the skill from
(phi(s), phi(s')), and a forward head predicting phi(s') from (phi(s), a); the reward is
eta / 2 * ||f(phi(s), a) - phi(s')||^2 with eta = 0.5.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from petcat_brain.geometry import Footprint, distance_to_footprint
from petcat_brain.mood import RewardWeights
from petcat_brain.observation import OBS_DIM
from petcat_msgs_py.types import BRAIN_SKILLS

COMFORT_SIGMA = 1.0
PLAY_RADIUS = 1.5
HOLD_BONUS = 0.01
#: The robot counts as still below this trunk speed, m/s.
STILL_SPEED = 0.1
#: A play target counts as moving above this speed, m/s.
MOVING_TARGET_SPEED = 0.05
#: Ball speeds above this are clipped in r_play (a kicked ball is no better than a nudged one).
MAX_PLAY_SPEED = 2.0
ICM_ETA = 0.5
NUM_SKILLS = len(BRAIN_SKILLS)


# --------------------------------------------------------------------------- terms


def r_comfort(trunk_xy: np.ndarray, soft_spots: Iterable[Footprint],
              sigma: float = COMFORT_SIGMA) -> float:
    """Gaussian proximity exp(-d^2 / 2 sigma^2) to the nearest soft-tagged entity, in [0, 1]."""
    distances = [distance_to_footprint(trunk_xy, s) for s in soft_spots]
    if not distances:
        return 0.0
    d = min(distances)
    return float(np.exp(-0.5 * (d / sigma) ** 2))


def r_play(ball_position: np.ndarray | None, ball_velocity: np.ndarray | None,
           paw_positions: np.ndarray, radius: float = PLAY_RADIUS) -> float:
    """Horizontal ball speed (clipped to MAX_PLAY_SPEED) while a paw is within ``radius``."""
    if ball_position is None or ball_velocity is None:
        return 0.0
    paws = np.asarray(paw_positions, dtype=float).reshape(-1, np.shape(paw_positions)[-1])
    ball = np.asarray(ball_position, dtype=float)[: paws.shape[1]]
    if np.min(np.linalg.norm(paws - ball, axis=1)) > radius:
        return 0.0
    speed = float(np.hypot(ball_velocity[0], ball_velocity[1]))
    return min(speed, MAX_PLAY_SPEED)


def moving_target_salient(play_target_velocity: np.ndarray | None) -> bool:
    """A play target is seen and moving."""
    if play_target_velocity is None:
        return False
    v = np.asarray(play_target_velocity, dtype=float)
    return bool(np.hypot(v[0], v[1]) > MOVING_TARGET_SPEED)


def r_hold(trunk_speed: float, play_target_velocity: np.ndarray | None,
           bonus: float = HOLD_BONUS) -> float:
    """+0.01 for keeping still while no moving play target is salient."""
    if trunk_speed < STILL_SPEED and not moving_target_salient(play_target_velocity):
        return bonus
    return 0.0


@dataclass(frozen=True)
class RewardTerms:
    curiosity: float
    comfort: float
    play: float
    hold: float


def composite_reward(weights: RewardWeights, terms: RewardTerms) -> float:
    """R = w_cur r_curiosity + w_com r_comfort + w_play r_play + r_hold."""
    return (
        weights.curiosity * terms.curiosity
        + weights.comfort * terms.comfort
        + weights.play * terms.play
        + terms.hold
    )


# --------------------------------------------------------------------------- curiosity


class ICM(nn.Module):
    """Intrinsic curiosity module over the 15-dim brain observation and Discrete(5) skills.

    Small on purpose (a 32-dim feature space, 64-unit heads): it runs once per brain
    decision on CPU. ``forward_weight`` is Pathak's beta (loss = (1-beta) L_inv + beta L_fwd).
    """

    def __init__(self, obs_dim: int = OBS_DIM, num_actions: int = NUM_SKILLS,
                 feature_dim: int = 32, hidden: int = 64, eta: float = ICM_ETA,
                 forward_weight: float = 0.2, lr: float = 1e-3, seed: int = 0) -> None:
        super().__init__()
        generator_state = torch.random.get_rng_state()
        torch.manual_seed(seed)
        self.encoder = nn.Sequential(nn.Linear(obs_dim, hidden), nn.ELU(),
                                     nn.Linear(hidden, feature_dim))
        self.inverse_head = nn.Sequential(nn.Linear(2 * feature_dim, hidden), nn.ELU(),
                                          nn.Linear(hidden, num_actions))
        self.forward_head = nn.Sequential(nn.Linear(feature_dim + num_actions, hidden),
                                          nn.ELU(), nn.Linear(hidden, feature_dim))
        torch.random.set_rng_state(generator_state)
        self.num_actions = num_actions
        self.eta = eta
        self.forward_weight = forward_weight
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr)

    def _losses(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        phi, phi_next = self.encoder(obs), self.encoder(next_obs)
        one_hot = nn.functional.one_hot(action, self.num_actions).float()
        phi_pred = self.forward_head(torch.cat([phi, one_hot], dim=-1))
        # The forward loss must not move the encoder toward trivial (constant) features.
        forward_err = 0.5 * (phi_pred - phi_next.detach()).pow(2).sum(dim=-1)
        logits = self.inverse_head(torch.cat([phi, phi_next], dim=-1))
        inverse_loss = nn.functional.cross_entropy(logits, action)
        return forward_err, inverse_loss, logits

    @staticmethod
    def _tensors(obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray):
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32).reshape(-1, OBS_DIM))
        a = torch.as_tensor(np.asarray(action, dtype=np.int64).reshape(-1))
        n = torch.as_tensor(np.asarray(next_obs, dtype=np.float32).reshape(-1, OBS_DIM))
        return o, a, n

    def intrinsic_reward(self, obs: np.ndarray, action: np.ndarray | int,
                         next_obs: np.ndarray) -> np.ndarray:
        """r_curiosity = eta / 2 ||f(phi(s), a) - phi(s')||^2, one value per transition."""
        o, a, n = self._tensors(obs, action, next_obs)
        with torch.no_grad():
            forward_err, _, _ = self._losses(o, a, n)
        return (self.eta * forward_err).numpy()

    def loss(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray) -> torch.Tensor:
        o, a, n = self._tensors(obs, action, next_obs)
        forward_err, inverse_loss, _ = self._losses(o, a, n)
        return (1 - self.forward_weight) * inverse_loss + self.forward_weight * forward_err.mean()

    def update(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray) -> float:
        """One Adam step on a batch of transitions; returns the loss before the step."""
        loss = self.loss(obs, action, next_obs)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return float(loss.detach())


def r_curiosity(icm: ICM, obs: np.ndarray, action: int, next_obs: np.ndarray) -> float:
    """ICM forward-model error of one transition."""
    return float(icm.intrinsic_reward(obs, action, next_obs)[0])
