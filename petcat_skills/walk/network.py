"""The project's walk policy: a command map in front of a gait MLP.

``WalkPolicy`` maps the shared observation [B, 48] (proprioception, last action, target
command) to actions [B, 12] in [-1, 1]:

    c', alpha = CommandMap(target, measured velocity)  (command_map.py)
    x = [proprioception, last_action / alpha, c']     (the gait network's own coordinates)
    action = alpha * clamp(MLP((x - mean) / std), -1, 1)

The MLP is distilled from the teacher in the teacher's coordinates (where it is a smooth
function), so the map can drive it slower than the teacher ever walked. The whole thing is
one TorchScript module (what gets exported).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from petcat_skills.observation import PROPRIO_SIZE
from petcat_skills.walk.command_map import LAST_ACTION, MEASURED_VELOCITY, CommandMap

OBS_SIZE = PROPRIO_SIZE + 3
ACTION_SIZE = 12
HIDDEN = (256, 128)


def mlp(sizes: tuple[int, ...], activation: type[nn.Module] = nn.ELU) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class WalkPolicy(nn.Module):
    def __init__(self, command_map: CommandMap, hidden: tuple[int, ...] = HIDDEN) -> None:
        super().__init__()
        self.command_map = command_map
        self.register_buffer("obs_mean", torch.zeros(OBS_SIZE))
        self.register_buffer("obs_std", torch.ones(OBS_SIZE))
        self.net = mlp((OBS_SIZE, *hidden, ACTION_SIZE))
        self.last_start: int = LAST_ACTION.start
        #: the last action ends where the command begins
        self.last_stop: int = LAST_ACTION.stop
        self.register_buffer("measured", torch.tensor(MEASURED_VELOCITY, dtype=torch.long))

    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.obs_mean.copy_(mean)
        self.obs_std.copy_(torch.clamp(std, min=1e-2))

    def gait_inputs(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(gait-network observation, alpha) of shared observations."""
        command, alpha = self.command_map(obs[:, self.last_stop:],
                                          obs.index_select(1, self.measured))
        x = torch.cat([obs[:, :self.last_start], obs[:, self.last_start:self.last_stop] / alpha,
                       command], dim=1)
        return x, alpha

    def gait_mean(self, x: torch.Tensor) -> torch.Tensor:
        """Unclamped gait-network action for gait-network observations."""
        return self.net((x - self.obs_mean) / self.obs_std)

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """alpha * unclamped gait action (what the PPO fine-tune's Gaussian is centred on)."""
        x, alpha = self.gait_inputs(obs)
        return alpha * self.gait_mean(x)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x, alpha = self.gait_inputs(obs)
        return alpha * torch.clamp(self.gait_mean(x), -1.0, 1.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One observation (numpy) -> action, for rollouts."""
        with torch.no_grad():
            return self(torch.from_numpy(np.asarray(obs, dtype=np.float32))[None])[0].numpy(
            ).astype(np.float64)

    def gait(self, x: np.ndarray) -> np.ndarray:
        """The gait network alone, in its own coordinates (for calibrating the map on it)."""
        with torch.no_grad():
            out = self.gait_mean(torch.from_numpy(np.asarray(x, dtype=np.float32))[None])
        return torch.clamp(out, -1.0, 1.0)[0].numpy().astype(np.float64)
