"""``guide=none``: no guide. An actor that needs one says so before any work."""
from __future__ import annotations

from dataclasses import dataclass

from gne.bricks import GUIDES
from gne.config import ConfigError, GuideConfig


@dataclass
class NoGuideConfig(GuideConfig):
    kind: str = "none"


@GUIDES.register(NoGuideConfig, name="none")
class NoGuide:
    NAME = "none"
    DISCRETE = True

    def __init__(self, cfg: NoGuideConfig, system, seed: int, device=None):
        raise ConfigError("this explorer or value needs a guide, and guide=none: "
                          "set guide=dqn (discrete actions) or guide=sac (continuous)")

    @staticmethod
    def sb3(cfg, env, seed, device=None):
        raise ConfigError("runner=model_free trains a guide's algorithm: set guide=dqn_paper or guide=sac_paper")
