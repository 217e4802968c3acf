"""TRAJOPT (paper Fig. 5): n rollouts of horizon L from s, one shooting policy per rollout.

All n rollouts advance together: each of the L steps is one batched policy call, one batched
model step and one batched reward; nothing loops over rollouts.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import torch

# (obs [n, d_s]) -> actions [n] or [n, d_a]; row i is the shooting policy ρ_i
ShootingPolicies = Callable[[torch.Tensor], torch.Tensor]
Step = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
Reward = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
ValueFn = Callable[[torch.Tensor], torch.Tensor]


def total_reward(rewards: torch.Tensor) -> torch.Tensor:
    """TOTALREWARD: V^(i) = Σ_{t=1..L} r_t^(i) = L·R(𝒯^(i)); rewards [n, L] -> [n]."""
    return rewards.sum(-1)


def bootstrap_value(rewards: torch.Tensor, last_value: torch.Tensor, alpha: float) -> torch.Tensor:
    """BOOTSTRAP(V, α): V^(i) = Σ_t r_t^(i) + α·V(s_L^(i)); rewards [n, L], last_value [n]."""
    return rewards.sum(-1) + alpha * last_value


@dataclass
class Plan:
    action: torch.Tensor  # a_1* of the best rollout
    best: int  # i*, the index of the best rollout (which temperature / ε won)
    values: torch.Tensor  # [n] value of every rollout


@torch.inference_mode()
def trajopt(s: torch.Tensor, step: Step, reward: Reward, policies: ShootingPolicies, n: int,
            L: int, value: Optional[ValueFn] = None, alpha: float = 1.0) -> Plan:
    """Random shooting from state ``s`` [d_s]: returns the first action of the best rollout.

    ``value`` None scores rollouts by TOTALREWARD; otherwise by BOOTSTRAP with α = ``alpha``.
    Ties go to the lowest index (torch.argmax).
    """
    obs = s.reshape(1, -1).expand(n, -1)
    rewards = torch.empty(n, L)
    first = None
    for t in range(L):
        act = policies(obs)
        nxt = step(obs, act)
        rewards[:, t] = reward(obs, act, nxt)
        if first is None:
            first = act
        obs = nxt
    scores = total_reward(rewards) if value is None else bootstrap_value(rewards, value(obs), alpha)
    best = int(torch.argmax(scores))
    return Plan(action=first[best], best=best, values=scores)
