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
from dataclasses import dataclass, field
from typing import Optional, cast

import numpy as np
import torch

from gne.bricks import DISCRETE, GUIDES, Guide
from gne.config import APPLIED, DYNA, NEUTRAL, GuideConfig, positive, require
from gne.guides.dual import imitate, planner_choices
from gne.guides.heads import HeadsDQN, HeadsQNetwork, heads_fn, q_spread
from gne.guides.replay import add_real_transitions
from gne.guides.sb3_fast import LeanDQN
from gne.models.model_env import ModelVecEnv
from gne.systems import System


@dataclass
class DQNConfig(GuideConfig):
    """SB3 DQN knobs (Table 3 names) and the Dyna schedule on the model."""

    kind: str = "dqn"
    # Dyna knobs (DYNA: the model-free runner, which trains on the real system, has none)
    steps_per_episode: int = field(default=40_000, metadata=DYNA)  # model steps per episode
    n_envs: int = field(default=16, metadata=DYNA)  # model envs stepped in one forward
    horizon: int = field(default=200, metadata=DYNA)  # model rollout length before truncation
    # every real transition of the traces in the replay buffer before each episode's training
    # (paper Sec. 4.3; gne.guides.replay), beside the model rollouts. The presets dqn.yaml and
    # dqn_paper.yaml turn it on; the schema keeps False, the behaviour of the runs stored
    # before the knob, so that it stays hash-neutral (NEUTRAL) and those runs are not orphaned
    real_transitions: bool = field(default=False, metadata={**DYNA, **NEUTRAL})
    learning_rate: float = 1e-3
    buffer_size: int = 100_000
    learning_starts: int = 1000
    batch_size: int = 256
    tau: float = 0.5
    gamma: float = 0.99
    # paper App. A.2: "when bootstrapping with the value function we used a discount factor
    # of 0.95 as it lead to the best performance" (V then spans ~20 steps, the scale of Σ r
    # over L=10..20); applied over gamma under value=bootstrap only
    bootstrap_gamma: Optional[float] = field(default=0.95, metadata=APPLIED)
    train_freq: int = 1  # in VecEnv steps (n_envs transitions each)
    gradient_steps: int = 1
    target_update_interval: int = 1000
    exploration_fraction: float = 0.1
    exploration_final_eps: float = 0.01
    net_arch: list[int] = field(default_factory=lambda: [128, 128])
    # torch's fused Adam in the guide (LeanDQN, docs/guide_profile.md): ≈ 1.1x more gradient
    # steps per CPU-second again, but not SB3's Adam bit for bit (trajectories drift apart)
    fused_adam: bool = field(default=False, metadata=NEUTRAL)
    # a front-loaded schedule (the paper's future work; the compute frontier's guide steps buy
    # early MRCP): the first ``front_episodes`` trainings take ``front_steps`` model steps
    # each, the later ones ``steps_per_episode``. 0: off, every episode alike (hash-neutral)
    front_steps: int = field(default=0, metadata={**DYNA, **NEUTRAL})
    front_episodes: int = field(default=0, metadata={**DYNA, **NEUTRAL})
    # dual policy iteration (gne/guides/dual.py): after each episode's training, this many
    # gradient steps of a large-margin loss towards the planner's chosen actions on the real
    # states (0: off, hash-neutral); the margin m in Q's units
    imitate_steps: int = field(default=0, metadata={**DYNA, **NEUTRAL})
    imitate_margin: float = field(default=0.8, metadata={**DYNA, **NEUTRAL})
    # the guide's value uncertainty (gne/guides/heads.py): K bootstrapped Q heads on a shared
    # torso, each trained on its own Bernoulli(head_p) sample of the buffer; Q is their mean,
    # σ_Q their spread (value.kappa_v reads it). 1: one head, today's guide (hash-neutral)
    q_heads: int = field(default=1, metadata=NEUTRAL)
    head_p: float = field(default=0.5, metadata=NEUTRAL)

    def steps_at(self, episodes: int) -> int:
        """Model steps of the training that follows ``episodes`` real episodes (the random
        one included: the first training is ``steps_at(1)``)."""
        front = self.front_steps > 0 and episodes <= self.front_episodes
        return self.front_steps if front else self.steps_per_episode

    def check(self) -> None:
        super().check()
        positive(self, "guide", "n_envs", "horizon", "batch_size", "train_freq",
                 "target_update_interval", "buffer_size")
        require(self.steps_per_episode >= 0, f"guide.steps_per_episode must be >= 0, got {self.steps_per_episode}")
        require(self.front_steps >= 0 and self.front_episodes >= 0,
                f"guide.front_steps and guide.front_episodes must be >= 0, "
                f"got {self.front_steps}, {self.front_episodes}")
        require(self.front_steps == 0 or self.front_episodes >= 1,
                "guide.front_steps needs guide.front_episodes >= 1 (the episodes it applies to)")
        require(self.imitate_steps >= 0, f"guide.imitate_steps must be >= 0, got {self.imitate_steps}")
        require(self.imitate_margin >= 0, f"guide.imitate_margin must be >= 0, got {self.imitate_margin}")
        require(self.q_heads >= 1, f"guide.q_heads must be >= 1, got {self.q_heads}")
        require(0.0 < self.head_p <= 1.0, f"guide.head_p must be in (0, 1], got {self.head_p}")
        require(self.q_heads >= 2 or self.head_p == 0.5,
                f"guide.head_p={self.head_p} samples the buffer per Q head: it needs guide.q_heads >= 2")
        require(0.0 <= self.gamma <= 1.0, f"guide.gamma must be in [0, 1], got {self.gamma}")
        require(all(h >= 1 for h in self.net_arch), f"guide.net_arch must be positive layer sizes, got {self.net_arch}")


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


@GUIDES.register(DQNConfig, name="dqn")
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
