"""``runner=iterated``: ITERATEDMBRL (gne/loop.py) with a model, an actor and checkpoints
after every episode, so a killed run resumes from its last finished episode."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from gne.actors import agent_name, make_actor, plans, used_groups
from gne.bricks import MODELS, RUNNERS
from gne.config import Config, RunnerConfig
from gne.device import resolve_device
from gne.loop import iterated_mbrl
from gne.runners.common import EpisodeLog
from gne.traces import Trace


@dataclass
class IteratedConfig(RunnerConfig):
    kind: str = "iterated"


@RUNNERS.register(IteratedConfig, name="iterated")
class IteratedRunner:
    def __init__(self, cfg: Config, system):
        self.cfg, self.system = cfg, system
        self.device = resolve_device(cfg.device)
        self.model = MODELS.make(cfg.model, system, device=self.device)
        # builds the guide: refuses a misfit (e.g. guide=dqn on a continuous system) before any work
        self.actor = make_actor(cfg, system, self.device)
        self.name = self.actor.name
        self.episodes = "learning" if self.model.LEARNS else "test"

    @staticmethod
    def agent_name(cfg: Config) -> str:
        return agent_name(cfg)

    @staticmethod
    def uses(cfg: Config) -> dict[str, Any]:
        groups = ["env", "budget", "model", "runner", *used_groups(cfg)]
        used = {g: getattr(cfg, g) for g in groups}
        if not plans(cfg):  # the greedy guide (MBPO) rolls nothing out: n and L change nothing
            used["budget"] = {"N": cfg.budget.N, "T": cfg.budget.T}
        return used

    def restore(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.actor.load_state_dict(state["actor"])

    def run(self, log: EpisodeLog, traces: Optional[list[Trace]] = None) -> list[float]:
        b = self.cfg.budget
        model, actor = self.model, self.actor

        def on_episode(tau, trace, stats):
            log(tau, trace, stats, lambda: {"model": model.state_dict(), "actor": actor.state_dict()})

        done = list(traces or [])
        out = iterated_mbrl(self.system, model, actor, b.N, b.T, self.cfg.seed, traces=done,
                            on_episode=on_episode)
        return [tr.mean_reward for tr in out]
