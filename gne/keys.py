"""The keys of a config schema, for the messages that refuse an unknown one: the close match
and the valid keys (:func:`keys_hint`), and the keys Hydra adds with ``+key=value`` without a
word (:func:`unknown_keys`)."""
from __future__ import annotations

import difflib
from dataclasses import fields, is_dataclass
from typing import Any, Optional

from gne.errors import ConfigError


def field_names(object_type: Any) -> list[str]:
    """The keys of a schema (a dataclass type), its private fields left out; none for another type.

    Args:
        object_type: a schema, or anything else.
    Returns:
        the field names, in their order.
    """
    if object_type is not None and is_dataclass(object_type):
        return [f.name for f in fields(object_type) if not f.name.startswith("_")]
    return []


def keys_hint(key: Optional[str], object_type: Any) -> str:
    """`` (did you mean 'x'? valid keys: ...)`` for an unknown ``key`` of a schema.

    Args:
        key: the key refused.
        object_type: the schema it is not in.
    Returns:
        the hint, or "" where ``object_type`` is no schema.
    """
    names = field_names(object_type)
    if not names:
        return ""
    close = difflib.get_close_matches(str(key), names, n=1) if key else []
    mean = f"did you mean {close[0]!r}? " if close else ""
    return f" ({mean}valid keys: {', '.join(names)})"


def unknown_keys(cfg: Any) -> None:
    """Refuse keys a schema does not have, also those added with ``+key=value`` (Hydra adds
    them to a structured config without a word).

    Args:
        cfg: the composed config (a DictConfig with structured nodes).
    Raises:
        ConfigError: ``<key>: no such key`` with the close match and the valid keys.
    """
    from omegaconf import DictConfig, OmegaConf

    def walk(node: Any, prefix: str) -> None:
        if not isinstance(node, DictConfig):
            return
        kind = OmegaConf.get_type(node)
        names = field_names(kind)
        for key in node.keys():
            full = f"{prefix}{key!s}"
            if names and key not in names:
                raise ConfigError(f"{full}: no such key{keys_hint(str(key), kind)}")
            walk(node._get_node(key), f"{full}.")  # unresolved: an interpolation is not read

    walk(cfg, "")
