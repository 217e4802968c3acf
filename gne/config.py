"""Structured configs: every knob of a run in one typed object (validated before any work).

Hydra composes the groups ``env``, ``budget`` and the bricks ``model``, ``guide``,
``explorer``, ``planner``, ``value``, ``actor``, ``runner`` into a :class:`Config`. Each brick option is
a schema of its own (a subclass of the brick's base below, stored as ``<group>/base_<name>``
by its module in gne/schemas/), so types are checked by OmegaConf on composition, an
unknown key of a brick is refused, and ranges are checked by the schema's ``check()`` in
:func:`validate`: a bad value fails with a message that names its key.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import Field, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, ClassVar, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from gne.device import check_device
from gne.errors import ConfigError
from gne.keys import unknown_keys
from gne.registry import load_schemas

# field metadata of a guide knob that only the Dyna schedule on the model uses
DYNA = {"dyna": True}
# field metadata of a knob added after runs were stored whose default reproduces the
# earlier behaviour: at its default it is left out of the config hash, so those runs stay
# reusable and resumable (:func:`relevant`)
NEUTRAL = {"neutral": True}
# field metadata of a knob whose whole effect is written into another field by validate()
# (a brick's ``adjust``): that field is hashed, so this one never is (:func:`relevant`)
APPLIED = {"applied": True}

LOGGED = "logged"  # a system's reward: the one it logs, learned by a reward model from the traces


@dataclass
class RewardModelConfig:
    """The reward model that learns a ``reward: logged`` system's reward from the traces so
    far (gne/systems/reward.py): ``mlp`` (an MLP on the normalised (s, a, s'), for shapes like
    dm_control's tolerances: bumps, plateaus, ramps) or ``quadratic`` (least squares on
    quadratic features: one solve; exact for heights, distances and costs)."""

    kind: str = "mlp"
    hidden: int = 64  # mlp: the width of each hidden layer
    layers: int = 2  # mlp: hidden layers
    steps: int = 1000  # mlp: Adam steps of each fit (the fit starts afresh every episode)
    batch: int = 256  # mlp: transitions per step (all of them when fewer)
    lr: float = 3e-3  # mlp: Adam's learning rate
    ridge: float = 1e-6  # quadratic: the ridge term, relative to the number of transitions

    def check(self, where: str) -> None:
        """Range checks; ``where`` is the key's prefix (``env.reward_model``)."""
        kinds = ("mlp", "quadratic")
        require(self.kind in kinds, f"{where}.kind must be one of {'|'.join(kinds)}, got {self.kind!r}")
        positive(self, where, "hidden", "layers", "steps", "batch")
        require(self.lr > 0, f"{where}.lr must be > 0, got {self.lr}")
        require(self.ridge >= 0, f"{where}.ridge must be >= 0, got {self.ridge}")


@dataclass
class SystemDescription:
    """What the loop's system (:class:`EnvConfig`) and the fit's
    (:class:`gne.systems.spec.SystemConfig`) both say: the name, how the reward is known, r̄.

    The reward is a batched torch function (``module:function``, (obs, action, next_obs) ->
    reward over leading dims) or ``logged``: the system logs its own reward (the env's, in the
    loop; the logs' reward column, in the fit) and ``reward_model`` learns it from the traces
    so far, for the planner and the guide (None: ``quadratic``).
    """

    name: str = MISSING
    reward: str = MISSING
    rbar: float = 1.8  # MRCP threshold r̄ reported for this system
    reward_model: Optional[RewardModelConfig] = field(default=None, metadata=NEUTRAL)

    def check_reward(self, prefix: str) -> None:
        """Refuse a reward model beside a known reward (it would be ignored)."""
        require(bool(self.reward), f"{prefix}.reward is empty: set 'module:function' or '{LOGGED}'")
        if self.reward_model is not None:
            require(self.reward == LOGGED, f"{prefix}.reward_model learns a logged reward: it needs "
                                           f"{prefix}.reward={LOGGED}, got {self.reward!r}")
            self.reward_model.check(f"{prefix}.reward_model")


@dataclass
class EnvConfig(SystemDescription):
    """A system the loop steps: any gymnasium env id plus how its reward is known."""

    id: str = MISSING
    kwargs: dict[str, Any] = field(default_factory=dict)
    # the env's ``task`` argument (gne.systems.dmc: the dm_control suite's "domain/task")
    task: Optional[str] = field(default=None, metadata=NEUTRAL)
    # Fixed-length episodes: the system's own termination is ignored (the paper's setup).
    ignore_termination: bool = True
    # "module:function" giving the system's own batched dynamics (obs, action) -> next_obs,
    # for planning on the true system (model=oracle); None where there is none
    dynamics: Optional[str] = None

    def check(self) -> None:
        """Refuse an incoherent system with a message naming the key."""
        self.check_reward("env")
        require(self.task is None or "task" not in self.kwargs,
                f"env.task={self.task!r} and env.kwargs.task both set: keep one")


@dataclass
class BudgetConfig:
    N: int = MISSING  # episodes after the random one
    T: int = MISSING  # system access steps per episode
    n: int = MISSING  # rollouts per decision
    L: int = MISSING  # rollout horizon


@dataclass
class BrickConfig:
    """What every brick's schema has: its ``kind`` (the option's name) and range checks. Each
    schema (gne/schemas/) subclasses a base below with its knobs and what validation must know."""

    # keys that archived configs of this brick record and this schema no longer has, each with
    # the value at which leaving it out is the same run (a NEUTRAL knob at its default, or a
    # knob another schema took over): the archive's rehash drops them (gne/store/rehash.py)
    RETIRED: ClassVar[dict[str, Any]] = {}
    PLAIN: ClassVar[bool] = False  # True: at its defaults, the group's plain option (not a choice)
    kind: str = MISSING

    def check(self) -> None:
        """Range checks of this brick's knobs (raise ConfigError naming the key); a schema
        that extends another calls its parent's first."""


@dataclass
class ModelConfig(BrickConfig):
    """The system model p̂ (implementations: gne/models/)."""


@dataclass
class GuideConfig(BrickConfig):
    """The guide ξ (implementations: gne/guides/). Every guide has a discount ``gamma``;
    ``bootstrap_gamma`` (None: ``gamma``) is the one it trains with when a value that reads
    the guide's V (``value=bootstrap``) scores rollouts (each guide's default says why):
    :func:`trained_guide` gives the config the guide is built and hashed with."""

    NULL: ClassVar[bool] = False  # True: no guide (``guide=none``); an actor that needs one refuses it

    gamma: float = 0.99
    bootstrap_gamma: Optional[float] = field(default=None, metadata=APPLIED)

    def check(self) -> None:
        b = self.bootstrap_gamma  # refused even where no value=bootstrap applies it
        require(b is None or 0.0 <= b <= 1.0, f"guide.bootstrap_gamma must be in [0, 1], got {b}")


@dataclass
class ExplorerConfig(BrickConfig):
    """How the guide becomes n shooting policies (implementations: gne/explorers/)."""

    NEEDS_GUIDE: ClassVar[bool] = False  # True: it decorates a guide (the actor builds one)
    NULL: ClassVar[bool] = False  # True: no shooting policies (``explorer=none``: nothing to plan over)


@dataclass
class PlannerConfig(BrickConfig):
    """TRAJOPT: how imagined rollouts choose an action (implementations: gne/planning/)."""

    # False: it samples its own action sequences and plans over no explorer's shooting policies
    SHOOTS: ClassVar[bool] = True


@dataclass
class ValueConfig(BrickConfig):
    """The score of a rollout (implementations: gne/planning/values.py)."""

    NEEDS_GUIDE: ClassVar[bool] = False  # True: it reads the guide's value


@dataclass
class ActorConfig(BrickConfig):
    """ACTOR: what is deployed on the real system (implementations: gne/actors.py):
    ``planning`` (TRAJOPT over the explorer's shooting policies) or ``greedy`` (the guide
    alone: MBPO(guide)). What bricks it takes is the schema's to say, before any work."""

    def needs_guide(self, b: "Bricks") -> bool:
        """Whether this actor, with ``b``'s bricks, trains a guide."""
        raise NotImplementedError

    def check_bricks(self, b: "Bricks") -> None:
        """Refuse, in one line (ConfigError), bricks of ``b`` it would ignore or cannot use."""


@dataclass
class RunnerConfig(BrickConfig):
    """What one (config, seed) run executes (implementations: gne/runners/)."""


@dataclass
class TrackingConfig:
    uri: Optional[str] = None  # None: sqlite file `mlflow.db` at the project root
    experiment: str = "gne"
    log_traces: bool = True
    rerun: bool = False  # False: a FINISHED run with the same config and seed is reused
    # the run archive (gne.store.archive, e.g. experiments/runs) a FINISHED run saves itself
    # to; `make <artifact>` sets it. None: only the store holds the run
    archive: Optional[str] = None
    # log the actor of a FINISHED loop run as an MLflow pyfunc model under actor/ (what
    # `mlflow models serve -m runs:/<id>/actor` serves: docs/campaign.md), and register it
    # under this name if one is given
    log_actor: bool = False
    registered_model_name: Optional[str] = None


@dataclass
class Bricks:
    """What an actor is made of: the bricks' configs, the budget it plans with, its seed and
    device. One schema, the base of the run's (:class:`Config`), the fit's
    (``gne.schemas.fit.FitConfig``) and the deployed actor's (``gne.serve.decide.DeployConfig``)
    configs, so the same keys mean the same on every command line; :func:`check_bricks`
    validates it."""

    budget: BudgetConfig = MISSING  # n, L of the planner (N, T: the run's episodes)
    model: ModelConfig = MISSING
    guide: GuideConfig = MISSING
    explorer: ExplorerConfig = MISSING
    planner: PlannerConfig = MISSING
    value: ValueConfig = MISSING
    actor: ActorConfig = MISSING
    seed: int = 0
    device: str = "cpu"  # cpu | cuda | cuda:N | auto (CUDA when present); not in the config hash


@dataclass
class Config(Bricks):
    env: EnvConfig = MISSING
    runner: RunnerConfig = MISSING
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    threads: int = 1  # torch threads per job (jobs x threads <= cores)
    progress: bool = True


ACTOR_BRICKS = ("model", "guide", "explorer", "planner", "value", "actor")  # the groups of Bricks
BRICKS = (*ACTOR_BRICKS, "runner")


def register() -> None:
    """Store the root schema and every brick's (:mod:`gne.schemas`) in Hydra's ConfigStore."""
    ConfigStore.instance().store(name="base_config", node=Config)
    load_schemas()


def require(ok: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``ok``."""
    if not ok:
        raise ConfigError(message)


def positive(obj: Any, prefix: str, *keys: str) -> None:
    """Each ``obj.key`` must be >= 1; the message names ``prefix.key``."""
    for key in keys:
        value = getattr(obj, key)
        require(value >= 1, f"{prefix}.{key} must be >= 1, got {value}")


def validate(cfg: DictConfig) -> Config:
    """Type-check (OmegaConf) and range-check a composed config; return the typed object.

    Ranges are checked by each brick's schema (its ``check()``), so a new brick brings its
    own rules; whether the bricks fit the system is checked when they are built, still
    before any work.
    """
    unknown_keys(cfg)  # also a key added with +key=value
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise ConfigError(f"missing config value(s): {', '.join(missing)}")
    obj: Config = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    positive(obj.budget, "budget", "N", "T")
    require(obj.threads >= 1, f"threads must be >= 1, got {obj.threads}")
    obj.env.check()
    check_bricks(obj)
    obj.runner.check()
    return obj


def bricks_of(cfg: Bricks) -> dict[str, Any]:
    """The :class:`Bricks` fields of a config that embeds them (a run's, a fit's), e.g. to
    make another one from them (``DeployConfig(system=..., **bricks_of(cfg))``).

    Args:
        cfg: a Bricks or a config derived from it.
    Returns:
        {field name: value} of the Bricks fields alone (the values themselves, not copies).
    """
    return {f.name: getattr(cfg, f.name) for f in fields(Bricks)}


def check_bricks(b: Bricks) -> None:
    """The checks every config of an actor gets (run, fit, deploy), before any work: the
    budget's n and L, the seed, the device, each brick's ranges (its ``check()``), and whether
    the actor uses every brick it is given (its ``check_bricks``: a brick it would ignore is
    refused).

    Args:
        b: the composed bricks.
    Raises:
        ConfigError: naming the key, in one line.
    """
    positive(b.budget, "budget", "n", "L")
    require(b.seed >= 0, f"seed must be >= 0, got {b.seed}")
    check_device(b.device)  # cuda where there is none fails here, before any work
    for group in ACTOR_BRICKS:
        brick: BrickConfig = getattr(b, group)
        brick.check()
    b.actor.check_bricks(b)


def trained_guide(b: Bricks) -> GuideConfig:
    """The guide's config as it is built and hashed: ``gamma`` its ``bootstrap_gamma`` where
    the value reads the guide's V (``value=bootstrap``; the value's config is left as it is).

    Args:
        b: the composed bricks.
    Returns:
        ``b.guide``, or a copy with the bootstrap discount.
    """
    g = b.guide
    if b.value.NEEDS_GUIDE and g.bootstrap_gamma is not None:
        return replace(g, gamma=g.bootstrap_gamma)
    return g


def compose(*overrides: str) -> Config:
    """The validated config that ``python -m gne.run <overrides>`` would run (for
    benchmarks, scripts and notebooks)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    register()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return validate(hydra_compose("config", overrides=list(overrides)))


def hashed(obj: Any, f: Field) -> bool:
    """Whether field ``f`` of the config dataclass ``obj`` counts in the config hash: not an
    :data:`APPLIED` knob, not a :data:`NEUTRAL` one at its default."""
    if f.metadata.get("applied"):
        return False
    return not (f.metadata.get("neutral") and getattr(obj, f.name) == f.default)


def flatten(obj: Any, prefix: str = "", hashing: bool = False) -> dict[str, Any]:
    """Flatten a (dataclass or dict) config to dotted keys, for MLflow params; ``hashing``
    leaves out the :data:`NEUTRAL` knobs that are at their default and every :data:`APPLIED`
    knob."""
    if is_dataclass(obj):
        items = [(f.name, getattr(obj, f.name)) for f in fields(obj) if not hashing or hashed(obj, f)]
    elif isinstance(obj, dict):
        items = list(obj.items())
    else:
        return {prefix: obj}
    out: dict[str, Any] = {}
    for key, value in items:
        name = f"{prefix}.{key}" if prefix else str(key)
        if is_dataclass(value) or (isinstance(value, dict) and value):
            out.update(flatten(value, name, hashing))
        else:
            out[name] = value
    return out


# -- the config hash: which runs are the same run --------------------------------------------
# top-level keys that never change a run's numbers: the report shows them apart from a run's
# config (no runner's ``uses`` names them, so the hash never sees them either)
UNHASHED_PREFIXES = ("tracking.", "threads", "progress")


def relevant(cfg: Config) -> dict[str, Any]:
    """The flattened config values that can change a run's numbers: the seed and the knobs
    of exactly the bricks the run uses, as its runner declares them (``uses``). So a knob
    added to (or retuned in) a brick a run does not use does not orphan its finished runs,
    and tracking, threads and progress never count."""
    from gne.bricks import RUNNERS  # the runners register themselves there

    keep: dict[str, Any] = {"seed": cfg.seed}
    for group, obj in RUNNERS.get(cfg.runner).uses(cfg).items():
        keep.update(flatten(obj, group, hashing=True))
    return keep


def group_hash(cfg: Config) -> str:
    """:func:`config_hash` without the seed: the runs a table pools over seeds (tag ``gne.group``)."""
    flat = {k: v for k, v in relevant(cfg).items() if k != "seed"}
    return hashlib.sha1(json.dumps(flat, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_hash(cfg: Config) -> str:
    """Hash of every result-relevant config value (:func:`relevant`), seed included."""
    flat = relevant(cfg)
    return hashlib.sha1(json.dumps(flat, sort_keys=True, default=str).encode()).hexdigest()[:16]
