"""LeanDQN: stable-baselines3's DQN with the per-step overhead taken out, same learning rule.

What a gradient step computes is SB3's ``DQN.train`` to the operation: uniform replay
sample (same two ``np.random.randint`` draws, so the same transitions for the same numpy
RNG state), target ``r + (1 − done·(1 − timeout))·γ·max_a Q_target(s', a)``, Huber loss on
``Q(s, a)``, gradient-norm clipping at ``max_grad_norm``, one optimiser step; the target
network is the same Polyak update every ``target_update_interval // n_envs`` env steps and
the exploration schedule is the same. What goes:

* **fused Adam** (``torch.optim.Adam(fused=True)``, passed to the policy through
  ``policy_kwargs["optimizer_kwargs"]``; ``fused_adam=False`` keeps SB3's default
  for-loop Adam, and then a gradient step is bit-for-bit SB3's). Fused Adam evaluates the
  same update in another order, so parameters differ from SB3's in the last float32 bits
  after a step, and training trajectories drift apart like two runs on different hardware;
* **replay sampling in one gather per field**: the buffer's arrays are viewed once as
  flat torch tensors (no copy) and indexed with ``batch_ind · n_envs + env_ind``, instead
  of SB3's numpy fancy indexing then ``torch.tensor`` copies (two copies per field);
* **no per-step logging**: SB3 records ``train/loss`` (a ``loss.item()`` per gradient
  step), ``train/learning_rate``, ``train/n_updates`` every ``train()`` call and
  ``rollout/exploration_rate`` every env step; LeanDQN keeps the loss as a tensor sum and
  records these when SB3 dumps its logs (``train/loss`` is then the mean since the last
  dump rather than over the last ``train()`` call);
* **fewer module calls**: for flat Box observations the Q-values come from the MLP
  directly (SB3's ``preprocess_obs`` is then ``obs.float()`` and its flatten the identity);
* **mode switches only when needed**: the policy (``LeanMlpPolicy`` for "MlpPolicy") sets
  train/eval mode on its modules only when a mode differs, without ``nn.Module.train``'s
  recursion;
* **collection without SB3's generic wrappers**: ``predict`` for a batch of Box
  observations is one Q forward and an argmax (SB3's ε-greedy draw kept as it is), and
  storing a transition skips a ``deepcopy`` of the observations.

Anything the lean paths do not cover (dict observations, ``optimize_memory_usage``,
n-step or custom replay buffers, ``VecNormalize``) falls back to SB3's own code.
"""
from __future__ import annotations

from typing import Any, Optional

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import polyak_update, update_learning_rate
from stable_baselines3.dqn.policies import CnnPolicy, DQNPolicy, MultiInputPolicy
from torch import nn
from torch.nn import functional as F


class LeanModeMixin:
    """An SB3 policy's ``set_training_mode`` (the modules of the nets it trains, named in
    ``TRAINED``, and the policy's flag; target nets stay in eval mode), walking the modules
    once and only when a mode differs: SB3 calls it up to three times per env step plus
    gradient step (collect, predict, train), and ``nn.Module.train``'s recursion is a
    measurable part of a small net's step. The modes it leaves are the ones SB3 leaves."""

    TRAINED: tuple[str, ...] = ("q_net",)  # DQNPolicy's online Q-net (its QNetwork)
    training: bool

    def set_training_mode(self, mode: bool) -> None:
        nets = tuple(getattr(self, name) for name in self.TRAINED)
        cache = self.__dict__.get("_lean_modules")
        if cache is None or any(a is not b for a, b in zip(cache[0], nets, strict=True)):
            mods = [m for net in nets for m in net.modules()]
            plain = all(type(m).train is nn.Module.train for m in mods)
            cache = self.__dict__["_lean_modules"] = (nets, mods, plain)
        _, mods, plain = cache
        if self.training is mode and all(m.training is mode for m in mods):
            return
        if plain:
            for m in mods:
                m.__dict__["training"] = mode
        else:  # a module with its own train(): let it run
            for net in nets:
                net.set_training_mode(mode)
        self.training = mode


class LeanMlpPolicy(LeanModeMixin, DQNPolicy):
    pass


class LeanCnnPolicy(LeanModeMixin, CnnPolicy):
    pass


class LeanMultiInputPolicy(LeanModeMixin, MultiInputPolicy):
    pass


class LeanReplayMixin(OffPolicyAlgorithm):
    """SB3's uniform ``ReplayBuffer.sample`` in one gather per field, for an SB3 off-policy
    algorithm (LeanDQN, LeanSAC: ``class LeanX(LeanReplayMixin, X)``), and the lean state
    kept outside SB3's saved attributes."""

    # -- state that lives outside SB3's saved attributes -------------------------------------
    def _lean_state(self) -> dict:
        st = self.__dict__.get("_lean")
        if st is None:
            st = self.__dict__["_lean"] = {"views": None, "src": None}
        return st

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + ["_lean"]

    # -- replay sampling ----------------------------------------------------------------------
    def _lean_views(self) -> Optional[tuple[th.Tensor, ...]]:
        """Flat, zero-copy torch views of the replay buffer's arrays; None when the buffer
        is not one the lean sampler reproduces exactly."""
        rb = self.replay_buffer
        if (type(rb) is not ReplayBuffer or rb.optimize_memory_usage
                or self._vec_normalize_env is not None or not isinstance(rb.obs_shape, tuple)):
            return None
        st = self._lean_state()
        src = (rb, rb.observations, rb.next_observations, rb.actions, rb.rewards, rb.dones, rb.timeouts)
        if st["src"] is None or any(a is not b for a, b in zip(st["src"], src, strict=True)):
            n = rb.buffer_size * rb.n_envs
            flat = lambda arr, *shape: th.from_numpy(arr.reshape(n, *shape))  # noqa: E731
            st["views"] = (flat(rb.observations, *rb.obs_shape), flat(rb.next_observations, *rb.obs_shape),
                           flat(rb.actions, rb.action_dim), flat(rb.rewards), flat(rb.dones),
                           flat(rb.timeouts))
            st["src"] = src
        return st["views"]

    def _lean_sample(self, batch_size: int, views: tuple[th.Tensor, ...]):
        """SB3's ``ReplayBuffer.sample`` (same RNG draws, same transitions), one gather each."""
        return self._lean_sample_indexed(batch_size, views)[:5]

    def _lean_sample_indexed(self, batch_size: int, views: tuple[th.Tensor, ...]):
        """:meth:`_lean_sample` and the flat buffer slots it drew, [B] int64 on the CPU (what
        per-slot data beside the buffer, e.g. bootstrap masks, is indexed with)."""
        rb = self.replay_buffer
        assert rb is not None, "sampling before the replay buffer exists"
        upper = rb.buffer_size if rb.full else rb.pos
        batch_inds = np.random.randint(0, upper, size=batch_size)
        env_inds = np.random.randint(0, high=rb.n_envs, size=(batch_size,))
        idx = th.from_numpy(batch_inds * rb.n_envs + env_inds)
        obs, next_obs, actions, rewards, dones, timeouts = (v.index_select(0, idx) for v in views)
        dones = (dones * (1 - timeouts)).reshape(-1, 1)
        out: tuple[th.Tensor, ...] = (obs, actions, next_obs, dones, rewards.reshape(-1, 1))
        if self.device.type != "cpu":
            out = tuple(t.to(self.device, non_blocking=True) for t in out)
        return (*out, idx)


class LeanDQN(LeanReplayMixin, DQN):
    """``stable_baselines3.DQN`` with fused Adam and the per-step Python overhead removed.

    Same constructor as ``DQN`` plus ``fused_adam`` (default True: ``fused=True`` is added
    to ``policy_kwargs["optimizer_kwargs"]`` unless the caller set ``fused`` or another
    optimiser class). Saved and loaded like any SB3 model (``LeanDQN.load``).
    """

    policy_aliases = {"MlpPolicy": LeanMlpPolicy, "CnnPolicy": LeanCnnPolicy,
                      "MultiInputPolicy": LeanMultiInputPolicy}

    def __init__(self, policy: Any, env: Any, *args: Any, fused_adam: bool = True, **kwargs: Any):
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        if fused_adam and policy_kwargs.get("optimizer_class", th.optim.Adam) is th.optim.Adam:
            opt_kwargs = dict(policy_kwargs.get("optimizer_kwargs") or {})
            opt_kwargs.setdefault("fused", True)
            policy_kwargs["optimizer_kwargs"] = opt_kwargs
        kwargs["policy_kwargs"] = policy_kwargs
        super().__init__(policy, env, *args, **kwargs)

    def _lean_q_fn(self, net):
        """``net(obs)`` for a QNetwork; for flat Box observations through SB3's
        FlattenExtractor, straight to its MLP: ``preprocess_obs`` is ``obs.float()`` and
        flattening a [B, d] tensor is the identity, so the Q-values are the same tensors."""
        st = self._lean_state()
        key = ("q_fn", id(net))
        fn = st.get(key)
        if fn is None or fn[0] is not net:
            space = self.observation_space
            direct = (isinstance(space, spaces.Box) and len(space.shape) == 1
                      and type(net.features_extractor) is FlattenExtractor)
            mlp = net.q_net
            fn = st[key] = (net, (lambda obs: mlp(obs.float())) if direct else net)
        return fn[1]

    # -- the gradient step --------------------------------------------------------------------
    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        views = self._lean_views()
        if views is None:
            return super().train(gradient_steps, batch_size)
        self.policy.set_training_mode(True)
        opt = self.policy.optimizer
        update_learning_rate(opt, self.lr_schedule(self._current_progress_remaining))
        st = self._lean_state()
        if st.get("params") is None or st["params"][0] is not opt:
            # the optimiser holds the online net's parameters: the same gradients SB3 clips
            # (its policy.parameters() adds the target net's, whose .grad is always None)
            st["params"] = (opt, [p for g in opt.param_groups for p in g["params"]])
        params = st["params"][1]
        q_net, q_target, gamma = self._lean_q_fn(self.q_net), self._lean_q_fn(self.q_net_target), self.gamma
        loss_sum = None
        for _ in range(gradient_steps):
            obs, actions, next_obs, dones, rewards = self._lean_sample(batch_size, views)
            with th.no_grad():
                next_q = q_target(next_obs).amax(dim=1, keepdim=True)
                target_q = rewards + (1 - dones) * gamma * next_q
            current_q = th.gather(q_net(obs), dim=1, index=actions)
            loss = F.smooth_l1_loss(current_q, target_q)
            opt.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
            opt.step()
            loss_sum = loss.detach() if loss_sum is None else loss_sum + loss.detach()
        self._n_updates += gradient_steps
        if loss_sum is not None:
            st["loss_sum"] = loss_sum if st.get("loss_sum") is None else st["loss_sum"] + loss_sum
            st["loss_n"] = st.get("loss_n", 0) + gradient_steps

    def _on_step(self) -> None:
        """SB3's DQN._on_step without the per-step ``logger.record``."""
        self._n_calls += 1
        if self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
            polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)

    def dump_logs(self) -> None:
        """Record what SB3 records every step, once, then SB3's dump."""
        st = self._lean_state()
        if st.get("loss_n"):
            self.logger.record("train/loss", float(st["loss_sum"]) / st["loss_n"])
            st["loss_sum"], st["loss_n"] = None, 0
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/learning_rate", self.lr_schedule(self._current_progress_remaining))
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        super().dump_logs()

    # -- collection ---------------------------------------------------------------------------
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """SB3's ε-greedy ``DQN.predict``; a batch of Box observations is one Q forward."""
        if (not isinstance(observation, np.ndarray) or not isinstance(self.observation_space, spaces.Box)
                or observation.shape[1:] != self.observation_space.shape):
            return super().predict(observation, state, episode_start, deterministic)
        if not deterministic and np.random.rand() < self.exploration_rate:
            return np.array([self.action_space.sample() for _ in range(len(observation))]), state
        self.policy.set_training_mode(False)
        with th.no_grad():
            q = self._lean_q_fn(self.q_net)(th.as_tensor(observation, device=self.device))
        return q.argmax(dim=1).cpu().numpy(), state

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos) -> None:
        """SB3's ``_store_transition`` for array observations without VecNormalize, minus the
        deepcopy: the terminal observations are written into a copy only when an env is done."""
        if self._vec_normalize_env is not None or not isinstance(new_obs, np.ndarray):
            return super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        self._last_original_obs = self._last_obs
        next_obs = new_obs
        done_idx = np.flatnonzero(dones)
        if len(done_idx):
            next_obs = new_obs.copy()
            for i in done_idx:
                terminal = infos[i].get("terminal_observation")
                if terminal is not None:
                    next_obs[i] = terminal
        # ReplayBuffer.add copies what it stores (np.array), so next_obs may alias new_obs
        replay_buffer.add(self._last_original_obs, next_obs, buffer_action, reward, dones, infos)
        self._last_obs = new_obs
