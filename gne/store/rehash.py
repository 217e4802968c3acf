"""Whether an archived run is still the run its folder names: its ``config.yaml``, read by the
current code, must hash to the folder's name (the config hash reuse matches).

A code change can give the same recorded values another hash (a knob added to or dropped
from a brick the run uses, a hashing rule changed). Planning would then not ask for the old
hash and the record would only be dead weight; but a record whose hash says one config while
its values are another (a folder copied or edited by hand, a hash that changed meaning) would
be reused silently as a run of the wrong config. :func:`gne.store.archive.restore` leaves
both kinds in the archive, with one warning line each, and restores the rest.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf

from gne.config import BRICKS, BrickConfig, config_hash, register, validate
from gne.errors import describe
from gne.pins import paper_choices
from gne.store.display import command_overrides
from gne.store.location import project_root

HASH_TAG = "gne.config_hash"


class Rehasher:
    """The config hash of archived records under the current code: the command a run was made
    with (tag ``mlflow.source.name``; a record without one: ``env=<system>``) composed as
    ``gne.run`` composes it now, so that each config group has the code's schema and a knob
    the record lacks its default; the recorded ``config.yaml`` (less the keys its schemas
    retired: :func:`drop_retired`) merged over it, validated and hashed
    (:func:`gne.config.config_hash`). A context manager (Hydra's config search path); each
    command is composed once (a composition takes about half a second)."""

    def __enter__(self) -> "Rehasher":
        from hydra import initialize_config_dir
        from hydra.core.global_hydra import GlobalHydra

        register()
        if GlobalHydra.instance().is_initialized():  # left by a caller that composed before
            GlobalHydra.instance().clear()
        self._ctx = initialize_config_dir(config_dir=str(project_root() / "conf"), version_base="1.3")
        self._ctx.__enter__()
        self._base: dict[tuple[str, ...], Any] = {}
        return self

    def __exit__(self, *exc: Any) -> None:
        self._ctx.__exit__(*exc)

    def __call__(self, rec: dict[str, Any]) -> str:
        """The config hash of one record.

        Args:
            rec: an archived record as :func:`gne.store.archive.archived` gives it (its
                ``folder`` holds ``config.yaml``).

        Returns:
            The 16-hex-digit hash the current code gives its recorded config.

        Raises:
            FileNotFoundError: the record has no config.yaml; any error of composing or
            validating it (e.g. a value the code no longer has).
        """
        from hydra import compose

        yaml_file = Path(rec["folder"]) / "config.yaml"
        if not yaml_file.is_file():
            raise FileNotFoundError("no config.yaml to check its hash against")
        tags = rec.get("tags", {})
        words = command_overrides(tags.get("mlflow.source.name", "")) or [f"env={tags.get('gne.env', '')}"]
        # the seed (in a multirun command a list) and where the run was stored: from the yaml
        words = [w for w in words if not w.lstrip("+~").startswith(("seed=", "tracking.", "hydra"))]
        # the groups a command leaves to the defaults were the paper's options when it ran
        # (a later run's config.yaml records every value, so merged over them it is unchanged)
        env = next((w.split("=", 1)[1] for w in words if w.lstrip("+").startswith("env=")), "acrobot")
        key = tuple([*paper_choices(words, env), *words])
        if key not in self._base:
            self._base[key] = compose("config", overrides=list(key))
        recorded = OmegaConf.load(yaml_file)
        if isinstance(recorded, DictConfig):
            drop_retired(self._base[key], recorded)
        merged = OmegaConf.merge(self._base[key], recorded)
        if not isinstance(merged, DictConfig):  # a yaml list merged into the config's mapping
            raise TypeError(f"{yaml_file} is not a mapping")
        return config_hash(validate(merged))


def drop_retired(base: DictConfig, recorded: DictConfig) -> None:
    """Leave out of a recorded config the keys its bricks' schemas retired at the value that
    makes leaving them out the same run (:attr:`gne.config.BrickConfig.RETIRED`), so that
    the record merges into the code's schema; a key at another value stays (and fails the
    merge: that record cannot be vouched for).

    Args:
        base: the config the record's command composes now (each group typed by its schema).
        recorded: the record's config.yaml, edited in place.
    """
    for group in BRICKS:
        node, schema = recorded.get(group), OmegaConf.get_type(base, group) if group in base else None
        if not (isinstance(node, DictConfig) and isinstance(schema, type) and issubclass(schema, BrickConfig)):
            continue
        for k, v in schema.RETIRED.items():
            if k in node and node[k] == v:
                del node[k]


def stale(rehash: Rehasher, rec: dict[str, Any]) -> Optional[str]:
    """Why an archived record must not be restored, or None when it may.

    Args:
        rehash: an entered :class:`Rehasher`.
        rec: the record (``folder`` and ``tags`` as :func:`gne.store.archive.archived` gives).

    Returns:
        One phrase (its tag is not its folder's name; its config does not hash with this
        code; it hashes to another value), or None.
    """
    folder: Path = rec["folder"]
    chash = rec.get("tags", {}).get(HASH_TAG)
    if chash != folder.name:
        return f"its {HASH_TAG} {chash} is not its folder's name"
    try:
        now = rehash(rec)
    except Exception as err:  # noqa: BLE001  (whatever fails, the record cannot be vouched for)
        return f"its config.yaml does not hash with this code ({describe(err)})"
    if now != chash:
        return f"its config.yaml hashes to {now} with this code (the config hash changed): not reused"
    return None
