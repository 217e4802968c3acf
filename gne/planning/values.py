"""The score of a rollout: TOTALREWARD, or BOOTSTRAP with the guide's value (paper Fig. 5)."""
from __future__ import annotations

from dataclasses import dataclass

import torch

from gne.bricks import VALUES, Score
from gne.config import GuideConfig, ValueConfig


def total_reward(rewards: torch.Tensor) -> torch.Tensor:
    """TOTALREWARD: V^(i) = Σ_{t=1..L} r_t^(i) = L·R(𝒯^(i)); rewards [n, L] -> [n]."""
    return rewards.sum(-1)


def bootstrap_value(rewards: torch.Tensor, last_value: torch.Tensor, alpha: float) -> torch.Tensor:
    """BOOTSTRAP(V, α): V^(i) = Σ_t r_t^(i) + α·V(s_L^(i)); rewards [n, L], last_value [n]."""
    return rewards.sum(-1) + alpha * last_value


@dataclass
class TotalConfig(ValueConfig):
    kind: str = "total"


@VALUES.register(TotalConfig, name="total")
class TotalReward(Score):
    NEEDS_GUIDE = False

    def __init__(self, cfg: TotalConfig, guide=None):
        pass

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor) -> torch.Tensor:
        return total_reward(rewards)


@dataclass
class BootstrapConfig(ValueConfig):
    kind: str = "bootstrap"
    alpha: float = 1.0  # weight of V(s_L)

    def adjust(self, guide: GuideConfig) -> None:
        # V is the guide's own value, so its discount is the guide's training discount
        # (a bootstrap_gamma out of range is refused by the guide's check, which runs next)
        if guide.bootstrap_gamma is not None:
            guide.gamma = guide.bootstrap_gamma


@VALUES.register(BootstrapConfig, name="bootstrap")
class Bootstrap(Score):
    NEEDS_GUIDE = True

    def __init__(self, cfg: BootstrapConfig, guide):
        self.value, self.alpha = guide.value, cfg.alpha

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor) -> torch.Tensor:
        return bootstrap_value(rewards, self.value(last_obs), self.alpha)
