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

from dataclasses import dataclass, field
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from gne.config import LOGGED, SystemDescription, require
from gne.errors import ConfigError
from gne.systems.base import System
from gne.systems.reward import make_reward


@dataclass
class ObservableConfig:
    name: str = MISSING
    low: Optional[float] = None  # None: unbounded
    high: Optional[float] = None


@dataclass
class ActionsConfig:
    """``n`` discrete actions 0..n−1 (one column, ``names[0]``), or a box ``low`` / ``high``
    with one column per dimension (``names``)."""

    n: Optional[int] = None
    low: list[float] = field(default_factory=list)
    high: list[float] = field(default_factory=list)
    names: list[str] = field(default_factory=lambda: ["action"])


@dataclass
class SystemConfig(SystemDescription):
    """A system described by its file alone; its name, reward (``module:function`` or
    ``logged``, with ``reward_model``) and r̄ are said as the loop's env says them."""

    observations: list[ObservableConfig] = MISSING
    actions: ActionsConfig = field(default_factory=ActionsConfig)
    T: int = MISSING  # steps of one live test
    rbar: float = 0.0  # MRCP threshold r̄
    # the log's bookkeeping columns
    episode_column: str = "episode"
    t_column: str = "t"
    reward_column: str = "reward"

    @property
    def obs_names(self) -> list[str]:
        return [o.name for o in self.observations]

    def check(self) -> None:
        """Refuse an incoherent file with a message naming the key."""
        where = f"system {self.name!r}:"
        require(bool(self.observations), f"{where} system.observations is empty")
        names = self.obs_names
        require(len(set(names)) == len(names), f"{where} system.observations names repeat: {names}")
        for o in self.observations:
            require(o.low is None or o.high is None or o.low < o.high,
                    f"{where} system.observations {o.name!r} has low {o.low} >= high {o.high}")
        a = self.actions
        if a.n is not None:
            require(a.n >= 2, f"{where} system.actions.n must be >= 2, got {a.n}")
            require(not a.low and not a.high, f"{where} system.actions has both n and low/high")
            require(len(a.names) == 1, f"{where} discrete actions are one column: system.actions.names "
                                       f"must have one name, got {list(a.names)}")
        else:
            require(bool(a.low) and len(a.low) == len(a.high),
                    f"{where} system.actions needs n (discrete) or low and high of equal length (a box)")
            require(all(lo < hi for lo, hi in zip(a.low, a.high, strict=True)),
                    f"{where} system.actions.low must be < high, got {list(a.low)}, {list(a.high)}")
            require(len(a.names) == len(a.low), f"{where} system.actions.names must name each of the "
                                                f"{len(a.low)} action dimensions, got {list(a.names)}")
        cols = [*names, *a.names, self.episode_column, self.t_column, self.reward_column]
        require(len(set(cols)) == len(cols), f"{where} column names repeat among observations, "
                                             f"actions, episode, t and reward: {cols}")
        require(self.T >= 2, f"{where} system.T must be >= 2, got {self.T}")
        self.check_reward("system")


ConfigStore.instance().store(group="system", name="base_system", node=SystemConfig)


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
