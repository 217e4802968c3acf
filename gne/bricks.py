"""The seams: one small protocol per brick, and the registries that find an implementation
from its config schema.

Every brick (model, guide, explorer, planner, value, actor, runner) has a base config schema
(a dataclass, in ``gne/config.py``) and implementations that each bring their own schema,
a subclass of the base in :mod:`gne.schemas`, stored under ``base_<name>`` in Hydra's
ConfigStore, so the group's yaml starts with ``defaults: [base_<name>]``. The schema says
what validation needs to know of the brick (its knobs and ranges, and ``NULL`` /
``NEEDS_GUIDE`` below); the implementation registers itself for it::

    @GUIDES.schema("dqn")          # gne/schemas/guide.py
    class DQNConfig(GuideConfig): ...

    @GUIDES.register(DQNConfig)    # gne/guides/dqn.py
    class DQNGuide: ...

and ``GUIDES.make(cfg.guide, ...)`` builds whatever the composed config names; what the
contract tests run it with is declared on :class:`Brick`. Nothing in ``run.py`` or
``actors.py`` tests a brick's ``kind``. Every module of the brick packages is imported by
:func:`load_bricks` (when a registry is first asked for an implementation), so a new brick is
its schema, one new file and one yaml.

Where an option is "none of it" (``guide=none``, ``explorer=none``), it is a null brick:
registered like the others, its schema with ``NULL = True``; an actor that needs the brick
says so before any work.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Optional, Protocol, Sequence, runtime_checkable

import numpy as np
import torch

# re-exported: a brick finds its registry here, beside its protocol
from gne.registry import (  # noqa: F401
    ACTORS,
    EXPLORERS,
    GUIDES,
    MODELS,
    PLANNERS,
    RUNNERS,
    VALUES,
    Registry,
    load_bricks,
)

if TYPE_CHECKING:
    from gne.traces import Trace

# -- the protocols -------------------------------------------------------------------------
# An implementation subclasses its protocol, so it inherits the defaults of the optional
# capabilities declared here: nothing outside a brick probes it with getattr.

DISCRETE, CONTINUOUS = "discrete", "continuous"  # the action types a brick may serve


class Brick(Protocol):
    """What every brick declares for the contract tests (tests/test_contracts.py), which run
    each registered implementation at ``budget=smoke`` on one system of each action type it
    serves (Acrobot: discrete, Cartpole: continuous), once as it is and once per declared case:
    N+1 points recorded, the paper-style name, same seed -> same numbers, a killed run resumed
    to an uninterrupted one's numbers; on another action type it is refused before any work."""

    SMOKE: ClassVar[tuple[str, ...]] = ()  # overrides under which a smoke run uses it quickly
    # the action types it serves; on another, building it raises ConfigError before any work
    ACTIONS: ClassVar[tuple[str, ...]] = (DISCRETE, CONTINUOUS)
    # its further contract cases, each the overrides of one (e.g. ``("model.sampling=stochastic",)``)
    CASES: ClassVar[tuple[tuple[str, ...], ...]] = ()


Step = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (obs [n, d_s], act [n, ...]) -> next obs [n, d_s]
Spread = Callable[[], Optional[torch.Tensor]]  # () -> the last step's disagreement [n] or None
Info = dict[str, float]  # per decision, kept in the trace (e.g. ``winner``, ``winner_param``)


class Reward(Protocol):
    """r(s, a, s'), batched: a system's own torch function, or one learned from logged rewards
    (:class:`LearnedReward`)."""

    def __call__(self, obs: torch.Tensor, act: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """Args: obs [n, d_s], act [n] or [n, d_a], next_obs [n, d_s]. Returns: rewards [n]."""
        ...


@runtime_checkable
class LearnedReward(Reward, Protocol):
    """A reward fitted to the rewards a system logged (``reward: logged``;
    :mod:`gne.systems.reward` has the models)."""

    def learn(self, traces: Sequence[Any], seed: int = 0) -> dict[str, float]:
        """Fit afresh on every transition of ``traces`` and the rewards they logged, seeded
        by ``seed`` alone. Returns: the fit's figures (e.g. ``reward_fit_rmse``)."""
        ...

    def state_dict(self) -> dict:
        """The fitted reward's checkpoint (its weights or coefficients)."""
        ...

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s checkpoint exactly."""
        ...


@runtime_checkable
class Model(Brick, Protocol):
    """p̂, the system model: LEARN and a batched one-step prediction.

    Built as ``MODELS.make(cfg.model, system, device=device)``.
    """

    LEARNS: ClassVar[bool] = True  # False: nothing is learned (the true dynamics); the loop skips LEARN

    def fit(self, traces: list[Trace]) -> dict[str, float]:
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

    def state_dict(self) -> dict:
        """The model's checkpoint: weights, normalisation, what a warm fit continues from."""
        ...

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s checkpoint, so that the run goes on bit for bit."""
        ...


@runtime_checkable
class Guide(Brick, Protocol):
    """ξ: a model-free policy trained on the model (Dyna-style).

    Built as ``GUIDES.make(cfg.guide, system, seed=seed, device=device)`` (its torch reads on
    ``device``); raises ConfigError when the system's action space is not the one it serves
    (``ACTIONS``). What the runners and the served actor need of it is declared here, never
    probed: a guide the model-free runner can train (:meth:`model_free` None) has ``sb3(cfg,
    env, seed, device)`` (a staticmethod: the stable-baselines3 algorithm with this guide's
    knobs on any env), which the runner trains on the real system and resumes with
    ``SB3.load`` (``SB3``: the class ``sb3`` returns); :meth:`requirements` names what a
    checkpoint of it needs beyond torch's stack (SBX's: sbx-rl, jax).
    """

    NAME: ClassVar[str]  # the guide's part of the agent name: "DQN", "SAC"
    SB3: ClassVar[type]  # the stable-baselines3 class sb3() builds (a guide the model-free runner trains)

    @classmethod
    def model_free(cls, cfg: Any) -> Optional[str]:
        """None where ``sb3(cfg, ...)`` is what the model-free runner trains on the real
        system; else why not, with the advice (the runner's one-line refusal)."""
        return None

    @classmethod
    def requirements(cls, cfg: Any) -> tuple[str, ...]:
        """The distributions beyond torch's stack a checkpoint of it needs (a served actor pins them)."""
        return ()

    def learn(self, model: Model, traces: list[Trace]) -> dict[str, float]:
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

    def uncertain(self) -> bool:
        """Whether it models its value uncertainty σ_Q (:meth:`optimistic_value` reads it)."""
        return False

    def optimistic_value(self, obs: torch.Tensor, kappa: float) -> torch.Tensor:
        """max_a [Q(s, a) + κ·σ_Q(s, a)] [n] of obs [n, d_s]; without an uncertainty (σ_Q = 0)
        its :meth:`value`."""
        return self.value(obs)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide on obs [n, d_s]: argmax_a Q(s, a) [n], or μ(s) [n, d_a]."""
        ...

    def state_dict(self) -> Optional[dict]:
        """The guide's checkpoint (weights, optimisers, replay buffer where it is kept); None
        before it has learned."""
        ...

    def load_state_dict(self, state: Optional[dict]) -> None:
        """Restore :meth:`state_dict`'s checkpoint (None: nothing to restore), leaving the
        global RNGs as they are."""
        ...


@runtime_checkable
class Explorer(Brick, Protocol):
    """n shooting policies ρ_1..ρ_n as one batched call (row i is ρ_i).

    Built as ``EXPLORERS.make(cfg.explorer, action_space, n, guide)``.
    """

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
    value: float = math.nan  # the best rollout's score: its predicted return (NaN: no rollout)
    steps: int = 0  # imagined steps planned along the horizon, summed over the planner's iterations
    cut: bool = False  # a deadline ended the planning before its full plan


@runtime_checkable
class Score(Brick, Protocol):
    """The value of each rollout (TOTALREWARD, BOOTSTRAP)."""

    wants_spread: bool = False  # True: it reads the model's disagreement (planners pass it)

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Args: rewards [n, L], last_obs [n, d_s] (s_{L+1}), spread [n, L] the model's
        per-step disagreement (None: not asked for, or a model without members).
        Returns: scores [n]."""
        ...


@runtime_checkable
class Planner(Brick, Protocol):
    """TRAJOPT: choose the next action from state s by imagined rollouts.

    Built once per episode as ``PLANNERS.make(cfg.planner, n, L, explorer, action_space)``
    (a planner may carry state from one decision to the next, e.g. CEM's warm start).
    """

    @classmethod
    def agent_name(cls, cfg: Any, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        """The agent's paper-style name: ``RSActor(n=100,L=10)``,
        ``DQN(n=100,L=10)-Guide&Explore``, ``CEMActor(n=500,L=20,i=5)``."""
        ...

    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
             spread: Optional[Spread] = None, deadline: Optional[float] = None) -> Plan:
        """Args: s [d_s] the real system's state; ``step`` the model's batched step;
        ``reward`` the system's batched reward; ``score`` the rollouts' value; ``spread``
        the model's :meth:`Model.disagreement` (read after each step when the score wants it);
        ``deadline`` a ``time.perf_counter()`` value (the served actor's ``deadline_ms``):
        past it the planner stops at its next check and plays its best so far (None: it
        plans in full, the loop's call).
        Returns: the action, per-decision info, its predicted return and how far it planned."""
        ...


# the deployed policy: a real-system observation [d_s] -> (action, per-decision info)
Policy = Callable[[np.ndarray], "tuple[Any, Info]"]


@dataclass
class Decision:
    """One served decision (:meth:`EpisodePolicy.decide`): what the plant logs beside each step."""

    action: Any  # the system's action: an int (discrete) or [d_a]
    info: Info  # the planner's per-decision info (``winner_param``: the winning row's T_i or ε_i)
    predicted_return: float  # the best rollout's score (NaN: the actor does not plan)
    predicted_next: torch.Tensor  # [d_s] the model's next observation for the played action
    steps: int  # imagined steps planned (0: the actor does not plan)
    cut: bool  # a deadline ended the planning early


@runtime_checkable
class EpisodePolicy(Protocol):
    """An actor's policy for one episode (:meth:`Actor.policy`): a planner's state, e.g. CEM's
    warm start, lives from one decision to the next, and a new episode is a new policy."""

    def __call__(self, s: np.ndarray) -> tuple[Any, Info]:
        """The loop's call. Args: s [d_s]. Returns: the system's action and the decision's info."""
        ...

    def decide(self, s: np.ndarray, deadline: Optional[float] = None) -> Decision:
        """One served decision on s [d_s], as the loop's call plans it, with a deadline (as
        for :meth:`Planner.plan`) and what the decision predicts."""
        ...


@runtime_checkable
class Actor(Brick, Protocol):
    """ACTOR: builds the policy deployed on the real system for the next episode.

    Built as ``ACTORS.get(cfg.actor)(bricks, system, device)`` (:class:`gne.config.Bricks`).
    """

    name: str  # the paper-style agent name (tag ``gne.agent``)

    @classmethod
    def agent_name(cls, cfg: Any) -> str:
        """The paper-style name of the agent ``cfg`` runs; each brick names its own part."""
        ...

    @classmethod
    def uses(cls, cfg: Any) -> dict[str, Any]:
        """The config groups (or sub-dicts) whose knobs can change what it does (the hash)."""
        ...

    def update(self, model: Model, traces: list[Trace]) -> tuple[EpisodePolicy, dict[str, float]]:
        """Train (or continue) the guide on the newest model; returns the real-system policy and stats."""
        ...

    def policy(self, model: Model) -> EpisodePolicy:
        """A new episode's real-system policy on ``model``, with the guide as it is now."""
        ...

    def state_dict(self) -> dict:
        """The actor's checkpoint (its guide's, if any)."""
        ...

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s checkpoint."""
        ...


@runtime_checkable
class Runner(Brick, Protocol):
    """What one (config, seed) run executes, built as ``Runner(cfg, system)``."""

    name: str  # the paper-style agent name
    # "learning": each episode learns from the ones before; "test": nothing learned, τ ≥ 1 are tests
    episodes: str = "learning"

    @staticmethod
    def agent_name(cfg: Any) -> str:
        """The paper-style name of the agent ``cfg`` runs (tag ``gne.agent``)."""
        ...

    @staticmethod
    def uses(cfg: Any) -> dict[str, Any]:
        """The config groups (or sub-dicts) that can change its numbers (the config hash)."""
        ...

    def restore(self, state: dict) -> None:
        """Load the checkpoint of the last logged episode, before ``run`` resumes."""
        ...

    def deployable(self) -> Optional[tuple[Model, "Actor"]]:
        """(model, actor) as the run leaves them, for ``tracking.log_actor``; None: no planner on a model."""
        return None

    def run(self, log: Any, traces: Optional[list[Trace]] = None) -> list[float]:
        """Every episode through ``log(τ, trace, stats, state)`` (restored ones' traces given): MR(τ) of all."""
        ...
