"""The seams: one small protocol per brick, and the registry that finds an implementation
from its config schema.

Every brick (model, guide, explorer, planner, value, actor, runner) has a base config schema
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

Where an option is "none of it" (``guide=none``), its schema is registered with
:meth:`Registry.option` and has no implementation; an actor that needs the brick says so
before any work.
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
# An implementation subclasses its protocol, so it inherits the defaults of the optional
# capabilities declared here: nothing outside a brick probes it with getattr.

Step = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (obs [n, d_s], act [n, ...]) -> next obs [n, d_s]
Reward = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]  # (obs, act, next obs) -> [n]
Spread = Callable[[], Optional[torch.Tensor]]  # () -> the last step's disagreement [n] or None
Info = dict[str, float]  # per decision, kept in the trace (e.g. ``winner``, ``winner_param``)


@runtime_checkable
class Model(Protocol):
    """p̂, the system model: LEARN and a batched one-step prediction.

    Built as ``MODELS.make(cfg.model, system, device=device)``.
    """

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    LEARNS: ClassVar[bool] = True  # False: nothing is learned (the true dynamics); the loop skips LEARN

    def fit(self, traces: list) -> dict[str, float]:
        """LEARN(𝒯): fit on the traces so far (the model picks its own subset).

        Args:
            traces: every :class:`~gne.traces.Trace` so far, oldest first.
        Returns:
            stats to log (``fit_seconds``, losses, ...).
        """
        ...

    def step(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """One imagined step for a whole batch, in one forward.

        Args:
            obs: [n, d_s] observations.
            act: [n] discrete actions or [n, d_a] continuous ones.
        Returns:
            [n, d_s] next observations.
        """
        ...

    def disagreement(self) -> Optional[torch.Tensor]:
        """The members' disagreement of the last :meth:`step`, [n] (an ensemble); None for
        a model without members."""
        return None

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


@runtime_checkable
class Guide(Protocol):
    """ξ: a model-free policy trained on the model (Dyna-style).

    Built as ``GUIDES.make(cfg.guide, system, seed=seed, device=device)``; raises
    ConfigError when the system's action space is not the one it serves. ``sb3(cfg, env,
    seed)`` (a staticmethod) returns the stable-baselines3 algorithm with this guide's knobs
    on any env: the model-free runner trains it on the real system, and resumes it with
    ``SB3.load`` (``SB3``: the class ``sb3`` returns).
    """

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    NAME: ClassVar[str]  # the guide's part of the agent name: "DQN", "SAC"
    SB3: ClassVar[type]  # the stable-baselines3 class sb3() builds
    DISCRETE: ClassVar[bool]  # True: discrete actions; False: a Box

    def learn(self, model: Model, traces: list) -> dict[str, float]:
        """MFRL(ξ_prev, p̂, 𝒯): train on the newest model; returns stats to log."""
        ...

    def dist(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        """The action distribution the explorers heat.

        Args:
            obs: [n, d_s].
        Returns:
            Categorical(logits = Q̃) [n, |A|] for a Q-learner, Normal(μ(s), σ(s)) [n, d_a]
            for a Gaussian policy.
        """
        ...

    def log_probs(self, obs: torch.Tensor) -> torch.Tensor:
        """log ρ(·|s) of a discrete guide, [n, |A|]: ``dist(obs).logits``. A guide may
        compute it faster without building the distribution, bit for bit the same."""
        dist = self.dist(obs)
        assert isinstance(dist, torch.distributions.Categorical), "log_probs is for discrete guides"
        return dist.logits

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) [n] of obs [n, d_s], for BOOTSTRAP."""
        ...

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide on obs [n, d_s]: argmax_a Q(s, a) [n], or μ(s) [n, d_a]."""
        ...

    def state_dict(self) -> Optional[dict]: ...

    def load_state_dict(self, state: Optional[dict]) -> None: ...


@runtime_checkable
class Explorer(Protocol):
    """n shooting policies ρ_1..ρ_n as one batched call (row i is ρ_i).

    Built as ``EXPLORERS.make(cfg.explorer, action_space, n, guide)``.
    """

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    NEEDS_GUIDE: ClassVar[bool] = False  # True: it decorates a guide (the actor builds one)
    # the per-row parameter recorded for the winning rollout (temperature T_i or ε_i), [n];
    # None when the rows do not differ
    params: Optional[np.ndarray] = None

    @classmethod
    def label(cls, cfg: Any) -> Optional[str]:
        """Its part of the agent name ("Guide&Explore", "EpsGreedyExplore(ε=0.4)"); None for π0."""
        return None

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """Args: obs [n, d_s]. Returns: actions [n] (discrete) or [n, d_a]."""
        ...


@dataclass
class Plan:
    """A decision: the action to play and what to record of it."""

    action: torch.Tensor  # a_1* of the chosen sequence: [] (discrete) or [d_a]
    info: Info = field(default_factory=dict)


@runtime_checkable
class Score(Protocol):
    """The value of each rollout (TOTALREWARD, BOOTSTRAP)."""

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    NEEDS_GUIDE: ClassVar[bool] = False  # True: it reads the guide's value
    wants_spread: bool = False  # True: it reads the model's disagreement (planners pass it)

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Args: rewards [n, L], last_obs [n, d_s] (s_{L+1}), spread [n, L] the model's
        per-step disagreement (None: not asked for, or a model without members).
        Returns: scores [n]."""
        ...


@runtime_checkable
class Planner(Protocol):
    """TRAJOPT: choose the next action from state s by imagined rollouts.

    Built once per episode as ``PLANNERS.make(cfg.planner, n, L, explorer, action_space)``
    (a planner may carry state from one decision to the next, e.g. CEM's warm start).
    """

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    @classmethod
    def agent_name(cls, cfg: Any, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        """The agent's paper-style name: ``RSActor(n=100,L=10)``,
        ``DQN(n=100,L=10)-Guide&Explore``, ``CEMActor(n=500,L=20,i=5)``."""
        ...

    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
             spread: Optional[Spread] = None) -> Plan:
        """Args: s [d_s] the real system's state; ``step`` the model's batched step;
        ``reward`` the system's batched reward; ``score`` the rollouts' value; ``spread``
        the model's :meth:`Model.disagreement` (read after each step when the score wants it).
        Returns: the action and per-decision info."""
        ...


# the deployed policy: a real-system observation [d_s] -> (action, per-decision info)
Policy = Callable[[np.ndarray], "tuple[Any, Info]"]


@runtime_checkable
class Actor(Protocol):
    """ACTOR: builds the policy deployed on the real system for the next episode.

    Built as ``ACTORS.get(cfg.actor)(cfg, system, device)`` (it reads the whole config).
    """

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    name: str  # the paper-style agent name (tag ``gne.agent``)

    @classmethod
    def agent_name(cls, cfg: Any) -> str:
        """The paper-style name of the agent ``cfg`` runs; each brick names its own part."""
        ...

    @classmethod
    def uses(cls, cfg: Any) -> dict[str, Any]:
        """The config groups (or sub-dicts) whose knobs can change what it does (the hash)."""
        ...

    def update(self, model: Model, traces: list) -> tuple[Policy, dict[str, float]]:
        """Train (or continue) the guide on the newest model; returns the real-system
        policy and stats to log."""
        ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


@runtime_checkable
class Runner(Protocol):
    """What one (config, seed) run executes, built as ``Runner(cfg, system)``."""

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly

    name: str  # the paper-style agent name
    # "learning": every episode learns from the ones before (a learning curve, MRCP);
    # "test": nothing is learned (the true dynamics), every episode after τ = 0 is a test
    episodes: str = "learning"

    @staticmethod
    def agent_name(cfg: Any) -> str: ...

    @staticmethod
    def uses(cfg: Any) -> dict[str, Any]:
        """The config groups (or sub-dicts) that can change its numbers (the config hash)."""
        ...

    def restore(self, state: dict) -> None:
        """Load the checkpoint of the last logged episode, before ``run`` resumes."""
        ...

    def deployable(self) -> Optional[tuple[Model, "Actor"]]:
        """(model, actor) as the run leaves them, for the actor logged as an MLflow model
        (``tracking.log_actor``); None where the run deploys no planner on a model."""
        return None

    def run(self, log: Any, traces: Optional[list] = None) -> list[float]:
        """Every episode through ``log(τ, trace, stats, state)``, the traces of the restored
        episodes given; returns the per-episode mean rewards of the whole run."""
        ...


# -- the registry ----------------------------------------------------------------------------

T = TypeVar("T")


class Registry(Generic[T]):
    """Implementations of one brick, keyed by their config schema (a dataclass type)."""

    def __init__(self, brick: str):
        self.brick = brick
        self._impl: dict[type, type] = {}
        self.names: dict[type, str] = {}  # schema -> its option name in conf/<brick>/
        self.bare: dict[type, str] = {}  # schemas of options without an implementation ("none")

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

    def option(self, schema: type, name: str) -> None:
        """A config option without an implementation (``guide=none``: no guide): stored as
        ``<brick>/base_<name>`` like the others; :meth:`implemented` is False for it."""
        from hydra.core.config_store import ConfigStore

        self.bare[schema] = name
        ConfigStore.instance().store(group=self.brick, name=f"base_{name}", node=schema)

    def implemented(self, cfg: Any) -> bool:
        """Whether an implementation is registered for ``cfg``'s schema."""
        return any(klass in self._impl for klass in type(cfg).__mro__)

    def get(self, cfg: Any) -> type[T]:
        for klass in type(cfg).__mro__:  # a schema subclass inherits its parent's brick
            if klass in self._impl:
                return self._impl[klass]
        known = ", ".join(sorted(s.__name__ for s in self._impl))
        bases = ", ".join(f"base_{n}" for n in sorted(self.names.values()))
        kind = getattr(cfg, "kind", "?")  # any schema: a dataclass of the brick's group
        raise BrickError(f"no {self.brick} is registered for {type(cfg).__name__} (known: {known}): "
                         f"conf/{self.brick}/ yaml of {self.brick}.kind={kind} must start with a "
                         f"`defaults:` list naming its schema, one of {bases}")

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
ACTORS: Registry = Registry("actor")
RUNNERS: Registry = Registry("runner")

BRICK_PACKAGES = ("gne.models", "gne.guides", "gne.explorers", "gne.planning", "gne.runners")
BRICK_MODULES = ("gne.actors",)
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
    for name in BRICK_MODULES:
        importlib.import_module(name)
    _loaded = True
