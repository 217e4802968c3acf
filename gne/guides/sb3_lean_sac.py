"""LeanSAC: stable-baselines3's SAC with the per-step overhead taken out, same learning rule.

A gradient step computes what SB3 2.x ``SAC.train`` computes, operation for operation and
with the same RNG draws (the replay sample's two ``np.random.randint``, the actor's two
``normal_`` draws), so with SB3's Adam a LeanSAC trains **bit for bit** like SB3's SAC
(tests/test_lean_sac.py): α step on ``−log α·(log π(ã|s) + H̄)``, clipped double-Q target
``r + (1 − d)·γ·(min_i Q̄_i(s', ã') − α·log π(ã'|s'))``, critic loss ``½ Σ_i MSE(Q_i(s, a),
target)``, actor loss ``mean(α·log π(ã|s) − min_i Q_i(s, ã))`` on the updated critics, and
the Polyak update when ``gradient_step % target_update_interval == 0``. What goes:

* **replay sampling in one gather per field** (``LeanReplayMixin``, shared with LeanDQN):
  zero-copy flat torch views of the buffer, instead of numpy fancy indexing then copies;
* **no per-step ``.item()`` and logger records**: α, the α loss, the actor and critic losses
  stay tensors, summed once per ``train()`` call, and are recorded as means since the last
  log dump when SB3 dumps its logs (SB3 records the means over the last ``train()`` call);
* **fewer module calls**: for flat Box observations through SB3's FlattenExtractor and MLPs
  of ``nn.Linear``/``nn.ReLU`` (SB3's default), the actor and the critics are evaluated as
  the same ``F.linear``/``F.relu`` chain without the module wrappers, and the squashed
  Gaussian's sample and log-density are written out (torch's ``Normal`` without its
  argument validation; ``ones_like(μ)·σ`` is σ exactly);
* **the actor's backward reaches the actor's parameters only** (``backward(inputs=...)``):
  SB3's also accumulates critic gradients that its next ``zero_grad`` drops. The actor's
  gradients are the same; the critics' ``.grad`` left after ``train()`` holds the critic
  loss's gradients only (nothing reads it);
* **multi-tensor Adam** (``foreach=True``, the same elementwise ops as SB3's default
  for-loop Adam, one call per op for all of a network's tensors instead of one per tensor);
* **mode switches only when needed** (``_LeanModeMixin``).

Not changed: the collection loop, the α optimiser (SB3's Adam), the checkpoint format.
``use_sde``, n-step or custom replay buffers, ``optimize_memory_usage``, ``VecNormalize``
and other feature extractors fall back to SB3's own ``train``. Where SB3 would stop on a
NaN (``Normal``'s argument check), LeanSAC goes on (gne checks finiteness after ``learn``).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Optional, cast

import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, CnnPolicy, MlpPolicy, MultiInputPolicy
from torch import nn
from torch.nn import functional as F

from gne.guides.sb3_fast import LeanModeMixin, LeanReplayMixin

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # torch's Normal.log_prob constant, as it writes it
_LOGGED = ("ent_coef", "ent_coef_loss", "actor_loss", "critic_loss")


class _LeanModeMixin(LeanModeMixin):
    """SACPolicy's ``set_training_mode``: the actor's and the critic's modules (the target
    critic stays in eval mode)."""

    TRAINED = ("actor", "critic")


class LeanMlpPolicy(_LeanModeMixin, MlpPolicy):
    pass


class LeanCnnPolicy(_LeanModeMixin, CnnPolicy):
    pass


class LeanMultiInputPolicy(_LeanModeMixin, MultiInputPolicy):
    pass


def _chain(seq: nn.Module) -> Callable[[th.Tensor], th.Tensor]:
    """``seq(x)`` for an ``nn.Sequential`` of ``nn.Linear``/``nn.ReLU`` (or one such layer)
    as the functional calls their ``forward`` makes; any other module is called as it is."""
    mods = list(seq) if type(seq) is nn.Sequential else [seq]
    if not all(type(m) in (nn.Linear, nn.ReLU) and not getattr(m, "inplace", False) for m in mods):
        return seq
    layers = [(m.weight, m.bias) if type(m) is nn.Linear else None for m in mods]

    def run(x: th.Tensor) -> th.Tensor:
        for layer in layers:
            x = F.relu(x) if layer is None else F.linear(x, layer[0], layer[1])
        return x
    return run


class LeanSAC(LeanReplayMixin, SAC):
    """``stable_baselines3.SAC`` with the per-step Python overhead removed (see the module
    docstring); saved and loaded like any SB3 model (``LeanSAC.load``).

    Same constructor as ``SAC`` plus ``fused_adam`` (default False). The actor's and
    critics' Adam (``policy_kwargs["optimizer_kwargs"]``, unless the caller chose another
    optimiser or implementation) gets ``foreach=True``: torch's multi-tensor Adam, which on
    CPU runs the for-loop Adam's elementwise ops per tensor in one call (the same bits,
    checked by the tests). ``fused_adam=True`` gives ``fused=True`` instead: the same update
    in another order, so parameters differ from SB3's in the last bits after a step.
    """

    policy_aliases = {"MlpPolicy": LeanMlpPolicy, "CnnPolicy": LeanCnnPolicy,
                      "MultiInputPolicy": LeanMultiInputPolicy}

    def __init__(self, policy: Any, env: Any, *args: Any, fused_adam: bool = False, **kwargs: Any):
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        if policy_kwargs.get("optimizer_class", th.optim.Adam) is th.optim.Adam:
            opt_kwargs = dict(policy_kwargs.get("optimizer_kwargs") or {})
            if fused_adam:
                opt_kwargs.setdefault("fused", True)
            elif not opt_kwargs.get("fused"):
                opt_kwargs.setdefault("foreach", True)
            policy_kwargs["optimizer_kwargs"] = opt_kwargs
        kwargs["policy_kwargs"] = policy_kwargs
        super().__init__(policy, env, *args, **kwargs)

    # -- the networks without their wrappers --------------------------------------------------
    def _lean_nets(self) -> Optional[dict]:
        """The actor's and critics' forwards as functional chains, built once per policy;
        None where the direct path would not be SB3's arithmetic."""
        st = self._lean_state()
        nets = st.get("nets")
        if nets is not None and nets["policy"] is self.policy:
            return nets["fns"]
        space, actor = self.observation_space, self.actor
        direct = (isinstance(space, spaces.Box) and len(space.shape) == 1 and not self.use_sde
                  and all(type(m.features_extractor) is FlattenExtractor
                          for m in (actor, self.critic, self.critic_target)))
        fns = None
        if direct:
            fns = {"latent": _chain(actor.latent_pi), "mu": _chain(actor.mu),
                   "log_std": _chain(cast(nn.Module, actor.log_std)),  # a Linear without gSDE
                   "q": [_chain(q) for q in self.critic.q_networks],
                   "q_target": [_chain(q) for q in self.critic_target.q_networks]}
        st["nets"] = {"policy": self.policy, "fns": fns}
        return fns

    @staticmethod
    def _action_log_prob(fns: dict, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """``Actor.action_log_prob(obs)``: the squashed Gaussian's reparametrised sample ã
        [B, d_a] and its log-density [B], the same ops as SB3's distribution and torch's
        ``Normal`` (one ``normal_`` draw of [B, d_a])."""
        latent = fns["latent"](obs.float())
        mean = fns["mu"](latent)
        log_std = th.clamp(fns["log_std"](latent), LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        gaussian = mean + th.empty(mean.shape, dtype=mean.dtype, device=mean.device).normal_() * std
        actions = th.tanh(gaussian)
        log_prob = (-((gaussian - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI).sum(dim=1)
        log_prob -= th.sum(th.log(1 - actions**2 + 1e-6), dim=1)  # SB3's squash correction, ε 1e-6
        return actions, log_prob

    @staticmethod
    def _q(qs: list, obs: th.Tensor, actions: th.Tensor) -> list[th.Tensor]:
        """``ContinuousCritic.forward``: each Q_i(s, a) [B, 1] on cat(s, a)."""
        x = th.cat([obs.float(), actions], dim=1)
        return [q(x) for q in qs]

    # -- the gradient step --------------------------------------------------------------------
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        views, fns = self._lean_views(), self._lean_nets()
        squash = getattr(self.actor.action_dist, "epsilon", None)
        if views is None or fns is None or squash != 1e-6:
            return super().train(gradient_steps, batch_size)
        self.policy.set_training_mode(True)
        actor_opt, critic_opt, ent_opt = self.actor.optimizer, self.critic.optimizer, self.ent_coef_optimizer
        self._update_learning_rate([o for o in (actor_opt, critic_opt, ent_opt) if o is not None])
        st = self._lean_state()
        if st.get("params") is None or st["params"][0] is not self.policy:
            st["params"] = (self.policy, list(self.actor.parameters()),
                            list(self.critic.parameters()), list(self.critic_target.parameters()))
        _, actor_params, critic_params, target_params = st["params"]
        log_alpha, target_entropy, gamma = self.log_ent_coef, self.target_entropy, self.gamma
        learned = ent_opt is not None and log_alpha is not None
        assert isinstance(target_entropy, float)  # SB3's _setup_model made it one
        logged: dict[str, list[th.Tensor]] = {k: [] for k in _LOGGED}
        for gradient_step in range(gradient_steps):
            obs, actions, next_obs, dones, rewards = self._lean_sample(batch_size, views)
            actions_pi, log_prob = self._action_log_prob(fns, obs)
            log_prob = log_prob.reshape(-1, 1)
            if learned:
                assert ent_opt is not None and log_alpha is not None
                ent_coef = th.exp(log_alpha.detach())
                ent_coef_loss = -(log_alpha * (log_prob + target_entropy).detach()).mean()
                ent_opt.zero_grad()
                ent_coef_loss.backward()
                ent_opt.step()
                logged["ent_coef_loss"].append(ent_coef_loss.detach())
            else:
                ent_coef = self.ent_coef_tensor
            logged["ent_coef"].append(ent_coef.reshape(()))
            with th.no_grad():
                next_actions, next_log_prob = self._action_log_prob(fns, next_obs)
                next_q = th.cat(self._q(fns["q_target"], next_obs, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                target_q = rewards + (1 - dones) * gamma * next_q
            # ½ Σ_i MSE in SB3's order (Python's sum starts at 0, and 0 + x is x exactly)
            mses = [F.mse_loss(q, target_q) for q in self._q(fns["q"], obs, actions)]
            critic_loss = mses[0]
            for m in mses[1:]:
                critic_loss = critic_loss + m
            critic_loss = 0.5 * critic_loss
            critic_opt.zero_grad()
            critic_loss.backward()
            critic_opt.step()
            q_pi = th.cat(self._q(fns["q"], obs, actions_pi), dim=1)
            min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_q_pi).mean()
            actor_opt.zero_grad()
            actor_loss.backward(inputs=actor_params)
            actor_opt.step()
            logged["critic_loss"].append(critic_loss.detach())
            logged["actor_loss"].append(actor_loss.detach())
            if gradient_step % self.target_update_interval == 0:
                polyak_update(critic_params, target_params, self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        sums = st.setdefault("sums", {})
        for key, values in logged.items():
            if values:
                total, n = sums.get(key, (0.0, 0))
                sums[key] = (th.stack(values).sum() + total, n + len(values))

    def record_train_means(self) -> None:
        """Record SB3's ``train/`` values (α, α loss, actor and critic loss) as their means
        over the gradient steps since the last call."""
        sums = self._lean_state().get("sums") or {}
        for key, (total, n) in sums.items():
            self.logger.record(f"train/{key}", float(total) / n)
        sums.clear()

    def dump_logs(self) -> None:
        """The ``train/`` means since the last dump, then SB3's dump."""
        self.record_train_means()
        super().dump_logs()
