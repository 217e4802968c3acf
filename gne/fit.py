"""``python -m gne.fit system=<name> logs=<path or glob>``: learn from logged live tests.

For a system described by its file alone (``conf/system/``): read and validate the logs
(``gne.logs``, before any work), fit the model and train the guide exactly as the loop does
after that many episodes (episode τ = the number of logged episodes: every RNG seeded from
(seed, τ), ``Model.fit`` on all traces, ``actor.update``), and record one MLflow run: the
config, the logs' content hash and row counts, the fit report, the held-out one-step and
H-step error per observable, and the actor for the next live test (``actor/``, an MLflow
pyfunc model; ``registered_model_name=...`` registers it).

The held-out errors come from a second model fitted without the last ``holdout`` episodes:
the deployed model is fitted on every episode, as the loop's is. ``previous=runs:/<id>/actor``
(the round before's actor) continues its model and guide, as the loop continues them from
one episode to the next: rounds of fits on the loop's own traces end with the loop's model
and guide, bit for bit (tests/test_campaign.py).

This module is the command and its config: it imports Hydra and the schemas, so that bad
input (a key, a value, a log file or column) is refused in a second; the fit itself is
:mod:`gne.fitting`.
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from gne.cli import captured, cli
from gne.config import check_bricks, register, require
from gne.errors import ConfigError
from gne.keys import unknown_keys
from gne.logfiles import check_logs
from gne.schemas.fit import FitConfig


def validate(cfg: DictConfig) -> FitConfig:
    """Type- and range-check a composed fit config.

    Args:
        cfg: the config Hydra composed from ``conf/fit.yaml``.
    Returns:
        the typed config, checked as every actor's bricks are (:func:`gne.config.check_bricks`).
    """
    unknown_keys(cfg)  # also a key added with +key=value
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise ConfigError(f"missing config value(s): {', '.join(missing)}")
    c: FitConfig = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    c.system.check()
    require(c.holdout >= 0, f"holdout must be >= 0, got {c.holdout}")
    require(c.error_horizon is None or c.error_horizon >= 1,
            f"error_horizon must be >= 1 or null, got {c.error_horizon}")
    require(c.threads >= 1, f"threads must be >= 1, got {c.threads}")
    check_bricks(c)
    return c


CONF = Path(__file__).resolve().parents[1] / "conf"
MEMBER = "model@model.member"  # the override that names an ensemble's members' model


def check_overrides(overrides: list[str]) -> None:
    """Refuse, in one line, what Hydra would refuse with an unresolved ``${env}``: the
    ensemble's members follow ``env`` (``conf/model/ensemble.yaml``), which gne.run has and
    gne.fit, whose system is a file, has not; so ``model=ensemble`` here names its members'
    model.

    Args:
        overrides: the command line's overrides (``key=value``, ``+key=value``, ...).
    Raises:
        ConfigError: ``model=ensemble`` without ``model@model.member=<option>``.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    if chosen.get("model") == "ensemble" and MEMBER not in chosen:
        options = sorted(p.stem for p in (CONF / "model").glob("*.yaml") if p.stem not in ("ensemble", "oracle"))
        raise ConfigError(f"model=ensemble in gne.fit needs its members' model (gne.fit has no env group to "
                          f"take it from): add {MEMBER}=<{'|'.join(options)}>, e.g. {MEMBER}=acrobot")


def with_guide(overrides: list[str]) -> list[str]:
    """The overrides, with ``guide=sac`` added for a system whose actions are a box (the
    default guide, DQN, takes discrete actions) unless a ``guide=`` is given.

    Args:
        overrides: the command line's overrides.
    Returns:
        them, or them and ``guide=sac``.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    if "guide" in chosen:
        return overrides
    path = CONF / "system" / f"{chosen.get('system', 'acrobot')}.yaml"
    try:
        loaded = OmegaConf.load(path)
    except (OSError, ValueError):
        return overrides  # Hydra says what is wrong with the system file
    actions = loaded.get("actions") if isinstance(loaded, DictConfig) else None
    actions = actions if isinstance(actions, DictConfig) else {}
    box = actions.get("n") is None and "low" in actions
    return [*overrides, "guide=sac"] if box else overrides


def with_fixed_split(overrides: list[str]) -> list[str]:
    """The overrides, with the model's validation split fixed per transition
    (``model.valid_split=fixed``; an ensemble's members': ``model.member.valid_split``)
    unless given: a round's ``fit/valid_nll`` never scores a transition an earlier round's
    warm fit trained on. The oracle fits nothing.

    Args:
        overrides: the command line's overrides.
    Returns:
        them, or them and the split.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    model = chosen.get("model", "acrobot")
    key = "model.member.valid_split" if model == "ensemble" else "model.valid_split"
    if model == "oracle" or key in chosen:
        return overrides
    return [*overrides, f"{key}=fixed"]


def compose(*overrides: str) -> FitConfig:
    """The validated config that ``python -m gne.fit <overrides>`` would run (for scripts,
    benchmarks and notebooks), as :func:`gne.config.compose` is for ``gne.run``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    overrides = tuple(with_fixed_split(with_guide(list(overrides))))
    check_overrides(list(overrides))
    register()
    conf = CONF
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return validate(hydra_compose("fit", overrides=list(overrides)))



register()


@hydra.main(version_base="1.3", config_path="../conf", config_name="fit")
@captured
def _hydra_main(cfg: DictConfig) -> None:
    c = validate(cfg)
    check_logs(c.logs, c.system)  # a missing file or column: refused before a fit's libraries load
    from gne.fitting import fit  # torch, MLflow and the bricks

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = fit(c)
    print(json.dumps({"run_id": res.run_id, "actor": res.actor_uri,
                      **{k: v for k, v in res.report.items() if math.isfinite(v)}}, indent=1))


def main() -> None:
    import sys

    from gne.cli import exit_with

    sys.argv = [sys.argv[0], *with_fixed_split(with_guide(sys.argv[1:]))]
    try:
        check_overrides(sys.argv[1:])
    except ConfigError as err:
        exit_with(err)
    cli(_hydra_main)()


if __name__ == "__main__":
    main()
