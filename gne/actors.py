"""ACTOR (paper Fig. 4): builds the policy deployed on the real system for the next episode.

``PlanningActor`` runs the planner over the explorer's shooting policies: RSACTOR when the
explorer is π0, GUIDE&EXPLOREACTOR when a guide is trained and decorated by an explorer.
``GreedyGuideActor`` deploys the guide alone (MBPO(guide)). Which one, which guide and which
score follow from the bricks' own declarations (``PLANS``, ``NEEDS_GUIDE``), never from
their kind.
"""
from __future__ import annotations

import numpy as np
import torch

from gne.bricks import EXPLORERS, GUIDES, PLANNERS, VALUES, Policy
from gne.config import Config
from gne.systems import System


def needs_guide(cfg: Config) -> bool:
    return EXPLORERS.get(cfg.explorer).NEEDS_GUIDE or VALUES.get(cfg.value).NEEDS_GUIDE


def plans(cfg: Config) -> bool:
    return EXPLORERS.get(cfg.explorer).PLANS


def used_groups(cfg: Config) -> list[str]:
    """The config groups whose knobs can change what the actor does."""
    groups = ["explorer"]
    if plans(cfg):
        groups += ["planner", "value"]
    if needs_guide(cfg):
        groups.append("guide")
    return groups


def agent_name(cfg: Config) -> str:
    """The paper-style name of the actor a config runs (tag ``gne.agent``); each brick
    names its own part."""
    guide = GUIDES.get(cfg.guide).NAME if needs_guide(cfg) else None
    if not plans(cfg):
        return f"MBPO({guide})"
    label = EXPLORERS.get(cfg.explorer).label(cfg.explorer)
    return PLANNERS.get(cfg.planner).agent_name(cfg.planner, cfg.budget.n, cfg.budget.L, label, guide)


def _to_system(a: torch.Tensor, system: System):
    a_np = a.cpu().numpy()
    return int(a_np) if system.discrete else a_np


class GuideActor:
    """What both actors share: the guide (if any), trained on the newest model each episode."""

    def __init__(self, cfg: Config, system: System, device: torch.device | str = "cpu"):
        self.cfg, self.system, self.device = cfg, system, torch.device(device)
        self.name = agent_name(cfg)
        self.guide = (GUIDES.make(cfg.guide, system, seed=cfg.seed, device=device)
                      if needs_guide(cfg) else None)

    def _obs(self, s: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(s).to(self.device)

    def _learn(self, model, traces) -> dict[str, float]:
        return self.guide.learn(model, traces) if self.guide is not None else {}

    def state_dict(self) -> dict:
        return {"guide": self.guide.state_dict() if self.guide is not None else None}

    def load_state_dict(self, state: dict) -> None:
        if self.guide is not None and state.get("guide") is not None:
            self.guide.load_state_dict(state["guide"])


class GreedyGuideActor(GuideActor):
    """MBPO(guide): the greedy guide on the real system, no planning."""

    def update(self, model, traces) -> tuple[Policy, dict[str, float]]:
        stats = self._learn(model, traces)
        return self.policy(model), stats

    def policy(self, model) -> Policy:
        """The real-system policy with the guide as it is now (``model`` is not read)."""
        guide, system, obs = self.guide, self.system, self._obs
        assert guide is not None, "MBPO(guide) needs a guide"
        return lambda s: _to_system(guide.act(obs(s).reshape(1, -1))[0], system)


class PlanningActor(GuideActor):
    """TRAJOPT over n shooting policies from the explorer; optional guide and bootstrap."""

    def __init__(self, cfg: Config, system: System, device: torch.device | str = "cpu"):
        super().__init__(cfg, system, device)
        self.score = VALUES.make(cfg.value, guide=self.guide)

    def update(self, model, traces) -> tuple[Policy, dict[str, float]]:
        """Train/continue the guide on the newest model, then return the real-system policy."""
        stats = self._learn(model, traces)
        return self.policy(model), stats

    def policy(self, model) -> Policy:
        """The real-system policy: plan on ``model`` with the guide as it is now."""
        b, system, cfg = self.cfg.budget, self.system, self.cfg
        explorer = EXPLORERS.make(cfg.explorer, system.env.action_space, b.n, self.guide)
        planner = PLANNERS.make(cfg.planner, b.n, b.L, explorer, system.env.action_space)
        score, reward, obs = self.score, system.reward, self._obs

        def policy(s: np.ndarray):
            plan = planner.plan(obs(s), model.step, reward, score)
            return _to_system(plan.action, system), plan.info

        return policy


def make_actor(cfg: Config, system: System, device: torch.device | str = "cpu") -> GuideActor:
    """The actor of a config, with its guide built (and checked against the system)."""
    return (PlanningActor if plans(cfg) else GreedyGuideActor)(cfg, system, device)


__all__ = ["GreedyGuideActor", "PlanningActor", "agent_name", "make_actor", "needs_guide",
           "plans", "used_groups"]
