"""Structured configs: every knob of a run in one typed object (validated before any work).

Hydra composes the groups ``env``, ``model``, ``guide``, ``explorer``, ``value``, ``budget``
into a :class:`Config`; types are checked by OmegaConf on composition and ranges by
:func:`validate`, so a bad value fails with a message that names its key.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf


@dataclass
class EnvConfig:
    """A system: any gymnasium env id plus a batched reward named by import path."""

    name: str = MISSING
    id: str = MISSING
    reward: str = MISSING  # "module:function", (obs, action, next_obs) -> reward, batched torch
    kwargs: dict[str, Any] = field(default_factory=dict)
    # Fixed-length episodes: the system's own termination is ignored (the paper's setup).
    ignore_termination: bool = True
    rbar: float = 1.8  # MRCP threshold r̄ reported for this system


@dataclass
class BudgetConfig:
    N: int = MISSING  # episodes after the random one
    T: int = MISSING  # system access steps per episode
    n: int = MISSING  # rollouts per decision
    L: int = MISSING  # rollout horizon


@dataclass
class ModelConfig:
    kind: str = "dmdn"  # dmdn | darmdn
    K: int = 1  # mixture components
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    sampling: str = "det"  # det (mixture mean) | stochastic
    lr: float = 1e-3
    beta: float = 0.5  # β-NLL exponent (0 = plain NLL); validation/early stopping use plain NLL
    batch_size: int = 256
    max_epochs: int = 300
    patience: int = 10  # epochs without validation improvement before the lr drops / stop
    lr_drops: int = 0  # on a plateau multiply lr by lr_factor, this many times, then stop
    lr_factor: float = 0.3
    valid_frac: float = 0.1
    # Which transitions a fit uses: the first `first` and the last `last` (None, None = all).
    first: Optional[int] = None
    last: Optional[int] = None
    warm_start: bool = True  # start each fit from the previous episode's model


@dataclass
class GuideConfig:
    # auto: dqn when the explorer or the value needs a guide, else none
    kind: str = "auto"  # auto | none | dqn | dqn_real
    # DQN (SB3) knobs; Table 3 of the paper is the `dqn_paper` preset.
    steps_per_episode: int = 40_000  # model steps of guide training per episode
    n_envs: int = 16  # model envs stepped in one forward
    horizon: int = 200  # model rollout length before truncation
    learning_rate: float = 1e-3
    buffer_size: int = 100_000
    learning_starts: int = 1000
    batch_size: int = 256
    tau: float = 0.5
    gamma: float = 0.99
    train_freq: int = 1  # in VecEnv steps (n_envs transitions each)
    gradient_steps: int = 1
    target_update_interval: int = 1000
    exploration_fraction: float = 0.1
    exploration_final_eps: float = 0.01
    net_arch: list[int] = field(default_factory=lambda: [128, 128])


@dataclass
class ExplorerConfig:
    kind: str = "random"  # random | none | heating | epsgreedy
    # heating: temperatures T_1 < ... < T_n
    schedule: str = "logistic"  # linear | log | exp | logistic
    t_min: float = 1e-3
    t_max: float = 10.0
    knee: float = 0.9  # logistic: fraction of rollouts on the logistic part
    t_knee: float = 0.05  # logistic: temperature where the linear end starts
    # epsgreedy: one ε per rollout (`eps` list, None = the paper's list) or a fixed `epsilon`
    eps: Optional[list[float]] = None
    epsilon: Optional[float] = None


@dataclass
class ValueConfig:
    kind: str = "total"  # total | bootstrap
    alpha: float = 1.0  # weight of V(s_L) in bootstrap


@dataclass
class TrackingConfig:
    uri: Optional[str] = None  # None: sqlite file `mlflow.db` at the project root
    experiment: str = "gne"
    log_traces: bool = True
    rerun: bool = False  # False: a FINISHED run with the same config and seed is reused


@dataclass
class Config:
    env: EnvConfig = MISSING
    budget: BudgetConfig = MISSING
    model: ModelConfig = MISSING
    guide: GuideConfig = MISSING
    explorer: ExplorerConfig = MISSING
    value: ValueConfig = MISSING
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    seed: int = 0
    threads: int = 1  # torch threads per job (jobs x threads <= cores)
    progress: bool = True


CHOICES = {
    ("model", "kind"): ("dmdn", "darmdn"),
    ("model", "sampling"): ("det", "stochastic"),
    ("guide", "kind"): ("auto", "none", "dqn", "dqn_real"),
    ("explorer", "kind"): ("random", "none", "heating", "epsgreedy"),
    ("explorer", "schedule"): ("linear", "log", "exp", "logistic"),
    ("value", "kind"): ("total", "bootstrap"),
}
POSITIVE = {
    "budget": ("N", "T", "n", "L"),
    "model": ("K", "batch_size", "max_epochs", "patience"),
    "guide": ("n_envs", "horizon", "batch_size", "train_freq", "target_update_interval"),
}


def register() -> None:
    ConfigStore.instance().store(name="base_config", node=Config)


class ConfigError(ValueError):
    """A config value out of range; the message names the key."""


def validate(cfg: DictConfig) -> Config:
    """Type-check (OmegaConf) and range-check a composed config; return the typed object."""
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise ConfigError(f"missing config value(s): {', '.join(missing)}")
    obj: Config = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    for (group, key), allowed in CHOICES.items():
        value = getattr(getattr(obj, group), key)
        if value not in allowed:
            raise ConfigError(f"{group}.{key}={value!r} is not one of {', '.join(allowed)}")
    for group, keys in POSITIVE.items():
        for key in keys:
            value = getattr(getattr(obj, group), key)
            if value < 1:
                raise ConfigError(f"{group}.{key} must be >= 1, got {value}")
    if not all(h >= 1 for h in obj.model.hidden):
        raise ConfigError(f"model.hidden must be positive layer sizes, got {obj.model.hidden}")
    if not 0.0 < obj.model.valid_frac < 1.0:
        raise ConfigError(f"model.valid_frac must be in (0, 1), got {obj.model.valid_frac}")
    for key in ("first", "last"):
        value = getattr(obj.model, key)
        if value is not None and value < 0:
            raise ConfigError(f"model.{key} must be >= 0 or null, got {value}")
    if obj.threads < 1:
        raise ConfigError(f"threads must be >= 1, got {obj.threads}")
    if obj.seed < 0:
        raise ConfigError(f"seed must be >= 0, got {obj.seed}")
    ex = obj.explorer
    if ex.kind == "heating" and not 0 < ex.t_min < ex.t_max:
        raise ConfigError(f"explorer needs 0 < t_min < t_max, got {ex.t_min}, {ex.t_max}")
    if ex.epsilon is not None and not 0.0 <= ex.epsilon <= 1.0:
        raise ConfigError(f"explorer.epsilon must be in [0, 1], got {ex.epsilon}")
    if ex.eps is not None and not all(0.0 <= e <= 1.0 for e in ex.eps):
        raise ConfigError("explorer.eps values must be in [0, 1]")
    needs_guide = ex.kind in ("none", "heating", "epsgreedy") or obj.value.kind == "bootstrap"
    if obj.guide.kind == "auto":
        obj.guide.kind = "dqn" if needs_guide else "none"
    if needs_guide and obj.guide.kind == "none":
        raise ConfigError(
            f"explorer={ex.kind} value={obj.value.kind} needs a guide: set guide=dqn"
        )
    return obj


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a (dataclass or dict) config to dotted keys, for MLflow params."""
    if is_dataclass(obj):
        items = [(f.name, getattr(obj, f.name)) for f in fields(obj)]
    elif isinstance(obj, dict):
        items = list(obj.items())
    else:
        return {prefix: obj}
    out: dict[str, Any] = {}
    for key, value in items:
        name = f"{prefix}.{key}" if prefix else str(key)
        if is_dataclass(value) or (isinstance(value, dict) and value):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out
