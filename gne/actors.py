"""ACTOR (paper Fig. 4): builds the policy deployed on the real system for the next episode.

The actor is chosen by the config group ``actor``: ``planning`` runs the planner over the
explorer's shooting policies (RSACTOR when the explorer is π0, GUIDE&EXPLOREACTOR when a
guide is trained and decorated by an explorer); ``greedy`` deploys the guide alone
(MBPO(guide)). Whether a guide is built follows from the bricks' own declarations
(their schemas' ``NEEDS_GUIDE``: gne/schemas/actor.py), never from their kind.

An actor's policy (:class:`ActorPolicy`) is the one decision path of the loop and of the
served actor: the loop calls it, the server asks it to :meth:`~ActorPolicy.decide` (with a
deadline, and what the decision predicts); a new episode is a new policy.
"""
from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np
import torch

from gne.bricks import (
    ACTORS,
    EXPLORERS,
    GUIDES,
    PLANNERS,
    VALUES,
    Actor,
    Decision,
    EpisodePolicy,
    Guide,
    Info,
    Model,
    Plan,
)
from gne.config import Bricks, trained_guide
from gne.schemas.actor import GreedyConfig, PlanningConfig
from gne.systems import System
from gne.traces import Trace


def _to_system(a: torch.Tensor, system: System):
    a_np = a.cpu().numpy()
    return int(a_np) if system.discrete else a_np


class ActorPolicy(EpisodePolicy):
    """One episode's policy: ``plan(obs [d_s], deadline) -> Plan`` on the model, as the loop
    calls it and as the served actor decides with it (the same planner, the same calls)."""

    def __init__(self, plan: Callable[[torch.Tensor, Optional[float]], Plan], model: Model,
                 system: System, device: torch.device):
        self.plan, self.model, self.system, self.device = plan, model, system, device

    def __call__(self, s: np.ndarray) -> tuple[Any, Info]:
        plan = self.plan(torch.from_numpy(s).to(self.device), None)
        return _to_system(plan.action, self.system), plan.info

    def decide(self, s: np.ndarray, deadline: Optional[float] = None) -> Decision:
        obs = torch.as_tensor(np.asarray(s, dtype=np.float32), device=self.device)
        plan = self.plan(obs, deadline)
        return Decision(_to_system(plan.action, self.system), plan.info, plan.value,
                        self._predicted(obs, plan.action), plan.steps, plan.cut)

    def _predicted(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The model's next observation [d_s] for the played action, its draws (an ensemble's
        member, a stochastic sample) off the RNG stream the next decisions use, so that
        predicting changes none of them."""
        devices = [] if self.device.type != "cuda" else [self.device.index or 0]
        with torch.random.fork_rng(devices=devices), torch.inference_mode():
            return self.model.step(obs.reshape(1, -1), action.reshape(1, *action.shape))[0]


class GuideActor(Actor):
    """What both actors share: the guide (if any), trained on the newest model each episode,
    then :meth:`policy` for the next live test."""

    def __init__(self, cfg: Bricks, system: System, device: torch.device | str = "cpu"):
        self.cfg, self.system, self.device = cfg, system, torch.device(device)
        self.name = self.agent_name(cfg)
        self.guide: Optional[Guide] = None
        cfg.actor.check_bricks(cfg)  # as validation did: a direct caller is refused as a command line is
        if cfg.actor.needs_guide(cfg):
            self.guide = GUIDES.make(trained_guide(cfg), system, seed=cfg.seed, device=device)

    def update(self, model: Model, traces: list[Trace]) -> tuple[EpisodePolicy, dict[str, float]]:
        """Train/continue the guide on the newest model, then return the real-system policy."""
        stats = self.guide.learn(model, traces) if self.guide is not None else {}
        return self.policy(model), stats

    def policy(self, model: Model) -> EpisodePolicy:
        """A new episode's real-system policy on ``model`` with the guide as it is now."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        return {"guide": self.guide.state_dict() if self.guide is not None else None}

    def load_state_dict(self, state: dict) -> None:
        if self.guide is not None and state.get("guide") is not None:
            self.guide.load_state_dict(state["guide"])


@ACTORS.register(GreedyConfig)
class GreedyGuideActor(GuideActor):
    """MBPO(guide): the greedy guide on the real system, no planning."""

    @classmethod
    def agent_name(cls, cfg: Bricks) -> str:
        return f"MBPO({GUIDES.get(cfg.guide).NAME})"

    @classmethod
    def uses(cls, cfg: Bricks) -> dict[str, Any]:
        # no explorer (the hash keeps ``explorer.kind: none``, the option MBPO was first run
        # as, so stored runs stay theirs) and no rollouts: n and L change nothing
        return {"explorer": {"kind": "none"}, "guide": trained_guide(cfg),
                "budget": {"N": cfg.budget.N, "T": cfg.budget.T}}

    def policy(self, model: Model) -> EpisodePolicy:
        guide = self.guide
        assert guide is not None, "MBPO(guide) needs a guide"

        def plan(obs: torch.Tensor, deadline: Optional[float]) -> Plan:
            return Plan(guide.act(obs.reshape(1, -1))[0])  # nothing planned: no deadline to keep

        return ActorPolicy(plan, model, self.system, self.device)


@ACTORS.register(PlanningConfig)
class PlanningActor(GuideActor):
    """TRAJOPT over n shooting policies from the explorer; optional guide and bootstrap."""

    @classmethod
    def agent_name(cls, cfg: Bricks) -> str:
        guided = cfg.actor.needs_guide(cfg) and not cfg.guide.NULL
        name = GUIDES.get(cfg.guide).NAME if guided else None
        label = EXPLORERS.get(cfg.explorer).label(cfg.explorer)
        return PLANNERS.get(cfg.planner).agent_name(cfg.planner, cfg.budget.n, cfg.budget.L, label, name)

    @classmethod
    def uses(cls, cfg: Bricks) -> dict[str, Any]:
        used: dict[str, Any] = {"explorer": cfg.explorer, "planner": cfg.planner, "value": cfg.value,
                                "budget": cfg.budget}
        if cfg.actor.needs_guide(cfg):
            used["guide"] = trained_guide(cfg)
        return used

    def __init__(self, cfg: Bricks, system: System, device: torch.device | str = "cpu"):
        super().__init__(cfg, system, device)
        self.score = VALUES.make(cfg.value, guide=self.guide)

    def policy(self, model: Model) -> EpisodePolicy:
        """A new episode's policy: its own explorer and planner, planning on ``model`` with
        the guide as it is now."""
        b, system, cfg = self.cfg.budget, self.system, self.cfg
        explorer = EXPLORERS.make(cfg.explorer, system.env.action_space, b.n, self.guide)
        planner = PLANNERS.make(cfg.planner, b.n, b.L, explorer, system.env.action_space)
        score, reward = self.score, system.reward

        def plan(obs: torch.Tensor, deadline: Optional[float]) -> Plan:
            return planner.plan(obs, model.step, reward, score, spread=model.disagreement, deadline=deadline)

        return ActorPolicy(plan, model, system, self.device)


def make_actor(bricks: Bricks, system: System, device: torch.device | str = "cpu") -> GuideActor:
    """The actor of a config (group ``actor``), with its guide built and checked against the system.

    Args:
        bricks: the run's, fit's or deployed actor's config (each is a :class:`Bricks`).
        system: the system it acts on.
        device: where its guide and its plans run.
    Returns:
        the actor, its guide (where it needs one) built.
    """
    return ACTORS.get(bricks.actor)(bricks, system, device)


def agent_name(cfg: Bricks) -> str:
    """The paper-style name of the actor a config runs (tag ``gne.agent``)."""
    return ACTORS.get(cfg.actor).agent_name(cfg)


__all__ = ["ActorPolicy", "GreedyGuideActor", "PlanningActor", "agent_name", "make_actor"]
