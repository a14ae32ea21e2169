"""The 6-dim mood latent: an Ornstein-Uhlenbeck process read out in [-1, 1].

Dims 0-2 (energy, alertness, sociability) bias the attractor's mode softmax (see
``attractor.MODE_MOOD_BIAS``); dims 3-5 become the reward weights sigmoid(2 m_i) of
curiosity, comfort and play.

The latent x follows dx = -(x - mu) / tau dt + s sqrt(2 / tau) dW, whose stationary law is
N(mu, s^2). It is advanced with the exact transition law

    x(t + dt) = mu + (x(t) - mu) e^{-dt/tau} + s sqrt(1 - e^{-2 dt/tau}) eps,  eps ~ N(0, I),

so one step of 4 s has the same distribution as 1000 physics steps of 4 ms: the node (which
steps at its own rate), the env (which steps once per decision) and a physics-rate loop
all see the same process. The published mood is clip(x, -1, 1); clipping is a read-out, so
it never distorts the dynamics (with the default s = 0.4 it is active 1.2 % of the time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from petcat_msgs_py.types import MOOD_LABELS, Mood

MOOD_DIM = len(MOOD_LABELS)
#: Mood dims that bias the mode softmax (energy, alertness, sociability).
MODE_DRIVE_DIMS = slice(0, 3)
#: Mood dims that weight curiosity, comfort and play.
REWARD_WEIGHT_DIMS = slice(3, 6)
#: Slope of the reward-weight sigmoid: w_i = sigmoid(REWARD_WEIGHT_GAIN * m_i).
REWARD_WEIGHT_GAIN = 2.0


@dataclass(frozen=True)
class MoodParams:
    """Parameters of the mood process (scalars apply to all six dims, or give six values).

    Defaults: a drift time constant of 60 s, several times the 8 s minimum mode dwell, so a
    mood outlasts a few modes ("slow-drifting personality") yet changes within a 10-minute
    rollout; a stationary std of 0.4 so moods span most of [-1, 1]; mean 0; start at 0.
    """

    time_constant: float | tuple[float, ...] = 60.0
    """relaxation time tau of the OU process, seconds (> 0)"""
    stationary_std: float | tuple[float, ...] = 0.4
    """standard deviation s of the stationary law (>= 0); the noise scale"""
    mean: float | tuple[float, ...] = 0.0
    """long-run mean mu, in [-1, 1]"""
    initial: float | tuple[float, ...] | None = 0.0
    """initial latent state; None draws it from the stationary law N(mu, s^2)"""

    def vectors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = _dims(self.time_constant, "time_constant")
        std = _dims(self.stationary_std, "stationary_std")
        mean = _dims(self.mean, "mean")
        if np.any(tau <= 0):
            raise ValueError(f"mood time_constant must be > 0 s, got {tau.tolist()}")
        if np.any(std < 0):
            raise ValueError(f"mood stationary_std must be >= 0, got {std.tolist()}")
        if np.any(np.abs(mean) > 1):
            raise ValueError(f"mood mean must lie in [-1, 1], got {mean.tolist()}")
        return tau, std, mean


def _dims(value: float | tuple[float, ...], what: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (MOOD_DIM,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"mood {what} must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class RewardWeights:
    """Mood-derived weights of the composite reward."""

    curiosity: float
    comfort: float
    play: float


def reward_weights_of(mood_values: np.ndarray) -> RewardWeights:
    """sigmoid(2 m_i) of mood dims 3-5; all 0.5 when the mood is zero (equal weighting)."""
    m = np.asarray(mood_values, dtype=np.float64)[REWARD_WEIGHT_DIMS]
    w = 1.0 / (1.0 + np.exp(-REWARD_WEIGHT_GAIN * m))
    return RewardWeights(curiosity=float(w[0]), comfort=float(w[1]), play=float(w[2]))


#: Latent mood shift of one touch at intensity 1 and touch_response 1 (energy, alertness,
#: sociability, curiosity, comfort, play): petting calms a cat and makes it sociable.
TOUCH_MOOD = np.array([-0.3, -0.3, 0.8, 0.0, 0.6, 0.0])


class MoodProcess:
    """Seeded mood latent. ``enabled=False`` holds the mood at exactly zero (ablation)."""

    def __init__(
        self,
        params: MoodParams | None = None,
        rng: np.random.Generator | int | None = 0,
        enabled: bool = True,
    ) -> None:
        self.params = params or MoodParams()
        self._tau, self._std, self._mean = self.params.vectors()
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.enabled = enabled
        self.offset = np.zeros(MOOD_DIM)
        """added to the latent in the read-out (the drives', ``petcat_brain.drives``)"""
        self.reset()

    def reset(self, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """Return to the initial state (optionally with a new random stream)."""
        if rng is not None:
            self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        if not self.enabled:
            self._x = np.zeros(MOOD_DIM)
        elif self.params.initial is None:
            self._x = self._mean + self._std * self._rng.standard_normal(MOOD_DIM)
        else:
            self._x = _dims(self.params.initial, "initial")
        return self.values

    def step(self, dt: float) -> np.ndarray:
        """Advance by ``dt`` seconds with the exact OU transition; returns the new mood."""
        dt = float(dt)
        if not np.isfinite(dt) or dt < 0:
            raise ValueError(f"mood step dt must be a finite number >= 0, got {dt!r}")
        if not self.enabled or dt == 0.0:
            return self.values
        decay = np.exp(-dt / self._tau)
        noise = self._std * np.sqrt(-np.expm1(-2.0 * dt / self._tau))
        self._x = self._mean + (self._x - self._mean) * decay
        self._x = self._x + noise * self._rng.standard_normal(MOOD_DIM)
        return self.values

    def nudge(self, delta: np.ndarray) -> np.ndarray:
        """Shift the latent state by ``delta`` (an event such as a touch); the process then
        relaxes back towards its mean at its own time constant."""
        if self.enabled:
            self._x = self._x + np.asarray(delta, dtype=np.float64)
        return self.values

    @property
    def latent(self) -> np.ndarray:
        """The unclipped OU state (for tests and diagnostics)."""
        return self._x.copy()

    @property
    def values(self) -> np.ndarray:
        """The mood m in [-1, 1]^6 (the latent plus the drives' offset; zero when held)."""
        if not self.enabled:
            return np.clip(self._x, -1.0, 1.0)
        return np.clip(self._x + self.offset, -1.0, 1.0)

    @property
    def mood(self) -> Mood:
        return Mood(self.values)

    def mode_drive(self) -> np.ndarray:
        """Mood dims 0-2 (energy, alertness, sociability) that bias the mode softmax."""
        return self.values[MODE_DRIVE_DIMS]

    def reward_weights(self) -> RewardWeights:
        return reward_weights_of(self.values)
