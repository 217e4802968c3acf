"""π0, the uniform random policy — the one place it is written — and the explorers that
use it alone: ``random`` (π0 in every rollout: with it TRAJOPT is RSACTOR); ``none`` (no
shooting policies) is the option that selects ``actor=greedy``."""
from __future__ import annotations

from typing import Optional, cast

import gymnasium as gym
import torch

from gne.bricks import EXPLORERS, Explorer, Policy
from gne.config import ConfigError
from gne.schemas.explorer import NoExplorerConfig, RandomConfig


class Pi0:
    """π0: uniform over the discrete actions or the action box.

    ``pi0(obs)`` draws one action per row of obs [n, d_s] from torch's RNG (the planner's
    rollouts); ``pi0.on_system(seed)`` is the same policy on the real system, drawn by the
    action space's own seeded sampler (episode 0 of every run).
    """

    def __init__(self, action_space: gym.Space):
        self.space = action_space
        if isinstance(action_space, gym.spaces.Discrete):
            self.n_actions: Optional[int] = int(action_space.n)
        else:
            self.n_actions = None
            box = cast(gym.spaces.Box, action_space)  # not Discrete: a Box (low/high)
            self.low = torch.as_tensor(box.low, dtype=torch.float32)
            self.high = torch.as_tensor(box.high, dtype=torch.float32)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        n, dev = obs.shape[0], obs.device
        if self.n_actions is not None:
            return torch.randint(self.n_actions, (n,), device=dev)
        if self.low.device != dev:  # once: the bounds follow the rollouts' device
            self.low, self.high = self.low.to(dev), self.high.to(dev)
        low, high = self.low, self.high
        return low + (high - low) * torch.rand(n, *low.shape, device=dev)

    def on_system(self, seed: int) -> Policy:
        self.space.seed(seed)
        return lambda s: (self.space.sample(), {})


@EXPLORERS.register(RandomConfig)
class RandomExplorer(Pi0, Explorer):
    """π0 for every rollout (no per-row parameter to record, no name part)."""

    def __init__(self, cfg: RandomConfig, action_space: gym.Space, n: int, guide=None):
        super().__init__(action_space)


@EXPLORERS.register(NoExplorerConfig)
class NoExplorer(Explorer):
    """A null brick (its schema's ``NULL``): the planning actor refuses it before any work, so it
    is never built."""

    def __init__(self, cfg: NoExplorerConfig, *args, **kwargs):
        raise ConfigError("explorer=none has no shooting policies: set explorer=random, heating or epsgreedy")
