"""Acrobot with the paper's continuous reward (gymnasium's dynamics, no termination).

Observation (gymnasium): [cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2]; actions {0, 1, 2} are the
torques {−1, 0, 1}; start state uniform in [−0.1, 0.1]^4 (gymnasium's reset).
"""
from __future__ import annotations

import torch


def reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """Height of the tip over the hanging position, r = 2 − cos θ1 − cos(θ1 + θ2) ∈ [0, 4].

    Computed on ``next_obs`` (the state the action led to), batched over leading dims,
    with cos(θ1 + θ2) = cos θ1 cos θ2 − sin θ1 sin θ2.
    """
    c1, s1, c2, s2 = next_obs[..., 0], next_obs[..., 1], next_obs[..., 2], next_obs[..., 3]
    return 2.0 - c1 - (c1 * c2 - s1 * s2)
