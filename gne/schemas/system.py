"""The schema of a system described by its file alone (``conf/system/``, ``gne.fit``'s
``system=``; built by gne/systems/spec.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from gne.config import SystemDescription, require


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
