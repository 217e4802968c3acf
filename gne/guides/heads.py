"""Bootstrapped Q heads (Osband et al., 2016) for the DQN guide: its value uncertainty.

``guide.q_heads=K`` (K >= 2) gives the guide's Q network K linear heads on one shared torso
(SB3's MLP without its output layer). Head k learns from its own bootstrap sample of the
replay buffer, a fixed Bernoulli(``guide.head_p``) mask per buffer slot and head drawn once
from the guide's seed (a transition keeps its masks while it stays in the buffer, as in
Osband et al.'s storage-time masks), against its own target head: y_k = r + γ·max_a
Q⁻_k(s', a). The guide's Q is the heads' mean (everything that reads ``q_net(obs)``: the
ε-greedy collection on the model, the planner's heating and V), and their standard deviation
σ_Q(s, a) is its value uncertainty (:func:`q_spread`), small where the heads' samples agree.

One gradient step is LeanDQN's (gne/guides/sb3_fast.py: the same replay draws, Huber loss,
clipping, Polyak target update) with the per-head masked loss. K = 1 is not this class: the
guide then builds LeanDQN itself, bit for bit today's guide.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import FlattenExtractor, create_mlp
from stable_baselines3.common.utils import update_learning_rate
from stable_baselines3.dqn.policies import QNetwork
from torch import nn
from torch.nn import functional as F

from gne.guides.sb3_fast import LeanDQN, LeanMlpPolicy


class MeanOfHeads(nn.Module):
    """K linear heads on a shared torso; called, the heads' mean (what SB3's Q-net returns).

    Args:
        torso: features [B, d] -> [B, h].
        hidden: h, the torso's output width.
        n_actions: A.
        n_heads: K.
    """

    def __init__(self, torso: nn.Module, hidden: int, n_actions: int, n_heads: int):
        super().__init__()
        self.torso, self.n_actions, self.n_heads = torso, n_actions, n_heads
        # one Linear for the K heads: each head's rows get nn.Linear's own init (fan_in = h)
        self.heads = nn.Linear(hidden, n_heads * n_actions)

    def all(self, x: th.Tensor) -> th.Tensor:
        """Every head's Q: [B, d] -> [B, K, A]."""
        return self.heads(self.torso(x)).view(-1, self.n_heads, self.n_actions)

    def forward(self, x: th.Tensor) -> th.Tensor:
        """The heads' mean Q: [B, d] -> [B, A]."""
        return self.all(x).mean(1)


class HeadsQNetwork(QNetwork):
    """SB3's QNetwork whose ``q_net`` is :class:`MeanOfHeads` (forward: the heads' mean)."""

    def __init__(self, *args: Any, n_heads: int = 2, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.n_heads = n_heads
        torso = nn.Sequential(*create_mlp(self.features_dim, -1, self.net_arch, self.activation_fn))
        hidden = self.net_arch[-1] if self.net_arch else self.features_dim
        self.q_net = MeanOfHeads(torso, hidden, int(self.action_space.n), n_heads)  # type: ignore[assignment]

    def all_heads(self, obs: th.Tensor) -> th.Tensor:
        """Every head's Q: obs [B, d_s] -> [B, K, A]."""
        return self.q_net.all(self.extract_features(obs, self.features_extractor))  # type: ignore[operator]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "n_heads": self.n_heads}


class HeadsMlpPolicy(LeanMlpPolicy):
    """LeanMlpPolicy whose online and target Q-nets are :class:`HeadsQNetwork` (K heads)."""

    def __init__(self, *args: Any, n_heads: int = 2, **kwargs: Any):
        self.n_heads = n_heads  # before SB3's __init__: its _build makes the Q-nets
        super().__init__(*args, **kwargs)

    def make_q_net(self) -> HeadsQNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return HeadsQNetwork(n_heads=self.n_heads, **net_args).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "n_heads": self.n_heads}


def heads_fn(net: HeadsQNetwork, space: spaces.Space) -> Callable[[th.Tensor], th.Tensor]:
    """``net.all_heads``; for flat Box observations through SB3's FlattenExtractor straight to
    the heads (LeanDQN's direct path: the same tensors)."""
    if isinstance(space, spaces.Box) and len(space.shape) == 1 and type(net.features_extractor) is FlattenExtractor:
        mlp = net.q_net
        return lambda obs: mlp.all(obs.float())  # type: ignore[operator]
    return net.all_heads


def q_spread(q_heads: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The heads' mean and standard deviation.

    Args:
        q_heads: every head's Q [n, K, A].

    Returns:
        (mean Q [n, A], σ_Q [n, A]): the sample standard deviation over the K heads.
    """
    return q_heads.mean(1), q_heads.std(1)


class HeadsDQN(LeanDQN):
    """LeanDQN with K bootstrapped Q heads (module docstring).

    Same constructor as LeanDQN plus ``n_heads`` (K >= 2), ``head_p`` (each transition's
    chance to be in a head's bootstrap sample) and ``mask_seed`` (the masks' RNG); saved and
    loaded like any SB3 model (``HeadsDQN.load``), the masks drawn again from ``mask_seed``.
    """

    policy_aliases = {"MlpPolicy": HeadsMlpPolicy}

    def __init__(self, policy: Any, env: Any, *args: Any, n_heads: int = 2, head_p: float = 0.5,
                 mask_seed: int = 0, **kwargs: Any):
        self.n_heads, self.head_p, self.mask_seed = n_heads, head_p, mask_seed
        kwargs["policy_kwargs"] = {**(kwargs.get("policy_kwargs") or {}), "n_heads": n_heads}
        super().__init__(policy, env, *args, **kwargs)

    def head_masks(self, slots: int) -> th.Tensor:
        """The fixed bootstrap masks, [slots, K] float (1: the slot's transition is in head
        k's sample); drawn once per buffer size from ``mask_seed``, kept out of the save."""
        st = self._lean_state()
        masks = st.get("masks")
        if masks is None or masks.shape[0] != slots:
            rng = np.random.default_rng(self.mask_seed)
            masks = st["masks"] = th.from_numpy((rng.random((slots, self.n_heads)) < self.head_p).astype(np.float32))
        return masks

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        views = self._lean_views()
        # SB3's own train() would fit the heads' mean to one target: not bootstrapped heads
        assert views is not None, "guide.q_heads needs flat Box observations and SB3's ReplayBuffer"
        self.policy.set_training_mode(True)
        opt = self.policy.optimizer
        update_learning_rate(opt, self.lr_schedule(self._current_progress_remaining))
        st = self._lean_state()
        if st.get("params") is None or st["params"][0] is not opt:
            st["params"] = (opt, [p for g in opt.param_groups for p in g["params"]])
        params = st["params"][1]
        space = self.observation_space
        q_net, q_target = heads_fn(self.q_net, space), heads_fn(self.q_net_target, space)  # type: ignore[arg-type]
        rb = self.replay_buffer
        assert rb is not None, "training before the replay buffer exists"
        masks = self.head_masks(rb.buffer_size * rb.n_envs)
        gamma, loss_sum = self.gamma, None
        for _ in range(gradient_steps):
            obs, actions, next_obs, dones, rewards, idx = self._lean_sample_indexed(batch_size, views)
            with th.no_grad():
                target_q = rewards + (1 - dones) * gamma * q_target(next_obs).amax(dim=2)  # [B, K]
            q = q_net(obs)  # [B, K, A]
            current_q = th.gather(q, 2, actions[:, None, :].expand(-1, q.shape[1], 1)).squeeze(2)
            m = masks.index_select(0, idx).to(q.device)  # [B, K]
            huber = F.smooth_l1_loss(current_q, target_q, reduction="none")
            # each head's mean over its own sample, then the heads' mean: the torso's gradient
            # on the scale of one head's (Osband et al. normalise it by 1/K)
            loss = ((huber * m).sum(0) / m.sum(0).clamp_min(1.0)).mean()
            opt.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
            opt.step()
            loss_sum = loss.detach() if loss_sum is None else loss_sum + loss.detach()
        self._n_updates += gradient_steps
        if loss_sum is not None:
            st["loss_sum"] = loss_sum if st.get("loss_sum") is None else st["loss_sum"] + loss_sum
            st["loss_n"] = st.get("loss_n", 0) + gradient_steps
