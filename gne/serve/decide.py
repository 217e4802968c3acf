"""The deployed actor's decisions: the loop's actor, plus a deadline and what each decision
predicts (the chosen rollout's temperature or ε, its predicted return, the model's predicted
next observation).

A decision is the loop's own call, ``planner.plan(s, model.step, reward, score,
spread=model.disagreement, deadline=...)`` on the episode's planner
(:meth:`gne.actors.ActorPolicy.decide`), so every planner and value knob (``aggregate``,
``temperature``, ``keep_best``, ``kappa``, CEM's warm start) acts as in the loop, and
without a deadline the same RNG draws give the same action. A deadline is honoured by every
planner at its own checks: random shooting after each rollout step (the rollouts are scored
on the steps done, at least one), CEM and POPLIN after each iteration (at least one), a
compiled rollout (``planner.compile``) after its one graph, i.e. in full.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
from omegaconf import MISSING

from gne.actors import make_actor
from gne.bricks import MODELS
from gne.config import Bricks, EnvConfig
from gne.seeds import seed_everything
from gne.systems import System
from gne.systems.spec import ActionsConfig, ObservableConfig, SystemConfig, spec_system


@dataclass
class DeployConfig(Bricks):
    """What the deployed actor is made of: its system and the bricks' configs as the run or
    the fit composed them."""

    system: SystemConfig = MISSING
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


class Decider:
    """The actor of a run, rebuilt from its configs and state: ``decide(obs)`` per step.

    A thin adapter over the loop's own actor (:func:`~gne.actors.make_actor`): a decision is
    its episode policy's :meth:`~gne.bricks.EpisodePolicy.decide`, the loop's planner call
    with the deadline every planner honours. The policy is the episode's (the loop makes one
    per episode): :meth:`begin` starts an episode, a fresh policy (CEM's warm start,
    ``keep_best``'s last sequence) and every RNG reseeded.
    """

    def __init__(self, cfg: DeployConfig, state: dict[str, Any]):
        self.cfg = cfg
        self.system: System = spec_system(cfg.system)
        learned = self.system.learned
        if learned is not None:  # reward: logged, fitted with the model
            learned.load_state_dict(state["reward"])
        self.model = MODELS.make(cfg.model, self.system, device=cfg.device)
        self.model.load_state_dict(state["model"])
        self.actor = make_actor(cfg, self.system, cfg.device)
        self.actor.load_state_dict(state["actor"])
        self.policy = self.actor.policy(self.model)

    def begin(self, seed: int) -> None:
        """A new episode: a fresh policy, every RNG reseeded (the loop's per-episode start)."""
        self.policy = self.actor.policy(self.model)
        seed_everything(seed)

    def decide(self, s: np.ndarray, deadline: Optional[float] = None) -> dict[str, Any]:
        """One decision.

        Args:
            s: the observation [d_s].
            deadline: a ``time.perf_counter()`` value, as for :meth:`gne.bricks.Planner.plan`.
        Returns:
            the action, ``winner_param``, ``predicted_return``, ``predicted_next`` [d_s],
            ``planned_steps``, ``deadline_hit`` and ``decision_ms``.
        """
        t0 = time.perf_counter()
        d = self.policy.decide(s, deadline)
        a = d.action
        return {"action": int(a) if self.system.discrete else np.asarray(a, dtype=np.float32).reshape(-1),
                "winner_param": float(d.info.get("winner_param", float("nan"))),
                "predicted_return": d.predicted_return,
                "predicted_next": d.predicted_next.cpu().numpy().astype(np.float64).reshape(-1),
                "planned_steps": d.steps, "deadline_hit": d.cut,
                "decision_ms": 1e3 * (time.perf_counter() - t0)}


__all__ = ["Decider", "DeployConfig", "system_of_env"]
