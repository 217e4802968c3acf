"""``guide=sac_sbx``: the SAC guide trained by SBX (SB3's API on JAX) instead of LeanSAC: ≈ 2.5x
the gradient steps per CPU-second at 20 steps a call (docs/guide_profile.md "SBX"). Its own
SAC, so its own runs; gne/guides/sbx_jax.py says what differs and holds the JAX code, which is
imported only when this guide is built (the ``sbx`` extra: ``pip install -e '.[sbx]'``).

The schedule on the model and the reads are the shared base's (gne/guides/sac_base.py): the
reads are torch, on a copy of SBX's weights made after every episode's training.
"""
from __future__ import annotations

from typing import Any, Optional

import torch
from stable_baselines3.sac.policies import SACPolicy

from gne.bricks import GUIDES
from gne.config import ConfigError
from gne.guides.sac_base import SACBase, sac_knobs
from gne.schemas.guide import SBXSACConfig
from gne.seeds import global_rngs, set_global_rngs


@GUIDES.register(SBXSACConfig)
class SBXSACGuide(SACBase):
    """ξ = SBX's SAC trained on the model, read through a torch copy (gne/guides/sac_base.py)."""

    OPTION = "sac_sbx"
    cfg: SBXSACConfig
    SMOKE = ("explorer=heating", "value=bootstrap", "guide.steps_per_episode=400",
             "guide.n_envs=4", "guide.horizon=10", "guide.learning_starts=100",
             "guide.buffer_size=5000", "guide.net_arch=[32,32]", "guide.gradient_steps=5")

    @classmethod
    def model_free(cls, cfg: SBXSACConfig) -> Optional[str]:
        """Always a refusal: the model-free runner checkpoints SB3's own agent, not SBX's."""
        return "guide=sac_sbx is a Dyna guide only: use guide=sac_paper (LeanSAC)"

    @classmethod
    def requirements(cls, cfg: SBXSACConfig) -> tuple[str, ...]:
        """SBX's checkpoint needs sbx-rl and jax beside torch's stack."""
        return ("sbx-rl", "jax")  # its checkpoint is SBX's

    def __init__(self, cfg: SBXSACConfig, system, seed: int, device: torch.device | str = "cpu"):
        super().__init__(cfg, system, seed, device)
        from gne.guides import sbx_jax

        self._jax = sbx_jax
        self._mirror: Optional[SACPolicy] = None  # the torch copy the reads use
        sbx_jax.start_xla(cfg.xla_threads)  # before any SBX agent is built or loaded

    def _build(self, env, seed: int) -> Any:
        # SBX's SAC with every knob of the config (Table 5 names); JAX picks its own device
        return self._jax.SBXSAC("MlpPolicy", env, **sac_knobs(self.cfg, seed))

    def _trained(self) -> None:
        self._mirror = self._jax.mirror(self._agent(), self._mirror, self.device)

    def _policy(self) -> SACPolicy:
        self._agent()
        assert self._mirror is not None  # made with the agent, by learn() or load_state_dict()
        return self._mirror

    @property
    def ent_coef(self) -> float:
        """The entropy coefficient α now (learned or fixed)."""
        return self._jax.ent_coef(self._agent())

    # -- checkpoints: SBX's zip, its JAX key and, for a SAC continued across episodes, the
    # replay buffer (gne/guides/sbx_jax.py:state) ----------------------------------------------
    def state_dict(self) -> dict | None:
        """The guide's checkpoint (None before it has learned)."""
        if self.agent is None:
            return None
        return {**self._jax.state(self.agent, not self.cfg.from_scratch), "episodes": self.episodes}

    def load_state_dict(self, state: dict | None) -> None:
        """Continue from :meth:`state_dict`'s checkpoint, the global RNGs left as they are."""
        if state is None:
            return
        if "sbx" not in state:  # LeanSAC's checkpoint holds SB3's zip
            raise ConfigError("this SAC guide checkpoint was not trained by guide=sac_sbx (LeanSAC's "
                              "is guide=sac's)")
        rngs = global_rngs()  # as LeanSAC's load: a restored run goes on as an uninterrupted one
        try:
            self.agent = self._jax.load(state)
            self._mirror = self._jax.mirror(self.agent, None, self.device)
        finally:
            set_global_rngs(rngs)
        self.episodes = int(state.get("episodes", 0))
