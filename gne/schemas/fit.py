"""The schema of ``python -m gne.fit``'s config (``conf/fit.yaml``; the command is
:mod:`gne.fit`, the fit :mod:`gne.fitting`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from gne.config import Bricks, TrackingConfig
from gne.schemas.system import SystemConfig


@dataclass
class FitConfig(Bricks):
    """A fit's config: the system file, the logs, and the bricks (budget: n, L of the deployed
    planner; N, T unused here)."""

    system: SystemConfig = MISSING
    logs: str = MISSING  # a file, or a glob of Parquet / CSV logs
    tracking: TrackingConfig = field(default_factory=lambda: TrackingConfig(experiment="campaign"))
    holdout: int = 1  # last episodes held out for the model's errors (0: none)
    error_horizon: Optional[int] = None  # H of the H-step error; None: budget.L
    log_actor: bool = True
    # runs:/<id>/actor of the previous round's fit: its model and guide continue here, as the
    # loop's do from one episode to the next (None: both start afresh)
    previous: Optional[str] = None
    registered_model_name: Optional[str] = None
    threads: int = 1


ConfigStore.instance().store(name="base_fit", node=FitConfig)
