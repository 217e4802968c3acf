"""``guide=sac``: the SAC guide trained by stable-baselines3's SAC (as LeanSAC: SB3's learning
rule without its per-step overhead), Dyna-style on the learned model: the continuous half of
the paper (Sec. 4.3, App. A.2; Table 5). The schedule on the model and the reads are the
shared base's (gne/guides/sac_base.py); ``guide=sac_sbx`` (gne/guides/sac_sbx.py) is the same
guide trained by SBX on JAX.
"""
from __future__ import annotations

import io

import torch
from stable_baselines3 import SAC
from stable_baselines3.sac.policies import SACPolicy

from gne.bricks import GUIDES
from gne.config import ConfigError
from gne.guides.sac_base import SACBase, sac_knobs
from gne.guides.sb3_lean_sac import LeanSAC
from gne.schemas.guide import SACConfig, ent_coef_value
from gne.seeds import global_rngs, set_global_rngs

__all__ = ["SACConfig", "SACGuide", "ent_coef_value", "sac_knobs"]


@GUIDES.register(SACConfig)
class SACGuide(SACBase):
    """ξ = SB3 SAC (LeanSAC) trained on the model (gne/guides/sac_base.py)."""

    OPTION = "sac"
    cfg: SACConfig
    SB3 = LeanSAC  # the class sb3() builds: what a checkpoint of it is loaded with
    SMOKE = ("explorer=heating", "value=bootstrap", "guide.steps_per_episode=400",
             "guide.n_envs=4", "guide.horizon=10", "guide.learning_starts=100",
             "guide.buffer_size=5000", "guide.net_arch=[32,32]", "guide.gradient_steps=5")

    @staticmethod
    def sb3(cfg: SACConfig, env, seed: int, device: torch.device | str = "cpu") -> SAC:
        """SB3 SAC with every knob of the config (Table 5 names), on any env (the model-free
        runner trains it on the real system), as LeanSAC: SB3's learning rule without its
        per-step overhead (bit for bit SB3's SAC unless ``fused_adam``;
        gne/guides/sb3_lean_sac.py). Seeding reseeds python/numpy/torch (SB3)."""
        return LeanSAC("MlpPolicy", env, fused_adam=cfg.fused_adam, device=device,
                       **sac_knobs(cfg, seed))

    def _build(self, env, seed: int) -> SAC:
        return self.sb3(self.cfg, env, seed=seed, device=self.device)

    def _policy(self) -> SACPolicy:
        return self._agent().policy

    @property
    def ent_coef(self) -> float:
        """The entropy coefficient α now (learned or fixed)."""
        a = self._agent()
        if a.log_ent_coef is not None:
            return float(torch.exp(a.log_ent_coef.detach()).item())
        return float(a.ent_coef_tensor.item())

    # -- checkpoints: the SB3 zip (weights, optimisers, α, counters) and, for a SAC that is
    # continued across episodes, the replay buffer (a fresh one is built every episode
    # otherwise, so it is not kept) ----------------------------------------------------------
    def state_dict(self) -> dict | None:
        """The guide's checkpoint (None before it has learned)."""
        if self.agent is None:
            return None
        zipped = io.BytesIO()
        self.agent.save(zipped)
        buf = None
        if not self.cfg.from_scratch:
            b = io.BytesIO()
            self.agent.save_replay_buffer(b)
            buf = b.getvalue()
        return {"sb3": zipped.getvalue(), "buffer": buf, "episodes": self.episodes}

    def load_state_dict(self, state: dict | None) -> None:
        """Continue from :meth:`state_dict`'s checkpoint, the global RNGs left as they are."""
        if state is None:
            return
        if "sb3" not in state:  # SBX's checkpoint holds its own zip
            raise ConfigError("this SAC guide checkpoint was not trained by guide=sac (SBX's is "
                              "guide=sac_sbx's)")
        # LeanSAC.load builds fresh networks before loading the weights, which draws from the
        # global RNGs: keep them, so a restored run goes on exactly as an uninterrupted one
        rngs = global_rngs()
        try:
            self.agent = self.SB3.load(io.BytesIO(state["sb3"]), device=self.device)
            if state.get("buffer") is not None:
                self.agent.load_replay_buffer(io.BytesIO(state["buffer"]))
        finally:
            set_global_rngs(rngs)
        self.episodes = int(state.get("episodes", 0))
