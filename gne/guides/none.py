"""``guide=none``: no guide, a null brick (its schema's ``NULL``). An actor or runner that
needs a guide refuses it before any work (``check_bricks``), so it is never built."""
from __future__ import annotations

from gne.bricks import GUIDES, Guide
from gne.config import ConfigError
from gne.schemas.guide import NoGuideConfig


@GUIDES.register(NoGuideConfig)
class NoGuide(Guide):
    NAME = "none"

    @classmethod
    def model_free(cls, cfg: NoGuideConfig) -> str:
        return "guide=none has no algorithm to train: set guide=dqn_paper or guide=sac_paper"

    def __init__(self, cfg: NoGuideConfig, *args, **kwargs):
        raise ConfigError("guide=none builds no guide: set guide=dqn (discrete actions) or guide=sac (continuous)")
