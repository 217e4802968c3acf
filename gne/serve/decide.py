"""The deployed actor's decisions: the same bricks as the loop's actor, plus a deadline and
what each decision predicts (the chosen rollout's temperature or ε, its predicted return,
the model's predicted next observation).

:func:`deadline_trajopt` is TRAJOPT (``gne.planning.shooting.trajopt``) step for step — the
same calls in the same order, so the same RNG draws and the same action for the same seed —
that stops after the rollout step during which the deadline passed and scores the rollouts
on the steps done (at least one): the best action so far.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Optional

import numpy as np
import torch

from gne.actors import PlanningActor, make_actor
from gne.bricks import EXPLORERS, MODELS, PLANNERS, Reward, Score, Step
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
from gne.planning.shooting import RandomShooting, ShootingPolicies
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
        its spaces, reward and r̄, the observables named ``obs_0``, ``obs_1``, ... (a
        gymnasium observation has no names).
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
    return SystemConfig(name=env.name, observations=obs, actions=actions, T=T, reward=env.reward, rbar=env.rbar)


class Shot(NamedTuple):
    action: torch.Tensor
    best: int
    value: float
    next_obs: torch.Tensor  # the model's s_2 of the chosen rollout
    steps: int  # rollout steps done (L unless the deadline passed)


@torch.inference_mode()
def deadline_trajopt(s: torch.Tensor, step: Step, reward: Reward, policies: ShootingPolicies, n: int,
                     L: int, score: Score, deadline: Optional[float] = None) -> Shot:
    """Random shooting from ``s`` as ``trajopt``, with a deadline.

    Args:
        s: the observation [d_s].
        step, reward, policies, score: the model, the reward, the explorer and the score.
        n, L: the budget.
        deadline: a ``time.perf_counter`` value: the rollouts end after the step that
            crosses it (None: all L steps).
    Returns:
        the best rollout's first action, index, score and predicted s_2, and the steps done.
    """
    obs = s.reshape(1, -1).expand(n, -1)
    rewards = torch.empty(n, L, device=obs.device)
    first: Optional[torch.Tensor] = None
    second: Optional[torch.Tensor] = None
    done = 0
    for t in range(L):
        act = policies(obs)
        nxt = step(obs, act)
        rewards[:, t] = reward(obs, act, nxt)
        if first is None:
            first, second = act, nxt
        obs, done = nxt, t + 1
        if deadline is not None and time.perf_counter() >= deadline:
            break
    values = score(rewards[:, :done], obs)
    best = int(torch.argmax(values))
    if not math.isfinite(float(values[best])):
        raise FloatingPointError(f"rollout score {float(values[best])}: the model, the guide or the "
                                 "reward produced a non-finite value")
    assert first is not None and second is not None, "trajopt needs L >= 1"
    return Shot(first[best], best, float(values[best]), second[best], done)


class Decider:
    """The actor of a run, rebuilt from its configs and state: ``decide(obs)`` per step."""

    def __init__(self, cfg: DeployConfig, state: dict[str, Any]):
        self.cfg = cfg
        self.system: System = spec_system(cfg.system)
        if cfg.system.reward == LOGGED:
            self.system.reward.load_state_dict(state["reward"])  # type: ignore[attr-defined]
        self.model = MODELS.make(cfg.model, self.system, device=cfg.device)
        self.model.load_state_dict(state["model"])
        self.actor = make_actor(cfg, self.system, cfg.device)  # type: ignore[arg-type]
        self.actor.load_state_dict(state["actor"])
        b, space = cfg.budget, self.system.env.action_space
        self.plans = isinstance(self.actor, PlanningActor)
        if self.plans:
            self.explorer = EXPLORERS.make(cfg.explorer, space, b.n, self.actor.guide)
            self.planner = PLANNERS.make(cfg.planner, b.n, b.L, self.explorer, space)
            self.params: Optional[np.ndarray] = getattr(self.explorer, "params", None)
        self.device = torch.device(cfg.device)

    @property
    def deadline_capable(self) -> bool:
        """Random shooting can stop early; other planners always plan in full."""
        return self.plans and isinstance(self.planner, RandomShooting)

    def seed(self, seed: int) -> None:
        """Reseed every RNG, as the loop does at the start of an episode."""
        seed_everything(seed)

    def decide(self, s: np.ndarray, deadline: Optional[float] = None) -> dict[str, Any]:
        """One decision.

        Args:
            s: the observation [d_s].
            deadline: as for :func:`deadline_trajopt`.
        Returns:
            the action, ``winner_param``, ``predicted_return``, ``predicted_next`` [d_s],
            ``planned_steps``, ``deadline_hit`` and ``decision_ms``.
        """
        t0 = time.perf_counter()
        obs = torch.as_tensor(np.asarray(s, dtype=np.float32), device=self.device)
        b, sysm = self.cfg.budget, self.system
        param, value, steps = float("nan"), float("nan"), 0
        if not self.plans:  # MBPO(guide): the greedy guide, the model predicts where it leads
            guide = self.actor.guide
            assert guide is not None, "MBPO(guide) needs a guide"
            action = guide.act(obs.reshape(1, -1))[0]
            nxt = self.model.step(obs.reshape(1, -1), action.reshape(1, *action.shape))[0]
        elif self.deadline_capable:
            shot = deadline_trajopt(obs, self.model.step, sysm.reward, self.explorer, b.n, b.L,
                                    self.actor.score, deadline)  # type: ignore[attr-defined]
            action, nxt, value, steps = shot.action, shot.next_obs, shot.value, shot.steps
            if self.params is not None:
                param = float(self.params[shot.best])
        else:
            plan = self.planner.plan(obs, self.model.step, sysm.reward, self.actor.score)  # type: ignore[attr-defined]
            action, steps = plan.action, b.L
            param = float(plan.info.get("winner_param", float("nan")))
            with torch.inference_mode():
                nxt = self.model.step(obs.reshape(1, -1), action.reshape(1, *action.shape))[0]
        a = action.cpu().numpy()
        return {"action": int(a) if sysm.discrete else a.astype(np.float32).reshape(-1),
                "winner_param": param, "predicted_return": value,
                "predicted_next": nxt.cpu().numpy().astype(np.float64).reshape(-1),
                "planned_steps": steps, "deadline_hit": bool(self.plans and steps < b.L),
                "decision_ms": 1e3 * (time.perf_counter() - t0)}


__all__ = ["Decider", "DeployConfig", "Shot", "deadline_trajopt", "system_of_env"]
