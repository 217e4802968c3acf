"""A system described by a YAML file alone: a real plant that gne cannot step.

The file (``conf/system/<name>.yaml``, Hydra group ``system``) names the observables (and
optional bounds), the action space (``actions.n`` discrete actions, or a box with
``actions.low`` / ``actions.high``), the live-test length T, the reward (``module:function``,
batched torch, as for the benchmark systems, or ``logged``: the logs carry it and a reward
model is fitted to them, ``reward_model``: gne/systems/reward.py) and r̄ for MRCP. :func:`spec_system`
turns it into a :class:`~gne.systems.base.System` whose ``env`` holds the two spaces only:
models, guides, explorers and planners read what they need from it (obs width, action
space, reward) and nothing steps it — its live tests arrive as logs (``gne.logs``).
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from omegaconf import DictConfig, OmegaConf

from gne.config import LOGGED
from gne.errors import ConfigError
from gne.schemas.system import ActionsConfig, ObservableConfig, SystemConfig
from gne.systems.base import System
from gne.systems.reward import make_reward


class Spaces:
    """The two spaces of a system gne cannot step: what an env gives the bricks, no more."""

    def __init__(self, name: str, observation_space: gym.spaces.Box, action_space: gym.Space):
        self.name, self.observation_space, self.action_space = name, observation_space, action_space

    def _refuse(self, *args: Any, **kwargs: Any) -> Any:
        raise RuntimeError(f"system {self.name!r} is described by its file alone: gne cannot step it; "
                           "its live tests come as logs (python -m gne.fit)")

    reset = step = _refuse


def system_config(node: Any) -> SystemConfig:
    """A checked :class:`SystemConfig`.

    Args:
        node: a :class:`SystemConfig` (as Hydra composed it), a dict, or a YAML file's path.
    Returns:
        the config, its ranges checked; a bad file raises ConfigError naming the key.
    """
    if isinstance(node, SystemConfig):
        cfg = node
    else:
        raw = OmegaConf.load(node) if isinstance(node, str) else OmegaConf.create(node)
        if isinstance(raw, DictConfig):
            raw.pop("defaults", None)  # a Hydra group file's defaults list is not a field
        try:
            merged = OmegaConf.merge(OmegaConf.structured(SystemConfig), raw)
            missing = sorted(OmegaConf.missing_keys(merged))
            if missing:
                raise ConfigError(f"system file lacks {', '.join('system.' + m for m in missing)}")
            cfg = OmegaConf.to_object(merged)  # type: ignore[assignment]
        except ConfigError:
            raise
        except Exception as err:  # noqa: BLE001 - OmegaConf's validation errors, one line
            raise ConfigError(f"system file: {str(err).splitlines()[0]}") from err
    cfg.check()
    return cfg


def spaces(cfg: SystemConfig) -> tuple[gym.spaces.Box, gym.Space]:
    """The system's spaces.

    Args:
        cfg: the system file.
    Returns:
        (the observation Box, ±inf where no bound is given; the action space, Discrete or Box).
    """
    low = np.array([-np.inf if o.low is None else o.low for o in cfg.observations], dtype=np.float32)
    high = np.array([np.inf if o.high is None else o.high for o in cfg.observations], dtype=np.float32)
    obs = gym.spaces.Box(low, high, dtype=np.float32)
    a = cfg.actions
    if a.n is not None:
        return obs, gym.spaces.Discrete(int(a.n))
    return obs, gym.spaces.Box(np.asarray(a.low, np.float32), np.asarray(a.high, np.float32), dtype=np.float32)


def spec_system(cfg: SystemConfig) -> System:
    """The :class:`System` of a system file: its ``env`` holds the spaces and cannot be stepped.

    Args:
        cfg: the system file (any form :func:`system_config` takes).
    Returns:
        the system; with ``reward: logged`` its reward is a
        :class:`~gne.systems.reward.RewardModel` still to be fitted to the logs (``gne.fit`` does).
    """
    cfg = system_config(cfg)
    obs_space, act_space = spaces(cfg)
    reward = make_reward(cfg.reward, cfg.reward_model, obs_space, act_space, prefix="system")
    return System(env=Spaces(cfg.name, obs_space, act_space), reward=reward,  # type: ignore[arg-type]
                  name=cfg.name, ignore_termination=True)


__all__ = ["LOGGED", "ActionsConfig", "ObservableConfig", "Spaces", "SystemConfig",
           "spaces", "spec_system", "system_config"]
