"""The planners' schemas (``planner=``): random shooting (gne/planning/shooting.py), CEM
(gne/planning/cem.py) and POPLIN (gne/planning/poplin.py), with the knobs every planner
takes (gne/planning/mppi.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from gne.config import NEUTRAL, PlannerConfig, positive, require
from gne.registry import PLANNERS

AGGREGATES = ("best", "mppi")


@dataclass
class ActionChoiceConfig(PlannerConfig):
    """How a planner chooses its action from its scored rollouts (``aggregate``: the best
    rollout's first action, or MPPI's weighted one at ``temperature``) and whether it keeps the
    last decision's best sequence as a row (``keep_best``): the base of every planner schema
    that takes them (RS, CEM, POPLIN). NEUTRAL: at their defaults the planner is the one before
    them, bit for bit, and they stay out of the hash."""

    aggregate: str = field(default="best", metadata=NEUTRAL)  # best | mppi
    temperature: float = field(default=1.0, metadata=NEUTRAL)  # MPPI's λ, in score units
    keep_best: bool = field(default=False, metadata=NEUTRAL)  # iCEM: last best, shifted, as a row

    def check(self) -> None:
        """Range checks: a known ``aggregate`` and a temperature > 0."""
        require(self.aggregate in AGGREGATES,
                f"planner.aggregate={self.aggregate!r} is not one of {', '.join(AGGREGATES)}")
        require(self.temperature > 0, f"planner.temperature must be > 0, got {self.temperature}")


def check_sampling(elites: float, min_prob: float, min_std: float) -> None:
    """The shared knobs: ``elites`` a fraction in (0, 1) or a whole count, the floors >= 0."""
    require(0 < elites < 1 or (elites >= 1 and float(elites).is_integer()),
            f"planner.elites must be a fraction in (0, 1) or a whole count >= 1, got {elites}")
    require(0 <= min_prob < 1, f"planner.min_prob must be in [0, 1), got {min_prob}")
    require(min_std >= 0, f"planner.min_std must be >= 0, got {min_std}")


@PLANNERS.schema("rs")
@dataclass
class RSConfig(ActionChoiceConfig):
    """``planner=rs``'s knobs: those of every planner, and ``compile``."""
    PLAIN: ClassVar[bool] = True
    kind: str = "rs"
    # the rollout as one compiled graph (gne/planning/compiled.py): other draws, so in the hash when on
    compile: bool = field(default=False, metadata=NEUTRAL)

    def check(self) -> None:
        """Range checks; the compiled rollout refuses ``keep_best``."""
        super().check()
        require(not (self.compile and self.keep_best),
                "planner.compile=true compiles the plain rollout: it does not combine with "
                "planner.keep_best=true (planner=rs_compiled compiles it: use planner=rs)")


@PLANNERS.schema("cem")
@dataclass
class CEMConfig(ActionChoiceConfig):
    """``planner=cem``'s knobs (gne/planning/cem.py's docstring)."""
    SHOOTS: ClassVar[bool] = False  # it samples its own action sequences
    kind: str = "cem"
    iterations: int = 5  # the paper's 5 (Appendix C.2)
    elites: float = 0.1  # a fraction of n in (0, 1), or a count >= 1
    init_std: float = 0.5  # initial std, in units of the action half-range (PETS: range/4)
    momentum: float = 0.1  # α: new = α·old + (1 − α)·elite fit (PETS' 0.1); 0 = none
    warm_start: bool = True  # start from the previous decision's mean shifted one step
    min_std: float = 0.0  # std floor, in units of the half-range (continuous)
    min_prob: float = 0.0  # probability floor of every action at every step (discrete)

    def check(self) -> None:
        """Range checks of CEM's knobs (and the action-choice ones it inherits)."""
        super().check()
        require(self.iterations >= 1, f"planner.iterations must be >= 1, got {self.iterations}")
        check_sampling(self.elites, self.min_prob, self.min_std)
        require(self.init_std > 0, f"planner.init_std must be > 0, got {self.init_std}")
        require(0 <= self.momentum < 1, f"planner.momentum must be in [0, 1), got {self.momentum}")


@PLANNERS.schema("poplin")
@dataclass
class POPLINConfig(ActionChoiceConfig):
    """``planner=poplin``'s knobs (gne/planning/poplin.py's docstring)."""
    kind: str = "poplin"
    iterations: int = 2  # CEM iterations after the proposals
    fraction: float = 0.5  # share of n that the proposals (iteration 0) get
    samples: int = 0  # sequences per CEM iteration; 0: the n − n0 left, split evenly
    elites: float = 0.1  # a fraction in (0, 1) of each iteration's rollouts, or a count >= 1
    min_prob: float = 0.05  # probability floor of every action at every step (discrete)
    min_std: float = 0.05  # std floor, in units of the action half-range (continuous)

    def check(self) -> None:
        """Range checks, and a split of the budget the knobs can make."""
        super().check()
        positive(self, "planner", "iterations")
        require(0 < self.fraction <= 1, f"planner.fraction must be in (0, 1], got {self.fraction}")
        require(self.samples >= 0, f"planner.samples must be >= 0, got {self.samples}")
        require(self.fraction < 1 or self.samples >= 1,
                "planner.fraction=1 leaves no rollouts for the CEM iterations: set planner.samples >= 1 "
                "(sequences per iteration, beyond the budget) or planner.fraction < 1")
        check_sampling(self.elites, self.min_prob, self.min_std)
