"""planner=poplin: Guide&Explore's proposals refined by CEM in action-sequence space
(POPLIN-A, Wang & Ba 2019: a policy's proposals as the start of CEM over action sequences).

Per decision, at the paper's budget of n rollouts of horizon L (the model steps n·L rows):

* iteration 0 is TRAJOPT (planner=rs) over n0 = round(fraction·n) of the explorer's n
  shooting policies, scored by the value brick (TOTALREWARD or BOOTSTRAP). The n0 rows are
  evenly spaced over the n (for heating: the temperature schedule thinned, coldest and
  hottest kept); at ``fraction=1`` iteration 0 is planner=rs's step, bit for bit;
* the top-k proposals (the elites) set an open-loop sampling distribution over sequences
  [L, ...]: discrete actions, per-step categorical probabilities (the elites' action
  frequencies, every action kept at >= ``min_prob``); a Box, per-step mean and std of the
  elites' sequences (std >= ``min_std`` half-ranges, samples clipped to the box);
* each of ``iterations`` CEM iterations samples its share of the n − n0 remaining rollouts
  (``samples`` > 0: that many each instead, beyond the budget), rolls them out together,
  scores them with the same value, and refits to its own elites (not after the last);
* the action played is a_1 of the best-scored sequence of any iteration, proposals
  included: a best-of over a superset of iteration 0's rollouts, so its score is never below
  iteration 0's best on the same model.

Unlike POPLIN-A's policy network, whose single proposal sets the CEM mean, the G&E
proposals are n0 heated rollouts, so they set a spread too. ``aggregate=mppi`` plays the
MPPI action over every candidate of every iteration; ``keep_best`` replays the last best
sequence, shifted, as the last proposal (gne/planning/mppi.py).
"""
from __future__ import annotations

import math
from typing import Optional

import gymnasium as gym
import numpy as np
import torch
from torch.nn import functional as F

from gne.bricks import PLANNERS, Explorer, Plan, Planner, Reward, Score, Spread, Step
from gne.config import require
from gne.planning.mppi import mppi_action, shifted
from gne.planning.sequences import n_elites, sequence_space
from gne.planning.shooting import RandomShooting, past, rollout_sequences, spread_info, trajopt
from gne.schemas.planner import POPLINConfig


def split(cfg: POPLINConfig, n: int) -> tuple[int, list[int]]:
    """The rollouts of one decision: n0 proposals and each CEM iteration's samples.

    Returns:
        (n0, [m_1, ..., m_I]); with ``samples`` = 0, n0 + Σ m_j = n (the remainder of the
        split goes to the first iterations).
    """
    n0 = max(1, int(round(cfg.fraction * n)))
    if cfg.samples:
        return n0, [cfg.samples] * cfg.iterations
    rest = n - n0
    require(rest >= cfg.iterations,
            f"planner.fraction={cfg.fraction:g} of n={n} leaves {rest} rollouts for "
            f"planner.iterations={cfg.iterations} (at least one each): lower planner.fraction or "
            "planner.iterations, or set planner.samples")
    q, r = divmod(rest, cfg.iterations)
    return n0, [q + (j < r) for j in range(cfg.iterations)]


@PLANNERS.register(POPLINConfig)
class POPLINPlanner(Planner):
    """G&E's TRAJOPT, then CEM from its elites; ``plan`` returns a_1 of the best sequence
    (module docstring)."""

    SMOKE = ("explorer=heating", "value=bootstrap")  # the G&E proposals it refines

    def __init__(self, cfg: POPLINConfig, n: int, L: int, explorer: Explorer, action_space: gym.Space):
        cfg.check()
        require(explorer is not None, "planner=poplin refines the explorer's proposals: it needs an explorer")
        require(n >= 1 and L >= 1, f"planner=poplin needs n >= 1 and L >= 1, got n={n}, L={L}")
        self.cfg, self.n, self.L, self.explorer = cfg, n, L, explorer
        self.n0, self.samples = split(cfg, n)
        # the proposals' rows among the explorer's n, evenly spaced; every explorer row reads
        # the state of the proposal at or before it (the explorer's batch is n rows)
        rows = np.round(np.linspace(0, n - 1, self.n0)).astype(np.int64)
        self.rows = None if self.n0 == n else rows
        self.rowmap = None if self.n0 == n else np.searchsorted(rows, np.arange(n), side="right") - 1
        self._index: dict[torch.device, tuple[torch.Tensor, torch.Tensor]] = {}
        self.params: Optional[np.ndarray] = None if explorer.params is None else explorer.params[rows]
        space = sequence_space(action_space, "poplin", cfg.min_prob)
        self.discrete = space.n_actions is not None
        self.n_actions: Optional[int] = space.n_actions
        if space.lo is not None and space.hi is not None:  # cast to the actions' dtype when used
            self.lo, self.hi = torch.as_tensor(space.lo), torch.as_tensor(space.hi)
        self._best: Optional[torch.Tensor] = None  # the last decision's best sequence (keep_best)

    @classmethod
    def agent_name(cls, cfg: POPLINConfig, n: int, L: int, explorer_label: Optional[str],
                   guide_name: Optional[str]) -> str:
        """RS's name of the proposals plus ``+POPLIN(i=<iterations>)``; a budget the knobs cannot
        split is refused here."""
        split(cfg, n)  # a budget the knobs cannot split is refused here, before any work
        base = RandomShooting.agent_name(cfg, n, L, explorer_label, guide_name)  # type: ignore[arg-type]
        return f"{base}+POPLIN(i={cfg.iterations})"

    # -- iteration 0: the explorer's proposals --------------------------------------------------
    def _propose(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
                 spread: Optional[Spread], warm: Optional[torch.Tensor]):
        """TRAJOPT over the n0 proposals: (its Shot, their sequences [n0, L, ...])."""
        acts: list[torch.Tensor] = []
        explorer, index = self.explorer, None
        if self.rows is not None:
            if s.device not in self._index:
                self._index[s.device] = (torch.as_tensor(self.rows, device=s.device),
                                         torch.as_tensor(self.rowmap, device=s.device))
            index = self._index[s.device]

        def recorded(obs: torch.Tensor) -> torch.Tensor:
            act = explorer(obs) if index is None else explorer(obs[index[1]])[index[0]]
            acts.append(act)
            return act

        shot = trajopt(s, step, reward, recorded, self.n0, self.L, score, spread=spread, warm=warm)
        seqs = torch.stack(acts, 1)
        if warm is not None:  # what trajopt played in the last row
            seqs[-1, :len(warm)] = warm
        return shot, seqs

    # -- the CEM iterations ---------------------------------------------------------------------
    def _fit(self, elite: torch.Tensor) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
        """The sampling distribution of elite sequences [k, L, ...]: (probs [L, K], None)
        for discrete actions, (mean, std) [L, d_a] for a Box."""
        cfg = self.cfg
        if self.n_actions is not None:
            freq = F.one_hot(elite.long(), self.n_actions).to(torch.float32).mean(0)
            return (1 - self.n_actions * cfg.min_prob) * freq + cfg.min_prob, None
        half = ((self.hi - self.lo) / 2).to(elite)
        return elite.mean(0), torch.maximum(elite.std(0, unbiased=False), cfg.min_std * half)

    def _sample(self, m: int, mean: torch.Tensor, std: Optional[torch.Tensor], like: torch.Tensor) -> torch.Tensor:
        """m sequences [m, L, ...] of ``like``'s dtype (the proposals')."""
        if std is None:
            return torch.multinomial(mean, m, replacement=True).T.to(like.dtype)
        eps = torch.randn((m, *mean.shape), dtype=mean.dtype, device=mean.device)
        return torch.maximum(torch.minimum(mean + std * eps, self.hi.to(mean)), self.lo.to(mean))

    @staticmethod
    def _rollout(s: torch.Tensor, seqs: torch.Tensor, step: Step, reward: Reward, score: Score,
                 spread: Optional[Spread]) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
        """Scores [m] of the open-loop sequences [m, L, ...] from s, all m together, and
        their summed disagreements [m] where the score reads them."""
        reads = spread is not None and score.wants_spread
        scores, spreads = rollout_sequences(s.reshape(1, -1), seqs, step, reward, score, spread if reads else None)
        return scores, (torch.stack(spreads, -1).sum(-1) if spreads else None)

    @torch.inference_mode()
    def plan(self, s: torch.Tensor, step: Step, reward: Reward, score: Score,
             spread: Optional[Spread] = None, deadline: Optional[float] = None) -> Plan:
        """POPLIN from ``s`` (as for :meth:`Planner.plan`); past the deadline it stops after
        the iteration it is in (the proposals at least), with the best sequence so far."""
        cfg = self.cfg
        warm = shifted(self._best) if cfg.keep_best else None
        shot, seqs = self._propose(s, step, reward, score, spread, warm)
        proposal = float(shot.values[shot.best])
        best_score, best_seq, best_it, best_i, summed = proposal, seqs[shot.best], 0, shot.best, shot.spread
        firsts, values = [shot.first], [shot.values]  # every candidate's a_1 and score (mppi)
        scores, done = shot.values, 0
        for it, m in enumerate(self.samples, 1):
            if past(deadline):
                break
            top = torch.topk(scores, n_elites(cfg.elites, len(scores), clip=True), sorted=False).indices
            mean, std = self._fit(seqs[top])
            seqs = self._sample(m, mean, std, seqs)
            scores, spreads = self._rollout(s, seqs, step, reward, score, spread)
            i = int(torch.argmax(scores))  # a NaN score wins the argmax: one check catches any
            if not math.isfinite(float(scores[i])):
                raise FloatingPointError(f"rollout score {float(scores[i])} in POPLIN iteration {it}: the "
                                         "model, the guide or the reward produced a non-finite value")
            if float(scores[i]) > best_score:  # strictly better: ties keep the earlier
                best_score, best_seq, best_it, best_i, summed = float(scores[i]), seqs[i], it, i, spreads
            firsts.append(seqs[:, 0])
            values.append(scores)
            done = it
        info: dict[str, float] = {"winner": float(best_i), "winner_iteration": float(best_it),
                                  "best_score": best_score, "proposal_score": proposal}
        if self.params is not None:  # the best proposal's, whichever iteration won
            info["winner_param"] = float(self.params[shot.best])
        if cfg.keep_best:  # every decision has the key (a trace's info keys are its first step's)
            info["winner_kept"] = float(warm is not None and best_it == 0 and best_i == self.n0 - 1)
        spread_info(info, summed, best_i)
        self._best = best_seq
        action = best_seq[0]
        if cfg.aggregate == "mppi":  # over every candidate of every iteration
            action, info["mppi_ess"] = mppi_action(torch.cat(firsts), torch.cat(values), cfg.temperature,
                                                   self.n_actions)
        return Plan(action, info, value=best_score, steps=(done + 1) * self.L, cut=done < len(self.samples))
