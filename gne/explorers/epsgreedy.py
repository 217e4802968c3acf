"""EPSGREEDYEXPLORE (paper Fig. 7): row i plays the greedy guide, or π0 with probability ε_i.

Discrete or continuous: the greedy action is argmax_a Q or μ(s), the random one π0's.
"""
from __future__ import annotations

from typing import Optional

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import EXPLORERS, Explorer
from gne.explorers.random import Pi0
from gne.schemas.explorer import EpsGreedyConfig

# the paper's n = 100 list: {0.001, 0.01, 0.02, ..., 0.99}
PAPER_EPS = np.r_[0.001, np.round(np.arange(1, 100) / 100, 2)]


def eps_for(n: int, eps=None, epsilon=None) -> np.ndarray:
    """n values of ε: a fixed ``epsilon`` for all rows, else the list (default the paper's),
    linearly interpolated onto n rows when its length is not n."""
    if epsilon is not None:
        return np.full(n, float(epsilon))
    base = np.asarray(PAPER_EPS if eps is None else eps, dtype=np.float64)
    if len(base) == n:
        return base
    return np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(base)), np.sort(base))


@EXPLORERS.register(EpsGreedyConfig)
class EpsGreedyExplorer(Explorer):
    SMOKE = ("explorer.epsilon=0.4",)  # the multi-ε row runs in the test of defaults

    def __init__(self, cfg: EpsGreedyConfig, action_space: gym.Space, n: int, guide):
        self.guide, self.pi0 = guide, Pi0(action_space)
        self.params = eps_for(n, cfg.eps, cfg.epsilon)  # recorded: which ε won
        self.eps = torch.as_tensor(self.params, dtype=torch.float32)

    @classmethod
    def label(cls, cfg: EpsGreedyConfig) -> Optional[str]:
        fixed = f"(ε={cfg.epsilon:g})" if cfg.epsilon is not None else ""
        return f"EpsGreedyExplore{fixed}"

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        greedy = self.guide.act(obs)
        random = self.pi0(obs)
        if self.eps.device != obs.device:  # once, not a copy per rollout step
            self.eps = self.eps.to(obs.device)
        explore = torch.rand(greedy.shape[0], device=obs.device) < self.eps
        if greedy.dim() > 1:  # continuous: one draw per row, not per action dimension
            explore = explore.unsqueeze(-1)
        return torch.where(explore, random, greedy)
