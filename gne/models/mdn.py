"""DMDN(K) and DARMDN(K): mixture density networks for p̂(s_{t+1} | s_t, a_t).

Both predict the normalised increment y = (s_{t+1} − s_t − m) / σ from x = [norm(s_t), a_t]
(a_t one-hot for discrete actions) and are trained by negative log-likelihood.

* DMDN(K): one network, a K-component mixture of diagonal Gaussians over all of y.
* DARMDN(K): one network per output dimension j, predicting a univariate K-mixture for y_j
  from x and y_{<j} (autoregressive), so correlations between dimensions are modelled.

``Model.step(obs, act)`` advances any batch in one call (DARMDN loops over the d_s output
dimensions, never over the batch). The networks are gne/models/mdn_nets.py's; this module
fits and steps them.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch
from torch.nn import functional as F

from gne.bricks import MODELS, Model
from gne.models.mdn_nets import DARMDN, DMDN
from gne.models.split import fixed_validation
from gne.schemas.model import MDNConfig


@dataclass
class FitReport:
    """What one fit did: its data, epochs, final losses and cost (logged as ``fit_*``)."""

    n_train: int
    n_valid: int
    epochs: int
    train_nll: float
    valid_nll: float
    seconds: float
    steps: int = 0  # gradient steps taken
    warm: bool = False  # continued from the previous fit's weights


@MODELS.register(MDNConfig)
class MDNModel(Model):
    """p̂: a mixture density network with its input/output normalisation.

    ``fit(traces)`` learns from the transitions it selects (``first`` / ``last``);
    ``step(obs, act)`` returns the next observations for a whole batch (det: the mixture
    mean; stochastic: a draw).
    """

    LEARNS = True  # the loop runs LEARN before every episode
    SMOKE = ("model.max_epochs=20",)  # a smoke run's few hundred transitions need no more
    # a draw from the mixture instead of its mean: the RNG stream a resumed run must restore
    CASES = (("model.sampling=stochastic",),)

    def __init__(self, cfg: MDNConfig, system, device: torch.device | str = "cpu"):
        obs_dim, act_dim = system.obs_dim, system.act_dim
        n_actions = system.n_actions if system.discrete else None
        self._init(cfg, obs_dim, act_dim, n_actions, torch.device(device))

    @classmethod
    def for_dims(cls, cfg: MDNConfig, obs_dim: int, act_dim: int, n_actions: Optional[int]) -> "MDNModel":
        """A model for observations of ``obs_dim`` and actions of ``act_dim`` (one-hot width
        for ``n_actions`` discrete actions), without a system (tests, benchmarks)."""
        model = cls.__new__(cls)
        model._init(cfg, obs_dim, act_dim, n_actions)
        return model

    def _init(self, cfg: MDNConfig, obs_dim: int, act_dim: int, n_actions: Optional[int],
              device: torch.device | str = "cpu") -> None:
        self.cfg = cfg
        self.device = device = torch.device(device)
        self.obs_dim, self.act_dim, self.n_actions = obs_dim, act_dim, n_actions
        nets: dict[str, type[DMDN] | type[DARMDN]] = {"dmdn": DMDN, "darmdn": DARMDN}
        cls = nets[cfg.kind]
        # built on the CPU (the same initial weights whatever the device), then moved
        self._new_net = lambda: cls(obs_dim + act_dim, obs_dim, cfg.K, list(cfg.hidden),
                                    cfg.fast_tanh).to(device)
        self.net: DMDN | DARMDN = self._new_net()
        self.det = cfg.sampling == "det"
        self.fitted = False
        self._opt_state: Optional[dict] = None  # Adam's state after the last fit (warm_optimizer)
        zeros, ones = torch.zeros(obs_dim, device=device), torch.ones(obs_dim, device=device)
        self.s_mean, self.s_std, self.d_mean, self.d_std = zeros, ones, zeros.clone(), ones.clone()

    # -- encoding -------------------------------------------------------------------------
    def _encode_action(self, act: torch.Tensor) -> torch.Tensor:
        if self.n_actions is not None:
            return F.one_hot(act.long().reshape(-1), self.n_actions).to(torch.float32)
        return act.reshape(act.shape[0], -1).to(torch.float32)

    def _inputs(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return torch.cat([(obs - self.s_mean) / self.s_std, self._encode_action(act)], -1)

    # -- learning ---------------------------------------------------------------------------
    def fit(self, traces) -> dict[str, float]:
        """LEARN(𝒯): fit on the transitions of the traces this model's config selects;
        returns the fit's stats (logged per episode)."""
        from gne.traces import transitions

        r = self.fit_transitions(*transitions(traces, self.cfg.first, self.cfg.last))
        return {"fit_seconds": r.seconds, "fit_epochs": r.epochs, "fit_steps": r.steps,
                "valid_nll": r.valid_nll}

    def fit_transitions(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> FitReport:
        """Minimise the NLL of the increments; early-stop on a validation split (``valid_split``)."""
        cfg, t0 = self.cfg, time.perf_counter()
        dev = self.device
        s_t = torch.as_tensor(s, dtype=torch.float32, device=dev)
        s2_t = torch.as_tensor(s2, dtype=torch.float32, device=dev)
        a_t = torch.as_tensor(a, device=dev)
        d = s2_t - s_t
        self.s_mean, self.s_std = s_t.mean(0), s_t.std(0).clamp_min(1e-6)
        self.d_mean, self.d_std = d.mean(0), d.std(0).clamp_min(1e-6)
        x, y = self._inputs(s_t, a_t), (d - self.d_mean) / self.d_std
        n = len(x)
        if n < 2:
            raise ValueError(f"need at least 2 transitions to fit a model, got {n}")
        if cfg.valid_split == "fixed":
            held = torch.as_tensor(fixed_validation(s, a, s2, cfg.valid_frac))
            vi, ti = held.nonzero()[:, 0].to(dev), (~held).nonzero()[:, 0].to(dev)
        else:
            perm = torch.randperm(n).to(dev)  # drawn on the CPU: the same split on any device
            n_valid = max(1, int(round(cfg.valid_frac * n)))
            vi, ti = perm[:n_valid], perm[n_valid:]
        warm = cfg.warm_start and self.fitted
        if not warm:
            self.net = self._new_net()
        lr, patience, lr_drops = cfg.lr, cfg.patience, cfg.lr_drops
        levers = n >= cfg.warm_from  # below it: the full schedule, cap and warm knobs off
        if warm and levers:
            lr = cfg.lr if cfg.warm_lr is None else cfg.warm_lr
            patience = cfg.patience if cfg.warm_patience is None else cfg.warm_patience
            lr_drops = cfg.lr_drops if cfg.warm_lr_drops is None else cfg.warm_lr_drops
        batch = self.batch_size(n)
        opt = torch.optim.Adam(self.net.parameters(), lr=lr, fused=cfg.fused_adam or None)
        if warm and levers and cfg.warm_optimizer and self._opt_state is not None:
            opt.load_state_dict(self._opt_state)
            for group in opt.param_groups:  # the moments carry over, the schedule restarts
                group["lr"] = lr
        best, best_state, bad, epoch, train_loss = float("inf"), None, 0, 0, float("nan")
        drops, steps, cap = 0, 0, (cfg.max_steps if levers else 0) or math.inf
        for epoch in range(1, cfg.max_epochs + 1):
            self.net.train()
            order = ti[torch.randperm(len(ti)).to(dev)]
            total, seen = 0.0, 0
            for start in range(0, len(order), batch):
                idx = order[start:start + batch]
                loss = self.net.nll(x[idx], y[idx], cfg.beta).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
                seen += len(idx)
                steps += 1
                if steps >= cap:  # the step cap ends the fit mid-epoch, after validation
                    break
            train_loss = total / seen
            if not math.isfinite(train_loss):
                raise FloatingPointError(f"model NLL became {train_loss} at epoch {epoch}; "
                                         f"lower model.lr (now {cfg.lr})")
            self.net.eval()
            with torch.no_grad():
                valid = self.net.nll(x[vi], y[vi]).mean().item()
            if valid < best - cfg.min_delta:
                best, bad, best_state = valid, 0, copy.deepcopy(self.net.state_dict())
            else:
                bad += 1
                if bad >= patience:
                    # plateau: restart from the best weights at a lower learning rate; the
                    # precise fit this buys is what long model rollouts need
                    if drops >= lr_drops:
                        break
                    drops, bad = drops + 1, 0
                    assert best_state is not None, "no finite validation NLL to restart from"
                    self.net.load_state_dict(best_state)
                    for group in opt.param_groups:
                        group["lr"] *= cfg.lr_factor
            if steps >= cap:
                break
        if best_state is not None:
            self.net.load_state_dict(best_state)
        self.net.eval()
        self.fitted = True
        if cfg.warm_optimizer:
            self._opt_state = copy.deepcopy(opt.state_dict())
        return FitReport(len(ti), len(vi), epoch, train_loss, best, time.perf_counter() - t0, steps, warm)

    @torch.no_grad()
    def nll(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> float:
        """Mean plain NLL of transitions under this model, in its normalised increment space
        (what early stopping reads); for held-out data, e.g. later episodes.

        Args:
            s, s2: observations [B, d_s] before and after; a: actions [B] or [B, d_a].

        Returns:
            The mean NLL (nats per transition).
        """
        dev = self.device
        s_t = torch.as_tensor(s, dtype=torch.float32, device=dev)
        d = torch.as_tensor(s2, dtype=torch.float32, device=dev) - s_t
        x = self._inputs(s_t, torch.as_tensor(a, device=dev))
        self.net.eval()
        return float(self.net.nll(x, (d - self.d_mean) / self.d_std).mean())

    def batch_size(self, n: int) -> int:
        """The minibatch of a fit on ``n`` transitions (see ``epoch_steps``)."""
        cfg = self.cfg
        if cfg.epoch_steps is None:
            return cfg.batch_size
        return int(min(cfg.batch_size, max(min(cfg.min_batch, cfg.batch_size), round(n / cfg.epoch_steps))))

    # -- prediction -------------------------------------------------------------------------
    @torch.inference_mode()
    def step(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """s_{t+1} for a batch: obs [B, d_s], act [B] (discrete) or [B, d_a] -> [B, d_s]."""
        y = self.net.sample(self._inputs(obs, act), det=self.det)
        return obs + y * self.d_std + self.d_mean

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The weights, normalisation and (warm_optimizer) Adam's state: what the next warm
        fit starts from, so a resumed run fits exactly as the uninterrupted one."""
        state = {"net": self.net.state_dict(), "fitted": self.fitted,
                 "norm": [self.s_mean, self.s_std, self.d_mean, self.d_std]}
        if self.cfg.warm_optimizer:
            state["opt"] = self._opt_state
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s weights, fitted flag and Adam state (a warm fit goes on from
        it)."""
        self.net.load_state_dict(state["net"])
        self.fitted = state["fitted"]
        self._opt_state = state.get("opt")
        self.s_mean, self.s_std, self.d_mean, self.d_std = (t.to(self.device) for t in state["norm"])
        self.net.eval()
