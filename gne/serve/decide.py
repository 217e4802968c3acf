"""The deployed actor's decisions: the loop's actor, plus a deadline and what each decision
predicts (the chosen rollout's temperature or ε, its predicted return, the model's predicted
next observation).

Without a deadline a decision is the loop's own call, ``planner.plan(s, model.step, reward,
score, spread=model.disagreement)`` on the episode's planner, so every planner and value
knob (``aggregate``, ``temperature``, ``keep_best``, ``kappa``, CEM's warm start) acts as
in the loop. With one, random shooting plans by ``RandomShooting.shoot``: TRAJOPT
(``gne.planning.shooting.trajopt``) with the same calls in the same order, so the same RNG
draws and the same action for the same seed, that stops after the rollout step during which
the deadline passed and scores the rollouts on the steps done (at least one): the best
action so far.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
import torch

from gne.actors import PlanningActor, make_actor
from gne.bricks import EXPLORERS, MODELS, PLANNERS, Score
from gne.config import (
    ActorConfig,
    BudgetConfig,
    EnvConfig,
    ExplorerConfig,
    GuideConfig,
    ModelConfig,
    PlannerConfig,
    ValueConfig,
)
from gne.loop import seed_everything
from gne.planning.shooting import RandomShooting, wants_spread
from gne.systems import System
from gne.systems.spec import LOGGED, ActionsConfig, ObservableConfig, SystemConfig, spec_system


@dataclass
class DeployConfig:
    """What the deployed actor is made of (the bricks' configs as the run composed them)."""

    system: SystemConfig
    budget: BudgetConfig
    model: ModelConfig
    guide: GuideConfig
    explorer: ExplorerConfig
    planner: PlannerConfig
    value: ValueConfig
    actor: ActorConfig
    seed: int = 0
    device: str = "cpu"
    meta: dict[str, Any] = field(default_factory=dict)  # the run it came from, its errors


def system_of_env(env: EnvConfig, T: int) -> SystemConfig:
    """The system file of a benchmark system, so that a loop run's actor deploys as a fit's.

    Args:
        env: the benchmark system (a gymnasium env and its reward).
        T: the live-test length.
    Returns:
        its spaces, reward (a logged one with its reward model) and r̄, the observables
        named ``obs_0``, ``obs_1``, ... (a gymnasium observation has no names).
    """
    import gymnasium as gym

    from gne.systems import make_system

    spaces = make_system(env, T).env
    box = spaces.observation_space
    assert isinstance(box, gym.spaces.Box), f"env {env.name!r}: the observation space is not a Box"
    obs = [ObservableConfig(name=f"obs_{i}", low=float(lo) if np.isfinite(lo) else None,
                            high=float(hi) if np.isfinite(hi) else None)
           for i, (lo, hi) in enumerate(zip(box.low.reshape(-1), box.high.reshape(-1), strict=True))]
    space = spaces.action_space
    if isinstance(space, gym.spaces.Discrete):
        actions = ActionsConfig(n=int(space.n), names=["action"])
    else:
        assert isinstance(space, gym.spaces.Box), f"env {env.name!r}: the action space is neither Discrete nor Box"
        low, high = space.low.reshape(-1), space.high.reshape(-1)
        actions = ActionsConfig(low=[float(v) for v in low], high=[float(v) for v in high],
                                names=[f"action_{j}" for j in range(len(low))])
    return SystemConfig(name=env.name, observations=obs, actions=actions, T=T, reward=env.reward, rbar=env.rbar,
                        reward_model=env.reward_model)


class Recorded(Score):
    """A score that keeps the scores it last returned (the served ``predicted_return``);
    it scores as the score it wraps, spread included."""

    def __init__(self, score: Score):
        self.score, self.last = score, torch.empty(0)
        self.wants_spread = wants_spread(score)

    def __call__(self, rewards: torch.Tensor, last_obs: torch.Tensor,
                 spread: Optional[torch.Tensor] = None) -> torch.Tensor:
        self.last = self.score(rewards, last_obs) if spread is None else self.score(rewards, last_obs, spread)
        return self.last


class Decider:
    """The actor of a run, rebuilt from its configs and state: ``decide(obs)`` per step.

    It plans as the loop's :class:`~gne.actors.PlanningActor` does: the same explorer,
    planner and score objects, the model's disagreement as the spread. The planner is the
    episode's (the loop makes one per episode): :meth:`begin` starts an episode, fresh
    planner state (CEM's warm start, ``keep_best``'s last sequence) and every RNG reseeded.
    """

    def __init__(self, cfg: DeployConfig, state: dict[str, Any]):
        self.cfg = cfg
        self.system: System = spec_system(cfg.system)
        if cfg.system.reward == LOGGED:
            self.system.reward.load_state_dict(state["reward"])  # type: ignore[attr-defined]
        self.model = MODELS.make(cfg.model, self.system, device=cfg.device)
        self.model.load_state_dict(state["model"])
        self.actor = make_actor(cfg, self.system, cfg.device)  # type: ignore[arg-type]
        self.actor.load_state_dict(state["actor"])
        self.plans = isinstance(self.actor, PlanningActor)
        self.device = torch.device(cfg.device)
        self.new_planner()

    def new_planner(self) -> None:
        """The explorer and planner of a new episode, as ``PlanningActor.policy`` makes them."""
        if self.plans:
            b, space = self.cfg.budget, self.system.env.action_space
            self.explorer = EXPLORERS.make(self.cfg.explorer, space, b.n, self.actor.guide)
            self.planner = PLANNERS.make(self.cfg.planner, b.n, b.L, self.explorer, space)
            self.params: Optional[np.ndarray] = getattr(self.explorer, "params", None)

    @property
    def deadline_capable(self) -> bool:
        """Eager random shooting can stop early; other planners, and a compiled rollout
        (``planner.compile``: one graph), always plan in full."""
        return self.plans and isinstance(self.planner, RandomShooting) and not self.planner.cfg.compile

    def seed(self, seed: int) -> None:
        """Reseed every RNG, as the loop does at the start of an episode."""
        seed_everything(seed)

    def begin(self, seed: int) -> None:
        """A new episode: a fresh planner, every RNG reseeded (the loop's per-episode start)."""
        self.new_planner()
        self.seed(seed)

    def _predicted(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The model's next observation for the played action, its draws (an ensemble's
        member, a stochastic sample) off the RNG stream the next decisions use, so that
        predicting changes none of them."""
        devices = [] if self.device.type != "cuda" else [self.device.index or 0]
        with torch.random.fork_rng(devices=devices), torch.inference_mode():
            return self.model.step(obs.reshape(1, -1), action.reshape(1, *action.shape))[0]

    def decide(self, s: np.ndarray, deadline: Optional[float] = None) -> dict[str, Any]:
        """One decision.

        Args:
            s: the observation [d_s].
            deadline: as for :func:`gne.planning.shooting.trajopt`.
        Returns:
            the action, ``winner_param``, ``predicted_return``, ``predicted_next`` [d_s],
            ``planned_steps``, ``deadline_hit`` and ``decision_ms``.
        """
        t0 = time.perf_counter()
        obs = torch.as_tensor(np.asarray(s, dtype=np.float32), device=self.device)
        b, sysm = self.cfg.budget, self.system
        param, value, steps = float("nan"), float("nan"), 0
        nxt: Optional[torch.Tensor] = None
        if not self.plans:  # MBPO(guide): the greedy guide, the model predicts where it leads
            guide = self.actor.guide
            assert guide is not None, "MBPO(guide) needs a guide"
            action = guide.act(obs.reshape(1, -1))[0]
        else:
            score = Recorded(self.actor.score)  # type: ignore[attr-defined]
            if deadline is not None and isinstance(self.planner, RandomShooting):
                plan, shot = self.planner.shoot(obs, self.model.step, sysm.reward, score,
                                                self.model.disagreement, deadline)
                steps = shot.steps
                if self.planner.cfg.aggregate == "best" and shot.second is not None:
                    nxt = shot.second[shot.best]  # the played rollout's own s_2
            else:  # the loop's own call (PlanningActor.policy)
                plan = self.planner.plan(obs, self.model.step, sysm.reward, score, spread=self.model.disagreement)
                steps = b.L
            action = plan.action
            param = float(plan.info.get("winner_param", float("nan")))
            # the best rollout's score (CEM: over its iterations; MPPI plays a weighted action)
            best = plan.info.get("best_score")
            value = float(score.last[int(plan.info["winner"])] if best is None else best)
        if nxt is None:
            nxt = self._predicted(obs, action)
        a = action.cpu().numpy()
        return {"action": int(a) if sysm.discrete else a.astype(np.float32).reshape(-1),
                "winner_param": param, "predicted_return": value,
                "predicted_next": nxt.cpu().numpy().astype(np.float64).reshape(-1),
                "planned_steps": steps, "deadline_hit": bool(self.plans and steps < b.L),
                "decision_ms": 1e3 * (time.perf_counter() - t0)}


__all__ = ["Decider", "DeployConfig", "Recorded", "system_of_env"]
