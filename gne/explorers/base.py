"""Explorer interface and π0, the uniform random policy (with it TRAJOPT is RSACTOR)."""
from __future__ import annotations

from typing import Optional

import gymnasium as gym
import numpy as np
import torch

from gne.config import ExplorerConfig


class RandomExplorer:
    """π0 for every rollout: uniform over the discrete actions or the action box."""

    params: Optional[np.ndarray] = None  # no per-row temperature / ε to record

    def __init__(self, action_space: gym.Space):
        self.space = action_space
        if isinstance(action_space, gym.spaces.Discrete):
            self.n_actions: Optional[int] = int(action_space.n)
        else:
            self.n_actions = None
            self.low = torch.as_tensor(action_space.low, dtype=torch.float32)
            self.high = torch.as_tensor(action_space.high, dtype=torch.float32)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        n = obs.shape[0]
        if self.n_actions is not None:
            return torch.randint(self.n_actions, (n,))
        return self.low + (self.high - self.low) * torch.rand(n, *self.low.shape)


def make_explorer(cfg: ExplorerConfig, action_space: gym.Space, n: int, guide=None):
    """Build the explorer named by ``explorer.kind`` for n rollouts."""
    if cfg.kind == "random":
        return RandomExplorer(action_space)
    if not isinstance(action_space, gym.spaces.Discrete):
        raise ValueError(f"explorer={cfg.kind!r} is implemented for discrete actions only")
    if cfg.kind == "heating":
        from gne.explorers.heating import HeatingExplorer, temperatures

        temps = temperatures(n, cfg.schedule, cfg.t_min, cfg.t_max, cfg.knee, cfg.t_knee)
        return HeatingExplorer(guide, temps)
    if cfg.kind == "epsgreedy":
        from gne.explorers.epsgreedy import EpsGreedyExplorer, eps_for

        return EpsGreedyExplorer(guide, eps_for(n, cfg.eps, cfg.epsilon), int(action_space.n))
    raise ValueError(f"explorer={cfg.kind!r} has no shooting policies (valid: random, heating, epsgreedy)")
