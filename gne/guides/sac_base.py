"""What the SAC guides share (``guide=sac``: LeanSAC, gne/guides/sac.py; ``guide=sac_sbx``: SBX
on JAX, gne/guides/sac_sbx.py): Table 5's knobs (their schema, ``SACBaseConfig``, is in
gne/schemas/guide.py), the Dyna schedule on the model, and the reads the explorers and the
value make (torch, whoever trained the weights).

Every episode, MFRL(ξ_prev, p̂, 𝒯) is MBPO-style (Janner et al. 2019): short rollouts of
``horizon`` model steps from real observations, ``n_envs`` of them stepped by one batched
model forward (``ModelVecEnv``), go into SAC's replay buffer next to every real transition of
the traces (``real_transitions``); SAC is trained on that buffer for ``steps_per_episode``
model steps. The paper trains a fresh SAC every episode (``from_scratch: true``, 250 000
steps); a SAC continued across episodes (network, optimisers, α, buffer) is the cheap
alternative that ``conf/guide/sac.yaml`` measures.

The guide exposes the squashed Gaussian policy as the explorers need it: ``act(s) = μ(s)``,
the deterministic action in action-space units (SB3's ``predict(deterministic=True)``:
tanh of the Gaussian mean, rescaled to the Box), ``dist(s) = Normal(μ(s), σ(s))`` for
HEATINGEXPLORE's N(μ(s), T_i), and ``value(s) = min(Q_1, Q_2)(s, μ(s))`` for BOOTSTRAP.
"""
from __future__ import annotations

import copy
import time
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.sac.policies import SACPolicy

from gne.bricks import Guide
from gne.config import ConfigError
from gne.guides.replay import add_real_transitions
from gne.models.model_env import ModelVecEnv
from gne.schemas.guide import SACBaseConfig, ent_coef_value


def sac_knobs(cfg: SACBaseConfig, seed: int) -> dict:
    """The SAC constructor arguments of the config (Table 5 names), shared by both SAC guides."""
    return dict(learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
                learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau,
                gamma=cfg.gamma, train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
                target_update_interval=cfg.target_update_interval,
                ent_coef=ent_coef_value(cfg.ent_coef), policy_kwargs={"net_arch": list(cfg.net_arch)},
                seed=seed, verbose=0)


class _ModelRewards(BaseCallback):
    """Mean reward of the model transitions SAC collects (its behaviour policy on p̂)."""

    def __init__(self):
        super().__init__()
        self.total, self.count = 0.0, 0

    def _on_step(self) -> bool:
        r = self.locals["rewards"]
        self.total += float(np.sum(r))
        self.count += int(np.size(r))
        return True


def _seed() -> int:
    """A seed drawn from the episode's torch RNG (the loop reseeds it every episode)."""
    return int(torch.randint(2**31 - 1, ()).item())


class SACBase(Guide):
    """ξ = a SAC trained on the model (see the module docstring). A subclass says who trains
    it: :meth:`_build` (the agent), :meth:`_trained` (after each episode's training),
    :meth:`_policy` (the torch actor and critics the reads use), :attr:`ent_coef` and the
    checkpoint (:meth:`state_dict` / :meth:`load_state_dict`)."""

    NAME = "SAC"
    ACTIONS = ("continuous",)
    OPTION: ClassVar[str]  # the guide's option (conf/guide/<OPTION>.yaml), for the messages

    def __init__(self, cfg: SACBaseConfig, system, seed: int, device: torch.device | str = "cpu"):
        cfg.check()
        if system.discrete:
            raise ConfigError(f"guide={self.OPTION} needs continuous actions; {system.name} is discrete: "
                              f"use guide=dqn")
        space = system.env.action_space
        if not (isinstance(space, spaces.Box) and np.all(np.isfinite(space.low))
                and np.all(np.isfinite(space.high))):
            raise ConfigError(f"guide={self.OPTION} needs a bounded Box action space (SAC squashes with "
                              f"tanh); {system.name} has {space}")
        self.cfg, self.system, self.seed, self.device = cfg, system, seed, torch.device(device)
        self.agent: Any = None  # the SAC the subclass builds (None: not learned yet)
        self.episodes = 0  # learn() calls so far
        self._low = torch.as_tensor(space.low, dtype=torch.float32, device=self.device)
        self._half = torch.as_tensor((space.high - space.low) / 2, dtype=torch.float32, device=self.device)

    # -- what a subclass says ----------------------------------------------------------------
    def _build(self, env: ModelVecEnv, seed: int) -> OffPolicyAlgorithm:
        """A fresh SAC with the config's knobs on ``env``, seeded by ``seed``."""
        raise NotImplementedError

    def _trained(self) -> None:
        """After each episode's training (SBX: copy its weights into the torch reads)."""

    def _policy(self) -> SACPolicy:
        """The torch actor and critics the reads use."""
        raise NotImplementedError

    @property
    def ent_coef(self) -> float:
        """The entropy coefficient α now (learned or fixed)."""
        raise NotImplementedError

    # -- the schedule on the model -----------------------------------------------------------
    def _env(self, model, traces, seed: int) -> ModelVecEnv:
        starts = np.concatenate([tr.obs for tr in traces])  # MBPO: start from real states
        sp = self.system.env
        # copies: the agent must not share (and reseed) the real system's spaces
        return ModelVecEnv(model.step, self.system.reward, starts, self.cfg.n_envs,
                           self.cfg.horizon, copy.deepcopy(sp.observation_space),
                           copy.deepcopy(sp.action_space), seed=seed, device=self.device)

    def learn(self, model, traces) -> dict[str, float]:
        """MFRL(ξ_prev, p̂, 𝒯): one episode of SAC training on the newest model.

        A deterministic function of the torch/numpy/random RNG state at the call and of the
        guide's state: every seed the agent and the model env get is drawn from torch's RNG.
        """
        c, t0 = self.cfg, time.perf_counter()
        env = self._env(model, traces, seed=_seed())
        fresh = self.agent is None or c.from_scratch
        if fresh:
            self.agent = agent = self._build(env, seed=_seed())
        else:
            agent = self.agent
            agent.set_env(env)  # force_reset: the old env's last obs are not reused
        # the warm-up's uniform actions come from the agent's own action space
        agent.action_space.seed(_seed())
        n_real = (add_real_transitions(agent.replay_buffer, traces, self.system.reward)
                  if c.real_transitions else 0)
        steps0, updates0 = agent.num_timesteps, agent._n_updates
        rewards = _ModelRewards()
        agent.learn(c.steps_per_episode, callback=rewards, reset_num_timesteps=fresh,
                    progress_bar=False)
        self._trained()
        if not all(torch.isfinite(p).all() for p in self._policy().parameters()):
            raise FloatingPointError(
                "SAC guide weights became non-finite: check the model's rollouts "
                f"(guide.horizon={c.horizon}) or lower guide.learning_rate={c.learning_rate}")
        self.episodes += 1
        return {
            "guide_seconds": time.perf_counter() - t0,
            "guide_model_steps": float(agent.num_timesteps - steps0),
            "guide_gradient_steps": float(agent._n_updates - updates0),
            "guide_real_transitions": float(n_real),
            "guide_model_reward": rewards.total / max(rewards.count, 1),
            "guide_ent_coef": self.ent_coef,
        }

    # -- the policy and the value, batched: obs [n, d_s] float32, one forward ---------------
    def _agent(self) -> Any:
        if self.agent is None:
            raise RuntimeError(f"the SAC guide (guide={self.OPTION}) has not learned yet: call "
                               "learn(model, traces) or load_state_dict() first")
        return self.agent

    def _gaussian(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor's pre-tanh Gaussian: mean and log σ, [n, d_a] each."""
        mean, log_std, _ = self._policy().actor.get_action_dist_params(
            torch.as_tensor(obs, dtype=torch.float32))
        return mean, log_std

    def _unscale(self, squashed: torch.Tensor) -> torch.Tensor:
        return self._low + (squashed + 1.0) * self._half  # [-1, 1] -> [low, high]

    def _mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The Gaussian's mean m(s) alone: ``get_action_dist_params``' first steps, without
        the log σ head the planner does not read (the same arithmetic, bit for bit)."""
        actor = self._policy().actor
        features = actor.extract_features(torch.as_tensor(obs, dtype=torch.float32), actor.features_extractor)
        return actor.mu(actor.latent_pi(features))

    @torch.inference_mode()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide: μ(s) = low + (tanh(m(s)) + 1)·(high − low)/2, [n, d_a]."""
        return self._unscale(torch.tanh(self._mean(obs)))

    @torch.inference_mode()
    def dist(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """ξ(·|s) ≈ Normal(μ(s), σ(s)) in action-space units.

        μ(s) is ``act(s)``, exact. SAC's policy is a tanh-squashed Gaussian, not a Gaussian:
        σ(s) is its local linearisation at the mean, σ_m(s)·(1 − tanh²(m(s)))·(high − low)/2
        (floored at 1e-6 of the half range, so a saturated action still gives a valid
        Normal). HEATINGEXPLORE reads only μ (ρ_i = N(μ(s), T_i), clipped to the bounds).
        """
        mean, log_std = self._gaussian(obs)
        t = torch.tanh(mean)
        mu = self._unscale(t)
        sigma = (torch.exp(log_std) * (1.0 - t * t)).clamp_min(1e-6) * self._half
        return torch.distributions.Normal(mu, sigma)

    @torch.inference_mode()
    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) = min(Q_1, Q_2)(s, μ(s)), [n], for BOOTSTRAP.

        The min of the twin critics, not their mean: it is the estimate SAC itself trains
        against (clipped double-Q targets and the actor's loss), and at imagined end states
        s_L off the data, where the critics disagree, it is pessimistic instead of rewarding
        the planner for reaching states the guide knows least.
        """
        obs = torch.as_tensor(obs, dtype=torch.float32)
        squashed = torch.tanh(self._mean(obs))  # critics take actions in [-1, 1]
        return torch.cat(self._policy().critic(obs, squashed), dim=1).min(dim=1).values
