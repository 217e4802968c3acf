"""The score of a rollout: TOTALREWARD, or BOOTSTRAP with the guide's value (paper Fig. 5).

Either takes ``kappa`` (κ): the score plus κ·Σ_t u_t, u_t the model's per-step disagreement
along the rollout (an ensemble's, gne/models/ensemble.py): κ > 0 is optimistic (it seeks what
the model does not know yet: exploration), κ < 0 pessimistic (it avoids it: robustness).
κ = 0, the default, is the paper's score; a model without members disagrees nowhere (u = 0).
BOOTSTRAP's ``kappa_v`` (κ_V) is the same idea for the guide's value: V(s_L) = max_a [Q(s_L, a)
+ κ_V·σ_Q(s_L, a)], σ_Q the spread of its bootstrapped Q heads (``guide.q_heads``,
gne/guides/heads.py): κ_V > 0 steers towards the end states whose value the guide is unsure of.
"""
from __future__ import annotations

from functools import partial
from typing import Callable, Optional

import torch

from gne.bricks import VALUES, Score
from gne.config import require
from gne.schemas.value import BootstrapConfig, TotalConfig


def total_reward(rewards: torch.Tensor) -> torch.Tensor:
    """TOTALREWARD: V^(i) = Σ_{t=1..L} r_t^(i) = L·R(𝒯^(i)); rewards [n, L] -> [n]."""
    return rewards.sum(-1)


def bootstrap_value(rewards: torch.Tensor, last_value: torch.Tensor, alpha: float) -> torch.Tensor:
    """BOOTSTRAP(V, α): V^(i) = Σ_t r_t^(i) + α·V(s_L^(i)); rewards [n, L], last_value [n]."""
    return rewards.sum(-1) + alpha * last_value


def with_spread(values: torch.Tensor, spread: Optional[torch.Tensor], kappa: float) -> torch.Tensor:
    """values [n] + κ·Σ_t spread [n, L] (spread None: a model without members, nothing added)."""
    return values if spread is None or not kappa else values + kappa * spread.sum(-1)


class ScoreFunction(Score):
    """A plain function ``(rewards [n, L], last_obs [n, d_s]) -> [n]`` as a :class:`Score`
    that reads no disagreement (scripts and tests score rollouts with one)."""

    def __init__(self, fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]):
        self.fn = fn

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        return self.fn(rewards, last_obs)


@VALUES.register(TotalConfig)
class TotalReward(Score):
    """TOTALREWARD: Σ_t r_t (+ κ·Σ_t u_t)."""

    def __init__(self, cfg: TotalConfig, guide=None):
        self.kappa = cfg.kappa
        self.wants_spread = bool(cfg.kappa)

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        return with_spread(total_reward(rewards), spread, self.kappa)


@VALUES.register(BootstrapConfig)
class Bootstrap(Score):
    """BOOTSTRAP: Σ_t r_t + α·V(s_L) with the guide's V (+ κ·Σ_t u_t)."""

    def __init__(self, cfg: BootstrapConfig, guide):
        self.value, self.alpha, self.kappa = guide.value, cfg.alpha, cfg.kappa
        self.wants_spread = bool(cfg.kappa)
        if cfg.kappa_v:
            # a guide without σ_Q would make κ_V silently nothing
            require(guide.uncertain(), f"value.kappa_v={cfg.kappa_v} weighs the guide's value uncertainty: "
                                       "it needs guide=dqn with guide.q_heads >= 2")
            self.value = partial(guide.optimistic_value, kappa=cfg.kappa_v)

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        return with_spread(bootstrap_value(rewards, self.value(last_obs), self.alpha), spread, self.kappa)
