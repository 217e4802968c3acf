"""ACTOR (paper Fig. 4): builds the policy deployed on the real system for the next episode.

``PlanningActor`` is RSACTOR when the explorer is ``random`` and GUIDE&EXPLOREACTOR when a
guide is trained and decorated by an explorer; with explorer ``none`` the greedy guide acts
alone (MBPO(guide)).
"""
from __future__ import annotations

from typing import Optional

import numpy as np
import torch

from gne.config import Config
from gne.explorers import make_explorer
from gne.models import Model
from gne.planning import trajopt
from gne.systems import System
from gne.traces import Trace


def agent_name(cfg: Config) -> str:
    """The paper-style name of the agent a config runs (tag ``gne.agent``)."""
    n, L = cfg.budget.n, cfg.budget.L
    guide = cfg.guide.kind.upper().replace("_REAL", "")
    ex = cfg.explorer
    if cfg.guide.kind == "dqn_real":
        return "DQN"
    if ex.kind == "random":
        name = f"RSActor(n={n},L={L})"
    elif ex.kind == "none":
        return f"MBPO({guide})"
    elif ex.kind == "heating":
        name = f"{guide}(n={n},L={L})-Guide&Explore"
    else:
        fixed = f"(ε={ex.epsilon:g})" if ex.epsilon is not None else ""
        name = f"{guide}(n={n},L={L})-EpsGreedyExplore{fixed}"
    return name


class PlanningActor:
    """TRAJOPT over n shooting policies from the explorer; optional guide and bootstrap."""

    def __init__(self, cfg: Config, system: System, guide=None):
        self.cfg, self.system, self.guide = cfg, system, guide
        self.name = agent_name(cfg)

    def update(self, model: Model, traces: list[Trace]):
        """Train/continue the guide on the newest model, then return the real-system policy."""
        if self.guide is not None:
            self.guide.learn(model, traces)
        b, system = self.cfg.budget, self.system
        if self.cfg.explorer.kind == "none":  # MBPO(guide): the greedy guide, no planning
            guide = self.guide
            return lambda s: int(guide.act(torch.from_numpy(s).reshape(1, -1))[0])
        explorer = make_explorer(self.cfg.explorer, system.env.action_space, b.n, self.guide)
        value = self.guide.value if self.cfg.value.kind == "bootstrap" else None
        alpha = self.cfg.value.alpha
        params: Optional[np.ndarray] = getattr(explorer, "params", None)

        def policy(s: np.ndarray):
            plan = trajopt(torch.from_numpy(s), model.step, system.reward, explorer, b.n, b.L,
                           value=value, alpha=alpha)
            a = plan.action.numpy()
            info = {"winner": plan.best}
            if params is not None:
                info["winner_param"] = float(params[plan.best])
            return (int(a) if system.discrete else a), info

        return policy

    def state_dict(self) -> dict:
        return {"guide": self.guide.state_dict() if self.guide is not None else None}

    def load_state_dict(self, state: dict) -> None:
        if self.guide is not None and state.get("guide") is not None:
            self.guide.load_state_dict(state["guide"])


def make_actor(cfg: Config, system: System):
    guide = None
    if cfg.guide.kind == "dqn":
        from gne.guides import DQNGuide

        guide = DQNGuide(cfg.guide, system, seed=cfg.seed)
    elif cfg.guide.kind not in ("none", "dqn_real"):
        raise ValueError(f"guide={cfg.guide.kind!r} cannot be used in a planning actor")
    return PlanningActor(cfg, system, guide=guide)
