"""``runner=iterated``: ITERATEDMBRL (gne/loop.py) with a model, an actor and checkpoints
after every episode, so a killed run resumes from its last finished episode."""
from __future__ import annotations

from typing import Any, Optional

from gne.actors import agent_name, make_actor
from gne.bricks import ACTORS, MODELS, RUNNERS, Runner
from gne.config import Config
from gne.device import resolve_device
from gne.loop import iterated_mbrl
from gne.runners.common import EpisodeLog
from gne.schemas.runner import IteratedConfig
from gne.traces import Trace


@RUNNERS.register(IteratedConfig)
class IteratedRunner(Runner):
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
        # the actor names the groups it reads (and the part of the budget it spends)
        return {"env": cfg.env, "model": cfg.model, "runner": cfg.runner, **ACTORS.get(cfg.actor).uses(cfg)}

    def deployable(self):
        return self.model, self.actor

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
