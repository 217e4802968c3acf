"""The real system p_real: fixed-length episodes of a gymnasium env, scored by a torch reward."""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable, Optional

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import Reward
from gne.config import EnvConfig
from gne.errors import ConfigError


def load_callable(path: str) -> Callable:
    """Import ``"package.module:name"`` (or ``package.module.name``) and return the object."""
    module_name, sep, attr = path.partition(":")
    if not sep:
        module_name, _, attr = path.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise ConfigError(f"cannot import {path!r} (expected 'module:function'): {err}") from err
    if not callable(obj):
        raise ConfigError(f"{path!r} is not callable")
    return obj


@dataclass
class System:
    """A gymnasium env run for exactly T steps; rewards come from ``reward(obs, a, next_obs)``.

    The reward is computed from observations (not taken from the env) so that the planner
    scores imagined rollouts with the very same function.
    """

    env: gym.Env
    reward: Reward
    name: str
    ignore_termination: bool = True
    dynamics: Optional[str] = None  # "module:function" of the true batched dynamics (model=oracle)

    @property
    def discrete(self) -> bool:
        return isinstance(self.env.action_space, gym.spaces.Discrete)

    @property
    def n_actions(self) -> int:
        space = self.env.action_space
        if not isinstance(space, gym.spaces.Discrete):  # == not self.discrete
            raise AttributeError("continuous system has no finite action set")
        return int(space.n)

    @property
    def obs_dim(self) -> int:
        shape = self.env.observation_space.shape
        assert shape is not None, "the observation space has no shape"
        return int(np.prod(shape))

    @property
    def act_dim(self) -> int:
        """Width of the action as the model sees it (one-hot for discrete actions)."""
        if self.discrete:
            return self.n_actions
        shape = self.env.action_space.shape
        assert shape is not None, "the action space has no shape"
        return int(np.prod(shape))

    def reset(self, seed: int) -> np.ndarray:
        obs, _ = self.env.reset(seed=seed)
        return np.asarray(obs, dtype=np.float32)

    def step(self, action) -> tuple[np.ndarray, bool]:
        """Advance one step; returns (next_obs, terminated-by-the-env)."""
        obs, _, terminated, _, _ = self.env.step(action)
        return np.asarray(obs, dtype=np.float32), bool(terminated)

    def reward_np(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            r = self.reward(torch.as_tensor(obs), torch.as_tensor(actions), torch.as_tensor(next_obs))
        return r.numpy().astype(np.float32)


def make_system(cfg: EnvConfig, T: int) -> System:
    try:
        env = gym.make(cfg.id, max_episode_steps=max(T, 1) + 1, **cfg.kwargs)
    except gym.error.Error as err:
        raise ConfigError(f"env.id={cfg.id!r}: {err}") from err
    if not cfg.reward:
        raise ConfigError(f"env {cfg.name!r} has no reward: set env.reward='module:function'")
    return System(env=env, reward=load_callable(cfg.reward), name=cfg.name,
                  ignore_termination=cfg.ignore_termination, dynamics=cfg.dynamics)
