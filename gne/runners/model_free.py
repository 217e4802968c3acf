"""``runner=model_free``: the guide's own SB3 algorithm trained on the real system (Table 1's
model-free DQN / SAC rows).

Each of SB3's episodes of exactly T real steps is one "live test" for the metrics: its mean
reward is MR(τ), τ = 0..N, so MRCP counts real system steps as for the model-based agents.
The episode is recorded by the same ``TraceRecorder`` as ``rollout``.

Checkpoints, as for the model-based runner, after every episode: the episode is logged when
SB3 starts its next rollout (after the training call that follows the episode's last step),
and its checkpoint holds everything SB3's loop goes on from: the SB3 zip (weights,
optimisers, counters, last observation), the replay buffer, the real environment (pickled:
its physics and RNGs), the steps of the next episode already taken, and the global and
action-space RNGs. A killed run resumes from its last logged episode to the numbers of an
uninterrupted one (tests/test_contracts.py).
"""
from __future__ import annotations

import io
import pickle
from dataclasses import fields
from typing import Any, Callable, Optional

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv

from gne.bricks import GUIDES, RUNNERS, Runner
from gne.config import Config, hashed, trained_guide
from gne.device import resolve_device
from gne.errors import ConfigError
from gne.guides.replay import buffer_state, load_buffer_state
from gne.runners.common import EpisodeLog
from gne.schemas.runner import ModelFreeConfig
from gne.seeds import global_rngs, set_global_rngs
from gne.systems import System
from gne.traces import Trace, TraceRecorder


class FixedLengthEpisodes(gym.Wrapper):
    """The real system as the agents see it: the system's reward (the env's own where it is
    learned), T steps, no termination."""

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
        obs, logged, terminated, _, info = self.env.step(action)
        obs = np.asarray(obs, dtype=np.float32)
        if terminated and not self.system.ignore_termination:
            raise RuntimeError(f"{self.system.name} terminated before T")
        rec = self.rec
        assert rec is not None, "step() before reset()"
        last = rec.obs[-1]
        rec.add(action, obs, reward=float(logged))
        r = float(self.system.trace_rewards(last[None], np.asarray([action]), obs[None], np.asarray([logged]))[0])
        if len(rec) >= self.T:  # the VecEnv resets us before callbacks run: keep the episode
            self.finished = rec.trace()
        return obs, r, False, len(rec) >= self.T, info


class _EpisodeEnd(BaseCallback):
    """Hands each finished episode on at the start of SB3's next rollout (or at the end of
    training): by then the training call that follows the episode's last step is done, so a
    checkpoint taken there is a state SB3's loop resumes from exactly."""

    def __init__(self, wrapper: FixedLengthEpisodes, on_episode: Callable[[int, Trace], None],
                 tau: int = 0):
        super().__init__()
        self.wrapper, self.on_episode, self.tau = wrapper, on_episode, tau
        self.pending: Optional[Trace] = None

    def _on_step(self) -> bool:
        if self.locals["dones"][0]:
            finished = self.wrapper.finished
            assert finished is not None, "an episode ends only once T steps are recorded"
            self.pending = finished
        return True

    def _on_rollout_start(self) -> None:
        self._flush()

    def _on_training_end(self) -> None:
        self._flush()

    def _flush(self) -> None:
        if self.pending is not None:
            trace, self.pending = self.pending, None
            self.on_episode(self.tau, trace)
            self.tau += 1


def checkpoint(agent: OffPolicyAlgorithm, env: FixedLengthEpisodes) -> dict[str, Any]:
    """Everything SB3's training loop goes on from (see the module docstring)."""
    zipped = io.BytesIO()
    agent.save(zipped)
    rec = env.rec
    assert rec is not None, "a checkpoint is taken between steps of a reset env"
    assert agent.replay_buffer is not None
    return {"sb3": zipped.getvalue(), "buffer": buffer_state(agent.replay_buffer),
            "env": pickle.dumps(env.env),
            "next_episode": (rec.obs, rec.actions),
            "action_space_rng": agent.action_space.np_random.bit_generator.state,
            "rngs": global_rngs()}


def restore(cls: type[OffPolicyAlgorithm], state: dict[str, Any], env: FixedLengthEpisodes,
            vec: DummyVecEnv, device) -> OffPolicyAlgorithm:
    """The agent of :func:`checkpoint` on ``vec`` (which wraps ``env``), the RNGs as they were."""
    env.env = pickle.loads(state["env"])
    obs, actions = state["next_episode"]
    env.rec = TraceRecorder(env.system, obs[0])
    env.rec.obs, env.rec.actions = list(obs), list(actions)
    # loaded without the env, which load() would reseed for its next reset; set_env seeds nothing
    agent = cls.load(io.BytesIO(state["sb3"]), device=device)
    agent.set_env(vec, force_reset=False)
    assert agent.replay_buffer is not None
    load_buffer_state(agent.replay_buffer, state["buffer"])
    # load() reseeds the global RNGs and the action space: undo both
    agent.action_space.np_random.bit_generator.state = state["action_space_rng"]
    set_global_rngs(state["rngs"])
    return agent


@RUNNERS.register(ModelFreeConfig)
class ModelFreeRunner(Runner):
    SMOKE = ("guide.learning_starts=50",)  # the system's guide (DQN or SAC), on the real system

    def __init__(self, cfg: Config, system: System):
        self.cfg, self.system = cfg, system
        self.guide_cls = GUIDES.get(cfg.guide)
        why = self.guide_cls.model_free(cfg.guide)
        if why is not None:
            raise ConfigError(f"runner=model_free trains a guide's SB3 algorithm on the real system: {why}")
        self.name = self.agent_name(cfg)
        self.state: Optional[dict[str, Any]] = None

    @staticmethod
    def agent_name(cfg: Config) -> str:
        return GUIDES.get(cfg.guide).NAME

    @staticmethod
    def uses(cfg: Config) -> dict[str, Any]:
        g = trained_guide(cfg)  # the Dyna knobs (model steps, model envs) mean nothing here
        guide = {f.name: getattr(g, f.name) for f in fields(g)
                 if not f.metadata.get("dyna") and hashed(g, f)}
        return {"env": cfg.env, "budget": {"N": cfg.budget.N, "T": cfg.budget.T},
                "runner": cfg.runner, "guide": guide}

    def restore(self, state: dict) -> None:
        self.state = state

    def run(self, log: EpisodeLog, traces: Optional[list[Trace]] = None) -> list[float]:
        """N + 1 episodes of T real steps (after the restored ones), each logged as it ends."""
        c, system = self.cfg, self.system
        env = FixedLengthEpisodes(system, c.budget.T)
        vec = DummyVecEnv([lambda: env])  # ours, not SB3's: no Monitor (it refuses a resumed env)
        device = resolve_device(c.device)
        if self.state is None:
            tau = 0
            agent = self.guide_cls.sb3(trained_guide(c), vec, c.seed, device)
            torch.manual_seed(c.seed)
        else:  # load() builds the agent: no fresh one (SAC's would allocate a 1M-row buffer)
            tau = self.state["episode"] + 1
            agent = restore(self.guide_cls.SB3, self.state, env, vec, device)
        agent.learn((c.budget.N + 1) * c.budget.T - agent.num_timesteps, progress_bar=False,
                    reset_num_timesteps=tau == 0,
                    callback=_EpisodeEnd(env, lambda t, trace: log(t, trace, {}, lambda: checkpoint(agent, env)),
                                         tau))
        return [tr.mean_reward for tr in traces or []] + list(log.mean_rewards)
