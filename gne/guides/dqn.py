"""DQN guide (stable-baselines3) trained Dyna-style on the learned model.

The same SB3 DQN (network, replay buffer, step counter) is continued every episode for
``steps_per_episode`` model steps on a ``ModelVecEnv`` around the newest model. The guide
exposes Categorical(Q̃) — the action distribution the explorers heat — and V(s) = max_a Q.
With ``real_transitions`` the real traces go into the same replay buffer before each
episode's training, as the SAC guide does.
"""
from __future__ import annotations

import copy
import io
import time
from typing import Optional, cast

import numpy as np
import torch

from gne.bricks import DISCRETE, GUIDES, Guide
from gne.config import require
from gne.guides.dual import imitate, planner_choices
from gne.guides.heads import HeadsDQN, HeadsQNetwork, heads_fn, q_spread
from gne.guides.replay import add_real_transitions
from gne.guides.sb3_fast import LeanDQN
from gne.models.model_env import ModelVecEnv
from gne.schemas.guide import DQNConfig
from gne.systems import System


def q_tilde(q: torch.Tensor) -> torch.Tensor:
    """Q̃ = Q/|max_a' Q| (App. A.3); q [n, A]. The paper divides by max Q; dividing by its
    absolute value keeps the order of the actions when all Q-values are negative."""
    return q / q.max(-1, keepdim=True).values.abs().clamp_min(1e-8)


def dqn_knobs(cfg: DQNConfig, seed: int) -> dict:
    """The DQN constructor arguments of the config (Table 3 names), shared by SB3's and SBX's
    classes (LeanDQN adds ``fused_adam``)."""
    return dict(learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
                learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau,
                gamma=cfg.gamma, train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
                target_update_interval=cfg.target_update_interval,
                exploration_fraction=cfg.exploration_fraction,
                exploration_final_eps=cfg.exploration_final_eps,
                policy_kwargs={"net_arch": list(cfg.net_arch)}, seed=seed, verbose=0)


@GUIDES.register(DQNConfig)
class DQNGuide(Guide):
    NAME = "DQN"
    ACTIONS = (DISCRETE,)
    SB3 = LeanDQN  # the class sb3() builds: what a checkpoint of it is loaded with
    SMOKE = ("explorer=heating", "value=bootstrap", "guide.steps_per_episode=600",
             "guide.learning_starts=200", "guide.n_envs=4", "guide.horizon=20")

    def __init__(self, cfg: DQNConfig, system: System, seed: int, device: torch.device | str = "cpu"):
        require(system.discrete, f"guide=dqn needs discrete actions; {system.name} is continuous "
                                 "(use guide=sac)")
        self.cfg, self.system, self.seed, self.device = cfg, system, seed, torch.device(device)
        self.agent: Optional[LeanDQN] = None
        self.train_seconds = 0.0

    @classmethod
    def model_free(cls, cfg: DQNConfig) -> Optional[str]:
        if cfg.q_heads > 1:  # its checkpoint is HeadsDQN's, and only a planner reads σ_Q
            return "guide.q_heads is the planner's value uncertainty: leave guide.q_heads=1"
        return None

    @staticmethod
    def sb3(c: DQNConfig, env, seed: int, device: torch.device | str = "cpu") -> LeanDQN:
        """SB3 DQN with every knob from the guide config (Table 3 names), as LeanDQN: SB3's
        learning rule without its per-step overhead (bit for bit SB3's DQN unless
        ``fused_adam``; gne/guides/sb3_fast.py); with ``q_heads`` >= 2 its bootstrapped-heads
        subclass (gne/guides/heads.py, masks drawn from ``seed``)."""
        if c.q_heads > 1:
            return HeadsDQN("MlpPolicy", env, n_heads=c.q_heads, head_p=c.head_p, mask_seed=seed,
                            fused_adam=c.fused_adam, device=device, **dqn_knobs(c, seed))
        return LeanDQN("MlpPolicy", env, fused_adam=c.fused_adam, device=device, **dqn_knobs(c, seed))

    def _env(self, model, traces, seed: int) -> ModelVecEnv:
        starts = np.concatenate([tr.obs for tr in traces])
        sp = self.system.env
        # copies: the agent must not share (and reseed) the real system's action space
        return ModelVecEnv(model.step, self.system.reward, starts, self.cfg.n_envs,
                           self.cfg.horizon, copy.deepcopy(sp.observation_space),
                           copy.deepcopy(sp.action_space), seed=seed, device=self.device)

    def learn(self, model, traces) -> dict[str, float]:
        """MFRL(ξ_prev, p̂, 𝒯): continue training on the newest model for one episode's steps."""
        t0 = time.perf_counter()
        env = self._env(model, traces, seed=int(torch.randint(2**31 - 1, ()).item()))
        if self.agent is None:
            self.agent = self.sb3(self.cfg, env, self.seed, self.device)
            reset = True
        else:
            self.agent.set_env(env)  # force_reset: the old env's last obs are not reused
            reset = False
        # the exploration draws come from the agent's own action space: reseed it from the
        # episode's RNG so that a resumed run matches an uninterrupted one
        self.agent.action_space.seed(int(torch.randint(2**31 - 1, ()).item()))
        stats = {}
        if self.cfg.real_transitions:
            n_real = add_real_transitions(self.agent.replay_buffer, traces, self.system.reward)
            stats["guide_real_transitions"] = float(n_real)
        # the episode count from the traces, not a counter: a resumed run keeps its schedule
        steps = self.cfg.steps_at(len(traces))
        self.agent.learn(steps, reset_num_timesteps=reset, progress_bar=False)
        if self.cfg.front_steps:
            stats["guide_steps"] = float(steps)
        if self.cfg.imitate_steps:
            obs, acts = planner_choices(traces)
            if len(obs):  # after the random episode alone nothing is the planner's: no loss (not nan)
                stats["guide_imitation_loss"] = imitate(
                    self.agent.q_net, self.agent.policy.optimizer, obs, acts, self.cfg.imitate_steps,
                    self.cfg.batch_size, self.cfg.imitate_margin, self.device)
        self.train_seconds = time.perf_counter() - t0  # the imitation steps included
        if self.cfg.q_heads > 1:  # the scale value.kappa_v multiplies, on the real states
            states = torch.as_tensor(np.concatenate([tr.obs for tr in traces]), device=self.device)
            mean, std = self.q_stats(states)
            stats["guide_q_std"] = float(std.gather(-1, mean.argmax(-1, keepdim=True)).mean())
        return {"guide_seconds": self.train_seconds, **stats}

    @torch.inference_mode()
    def q_values(self, obs: torch.Tensor) -> torch.Tensor:
        """Q(s, ·) for a batch: [n, d_s] -> [n, |A|], one forward."""
        assert self.agent is not None, "the guide has not learned yet"
        # LeanDQN's direct path (flat Box observations: straight to the MLP, the same tensors
        # as SB3's QNetwork.forward) saves the wrapper's calls on the planner's hot path
        return self.agent._lean_q_fn(self.agent.q_net)(obs)

    @torch.inference_mode()
    def q_stats(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The Q heads' mean and spread σ_Q for a batch: [n, d_s] -> ([n, |A|], [n, |A|]);
        one head (``guide.q_heads=1``): (Q, 0)."""
        assert self.agent is not None, "the guide has not learned yet"
        if not isinstance(self.agent, HeadsDQN):
            q = self.q_values(obs)
            return q, torch.zeros_like(q)
        net = cast(HeadsQNetwork, self.agent.q_net)  # HeadsDQN's policy builds HeadsQNetworks
        return q_spread(heads_fn(net, self.agent.observation_space)(obs))

    def uncertain(self) -> bool:
        return self.cfg.q_heads > 1

    def optimistic_value(self, obs: torch.Tensor, kappa: float) -> torch.Tensor:
        """max_a [Q(s, a) + κ·σ_Q(s, a)] [n] of obs [n, d_s]: V with κ·σ_Q of optimism."""
        mean, std = self.q_stats(obs)
        return (mean + kappa * std).max(-1).values

    def dist(self, obs: torch.Tensor) -> torch.distributions.Categorical:
        """Categorical(softmax(Q̃)): heating it to T gives softmax(Q̃/T) (paper App. A.3)."""
        return torch.distributions.Categorical(logits=q_tilde(self.q_values(obs)))

    def log_probs(self, obs: torch.Tensor) -> torch.Tensor:
        """``dist(obs).logits`` (log softmax(Q̃), [n, |A|]) without building the distribution:
        the same arithmetic as Categorical's normalisation, bit for bit, minus its argument
        checks (the heating explorer's hot path, once per rollout step)."""
        logits = q_tilde(self.q_values(obs))
        return logits - logits.logsumexp(dim=-1, keepdim=True)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) = max_a Q(s, a), for BOOTSTRAP."""
        return self.q_values(obs).max(-1).values

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide: argmax_a Q(s, a)."""
        return self.q_values(obs).argmax(-1)

    # -- checkpoints: the SB3 zip (weights, optimiser, counters) and the replay buffer --------
    def state_dict(self) -> Optional[dict]:
        if self.agent is None:
            return None
        model, buf = io.BytesIO(), io.BytesIO()
        self.agent.save(model)
        self.agent.save_replay_buffer(buf)
        return {"sb3": model.getvalue(), "buffer": buf.getvalue()}

    def load_state_dict(self, state: Optional[dict]) -> None:
        if state is None:
            return
        cls = HeadsDQN if self.cfg.q_heads > 1 else LeanDQN  # the class sb3() built
        self.agent = cls.load(io.BytesIO(state["sb3"]), device=self.device)
        self.agent.load_replay_buffer(io.BytesIO(state["buffer"]))
