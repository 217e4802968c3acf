"""The registries that find a brick's implementation from its config schema, one per brick
(re-exported by :mod:`gne.bricks`), and the imports that fill them.

A brick's schema lives in :mod:`gne.schemas` (``@MODELS.schema("mdn")``: stored in Hydra's
ConfigStore as ``model/base_mdn``), its implementation in the brick's package
(``@MODELS.register(MDNConfig)``). Composing and validating a config needs the schemas alone,
which import no torch, MLflow or gymnasium: a refused command line is told so at once. The
implementations are imported when a registry is first asked for one (:func:`load_bricks`).
This module imports nothing heavy either.
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Any, Callable, Generic, TypeVar

from gne.errors import BrickError

T = TypeVar("T")
S = TypeVar("S", bound=type)


class Registry(Generic[T]):
    """Implementations of one brick, keyed by their config schema (a dataclass type)."""

    def __init__(self, brick: str):
        self.brick = brick
        self._impl: dict[type, type] = {}
        self.names: dict[type, str] = {}  # schema -> its option name in conf/<brick>/

    def schema(self, name: str) -> Callable[[S], S]:
        """Class decorator of a schema (in :mod:`gne.schemas`): the option ``name`` of the
        brick, stored in Hydra's ConfigStore as ``<brick>/base_<name>`` for the yaml's
        defaults."""

        def deco(schema: S) -> S:
            from hydra.core.config_store import ConfigStore

            self.names[schema] = name
            ConfigStore.instance().store(group=self.brick, name=f"base_{name}", node=schema)
            return schema

        return deco

    def register(self, schema: type) -> Callable[[type[T]], type[T]]:
        """Class decorator: ``cls`` implements ``schema``."""

        def deco(cls: type[T]) -> type[T]:
            if schema in self._impl and self._impl[schema] is not cls:
                raise BrickError(f"{self.brick} schema {schema.__name__} registered twice")
            self._impl[schema] = cls
            return cls

        return deco

    def get(self, cfg: Any) -> type[T]:
        """The implementation of ``cfg``'s schema (a subclass of a registered schema inherits
        its brick); a BrickError naming the known schemas otherwise."""
        load_bricks()
        for klass in type(cfg).__mro__:  # a schema subclass inherits its parent's brick
            if klass in self._impl:
                return self._impl[klass]
        known = ", ".join(sorted(s.__name__ for s in self._impl))
        bases = ", ".join(f"base_{n}" for n in sorted(self.names.values()))
        kind = getattr(cfg, "kind", "?")  # any schema: a dataclass of the brick's group
        raise BrickError(f"no {self.brick} is registered for {type(cfg).__name__} (known: {known}): "
                         f"conf/{self.brick}/ yaml of {self.brick}.kind={kind} must start with a "
                         f"`defaults:` list naming its schema, one of {bases}")

    def make(self, cfg: Any, *args: Any, **kwargs: Any) -> T:
        """Build the implementation of ``cfg``'s schema: ``Impl(cfg, *args, **kwargs)``."""
        factory: Callable[..., T] = self.get(cfg)  # implementations take (cfg, ...)
        return factory(cfg, *args, **kwargs)

    def options(self) -> list[tuple[str, type]]:
        """(option name, implementation) of every schema registered with a name."""
        load_bricks()
        return [(self.names[s], c) for s, c in self._impl.items() if s in self.names]

    def schemas(self) -> list[type]:
        """Every registered schema."""
        load_bricks()
        return list(self._impl)

    def __iter__(self):
        load_bricks()
        return iter(self._impl.items())



MODELS: Registry = Registry("model")
GUIDES: Registry = Registry("guide")
EXPLORERS: Registry = Registry("explorer")
PLANNERS: Registry = Registry("planner")
VALUES: Registry = Registry("value")
ACTORS: Registry = Registry("actor")
RUNNERS: Registry = Registry("runner")

SCHEMA_PACKAGE = "gne.schemas"
BRICK_PACKAGES = ("gne.models", "gne.guides", "gne.explorers", "gne.planning", "gne.runners")
BRICK_MODULES = ("gne.actors",)
# modules of the brick packages that register nothing and import an optional extra: the brick
# that needs one imports it when it is built (JAX takes seconds to import, and may be absent)
LAZY_MODULES = frozenset({"gne.guides.sbx_jax"})
_loaded = {"schemas": False, "bricks": False}


def _import_all(package: str) -> None:
    pkg = importlib.import_module(package)
    for info in pkgutil.iter_modules(pkg.__path__):
        if f"{package}.{info.name}" not in LAZY_MODULES:
            importlib.import_module(f"{package}.{info.name}")


def load_schemas() -> None:
    """Import every module of :mod:`gne.schemas`, so that each schema is stored in Hydra's
    ConfigStore (what composing a config needs)."""
    if not _loaded["schemas"]:
        _import_all(SCHEMA_PACKAGE)
        _loaded["schemas"] = True


def load_bricks() -> None:
    """Import every module of the brick packages (but :data:`LAZY_MODULES`), so that each
    implementation registers itself (torch and the rest come with them)."""
    if _loaded["bricks"]:
        return
    load_schemas()
    for package in BRICK_PACKAGES:
        _import_all(package)
    for name in BRICK_MODULES:
        importlib.import_module(name)
    _loaded["bricks"] = True
