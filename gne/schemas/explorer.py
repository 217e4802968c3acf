"""The explorers' schemas (``explorer=``): π0 and none (gne/explorers/random.py), heating
(gne/explorers/heating.py) and ε-greedy (gne/explorers/epsgreedy.py)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

from gne.config import ExplorerConfig, require
from gne.registry import EXPLORERS


@EXPLORERS.schema("random")
@dataclass
class RandomConfig(ExplorerConfig):
    PLAIN: ClassVar[bool] = True
    kind: str = "random"


@EXPLORERS.schema("none")
@dataclass
class NoExplorerConfig(ExplorerConfig):
    """``explorer=none``: no shooting policies; its yaml selects ``actor=greedy``."""

    NULL: ClassVar[bool] = True  # the planning actor refuses it before any work
    PLAIN: ClassVar[bool] = True
    kind: str = "none"


SCHEDULES = ("linear", "log", "exp", "logistic")


@EXPLORERS.schema("heating")
@dataclass
class HeatingConfig(ExplorerConfig):
    NEEDS_GUIDE: ClassVar[bool] = True
    kind: str = "heating"
    schedule: str = "logistic"  # linear | log | exp | logistic
    # discrete guides: temperatures of the Q̃-softmax (max-normalised Q gaps are ~0.005 on
    # Acrobot, so T >= 0.1 is about uniform)
    t_min: float = 1e-3
    t_max: float = 10.0
    t_knee: float = 0.05  # logistic: temperature where the linear end starts
    knee: float = 0.9  # logistic: fraction of rollouts on the logistic part
    # continuous guides: standard deviations in units of the action half-range; at 1 the
    # clipped Gaussian spreads over the whole box (≈ 1/3 of the draws at the bounds)
    gauss_t_min: float = 0.01
    gauss_t_knee: float = 0.3
    gauss_t_max: float = 1.0

    def check(self) -> None:
        require(self.schedule in SCHEDULES,
                f"explorer.schedule={self.schedule!r} is not one of {', '.join(SCHEDULES)}")
        require(0 < self.t_min < self.t_max,
                f"explorer needs 0 < t_min < t_max, got {self.t_min}, {self.t_max}")
        require(0 < self.gauss_t_min < self.gauss_t_max,
                f"explorer needs 0 < gauss_t_min < gauss_t_max, got {self.gauss_t_min}, {self.gauss_t_max}")
        require(0.0 < self.knee <= 1.0, f"explorer.knee must be in (0, 1], got {self.knee}")
        if self.schedule == "logistic":
            require(self.t_min < self.t_knee < self.t_max,
                    f"explorer needs t_min < t_knee < t_max, got {self.t_min}, {self.t_knee}, {self.t_max}")
            require(self.gauss_t_min < self.gauss_t_knee < self.gauss_t_max,
                    "explorer needs gauss_t_min < gauss_t_knee < gauss_t_max, got "
                    f"{self.gauss_t_min}, {self.gauss_t_knee}, {self.gauss_t_max}")


@EXPLORERS.schema("epsgreedy")
@dataclass
class EpsGreedyConfig(ExplorerConfig):
    NEEDS_GUIDE: ClassVar[bool] = True
    kind: str = "epsgreedy"
    # one ε per rollout (`eps` list, None = the paper's list) or a fixed `epsilon`
    eps: Optional[list[float]] = None
    epsilon: Optional[float] = None

    def check(self) -> None:
        require(self.epsilon is None or 0.0 <= self.epsilon <= 1.0,
                f"explorer.epsilon must be in [0, 1], got {self.epsilon}")
        require(self.eps is None or all(0.0 <= e <= 1.0 for e in self.eps),
                "explorer.eps values must be in [0, 1]")
