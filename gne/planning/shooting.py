"""TRAJOPT (paper Fig. 5) by random shooting: n rollouts of horizon L from s, one shooting
policy per rollout (the explorer's rows).

All n rollouts advance together: each of the L steps is one batched policy call, one batched
model step and one batched reward; nothing loops over rollouts.
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple, Optional

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import PLANNERS, Explorer, Plan, Planner, Reward, Score, Spread, Step
from gne.config import ConfigError
from gne.planning.compiled import Rollout, ShootingPolicies, compiled_rollout, compiled_trajopt
from gne.planning.mppi import mppi_action, shifted
from gne.schemas.planner import RSConfig


class Shot(NamedTuple):
    """What TRAJOPT saw: enough for a planner variant to aggregate rather than take the best."""

    action: torch.Tensor  # a_1 of the best rollout
    best: int  # i*, the index of the best rollout (which temperature / ε won)
    values: torch.Tensor  # [n] score of every rollout
    first: torch.Tensor  # [n, ...] the first action of every rollout
    seq: Optional[torch.Tensor] = None  # [steps, ...] the best rollout's actions (keep_seq)
    spread: Optional[torch.Tensor] = None  # [n] each rollout's summed disagreement (when read)
    second: Optional[torch.Tensor] = None  # [n, d_s] every rollout's predicted s_2 (trajopt)
    steps: int = 0  # rollout steps done (trajopt: L unless its deadline passed)


def past(deadline: Optional[float]) -> bool:
    """Whether ``deadline`` (a ``time.perf_counter()`` value; None: none) has passed."""
    return deadline is not None and time.perf_counter() >= deadline


def best_rollout(values: torch.Tensor) -> int:
    """The index of the best score of ``values`` [n] (ties: the lowest); a non-finite best
    (a diverged model or guide) raises FloatingPointError rather than being acted on."""
    best = int(torch.argmax(values))  # a NaN score wins the argmax: one check catches any
    if not math.isfinite(float(values[best])):
        raise FloatingPointError(f"rollout score {float(values[best])} in TRAJOPT: the model, the "
                                 "guide or the reward produced a non-finite value")
    return best


def score_rollouts(score: Score, rewards: torch.Tensor, last_obs: torch.Tensor,
                   spreads: Optional[list[torch.Tensor]]) -> torch.Tensor:
    """The scores [n] of rollouts with rewards [n, L]; ``spreads`` the L per-step
    disagreements [n] when the score wants them (None: it does not)."""
    if spreads is None:
        return score(rewards, last_obs)
    return score(rewards, last_obs, torch.stack(spreads, -1) if spreads else None)


def read_spread(spreads: Optional[list[torch.Tensor]], spread: Optional[Spread]) -> None:
    """Append the model's disagreement [n] of its last step to ``spreads`` (None: not read)."""
    if spreads is not None:
        d = spread()  # type: ignore[misc]
        if d is not None:
            spreads.append(d)


def rollout_sequences(start: torch.Tensor, seqs: torch.Tensor, step: Step, reward: Reward,
                      score: Score, spread: Optional[Spread]
                      ) -> tuple[torch.Tensor, Optional[list[torch.Tensor]]]:
    """Open-loop action sequences rolled out together on the model (CEM, POPLIN).

    Args:
        start: [1, d_s] the state they all start from.
        seqs: [m, L] discrete or [m, L, d_a] continuous actions.
        spread: the model's disagreement of its last step, or None where the score does
            not read it.
    Returns:
        the scores [m] and the L per-step disagreements [m] (None: not read).
    """
    m, L = seqs.shape[:2]
    obs = start.expand(m, -1)
    rewards = torch.empty(m, L, dtype=start.dtype, device=start.device)
    spreads: Optional[list[torch.Tensor]] = [] if spread is not None else None
    for t in range(L):  # all m candidates advance together
        act = seqs[:, t]
        nxt = step(obs, act)
        rewards[:, t] = reward(obs, act, nxt)
        read_spread(spreads, spread)
        obs = nxt
    return score_rollouts(score, rewards, obs, spreads), spreads


def spread_info(info: dict[str, float], summed: Optional[torch.Tensor], best: int) -> None:
    """Record the winner's and the mean rollout's summed disagreement (``winner_spread``,
    ``mean_spread``) where it was read: how much of what the model does not know a plan seeks."""
    if summed is not None:
        info["winner_spread"], info["mean_spread"] = float(summed[best]), float(summed.mean())


@torch.inference_mode()
def trajopt(s: torch.Tensor, step: Step, reward: Reward, policies: ShootingPolicies, n: int,
            L: int, score: Score, spread: Optional[Spread] = None,
            warm: Optional[torch.Tensor] = None, keep_seq: bool = False,
            deadline: Optional[float] = None) -> Shot:
    """Random shooting from state ``s`` [d_s]: the first action of the best-scored rollout.

    Ties go to the lowest index (torch.argmax); a non-finite best score (a diverged model or
    guide) raises FloatingPointError rather than acting on it.

    Args:
        spread: the model's disagreement of its last step, read after every step when the
            score wants it.
        warm: [L', ...] an open-loop sequence the last row plays for its first L' <= L steps
            instead of its policy (iCEM's warm start), the policy after.
        keep_seq: also return the best rollout's actions (``Shot.seq``).
        deadline: a ``time.perf_counter`` value (the served actor's ``deadline_ms``): the
            rollouts end after the step that crosses it and are scored on the steps done (at
            least one); until then the same calls in the same order (None: all L steps).
    """
    obs = s.reshape(1, -1).expand(n, -1)
    rewards = torch.empty(n, L, device=obs.device)
    first: Optional[torch.Tensor] = None
    second: Optional[torch.Tensor] = None
    spreads: Optional[list[torch.Tensor]] = [] if spread is not None and score.wants_spread else None
    acts: list[torch.Tensor] = []
    done = 0
    for t in range(L):
        act = policies(obs)
        if warm is not None and t < len(warm):
            act = act.clone()
            act[-1] = warm[t]
        nxt = step(obs, act)
        rewards[:, t] = reward(obs, act, nxt)
        read_spread(spreads, spread)
        if first is None:
            first, second = act, nxt
        if keep_seq:
            acts.append(act)
        obs, done = nxt, t + 1
        if past(deadline):
            break
    values = score_rollouts(score, rewards if done == L else rewards[:, :done], obs, spreads)
    best = best_rollout(values)
    assert first is not None, "trajopt needs L >= 1"
    seq = torch.stack([a[best] for a in acts]) if keep_seq else None
    summed = torch.stack(spreads, -1).sum(-1) if spreads else None
    return Shot(first[best], best, values, first, seq, summed, second, done)


@PLANNERS.register(RSConfig)
class RandomShooting(Planner):
    """TRAJOPT over the explorer's n shooting policies; records which row won. With
    ``aggregate=mppi`` it plays the MPPI action, with ``keep_best`` the last row replays the
    previous decision's best rollout shifted by one (gne/planning/mppi.py)."""

    def __init__(self, cfg: RSConfig, n: int, L: int, explorer: Explorer, action_space: gym.Space):
        cfg.check()
        self.cfg, self.n, self.L, self.explorer = cfg, n, L, explorer
        self.params: Optional[np.ndarray] = explorer.params
        self.n_actions = int(action_space.n) if isinstance(action_space, gym.spaces.Discrete) else None
        self._best: Optional[torch.Tensor] = None  # the last decision's best actions [L, ...]
        self._roll: Optional[Rollout] = None  # planner.compile: built on the first decision

    @classmethod
    def agent_name(cls, cfg: RSConfig, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        """``RSActor(n,L)`` over π0, else ``<guide>(n,L)-<explorer label>``."""
        if explorer_label is None:  # π0 in every rollout
            return f"RSActor(n={n},L={L})"
        return f"{guide_name}(n={n},L={L})-{explorer_label}"

    def warm(self) -> Optional[torch.Tensor]:
        """The row ``keep_best`` replays this decision: the last best actions shifted (or None)."""
        return shifted(self._best) if self.cfg.keep_best else None

    def conclude(self, shot: Shot, warm: Optional[torch.Tensor]) -> Plan:
        """The plan of a shot (its info, MPPI's action, the best score, the steps done) and
        the state the next decision reads (``keep_best``'s sequence)."""
        cfg = self.cfg
        info: dict[str, float] = {"winner": shot.best}
        if self.params is not None:
            info["winner_param"] = float(self.params[shot.best])
        if cfg.keep_best:  # every decision has the key (a trace's info keys are its first step's)
            info["winner_kept"] = float(warm is not None and shot.best == self.n - 1)  # the replayed plan won
        spread_info(info, shot.spread, shot.best)
        self._best = shot.seq
        action = shot.action
        if cfg.aggregate == "mppi":
            action, info["mppi_ess"] = mppi_action(shot.first, shot.values, cfg.temperature, self.n_actions)
        return Plan(action, info, value=float(shot.values[shot.best]), steps=shot.steps, cut=shot.steps < self.L)

    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
             spread: Optional[Spread] = None, deadline: Optional[float] = None) -> Plan:
        """TRAJOPT from ``s`` (as for :meth:`Planner.plan`). Eager, the deadline is checked
        after every rollout step (:func:`trajopt`); compiled, the L steps are one graph, so
        a decision always plans in full."""
        if self.cfg.compile:
            if self._roll is None:
                if score.wants_spread:
                    raise ConfigError("planner.compile=true compiles the plain rollout: it does not "
                                      "combine with a value that reads the model's disagreement")
                self._roll = compiled_rollout(self.explorer, step, reward, score, self.n, self.L, s.device)
            values, first = compiled_trajopt(self._roll, s)
            best = best_rollout(values)
            return self.conclude(Shot(first[best], best, values, first, steps=self.L), None)  # no keep_best
        warm = self.warm()
        shot = trajopt(s, step, reward, self.explorer, self.n, self.L, score, spread=spread,
                       warm=warm, keep_seq=self.cfg.keep_best, deadline=deadline)
        return self.conclude(shot, warm)
