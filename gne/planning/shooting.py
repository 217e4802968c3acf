"""TRAJOPT (paper Fig. 5) by random shooting: n rollouts of horizon L from s, one shooting
policy per rollout (the explorer's rows).

All n rollouts advance together: each of the L steps is one batched policy call, one batched
model step and one batched reward; nothing loops over rollouts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Optional

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import PLANNERS, Explorer, Plan, Planner, Reward, Score, Step
from gne.config import PlannerConfig

# (obs [n, d_s]) -> actions [n] or [n, d_a]; row i is the shooting policy ρ_i
ShootingPolicies = Callable[[torch.Tensor], torch.Tensor]


class Shot(NamedTuple):
    """What TRAJOPT saw: enough for a planner variant to aggregate rather than take the best."""

    action: torch.Tensor  # a_1 of the best rollout
    best: int  # i*, the index of the best rollout (which temperature / ε won)
    values: torch.Tensor  # [n] score of every rollout
    first: torch.Tensor  # [n, ...] the first action of every rollout


@torch.inference_mode()
def trajopt(s: torch.Tensor, step: Step, reward: Reward, policies: ShootingPolicies, n: int,
            L: int, score: Score) -> Shot:
    """Random shooting from state ``s`` [d_s]: the first action of the best-scored rollout.

    Ties go to the lowest index (torch.argmax); a non-finite best score (a diverged model or
    guide) raises FloatingPointError rather than acting on it.
    """
    obs = s.reshape(1, -1).expand(n, -1)
    rewards = torch.empty(n, L, device=obs.device)
    first: Optional[torch.Tensor] = None
    for t in range(L):
        act = policies(obs)
        nxt = step(obs, act)
        rewards[:, t] = reward(obs, act, nxt)
        if first is None:
            first = act
        obs = nxt
    values = score(rewards, obs)
    best = int(torch.argmax(values))  # a NaN score wins the argmax: one check catches any
    if not math.isfinite(float(values[best])):
        raise FloatingPointError(f"rollout score {float(values[best])} in TRAJOPT: the model, the "
                                 "guide or the reward produced a non-finite value")
    assert first is not None, "trajopt needs L >= 1"
    return Shot(first[best], best, values, first)


@dataclass
class RSConfig(PlannerConfig):
    kind: str = "rs"


@PLANNERS.register(RSConfig, name="rs")
class RandomShooting(Planner):
    """TRAJOPT over the explorer's n shooting policies; records which row won."""

    def __init__(self, cfg: RSConfig, n: int, L: int, explorer: Explorer, action_space: gym.Space):
        self.n, self.L, self.explorer = n, L, explorer
        self.params: Optional[np.ndarray] = explorer.params

    @classmethod
    def agent_name(cls, cfg: RSConfig, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        if explorer_label is None:  # π0 in every rollout
            return f"RSActor(n={n},L={L})"
        return f"{guide_name}(n={n},L={L})-{explorer_label}"

    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score) -> Plan:
        shot = trajopt(s, step, reward, self.explorer, self.n, self.L, score)
        info: dict[str, float] = {"winner": shot.best}
        if self.params is not None:
            info["winner_param"] = float(self.params[shot.best])
        return Plan(shot.action, info)
