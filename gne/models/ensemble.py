"""model=ensemble: E bootstrapped MDN members (PETS, Chua et al. 2018) stepped in one forward.

Each member is an :class:`~gne.models.mdn.MDNModel` of the ``member`` config, fit on its own
bootstrap resample of the transitions (drawn with replacement) from its own init seed. For
planning, the members' weights are stacked ([E, in, out] per layer), so a step is one
batched matmul per layer whatever E; ``propagation`` says which member predicts a row:

* ``TS1``: a member drawn per row and per step (PETS' TS1);
* ``TSinf``: one member per row for a whole rollout (PETS' TS∞): row i keeps its member
  until the next fit (each batch size gets a balanced random assignment);
* ``mean``: the members' mean (all E members on all n rows).

TS1 and TSinf group the rows by member ([E, ≈ n/E] rows), so they cost about one model's
forward; the disagreement needs every member on every row and is computed only when read.

The members' disagreement of the last step, per row (:meth:`EnsembleModel.disagreement`), is
the std over members of their predicted next states (mixture means), in units of the data's
increment std, averaged over the dimensions: 0 where the members agree, about 1 where they
differ by a typical one-step change. Planners (``value.kappa``) and the guide's model env read it.
"""
from __future__ import annotations

import copy
from typing import Callable, Optional, TypeVar

import numpy as np
import torch
from torch import nn

from gne.bricks import MODELS, Model
from gne.models.mdn import DARMDN, DMDN, MDNModel
from gne.models.mixture import FastTanh, fast_tanh
from gne.schemas.model import EnsembleConfig

Net = TypeVar("Net", bound=nn.Module)
# rows sorted by member, their members, their ranks within a member, the largest group
Route = tuple[torch.Tensor, torch.Tensor, torch.Tensor, int]


class StackedMLP(nn.Module):
    """E copies of one Linear/Tanh ``nn.Sequential`` as one batched module.

    Rows are member-major: ``forward`` takes [E·B, in] (member e owns rows e·B..(e+1)·B−1)
    and returns [E·B, out], so an MDN head that slices and reshapes row-wise runs on it
    unchanged.
    """

    def __init__(self, mlps: list[nn.Sequential]):
        super().__init__()
        self.E = len(mlps)
        self.layers: list[Optional[tuple[torch.Tensor, torch.Tensor]]] = []  # None: the tanh
        self.tanh: Callable[[torch.Tensor], torch.Tensor] = torch.tanh
        for mods in zip(*mlps, strict=True):
            if isinstance(mods[0], nn.Linear):
                w = torch.stack([m.weight.detach().T for m in mods])  # [E, in, out]
                b = torch.stack([m.bias.detach() for m in mods]).unsqueeze(1)  # [E, 1, out]
                self.layers.append((w, b))
            elif isinstance(mods[0], (nn.Tanh, FastTanh)):
                self.layers.append(None)
                self.tanh = fast_tanh if isinstance(mods[0], FastTanh) else torch.tanh
            else:
                raise TypeError(f"StackedMLP stacks Linear and Tanh layers, got {type(mods[0]).__name__}")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x [E·B, in], member-major -> [E·B, out]: each member's MLP on its own rows, one batched
        matmul a layer."""
        h = x.reshape(self.E, -1, x.shape[-1])
        for layer in self.layers:
            h = self.tanh(h) if layer is None else torch.baddbmm(layer[1], h, layer[0])
        return h.reshape(-1, h.shape[-1])


def stack_members(nets: list[Net]) -> Net:
    """One module that runs every member net on its own block of rows (``StackedMLP``).

    A copy of the first net with each of its MLPs (``nn.Sequential``) replaced by the stack
    of all members' corresponding MLPs; the head code around the MLPs (DMDN's slicing,
    DARMDN's autoregression) is the members' own.
    """
    twin = copy.deepcopy(nets[0])
    subs = [dict(net.named_modules()) for net in nets]
    for name, mod in nets[0].named_modules():
        if name and isinstance(mod, nn.Sequential):
            parent_name, _, attr = name.rpartition(".")
            parent = twin.get_submodule(parent_name) if parent_name else twin
            stacked = StackedMLP([s[name] for s in subs])
            if isinstance(parent, nn.ModuleList):
                parent[int(attr)] = stacked
            else:
                setattr(parent, attr, stacked)
    return twin


@MODELS.register(EnsembleConfig)
class EnsembleModel(Model):
    """p̂ as E bootstrapped MDN members; ``step`` propagates by ``propagation`` (module docstring)."""

    LEARNS = True
    SMOKE = ("model.members=2", "model.member.max_epochs=40")

    def __init__(self, cfg: EnsembleConfig, system, device: torch.device | str = "cpu"):
        cfg.check()
        self.cfg, self.device = cfg, torch.device(device)
        self.members = [MDNModel(cfg.member, system, device=device) for _ in range(cfg.members)]
        self._restack()

    @classmethod
    def for_dims(cls, cfg: EnsembleConfig, obs_dim: int, act_dim: int,
                 n_actions: Optional[int]) -> "EnsembleModel":
        """An ensemble for the given dimensions without a system (tests, benchmarks)."""
        cfg.check()
        model = cls.__new__(cls)
        model.cfg, model.device = cfg, torch.device("cpu")
        model.members = [MDNModel.for_dims(cfg.member, obs_dim, act_dim, n_actions) for _ in range(cfg.members)]
        model._restack()
        return model

    def _restack(self) -> None:
        """Stack the members' weights and normalisers for the batched step (after a fit or load)."""
        ms = self.members
        self.net: DMDN | DARMDN = stack_members([m.net for m in ms]).eval()
        self.s_mean, self.s_std, self.d_mean, self.d_std = (
            torch.stack([getattr(m, k) for m in ms]).unsqueeze(1)  # [E, 1, d_s]
            for k in ("s_mean", "s_std", "d_mean", "d_std"))
        self.det = ms[0].det
        self._assign: dict[int, tuple[torch.Tensor, Route]] = {}  # TSinf: batch size -> rows' members
        self._reads = False  # whether the disagreement is read (until the next fit or load)
        self._last: Optional[tuple[torch.Tensor, torch.Tensor]] = None  # the last step's inputs
        self._means: Optional[torch.Tensor] = None  # the last step's members' means, when it had them
        self._spread: Optional[torch.Tensor] = None

    # -- learning ---------------------------------------------------------------------------
    def fit(self, traces) -> dict[str, float]:
        """LEARN(𝒯): each member on its bootstrap resample of the selected transitions.

        Returns:
            ``fit_seconds`` (all members), the members' mean ``fit_epochs`` and ``valid_nll``.
        """
        from gne.traces import transitions

        s, a, s2 = transitions(traces, self.cfg.member.first, self.cfg.member.last)
        # one draw from the run's stream per member: its bootstrap and its init, whatever
        # the other members draw (so E = 3 shares its first members with E = 5)
        seeds = torch.randint(0, 2**62, (len(self.members),)).tolist()
        reports = []
        for member, seed in zip(self.members, seeds, strict=True):
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                idx = torch.randint(len(s), (len(s),)).numpy() if self.cfg.bootstrap else np.arange(len(s))
                reports.append(member.fit_transitions(s[idx], a[idx], s2[idx]))
        self._restack()
        return {"fit_seconds": float(sum(r.seconds for r in reports)),
                "fit_epochs": float(np.mean([r.epochs for r in reports])),
                "valid_nll": float(np.mean([r.valid_nll for r in reports]))}

    # -- prediction -------------------------------------------------------------------------
    def _encode_action(self, act: torch.Tensor) -> torch.Tensor:
        """The members' input encoding of actions: one-hot [n, |A|] or [n, d_a]."""
        k = self.members[0].n_actions
        if k is not None:
            return nn.functional.one_hot(act.long().reshape(-1), k).to(torch.float32)
        return act.reshape(act.shape[0], -1).to(torch.float32)

    def predict(self, obs: torch.Tensor, act: torch.Tensor, det: Optional[bool] = None) -> torch.Tensor:
        """Every member's next state for every row, in one batched forward.

        Args:
            obs: [n, d_s]; act: [n] (discrete) or [n, d_a].
            det: mixture means (True) or draws; None: the member config's ``sampling``.
        Returns:
            [E, n, d_s].
        """
        E, n = len(self.members), obs.shape[0]
        enc = self._encode_action(act)
        x = torch.cat([(obs - self.s_mean) / self.s_std, enc.expand(E, *enc.shape)], -1)
        y = self.net.sample(x.reshape(E * n, -1), det=self.det if det is None else det)
        return obs + y.reshape(E, n, -1) * self.d_std + self.d_mean

    def _route(self, n: int, who: torch.Tensor) -> Route:
        """Rows grouped by member (stable), their rank in the group and the largest group."""
        order = torch.argsort(who, stable=True)
        w = who[order]
        counts = torch.bincount(w, minlength=len(self.members))
        rank = torch.arange(n, device=who.device) - (torch.cumsum(counts, 0) - counts)[w]
        return order, w, rank, int(counts.max())

    def routed(self, obs: torch.Tensor, act: torch.Tensor, route: Route) -> torch.Tensor:
        """Each row through its own member only, in one batched forward: the rows grouped
        by member into [E, m] (m the largest group, the rest padded), so the cost is about
        one model's, not E.

        Args:
            obs: [n, d_s]; act: [n] or [n, d_a]; route: :meth:`_route` of the rows' members.
        Returns:
            [n, d_s], row i from its member.
        """
        order, w, rank, m = route
        E, o = len(self.members), obs[order]
        x = torch.cat([(o - self.s_mean[w, 0]) / self.s_std[w, 0], self._encode_action(act)[order]], -1)
        grid = x.new_zeros(E, m, x.shape[-1])
        grid[w, rank] = x
        y = self.net.sample(grid.reshape(E * m, -1), det=self.det).reshape(E, m, -1)[w, rank]
        out = torch.empty_like(obs)
        out[order] = o + y * self.d_std[w, 0] + self.d_mean[w, 0]
        return out

    @torch.inference_mode()
    def step(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """s_{t+1} for a batch by ``propagation``: obs [n, d_s], act [n] or [n, d_a] -> [n, d_s].

        TS1 and TSinf run each row through its member only (:meth:`routed`); the members'
        disagreement, which needs all of them, is computed when read (:meth:`disagreement`),
        and once it has been read every step runs all members and selects the rows' own.
        """
        E, n = len(self.members), obs.shape[0]
        self._last, self._means, self._spread = (obs, act), None, None
        if self.cfg.propagation == "mean" or E == 1:
            preds = self.predict(obs, act)
            if self.det:  # kept for the disagreement, reduced only when read (most scores do not)
                self._means = preds
            return preds.mean(0)
        if self.cfg.propagation == "TS1":
            who = torch.randint(E, (n,)).to(obs.device)
            route = None
        else:
            if n not in self._assign:  # balanced: each member gets n/E rows until the next fit
                who = (torch.randperm(n) % E).to(obs.device)
                self._assign[n] = (who, self._route(n, who))
            who, route = self._assign[n]
        if self._reads:  # the disagreement is read: all members on all rows, then select
            preds = self.predict(obs, act)
            if self.det:
                self._means = preds
            return preds[who, torch.arange(n, device=obs.device)]
        return self.routed(obs, act, route if route is not None else self._route(n, who))

    def _spread_of(self, means: torch.Tensor) -> torch.Tensor:
        """[n]: std over members of means [E, n, d_s], in units of the increment std, averaged
        over the dimensions (0 for one member)."""
        if means.shape[0] == 1:
            return torch.zeros(means.shape[1], device=means.device)
        return (means.std(0, unbiased=False) / self.d_std.mean(0)).mean(-1)

    @torch.inference_mode()
    def disagreement(self) -> Optional[torch.Tensor]:
        """The members' disagreement at the last :meth:`step`'s inputs, [n] (module
        docstring); None before any step."""
        if self._spread is None and self._last is not None:
            means = self._means if self._means is not None else self.predict(*self._last, det=True)
            self._spread = self._spread_of(means)
            self._reads = True  # read once, read every step: the next steps keep every member's prediction
        return self._spread

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Every member's checkpoint, in member order."""
        return {"members": [m.state_dict() for m in self.members]}

    def load_state_dict(self, state: dict) -> None:
        """Restore every member; a checkpoint of another ensemble size is refused (ValueError)."""
        states = state["members"]
        if len(states) != len(self.members):
            raise ValueError(f"checkpoint has {len(states)} ensemble members, model.members={len(self.members)}")
        for member, st in zip(self.members, states, strict=True):
            member.load_state_dict(st)
        self._restack()
