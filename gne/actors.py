"""ACTOR (paper Fig. 4): builds the policy deployed on the real system for the next episode.

The actor is chosen by the config group ``actor``: ``planning`` runs the planner over the
explorer's shooting policies (RSACTOR when the explorer is π0, GUIDE&EXPLOREACTOR when a
guide is trained and decorated by an explorer); ``greedy`` deploys the guide alone
(MBPO(guide)). Whether a guide is built follows from the bricks' own declarations
(``NEEDS_GUIDE``), never from their kind.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import torch

from gne.bricks import ACTORS, EXPLORERS, GUIDES, PLANNERS, VALUES, Actor, Guide, Model, Policy
from gne.config import ActorConfig, Config
from gne.errors import ConfigError
from gne.systems import System


@dataclass
class PlanningConfig(ActorConfig):
    kind: str = "planning"


@dataclass
class GreedyConfig(ActorConfig):
    kind: str = "greedy"


def _to_system(a: torch.Tensor, system: System):
    a_np = a.cpu().numpy()
    return int(a_np) if system.discrete else a_np


class GuideActor(Actor):
    """What both actors share: the guide (if any), trained on the newest model each episode,
    then :meth:`policy` for the next live test."""

    @classmethod
    def needs_guide(cls, cfg: Config) -> bool:
        """Whether this actor, with ``cfg``'s bricks, trains a guide."""
        raise NotImplementedError

    def __init__(self, cfg: Config, system: System, device: torch.device | str = "cpu"):
        self.cfg, self.system, self.device = cfg, system, torch.device(device)
        self.name = self.agent_name(cfg)
        self.guide: Optional[Guide] = None
        if self.needs_guide(cfg):
            if not GUIDES.implemented(cfg.guide):
                raise ConfigError(f"actor={cfg.actor.kind} with explorer={cfg.explorer.kind} and "
                                  f"value={cfg.value.kind} needs a guide, and guide={cfg.guide.kind}: "
                                  "set guide=dqn (discrete actions) or guide=sac (continuous)")
            self.guide = GUIDES.make(cfg.guide, system, seed=cfg.seed, device=device)

    def _obs(self, s: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(s).to(self.device)

    def update(self, model: Model, traces: list) -> tuple[Policy, dict[str, float]]:
        """Train/continue the guide on the newest model, then return the real-system policy."""
        stats = self.guide.learn(model, traces) if self.guide is not None else {}
        return self.policy(model), stats

    def policy(self, model: Model) -> Policy:
        """The real-system policy with the guide as it is now."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        return {"guide": self.guide.state_dict() if self.guide is not None else None}

    def load_state_dict(self, state: dict) -> None:
        if self.guide is not None and state.get("guide") is not None:
            self.guide.load_state_dict(state["guide"])


@ACTORS.register(GreedyConfig, name="greedy")
class GreedyGuideActor(GuideActor):
    """MBPO(guide): the greedy guide on the real system, no planning."""

    @classmethod
    def needs_guide(cls, cfg: Config) -> bool:
        return True

    @classmethod
    def agent_name(cls, cfg: Config) -> str:
        return f"MBPO({GUIDES.get(cfg.guide).NAME})" if GUIDES.implemented(cfg.guide) else "MBPO(none)"

    @classmethod
    def uses(cls, cfg: Config) -> dict[str, Any]:
        # no explorer (the hash keeps ``explorer.kind: none``, the option MBPO was first run
        # as, so stored runs stay theirs) and no rollouts: n and L change nothing
        return {"explorer": {"kind": "none"}, "guide": cfg.guide,
                "budget": {"N": cfg.budget.N, "T": cfg.budget.T}}

    def policy(self, model: Model) -> Policy:
        guide, system, obs = self.guide, self.system, self._obs
        assert guide is not None, "MBPO(guide) needs a guide"
        return lambda s: (_to_system(guide.act(obs(s).reshape(1, -1))[0], system), {})


@ACTORS.register(PlanningConfig, name="planning")
class PlanningActor(GuideActor):
    """TRAJOPT over n shooting policies from the explorer; optional guide and bootstrap."""

    @classmethod
    def needs_guide(cls, cfg: Config) -> bool:
        return EXPLORERS.get(cfg.explorer).NEEDS_GUIDE or VALUES.get(cfg.value).NEEDS_GUIDE

    @classmethod
    def agent_name(cls, cfg: Config) -> str:
        guide = GUIDES.get(cfg.guide).NAME if cls.needs_guide(cfg) and GUIDES.implemented(cfg.guide) else None
        label = EXPLORERS.get(cfg.explorer).label(cfg.explorer)
        return PLANNERS.get(cfg.planner).agent_name(cfg.planner, cfg.budget.n, cfg.budget.L, label, guide)

    @classmethod
    def uses(cls, cfg: Config) -> dict[str, Any]:
        used: dict[str, Any] = {"explorer": cfg.explorer, "planner": cfg.planner, "value": cfg.value,
                                "budget": cfg.budget}
        if cls.needs_guide(cfg):
            used["guide"] = cfg.guide
        return used

    def __init__(self, cfg: Config, system: System, device: torch.device | str = "cpu"):
        super().__init__(cfg, system, device)
        self.score = VALUES.make(cfg.value, guide=self.guide)

    def policy(self, model: Model) -> Policy:
        """The real-system policy: plan on ``model`` with the guide as it is now."""
        b, system, cfg = self.cfg.budget, self.system, self.cfg
        explorer = EXPLORERS.make(cfg.explorer, system.env.action_space, b.n, self.guide)
        planner = PLANNERS.make(cfg.planner, b.n, b.L, explorer, system.env.action_space)
        score, reward, obs = self.score, system.reward, self._obs

        def policy(s: np.ndarray):
            plan = planner.plan(obs(s), model.step, reward, score, spread=model.disagreement)
            return _to_system(plan.action, system), plan.info

        return policy


def make_actor(cfg: Config, system: System, device: torch.device | str = "cpu") -> GuideActor:
    """The actor of a config (group ``actor``), with its guide built and checked against the system."""
    return ACTORS.get(cfg.actor)(cfg, system, device)


def agent_name(cfg: Config) -> str:
    """The paper-style name of the actor a config runs (tag ``gne.agent``)."""
    return ACTORS.get(cfg.actor).agent_name(cfg)


__all__ = ["GreedyGuideActor", "PlanningActor", "agent_name", "make_actor"]
