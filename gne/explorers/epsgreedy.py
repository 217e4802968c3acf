"""EPSGREEDYEXPLORE (paper Fig. 7): row i plays the greedy guide, or π0 with probability ε_i."""
from __future__ import annotations

import numpy as np
import torch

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


class EpsGreedyExplorer:
    def __init__(self, guide, eps: np.ndarray, n_actions: int):
        self.guide, self.n_actions = guide, n_actions
        self.params = np.asarray(eps, dtype=np.float64)  # recorded: which ε won
        self.eps = torch.as_tensor(self.params, dtype=torch.float32)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        greedy = self.guide.act(obs)
        random = torch.randint(self.n_actions, greedy.shape)
        return torch.where(torch.rand(greedy.shape) < self.eps, random, greedy)
