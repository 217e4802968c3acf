"""``runner=model_free``: the guide's own SB3 algorithm trained on the real system (Table 1's
model-free DQN / SAC rows).

Each of SB3's episodes of exactly T real steps is one "live test" for the metrics: its mean
reward is MR(τ), τ = 0..N, so MRCP counts real system steps as for the model-based agents.
The episode is recorded by the same ``TraceRecorder`` as ``rollout``. There is no mid-run
checkpoint: a killed run starts again from scratch, which gives the numbers of an
uninterrupted run (same seed, deterministic on the CPU).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable, Optional

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from gne.bricks import GUIDES, RUNNERS
from gne.config import Config, RunnerConfig, hashed
from gne.device import resolve_device
from gne.runners.common import EpisodeLog
from gne.systems import System
from gne.traces import Trace, TraceRecorder


class FixedLengthEpisodes(gym.Wrapper):
    """The real system as the agents see it: the system's reward, T steps, no termination."""

    def __init__(self, system: System, T: int):
        super().__init__(system.env)
        self.system, self.T = system, T
        self.rec: Optional[TraceRecorder] = None
        self.finished: Optional[Trace] = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.rec = TraceRecorder(self.system, obs)
        return obs, info

    def step(self, action):
        obs, _, terminated, _, info = self.env.step(action)
        obs = np.asarray(obs, dtype=np.float32)
        if terminated and not self.system.ignore_termination:
            raise RuntimeError(f"{self.system.name} terminated before T")
        rec = self.rec
        assert rec is not None, "step() before reset()"
        last = rec.obs[-1]
        rec.add(action, obs)
        r = float(self.system.reward_np(last[None], np.asarray([action]), obs[None])[0])
        if len(rec) >= self.T:  # the VecEnv resets us before callbacks run: keep the episode
            self.finished = rec.trace()
        return obs, r, False, len(rec) >= self.T, info


class _EpisodeEnd(BaseCallback):
    def __init__(self, wrapper: FixedLengthEpisodes, on_episode: Callable[[int, Trace], None]):
        super().__init__()
        self.wrapper, self.on_episode, self.tau = wrapper, on_episode, 0

    def _on_step(self) -> bool:
        if self.locals["dones"][0]:
            finished = self.wrapper.finished
            assert finished is not None, "an episode ends only once T steps are recorded"
            self.on_episode(self.tau, finished)
            self.tau += 1
        return True


@dataclass
class ModelFreeConfig(RunnerConfig):
    kind: str = "model_free"


@RUNNERS.register(ModelFreeConfig, name="model_free")
class ModelFreeRunner:
    SMOKE = ("guide=dqn_paper", "guide.learning_starts=50")
    RESUMES = False  # no checkpoint: a killed run restarts (and ends with the same numbers)

    def __init__(self, cfg: Config, system: System):
        self.cfg, self.system = cfg, system
        self.guide_cls = GUIDES.get(cfg.guide)
        self.name = self.agent_name(cfg)

    @staticmethod
    def agent_name(cfg: Config) -> str:
        return GUIDES.get(cfg.guide).NAME

    @staticmethod
    def uses(cfg: Config) -> dict[str, Any]:
        g = cfg.guide  # the Dyna knobs (model steps, model envs) mean nothing here
        guide = {f.name: getattr(g, f.name) for f in fields(g)
                 if not f.metadata.get("dyna") and hashed(g, f)}
        return {"env": cfg.env, "budget": {"N": cfg.budget.N, "T": cfg.budget.T},
                "runner": cfg.runner, "guide": guide}

    def restore(self, state: dict) -> None:
        raise RuntimeError("runner=model_free keeps no checkpoint")

    def run(self, log: EpisodeLog, traces: Optional[list[Trace]] = None) -> list[float]:
        """N + 1 episodes of T real steps, each logged as it ends."""
        c, system = self.cfg, self.system
        env = FixedLengthEpisodes(system, c.budget.T)
        env.reset(seed=c.seed)
        agent = self.guide_cls.sb3(c.guide, env, c.seed, resolve_device(c.device))
        torch.manual_seed(c.seed)
        agent.learn((c.budget.N + 1) * c.budget.T, progress_bar=False,
                    callback=_EpisodeEnd(env, lambda tau, trace: log(tau, trace, {})))
        return list(log.mean_rewards)
