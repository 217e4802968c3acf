"""The guides' schemas (``guide=``): DQN (gne/guides/dqn.py), the SAC guides' shared knobs
(gne/guides/sac_base.py) with LeanSAC's (``guide=sac``: gne/guides/sac.py) and SBX's
(``guide=sac_sbx``: gne/guides/sac_sbx.py), and none (gne/guides/none.py)."""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from typing import Any, ClassVar, Optional

from gne.config import APPLIED, DYNA, NEUTRAL, ConfigError, GuideConfig, positive, require
from gne.registry import GUIDES


@GUIDES.schema("dqn")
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


@dataclass
class SACBaseConfig(GuideConfig):
    """SAC on the model. Defaults are the paper's (Table 5, App. A.2); SB3 argument names.

    SB3 semantics worth knowing: ``train_freq`` counts VecEnv steps (``n_envs`` model
    transitions each), after which SAC takes ``gradient_steps`` gradient steps, so the
    update-to-data ratio is gradient_steps / (train_freq · n_envs); ``target_update_interval``
    is tested against the gradient step's index *within* one such call, so any value above
    ``gradient_steps`` means one Polyak update (``tau``) per call.
    """

    kind: str = "sac"
    gamma: float = 1.0  # Table 5 "discount factor"
    # the paper gives DQN's bootstrap discount (0.95) only; for SAC the value keeps gamma:
    # 0.95 (a ~20-step horizon, 0.2 s of a 10 s swing-up) trained a guide whose greedy policy
    # reached 0.45 where gamma 0.99 reached 0.85 on the same model (bench/diag_planner.py)
    bootstrap_gamma: Optional[float] = field(default=None, metadata=APPLIED)
    tau: float = 0.1  # Polyak update parameter
    learning_rate: float = 5e-4
    buffer_size: int = 1_000_000  # >= steps_per_episode + N·T keeps this episode's real data
    train_freq: int = 10  # VecEnv steps between training calls
    batch_size: int = 128
    target_update_interval: int = 1000
    net_arch: list[int] = field(default_factory=lambda: [256, 256])  # actor and both critics
    gradient_steps: int = 20  # per training call
    ent_coef: str = "auto"  # "auto", "auto_<init α>", or a fixed α such as "0.1"
    # Dyna (MBPO) knobs
    # (DYNA: knobs of the schedule on the model, which the model-free runner does not have)
    steps_per_episode: int = field(default=250_000, metadata=DYNA)  # model transitions per episode
    n_envs: int = field(default=1, metadata=DYNA)  # model envs stepped in one batched forward
    horizon: int = field(default=100, metadata=DYNA)  # MBPO short-rollout length (bootstrapped cut)
    learning_starts: int = 100  # uniform random actions first (counted over the SAC's life)
    from_scratch: bool = field(default=True, metadata=DYNA)  # paper: a fresh SAC every episode
    real_transitions: bool = field(default=True, metadata=DYNA)  # real transitions in the buffer

    def check(self) -> None:
        """Range checks of the SAC knobs (Table 5's and the Dyna schedule's)."""
        super().check()
        positive(self, "guide", "steps_per_episode", "n_envs", "horizon", "buffer_size",
                 "train_freq", "batch_size", "target_update_interval", "gradient_steps")
        require(self.learning_starts >= 0,
                f"guide.learning_starts must be >= 0, got {self.learning_starts}")
        require(0.0 <= self.gamma <= 1.0, f"guide.gamma must be in [0, 1], got {self.gamma}")
        require(0.0 < self.tau <= 1.0, f"guide.tau must be in (0, 1], got {self.tau}")
        require(self.learning_rate > 0,
                f"guide.learning_rate must be > 0, got {self.learning_rate}")
        require(len(self.net_arch) > 0 and all(h >= 1 for h in self.net_arch),
                f"guide.net_arch must be a non-empty list of widths >= 1, got {list(self.net_arch)}")
        try:
            ent_coef_value(self.ent_coef)
        except ValueError as err:
            raise ConfigError(f"guide.ent_coef {err}") from None


@GUIDES.schema("sac")
@dataclass
class SACConfig(SACBaseConfig):
    """SAC on the model, trained by LeanSAC (the shared knobs: :class:`SACBaseConfig`)."""

    # the SAC guide had one schema for both trainers: its archived runs record these two, at
    # the values that meant LeanSAC, which the archive's rehash drops (gne/store/rehash.py)
    RETIRED: ClassVar[dict[str, Any]] = {"backend": "sb3", "xla_threads": 0}

    # torch's fused Adam for the actor and critics (LeanSAC, docs/guide_profile.md): ≈ 1.05x
    # more gradient steps per CPU-second, but not SB3's Adam bit for bit (runs drift apart)
    fused_adam: bool = field(default=False, metadata=NEUTRAL)


@GUIDES.schema("sac_sbx")
@dataclass
class SBXSACConfig(SACBaseConfig):
    """SAC on the model, trained by SBX (the shared knobs: :class:`SACBaseConfig`).

    ``kind`` and ``backend`` are what the SAC guide's single schema recorded for SBX before
    this schema was its own (``kind: sac``, ``backend: sbx``): both are in the config hash, so
    its archived runs keep their hashes. Neither is a choice: :meth:`check` holds them.
    """

    # the single schema's LeanSAC knob, at the value its SBX runs recorded (gne/store/rehash.py)
    RETIRED: ClassVar[dict[str, Any]] = {"fused_adam": False}

    kind: str = "sac"
    backend: str = "sbx"
    # XLA's CPU thread pool (0: XLA's own, one thread per CPU). Its matrix products split over
    # the pool, so the size is in the bits; 1 also saves its spinning threads (1.16x less CPU a
    # learn(): bench/bench_xla_pool.py). Once a process (gne/guides/sbx_jax.py:start_xla).
    # NEUTRAL at 0: the runs made before the knob had XLA's own pool
    xla_threads: int = field(default=0, metadata=NEUTRAL)

    def check(self) -> None:
        """Range checks; the hash's kind and backend held; the sbx extra installed."""
        super().check()
        require((self.kind, self.backend) == ("sac", "sbx"),
                f"guide.kind and guide.backend of guide=sac_sbx are its hash's (sac, sbx), got "
                f"({self.kind}, {self.backend}): guide=sac is LeanSAC's SAC")
        require(importlib.util.find_spec("sbx") is not None,
                "guide=sac_sbx needs the sbx extra: pip install -e '.[sbx]'")
        require(self.xla_threads >= 0, f"guide.xla_threads must be >= 0, got {self.xla_threads}")


def ent_coef_value(ent_coef: str | float) -> str | float:
    """SB3's ``ent_coef`` from the config string: "auto" / "auto_<init>" (learned α) or a
    fixed α >= 0 (as a float: SB3 reads any other string as a learned α's spec)."""
    text = str(ent_coef)
    try:
        if text == "auto":
            return text
        if text.startswith("auto_"):
            if float(text[5:]) > 0:
                return text
        elif float(text) >= 0:
            return float(text)
    except ValueError:
        pass
    raise ValueError(f"must be 'auto', 'auto_<initial α > 0>' or a number >= 0, got {ent_coef!r}")


@GUIDES.schema("none")
@dataclass
class NoGuideConfig(GuideConfig):
    NULL: ClassVar[bool] = True  # an actor or runner that needs a guide refuses it before any work
    kind: str = "none"
