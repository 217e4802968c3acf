"""planner=cem: the cross-entropy method over open-loop action sequences (CEM-MPC; de Boer
et al. 2004, as in PETS / Appendix C.2 of the paper: 5 iterations of n rollouts of
horizon L, a total budget of 5·n·L model steps per decision).

Each iteration samples n sequences [L, ...] from the current distribution, rolls all n out
together (one batched ``step`` and ``reward`` per time step), scores them, and refits the
distribution to the top-k (the elites):

* continuous (Box): a diagonal Gaussian per step and action dimension, samples clipped to
  the bounds; mean and std are the elites', smoothed by ``momentum``, std floored at
  ``min_std``;
* discrete: per-step categorical probabilities, refit to the elites' action frequencies,
  smoothed by ``momentum``, every action kept at probability >= ``min_prob``.

The action played is the first of the best sequence evaluated in any iteration (not of the
final mean): it is the only sequence whose score is known, on the true dynamics it is a
realised return, and it makes CEM never worse than its own first iteration, which is RS.
With ``warm_start`` the next decision starts from this decision's final mean shifted by one
step (the new last step at the centre of the range, or uniform), as CEM-MPC does; the
spread restarts at ``init_std`` every decision so it never collapses across decisions.
``aggregate=mppi`` plays the MPPI action over every candidate of every iteration, and
``keep_best`` seeds the first iteration with the last best sequence (gne/planning/mppi.py).
"""
from __future__ import annotations

import math
from typing import Optional

import gymnasium as gym
import torch
from torch.nn import functional as F

from gne.bricks import PLANNERS, Explorer, Plan, Planner, Reward, Score, Spread, Step
from gne.config import require
from gne.planning.mppi import mppi_action, shifted
from gne.planning.sequences import n_elites, sequence_space
from gne.planning.shooting import past, rollout_sequences, spread_info
from gne.schemas.planner import CEMConfig


@PLANNERS.register(CEMConfig)
class CEMPlanner(Planner):
    """CEM-MPC from state s: ``plan`` returns a_1 of the best sequence (module docstring).

    Every tensor lives on ``device``, and ``plan`` moves the planner to the device of the
    state it gets (as TRAJOPT follows its state): the model's, so bounds, distribution and
    samples are never created on one device and used on another.
    """

    def __init__(self, cfg: CEMConfig, n: int, L: int, explorer: Optional[Explorer], action_space: gym.Space,
                 device: torch.device | str = "cpu"):
        cfg.check()
        self.device = torch.device(device)
        require(n >= 1 and L >= 1, f"planner=cem needs n >= 1 and L >= 1, got n={n}, L={L}")
        self.cfg, self.n, self.L = cfg, n, L
        self.k = n_elites(cfg.elites, n)
        space = sequence_space(action_space, "cem", cfg.min_prob)
        self.discrete = space.n_actions is not None
        if space.n_actions is not None:
            self.n_actions = space.n_actions
        else:
            self.dtype, self.shape = space.dtype, space.shape
            self.lo = torch.as_tensor(space.lo, dtype=self.dtype, device=self.device)
            self.hi = torch.as_tensor(space.hi, dtype=self.dtype, device=self.device)
            self.mid, self.half = (self.hi + self.lo) / 2, (self.hi - self.lo) / 2
        self._mean: Optional[torch.Tensor] = None  # last decision's final mean (warm start)
        self._best: Optional[torch.Tensor] = None  # last decision's best sequence (keep_best)

    @classmethod
    def agent_name(cls, cfg: CEMConfig, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        """``CEMActor(n=…,L=…,i=<iterations>)``, whatever the explorer (CEM samples its own
        sequences)."""
        return f"CEMActor(n={n},L={L},i={cfg.iterations})"

    def to(self, device: torch.device | str) -> CEMPlanner:
        """Move the bounds and what is kept across decisions to ``device`` (a no-op there).

        Args:
            device: where the next decisions' tensors are created.
        Returns:
            this planner.
        """
        device = torch.device(device)
        if device != self.device:
            self.device = device
            if not self.discrete:
                self.lo, self.hi, self.mid, self.half = (
                    t.to(device) for t in (self.lo, self.hi, self.mid, self.half))
            if self._mean is not None:
                self._mean = self._mean.to(device)
            if self._best is not None:
                self._best = self._best.to(device)
        return self

    # -- the sampling distribution ----------------------------------------------------------
    def _initial(self) -> tuple[torch.Tensor, torch.Tensor]:
        """This decision's starting distribution: (mean, std) [L, *shape] (continuous), or
        (probs [L, K], uniform [L, K]) (discrete; the second is carried along unused)."""
        cfg, L = self.cfg, self.L
        if self.discrete:
            uniform = torch.full((L, self.n_actions), 1.0 / self.n_actions, device=self.device)
            probs = uniform
            if cfg.warm_start and self._mean is not None:
                probs = torch.cat([self._mean[1:], uniform[:1]], 0)
            return probs, uniform  # second: the floor target of min_prob
        centre = self.mid.expand(L, *self.shape)
        mean = centre.clone()
        if cfg.warm_start and self._mean is not None:
            mean = torch.cat([self._mean[1:], centre[:1]], 0)
        std = (cfg.init_std * self.half).expand(L, *self.shape).clone()
        return mean, std

    def _sample(self, mean: torch.Tensor, spread: torch.Tensor) -> torch.Tensor:
        """n sequences: [n, L] long (discrete) or [n, L, *shape] clipped to the bounds."""
        if self.discrete:
            return torch.multinomial(mean, self.n, replacement=True).T  # probs [L, K]
        eps = torch.randn((self.n, *mean.shape), dtype=self.dtype, device=self.device)
        return torch.maximum(torch.minimum(mean + spread * eps, self.hi), self.lo)

    def _refit(self, mean: torch.Tensor, spread: torch.Tensor,
               elite: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cfg, a = self.cfg, self.cfg.momentum
        if self.discrete:
            freq = F.one_hot(elite, self.n_actions).to(mean.dtype).mean(0)  # [L, K]
            probs = a * mean + (1 - a) * freq
            probs = (1 - self.n_actions * cfg.min_prob) * probs + cfg.min_prob
            return probs, spread
        new_mean = a * mean + (1 - a) * elite.mean(0)
        new_std = a * spread + (1 - a) * elite.std(0, unbiased=False)
        return new_mean, torch.maximum(new_std, cfg.min_std * self.half)

    # -- TRAJOPT ------------------------------------------------------------------------------
    @torch.inference_mode()
    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
             spread: Optional[Spread] = None, deadline: Optional[float] = None) -> Plan:
        """CEM from ``s`` (as for :meth:`Planner.plan`); past the deadline it stops after
        the iteration it is in (at least one), with the best sequence so far."""
        cfg, n, L = self.cfg, self.n, self.L
        self.to(s.device)  # the state's device is the model's: the rollouts run there
        mean, width = self._initial()
        start = s.reshape(1, -1)
        best_score, best_seq, best_it, best_i = -math.inf, None, 0, 0
        summed: Optional[torch.Tensor] = None  # the best iteration's summed disagreements
        kept = shifted(self._best) if cfg.keep_best else None
        firsts, values = [], []  # every candidate's a_1 and score (aggregate=mppi)
        reads = spread is not None and score.wants_spread
        done = 0
        for it in range(cfg.iterations):
            seqs = self._sample(mean, width)
            if it == 0 and kept is not None:  # iCEM: the last row replays the last best plan
                seqs[-1, :L - 1] = kept
            scores, spreads = rollout_sequences(start, seqs, step, reward, score, spread if reads else None)
            if cfg.aggregate == "mppi":
                firsts.append(seqs[:, 0])
                values.append(scores)
            top = torch.topk(scores, self.k, sorted=True).indices  # top[0]: the argmax
            if float(scores[top[0]]) > best_score:  # strictly better: ties keep the earliest
                best_score, best_seq = float(scores[top[0]]), seqs[top[0]]
                best_it, best_i = it, int(top[0])
                summed = torch.stack(spreads, -1).sum(-1) if spreads else None
            mean, width = self._refit(mean, width, seqs[top])
            done = it + 1
            if past(deadline) and done < cfg.iterations:
                break
        self._mean = mean
        info = {"winner": float(best_i), "winner_iteration": float(best_it),
                "best_score": best_score}
        if not self.discrete:
            info["final_std"] = float((width / self.half).mean())  # in half-ranges
        assert best_seq is not None, "no CEM candidate scored above -inf (NaN or -inf scores)"
        if cfg.keep_best:  # every decision has the key (a trace's info keys are its first step's)
            info["winner_kept"] = float(kept is not None and best_it == 0 and best_i == n - 1)
        spread_info(info, summed, best_i)
        self._best = best_seq
        action = best_seq[0]
        if cfg.aggregate == "mppi":  # over every candidate of every iteration
            action, info["mppi_ess"] = mppi_action(torch.cat(firsts), torch.cat(values), cfg.temperature,
                                                   self.n_actions if self.discrete else None)
        return Plan(action=action, info=info, value=best_score, steps=done * L, cut=done < cfg.iterations)
