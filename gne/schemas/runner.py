"""The runners' schemas (``runner=``): ITERATEDMBRL (gne/runners/iterated.py) and the guide's
algorithm on the real system (gne/runners/model_free.py)."""
from __future__ import annotations

from dataclasses import dataclass

from gne.config import RunnerConfig
from gne.registry import RUNNERS


@RUNNERS.schema("iterated")
@dataclass
class IteratedConfig(RunnerConfig):
    kind: str = "iterated"


@RUNNERS.schema("model_free")
@dataclass
class ModelFreeConfig(RunnerConfig):
    kind: str = "model_free"
