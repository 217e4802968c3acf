"""``guide=none``: no guide. An actor or runner that needs one says so before any work."""
from __future__ import annotations

from dataclasses import dataclass

from gne.bricks import GUIDES
from gne.config import GuideConfig


@dataclass
class NoGuideConfig(GuideConfig):
    kind: str = "none"


GUIDES.option(NoGuideConfig, "none")
