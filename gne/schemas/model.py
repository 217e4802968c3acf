"""The models' schemas (``model=``): DMDN / DARMDN (gne/models/mdn.py), their ensemble
(gne/models/ensemble.py) and the true dynamics (gne/models/oracle.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from gne.config import NEUTRAL, ModelConfig, positive, require
from gne.registry import MODELS


@MODELS.schema("mdn")
@dataclass
class MDNConfig(ModelConfig):
    """DMDN(K) / DARMDN(K) and how they are fit (β-NLL, early stopping, warm start)."""

    kind: str = "dmdn"  # dmdn | darmdn
    K: int = 1  # mixture components
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    sampling: str = "det"  # det (mixture mean) | stochastic
    lr: float = 1e-3
    beta: float = 0.5  # β-NLL exponent (0 = plain NLL); validation/early stopping use plain NLL
    batch_size: int = 256  # the largest minibatch
    # about this many gradient steps per epoch whatever the data: minibatch =
    # clip(n / epoch_steps, min_batch, batch_size), n the fit's transitions; null = always
    # batch_size. On the few hundred transitions of the first episodes batch_size alone
    # gives 1-5 steps an epoch and early stopping halts an under-trained fit
    # (docs/model_error.md).
    epoch_steps: Optional[int] = field(default=None, metadata=NEUTRAL)
    min_batch: int = field(default=32, metadata=NEUTRAL)
    # torch's fused Adam: the same update in one kernel, ≈ 1.2-1.8x faster fit steps here
    fused_adam: bool = field(default=False, metadata=NEUTRAL)
    max_epochs: int = 300
    patience: int = 10  # epochs without validation improvement before the lr drops / stop
    lr_drops: int = 0  # on a plateau multiply lr by lr_factor, this many times, then stop
    lr_factor: float = 0.3
    valid_frac: float = 0.1
    # the early-stopping split: "draw" (a new random one each fit, the paper's) or "fixed"
    # (by each transition's content: one held out for validation stays held out in every
    # later warm fit, so valid_nll never scores a transition an earlier fit trained on)
    valid_split: str = field(default="draw", metadata=NEUTRAL)
    # Which transitions a fit uses: the first `first` and the last `last` (None, None = all).
    first: Optional[int] = None
    last: Optional[int] = None
    warm_start: bool = True  # start each fit from the previous episode's model
    # The fit's cost levers (NEUTRAL: at their defaults every fit is the one before them, bit
    # for bit, and they stay out of the config hash). A warm fit starts near its optimum, so
    # it needs less of the cold fit's schedule (docs/benchmarks.md, "Model fit levers").
    # max_steps: stop after this many gradient steps (0 = no cap: max_epochs alone bounds it)
    max_steps: int = field(default=0, metadata=NEUTRAL)
    # a validation NLL counts as better when it is below the best by more than this
    min_delta: float = field(default=1e-4, metadata=NEUTRAL)
    # a warm fit's lr, patience and lr drops (null: the cold fit's lr, patience, lr_drops)
    warm_lr: Optional[float] = field(default=None, metadata=NEUTRAL)
    warm_patience: Optional[int] = field(default=None, metadata=NEUTRAL)
    warm_lr_drops: Optional[int] = field(default=None, metadata=NEUTRAL)
    # a warm fit also continues the previous fit's Adam moments (kept in the model's state)
    warm_optimizer: bool = field(default=False, metadata=NEUTRAL)
    # a fit on fewer transitions than this runs the full schedule (no max_steps cap, the cold
    # lr, patience and lr_drops, even when warm): the first episodes' fits are cheap and are
    # what the pace of learning (MRCP) rides on (docs/benchmarks.md)
    warm_from: int = field(default=0, metadata=NEUTRAL)
    # the hidden layers' tanh as 2·σ(2x) − 1 (gne/models/mixture.py): the same function to float32
    # rounding in about half the CPU time; other bits, so a run with it is its own
    fast_tanh: bool = field(default=False, metadata=NEUTRAL)

    def check(self) -> None:
        """Range checks of the network's and the fit's knobs."""
        require(self.kind in ("dmdn", "darmdn"), f"model.kind={self.kind!r} is not one of dmdn, darmdn")
        require(self.sampling in ("det", "stochastic"),
                f"model.sampling={self.sampling!r} is not one of det, stochastic")
        positive(self, "model", "K", "batch_size", "min_batch", "max_epochs", "patience")
        require(self.epoch_steps is None or self.epoch_steps >= 1,
                f"model.epoch_steps must be >= 1 or null, got {self.epoch_steps}")
        require(self.lr_drops >= 0, f"model.lr_drops must be >= 0, got {self.lr_drops}")
        require(self.max_steps >= 0, f"model.max_steps must be >= 0 (0 = no cap), got {self.max_steps}")
        require(self.min_delta >= 0, f"model.min_delta must be >= 0, got {self.min_delta}")
        require(self.warm_from >= 0, f"model.warm_from must be >= 0 (0 = every fit), got {self.warm_from}")
        require(self.warm_lr is None or self.warm_lr > 0, f"model.warm_lr must be > 0 or null, got {self.warm_lr}")
        require(self.warm_patience is None or self.warm_patience >= 1,
                f"model.warm_patience must be >= 1 or null, got {self.warm_patience}")
        require(self.warm_lr_drops is None or self.warm_lr_drops >= 0,
                f"model.warm_lr_drops must be >= 0 or null, got {self.warm_lr_drops}")
        require(all(h >= 1 for h in self.hidden), f"model.hidden must be positive layer sizes, got {self.hidden}")
        require(0.0 < self.valid_frac < 1.0, f"model.valid_frac must be in (0, 1), got {self.valid_frac}")
        require(self.valid_split in ("draw", "fixed"),
                f"model.valid_split={self.valid_split!r} is not one of draw, fixed")
        for key in ("first", "last"):
            value = getattr(self, key)
            require(value is None or value >= 0, f"model.{key} must be >= 0 or null, got {value}")


PROPAGATIONS = ("TS1", "TSinf", "mean")


@MODELS.schema("ensemble")
@dataclass
class EnsembleConfig(ModelConfig):
    """E members of one MDN config and how their predictions are propagated."""

    kind: str = "ensemble"
    members: int = 5  # E
    member: MDNConfig = field(default_factory=MDNConfig)  # every member's model and fit
    propagation: str = "TS1"  # TS1 | TSinf | mean
    bootstrap: bool = True  # False: every member fits all transitions (inits still differ)

    def check(self) -> None:
        """Range checks of the ensemble and of its members' model."""
        require(self.members >= 1, f"model.members must be >= 1, got {self.members}")
        require(self.propagation in PROPAGATIONS,
                f"model.propagation={self.propagation!r} is not one of {', '.join(PROPAGATIONS)}")
        self.member.check()


@MODELS.schema("oracle")
@dataclass
class OracleConfig(ModelConfig):
    """``model=oracle``: the system's own dynamics, no knobs."""

    kind: str = "oracle"
