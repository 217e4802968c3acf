"""The values' schemas (``value=``, gne/planning/values.py): TOTALREWARD and BOOTSTRAP."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from gne.config import NEUTRAL, ValueConfig
from gne.registry import VALUES


@VALUES.schema("total")
@dataclass
class TotalConfig(ValueConfig):
    """``value=total``: TOTALREWARD, plus κ·Σ disagreement."""
    PLAIN: ClassVar[bool] = True
    kind: str = "total"
    kappa: float = field(default=0.0, metadata=NEUTRAL)  # κ: weight of the summed disagreement


@VALUES.schema("bootstrap")
@dataclass
class BootstrapConfig(ValueConfig):
    """``value=bootstrap``: BOOTSTRAP(V, α), plus κ·Σ disagreement."""
    # V is the guide's own value, so the guide trains with its bootstrap discount
    # (gne.config.trained_guide reads it when the guide is built, as NEEDS_GUIDE says)
    NEEDS_GUIDE: ClassVar[bool] = True
    kind: str = "bootstrap"
    alpha: float = 1.0  # weight of V(s_L)
    kappa: float = field(default=0.0, metadata=NEUTRAL)  # κ: weight of the summed disagreement
    # κ_V: weight of the guide's value uncertainty σ_Q in V(s_L) (0: the paper's V)
    kappa_v: float = field(default=0.0, metadata=NEUTRAL)
