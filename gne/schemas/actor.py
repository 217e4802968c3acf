"""The actors' schemas (``actor=``, gne/actors.py): TRAJOPT over the explorer's shooting
policies (``planning``) and the guide alone (``greedy``, MBPO(guide)). Each says which bricks
it takes (``check_bricks``) and whether it trains a guide, before any work."""
from __future__ import annotations

from dataclasses import dataclass, fields

from gne.config import ActorConfig, BrickConfig, Bricks, require
from gne.errors import ConfigError
from gne.registry import ACTORS


def _ignored(bricks: dict[str, BrickConfig]) -> list[str]:
    """``group=option`` of each brick that is not its group's plain option (``PLAIN``:
    explorer=random or none, planner=rs, value=total) at its defaults: the bricks a user chose."""
    # whether the rollout is compiled says how it runs, not a choice the greedy actor ignores
    not_choices = {"kind", "compile"}
    out = []
    for group, cfg in bricks.items():
        at_defaults = all(vars(cfg)[f.name] == f.default for f in fields(cfg) if f.name not in not_choices)
        if not type(cfg).PLAIN or not at_defaults:
            out.append(f"{group}={cfg.kind}" + ("" if at_defaults else " (with its knobs set)"))
    return out


@dataclass
class GuideActorConfig(ActorConfig):
    """What both actors share: a guide they need must not be ``guide=none``."""

    def check_bricks(self, b: Bricks) -> None:
        if self.needs_guide(b) and b.guide.NULL:
            raise ConfigError(f"actor={self.kind} with explorer={b.explorer.kind} and "
                              f"value={b.value.kind} needs a guide, and guide={b.guide.kind}: "
                              "set guide=dqn (discrete actions) or guide=sac (continuous)")


@ACTORS.schema("planning")
@dataclass
class PlanningConfig(GuideActorConfig):
    kind: str = "planning"

    def needs_guide(self, b: Bricks) -> bool:
        return b.explorer.NEEDS_GUIDE or b.value.NEEDS_GUIDE

    def check_bricks(self, b: Bricks) -> None:
        if b.explorer.NULL:
            raise ConfigError(f"actor={self.kind} plans over the explorer's shooting policies and "
                              f"explorer={b.explorer.kind} has none: set explorer=random, heating or "
                              "epsgreedy, or drop actor=planning (explorer=none is the greedy guide alone)")
        require(b.planner.SHOOTS or not b.explorer.NEEDS_GUIDE,
                f"planner={b.planner.kind} samples its own action sequences and uses no shooting policies: "
                f"it takes explorer=random, got explorer={b.explorer.kind}")
        # the compiled rollout has no disagreement to read (gne/planning/compiled.py): say so
        # before any work, not at the first decision
        require(not (getattr(b.planner, "compile", False) and getattr(b.value, "kappa", 0.0)),
                "planner.compile=true compiles the plain rollout: it does not combine with value.kappa "
                "(planner=rs_compiled compiles it: use planner=rs)")
        super().check_bricks(b)


@ACTORS.schema("greedy")
@dataclass
class GreedyConfig(GuideActorConfig):
    kind: str = "greedy"

    def needs_guide(self, b: Bricks) -> bool:
        return True

    def check_bricks(self, b: Bricks) -> None:
        ignored = _ignored({"explorer": b.explorer, "planner": b.planner, "value": b.value})
        if ignored:
            raise ConfigError(f"actor={self.kind} plays the guide alone (MBPO(guide)) and would ignore "
                              f"{', '.join(ignored)}: drop {'them' if len(ignored) > 1 else 'it'}, or plan "
                              "with them by actor=planning")
        super().check_bricks(b)
