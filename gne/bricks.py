"""The seams: one small protocol per brick, and the registry that finds an implementation
from its config schema.

Every brick (model, guide, explorer, planner, value, runner) has a base config schema
(a dataclass, in ``gne/config.py``) and implementations that each bring their own schema,
a subclass of the base registered under ``base_<name>`` in Hydra's ConfigStore, so the
group's yaml starts with ``defaults: [base_<name>]``. The implementation registers itself
for that schema::

    @GUIDES.register(DQNConfig)
    class DQNGuide: ...

and ``GUIDES.make(cfg.guide, ...)`` builds whatever the composed config names. An
implementation may declare ``SMOKE``: the overrides under which a smoke run
(``budget=smoke``) uses it, quickly — the contract tests (tests/test_contracts.py) run every
registered implementation that way: records N+1 points, the paper-style name, same seed ->
same numbers, a killed run resumes to the numbers of an uninterrupted one. Nothing in
``run.py`` or ``actors.py`` tests a brick's ``kind``. Every module of the brick packages is
imported by :func:`load_bricks`, so a new brick is one new file plus one yaml.
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Generic, Optional, Protocol, TypeVar, runtime_checkable

import numpy as np
import torch

from gne.errors import BrickError

# -- the protocols -------------------------------------------------------------------------

Step = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (obs [n, d_s], act) -> next obs
Reward = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]  # -> [n]


@runtime_checkable
class Guide(Protocol):
    """ξ: a model-free policy trained on the model (Dyna-style).

    Built as ``GUIDES.make(cfg.guide, system, seed=seed)``; raises ConfigError when the
    system's action space is not the one it serves. ``sb3(cfg, env, seed)`` (a
    staticmethod) returns the stable-baselines3 algorithm with this guide's knobs on any
    env: the model-free runner trains it on the real system, and resumes it with
    ``SB3.load`` (``SB3``: the class ``sb3`` returns).
    """

    NAME: ClassVar[str]  # the guide's part of the agent name: "DQN", "SAC"
    SB3: ClassVar[type]  # the stable-baselines3 class sb3() builds
    DISCRETE: ClassVar[bool]  # True: discrete actions; False: a Box

    def learn(self, model: Any, traces: list) -> dict[str, float]:
        """MFRL(ξ_prev, p̂, 𝒯): train on the newest model; returns stats to log."""

    def dist(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        """The action distribution the explorers heat: Categorical(logits = Q̃) for a
        Q-learner, Normal(μ(s), σ(s)) for a Gaussian policy; batched over obs [n, d_s].
        A discrete guide may also define ``log_probs(obs)`` = ``dist(obs).logits``, bit for
        bit, without building the distribution: heating uses it where it exists."""

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) [n] for BOOTSTRAP."""

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide: argmax_a Q(s, a), or μ(s)."""

    def state_dict(self) -> Optional[dict]: ...

    def load_state_dict(self, state: Optional[dict]) -> None: ...


@runtime_checkable
class Explorer(Protocol):
    """n shooting policies ρ_1..ρ_n as one batched call: obs [n, d_s] -> actions [n, ...].

    ``params`` is the per-row parameter that is recorded for the winning rollout
    (temperature T_i or ε_i), None when rows do not differ. Built as
    ``EXPLORERS.make(cfg.explorer, action_space, n, guide)``. Class attributes:
    ``NEEDS_GUIDE`` (it decorates a guide), ``PLANS`` (False only for ``none``: the greedy
    guide acts alone, MBPO); ``label(cfg)`` (a classmethod) is its part of the agent name
    ("Guide&Explore", "EpsGreedyExplore(ε=0.4)", None for π0).
    """

    params: Optional[np.ndarray]

    def __call__(self, obs: torch.Tensor) -> torch.Tensor: ...


@dataclass
class Plan:
    action: torch.Tensor  # a_1* of the chosen sequence
    info: dict[str, float] = field(default_factory=dict)  # per decision, kept in the trace


@runtime_checkable
class Planner(Protocol):
    """TRAJOPT: choose the next action from state s [d_s] by imagined rollouts.

    Built once per episode as ``PLANNERS.make(cfg.planner, n, L, explorer, action_space)``
    (a planner may carry state from one decision to the next, e.g. CEM's warm start).
    ``agent_name(cfg, n, L, explorer_label, guide_name)`` (a classmethod) names the agent:
    ``RSActor(n=100,L=10)``, ``DQN(n=100,L=10)-Guide&Explore``, ``CEMActor(n=500,L=20,i=5)``.
    ``plan`` returns the action and per-decision info (e.g. ``winner``, ``winner_param``).
    """

    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: "Score") -> Plan: ...


@runtime_checkable
class Score(Protocol):
    """The value of each rollout: (rewards [n, L], last obs [n, d_s]) -> [n]."""

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor) -> torch.Tensor: ...


Policy = Callable[[np.ndarray], Any]  # real-system observation -> action or (action, info)


@runtime_checkable
class Actor(Protocol):
    """ACTOR: builds the policy deployed on the real system for the next episode."""

    name: str

    def update(self, model: Any, traces: list) -> tuple[Policy, dict[str, float]]: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


@runtime_checkable
class Runner(Protocol):
    """What one (config, seed) run executes, built as ``Runner(cfg, system)``.

    ``uses(cfg)``: the config groups (or sub-dicts) that can change its numbers (the config
    hash); ``agent_name(cfg)``: the paper's name; ``restore(state)``: the checkpoint of the
    last logged episode, before ``run`` resumes; ``run(log, traces)``: every episode through
    ``log(τ, trace, stats, state)``, the traces of the restored episodes given; returns the
    per-episode mean rewards of the whole run."""

    name: str

    @staticmethod
    def agent_name(cfg: Any) -> str: ...

    @staticmethod
    def uses(cfg: Any) -> dict[str, Any]: ...

    def restore(self, state: dict) -> None: ...

    def run(self, log: Any, traces: Optional[list] = None) -> list[float]: ...


# -- the registry ----------------------------------------------------------------------------

T = TypeVar("T")


class Registry(Generic[T]):
    """Implementations of one brick, keyed by their config schema (a dataclass type)."""

    def __init__(self, brick: str):
        self.brick = brick
        self._impl: dict[type, type] = {}
        self.names: dict[type, str] = {}  # schema -> its option name in conf/<brick>/

    def register(self, schema: type, name: Optional[str] = None) -> Callable[[type[T]], type[T]]:
        """Class decorator: ``cls`` implements ``schema``; with ``name``, the schema is also
        stored in Hydra's ConfigStore as ``<brick>/base_<name>`` for the yaml's defaults."""

        def deco(cls: type[T]) -> type[T]:
            if schema in self._impl and self._impl[schema] is not cls:
                raise BrickError(f"{self.brick} schema {schema.__name__} registered twice")
            self._impl[schema] = cls
            if name is not None:
                self.names[schema] = name
                from hydra.core.config_store import ConfigStore

                ConfigStore.instance().store(group=self.brick, name=f"base_{name}", node=schema)
            return cls

        return deco

    def get(self, cfg: Any) -> type[T]:
        for klass in type(cfg).__mro__:  # a schema subclass inherits its parent's brick
            if klass in self._impl:
                return self._impl[klass]
        known = ", ".join(sorted(s.__name__ for s in self._impl))
        raise BrickError(f"no {self.brick} is registered for {type(cfg).__name__} (known: {known})")

    def make(self, cfg: Any, *args: Any, **kwargs: Any) -> T:
        factory: Callable[..., T] = self.get(cfg)  # implementations take (cfg, ...)
        return factory(cfg, *args, **kwargs)

    def options(self) -> list[tuple[str, type]]:
        """(option name, implementation) of every schema registered with a name."""
        return [(self.names[s], c) for s, c in self._impl.items() if s in self.names]

    def schemas(self) -> list[type]:
        return list(self._impl)

    def __iter__(self):
        return iter(self._impl.items())


MODELS: Registry = Registry("model")
GUIDES: Registry = Registry("guide")
EXPLORERS: Registry = Registry("explorer")
PLANNERS: Registry = Registry("planner")
VALUES: Registry = Registry("value")
RUNNERS: Registry = Registry("runner")

BRICK_PACKAGES = ("gne.models", "gne.guides", "gne.explorers", "gne.planning", "gne.runners")
_loaded = False


def load_bricks() -> None:
    """Import every module of the brick packages, so that each registers itself."""
    global _loaded
    if _loaded:
        return
    for pkg_name in BRICK_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for info in pkgutil.iter_modules(pkg.__path__):
            importlib.import_module(f"{pkg_name}.{info.name}")
    _loaded = True
